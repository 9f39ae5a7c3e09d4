"""The selection's rule against fits pushed onto a bound holds through the joint refits, not only in the tests of
the candidates: a refit that would put a parameter on a bound of its range keeps the fit it started from."""

from __future__ import annotations

from damadics_bench.calibrate import fit as F

NAME = "positioner_parameters"
INSIDE = {NAME: {"gain": 40.0, "supply_pa": 240e3, "spring_preload_m": 0.01, "spring_n_per_m": 60e3}}


def refit_to(monkeypatch, values: dict, objective: float, previous: F.Candidate) -> F.Candidate:
    """F._refit from ``previous`` when its Gauss-Newton steps end at ``values`` with ``objective``."""
    monkeypatch.setattr(F, "polish", lambda ev, names, start: F.Fit(values, objective, {}, 1))
    monkeypatch.setattr(F, "evaluate_candidate", lambda ev, fitted, k, **labels: F.Candidate(
        fitted.values, fitted.objective, {}, 1, **labels))
    return F._refit(None, [NAME], previous.values, previous)[0]


def test_a_refit_onto_a_bound_keeps_the_fit_it_started_from(monkeypatch):
    previous = F.Candidate(INSIDE, -1.0, {}, 1, effect=NAME)
    on_bound = {NAME: {**INSIDE[NAME], "supply_pa": 140e3}}  # the lowest supply a positioner takes
    assert F.pushed_to_bounds(on_bound) == [f"{NAME}.supply_pa"]
    assert refit_to(monkeypatch, on_bound, -2.0, previous) is previous  # better, but on a bound
    within = {NAME: {**INSIDE[NAME], "supply_pa": 200e3}}
    assert refit_to(monkeypatch, within, -2.0, previous).values == within  # better and inside: taken
    assert refit_to(monkeypatch, within, -0.5, previous) is previous  # inside but worse


def test_the_step_says_whether_the_refit_was_taken(monkeypatch):
    previous = F.Candidate(INSIDE, -1.0, {}, 1, ratio=0.9, effect=NAME)
    monkeypatch.setattr(F, "evaluate_candidate", lambda ev, fitted, k, **labels: F.Candidate(
        fitted.values, fitted.objective, {}, 1, ratio=0.8, **labels))
    for values, objective, note in (
            ({NAME: {**INSIDE[NAME], "supply_pa": 140e3}}, -2.0,
             "the refit (Gauss-Newton) was not taken, as it put positioner_parameters.supply_pa on a bound of its "
             "range: ratio 0.900"),
            (INSIDE, -0.5, "the refit (Gauss-Newton) found nothing better: ratio 0.900"),
            ({NAME: {**INSIDE[NAME], "gain": 60.0}}, -2.0, "refitted (Gauss-Newton): ratio 0.800")):
        monkeypatch.setattr(F, "polish", lambda ev, names, start, v=values, j=objective: F.Fit(v, j, {}, 1))
        assert F._refit(None, [NAME], INSIDE, previous)[1] == note
