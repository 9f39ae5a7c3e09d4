"""Which readings the data leave open: for each selected effect, the other candidates whose held-out error cannot be
told from its own.

Two readings of the record are compared on the held-out window, sample by sample. The *selected* reading is the
calibrated model; a *rival* reading replaces one selected effect by another candidate, refitted on the fit window
jointly with the other selected effects (Gauss-Newton from the candidate's fit alone, as the selection refits what
it keeps).
Rivals are the candidates that the selection would accept on their own (:func:`~.fit.improves` against the
reference model): an effect that explains nothing, or only with a parameter on a bound of its range, is no reading
of the data; and a rival stands in for a selected effect only where the two explain a kind of structure in common
(:func:`could_stand_for`).

The test is Diebold and Mariano's (1995) of equal expected loss. The loss of a reading at sample t is
``L(t) = sum_s e_s(t)^2 / MSE_s,ref`` over X and F (each signal's squared error relative to the reference model's
held-out mean square, so that X and F weigh as in the held-out ratio; a sample where a signal is not usable adds
nothing). With ``d(t) = L_selected(t) - L_rival(t)``, the statistic is ``mean(d) / sqrt(LRV / n)``, where the
long-run variance LRV is the Newey-West (Bartlett kernel) estimate with the bandwidth of Andrews' (1991) AR(1)
plug-in rule. The residuals of a model against a plant are far from white (slow drifts, flow pulsation), and so
is ``d``: the HAC variance allows for that, where a plain t-test would call every small difference significant.
The p-value is two-sided from the normal distribution; a rival with ``p >= ALPHA`` cannot be told from the
selected reading and joins its group. Under strong autocorrelation a Newey-West test rejects somewhat more often
than its nominal level (about 10 % instead of 5 % for an AR(1) difference with rho = 0.8 over 600 samples): it
leans towards telling readings apart, so a group of two or more is a firm finding.

The selection ranks the candidates by their fits alone, before the joint refit; a rival refitted the same way as
the selected effects can come out better. When the test says a rival reading is better (``p < ALPHA`` in its
favour), it replaces the selected effect and the groups are formed again around it (once: :func:`identify`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import norm

from ..effects import get_effect
from .fit import (Candidate, Evaluator, Problem, Selection, Step, _worker_evaluator, evaluate_candidate, improves,
                  polish)
from .records import OUTPUT_SIGNALS

#: Two readings whose held-out losses differ with p >= ALPHA (two-sided) cannot be told apart.
ALPHA = 0.05
#: The Bartlett bandwidth is capped at this fraction of the series: beyond it the estimate has too few lag
#: products to mean anything (a drift that slow is a trend of the window, not noise around it).
MAX_BANDWIDTH_FRACTION = 0.25


def andrews_bandwidth(d: np.ndarray) -> float:
    """Bartlett-kernel bandwidth S of Andrews' (1991, eq. 6.4) AR(1) plug-in rule: ``1.1447 (alpha n)^(1/3)`` with
    ``alpha = 4 rho^2 / ((1 - rho)^2 (1 + rho)^2)``, ``rho`` the lag-1 autocorrelation of ``d``."""
    n = len(d)
    x = d - d.mean()
    denom = float(np.dot(x, x))
    if n < 3 or denom == 0.0:
        return 1.0
    rho = float(np.clip(np.dot(x[:-1], x[1:]) / denom, -0.99, 0.99))
    alpha = 4.0 * rho**2 / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
    return float(np.clip(1.1447 * (alpha * n) ** (1.0 / 3.0), 1.0, MAX_BANDWIDTH_FRACTION * n))


def long_run_variance(d: np.ndarray, bandwidth: float) -> float:
    """Newey-West estimate of the long-run variance of ``d``: autocovariances weighted by ``1 - j / bandwidth``
    (Bartlett) for the lags ``j < bandwidth``."""
    n = len(d)
    x = d - d.mean()
    lrv = float(np.dot(x, x)) / n
    for j in range(1, int(math.ceil(bandwidth))):
        w = 1.0 - j / bandwidth
        if w <= 0.0:
            break
        lrv += 2.0 * w * float(np.dot(x[:-j], x[j:])) / n
    return max(lrv, 0.0)


def diebold_mariano(loss_a: np.ndarray, loss_b: np.ndarray) -> dict:
    """Test of equal expected loss of two readings over the same samples.

    Returns the statistic (< 0: ``a`` has the lower loss), the two-sided p-value, the mean loss difference, the
    bandwidth used and the number of samples.
    """
    d = np.asarray(loss_a, float) - np.asarray(loss_b, float)
    d = d[np.isfinite(d)]
    n = len(d)
    if n < 3:
        return {"statistic": 0.0, "p_value": 1.0, "mean_difference": 0.0, "bandwidth": 0.0, "n": n}
    bandwidth = andrews_bandwidth(d)
    lrv = long_run_variance(d, bandwidth)
    mean = float(d.mean())
    if lrv <= 0.0:  # the two readings are the same model on these samples
        stat, p = 0.0, 1.0
    else:
        stat = mean / math.sqrt(lrv / n)
        p = float(2.0 * norm.sf(abs(stat)))
    return {"statistic": float(stat), "p_value": p, "mean_difference": mean, "bandwidth": bandwidth, "n": n}


def held_loss(res: dict[str, np.ndarray], held: dict[str, np.ndarray], ref_mse: dict[str, float]) -> np.ndarray:
    """Per-sample loss of the module docstring over the held-out window (``held[s]``: its usable samples of s)."""
    window = np.zeros(len(res[OUTPUT_SIGNALS[0]]), dtype=bool)
    for s in OUTPUT_SIGNALS:
        window |= held[s][:len(window)]
    loss = np.zeros(int(window.sum()))
    for s in OUTPUT_SIGNALS:
        e = np.where(held[s][:len(window)], res[s], 0.0)[window]
        loss += np.nan_to_num(e) ** 2 / max(ref_mse[s], 1e-12)
    return loss


@dataclass(frozen=True)
class Reading:
    """One reading of the record: its effects and parameters, judged on the held-out window."""

    replaced: str  # the selected effect this reading replaces ('' for the selected reading itself)
    effect: str  # the effect that stands in its place
    candidate: Candidate
    loss: np.ndarray = field(repr=False)  # per held-out sample (held_loss)


@dataclass(frozen=True)
class Group:
    """A selected effect and the rivals the data cannot tell from it."""

    effects: tuple[str, ...]  # the selected effect first, then the rivals in it by held-out loss, lowest first
    statistic: float | None
    p_value: float | None
    tests: tuple[dict, ...]  # one per rival: effect, statistic, p_value, mean_difference, bandwidth, n, ...
    readings: dict[str, Reading] = field(repr=False, default_factory=dict)  # effect -> its reading

    def to_dict(self) -> dict:
        return {"effects": list(self.effects), "statistic": self.statistic, "p_value": self.p_value,
                "alpha": ALPHA, "tests": [dict(t) for t in self.tests]}


def rivals(ranking, reference: Candidate, selected, margin: float) -> list[Candidate]:
    """The candidates, each fitted alone, that the selection would accept on their own and did not select."""
    return [c for c in ranking if c.effect not in selected and improves(c, reference, margin)[0]]


def could_stand_for(rival: str, effect: str) -> bool:
    """Whether ``rival`` is a reading of the structure ``effect`` explains: they share a kind of structure
    (``Effect.explains``). A quantisation, say, explains a lattice that no other effect makes, and a valve law no
    lattice, so the one is never tried in the other's place."""
    return bool(set(get_effect(rival).explains) & set(get_effect(effect).explains))


def _replacement(problem: Problem, others: dict, name: str, start: dict) -> tuple[Candidate, dict]:
    """Effect ``name`` in place of a selected one: refitted jointly with the ``others`` (Gauss-Newton, as the
    selection refits what it keeps) from their selected values and its own fit alone (``start``), and judged on
    the held-out window (in a worker)."""
    ev = _worker_evaluator(problem)
    k = sum(len(get_effect(n).parameters) for n in [*others, name])
    start_all = {**others, name: start}
    cand = evaluate_candidate(ev, polish(ev, list(start_all), start_all), k, effect=name)
    _stats, res, _ratio = ev.held_out(cand.values)
    return cand, res


def identify(problem: Problem, ranking, reference: Candidate, selection: Selection, *, margin: float,
             executor=None) -> tuple[Selection, list[Group]]:
    """The confounded groups of the selected effects (one group per selected effect, in the order selected), and
    the selection, with a selected effect replaced by a rival that the test finds better (module docstring)."""
    groups = _groups(problem, ranking, reference, selection, margin=margin, executor=executor)
    better = [(g, t) for g in groups for t in g.tests if t["statistic"] > 0 and t["p_value"] < ALPHA]
    if not better:
        return selection, groups
    group, test = max(better, key=lambda gt: gt[1]["statistic"])
    old, new = group.effects[0], test["effect"]
    reading = group.readings[new].candidate
    values = {(new if n == old else n): dict(reading.values[new if n == old else n]) for n in selection.values}
    why = (f"refitted with the other selected effects, its held-out loss is lower than {old}'s (Diebold-Mariano "
           f"statistic {test['statistic']:+.2f}, p = {test['p_value']:.2g}); held-out ratio "
           f"{selection.final.ratio:.3f} -> {reading.ratio:.3f}")
    steps = (*selection.steps, Step(old, False, f"replaced by {new}"),
             Step(new, True, f"replaces {old}: {why}", ratio=reading.ratio,
                  delta_bic=reading.bic - selection.final.bic))
    swapped = Selection(values=values, steps=steps, final=reading)
    return swapped, _groups(problem, ranking, reference, swapped, margin=margin, executor=executor)


def _groups(problem: Problem, ranking, reference: Candidate, selection: Selection, *, margin: float,
            executor=None) -> list[Group]:
    if not selection.values:
        return []
    ev = Evaluator(problem)
    selected = list(selection.values)
    ref_mse = {s: problem.ref_rms_held[s] ** 2 for s in OUTPUT_SIGNALS}
    _stats, res_sel, _ratio = ev.held_out(selection.values)
    loss_sel = held_loss(res_sel, ev.held_mask, ref_mse)
    open_ = rivals(ranking, reference, selected, margin)
    jobs = [({n: v for n, v in selection.values.items() if n != a}, a, c) for a in selected for c in open_
            if could_stand_for(c.effect, a)]
    args = ([problem] * len(jobs), [o for o, _, _ in jobs], [c.effect for *_, c in jobs],
            [c.values[c.effect] for *_, c in jobs])
    if executor is not None and jobs:
        done = list(executor.map(_replacement, *args))
    else:
        done = list(map(_replacement, *args))
    groups = []
    for a in selected:
        own = Reading("", a, selection.final, loss_sel)
        tests, readings = [], {a: own}
        for (others, replaced, c), (cand, res) in zip(jobs, done):
            if replaced != a:
                continue
            reading = Reading(a, c.effect, cand, held_loss(res, ev.held_mask, ref_mse))
            readings[c.effect] = reading
            dm = diebold_mariano(loss_sel, reading.loss)
            tests.append({"effect": c.effect, **dm, "held_out_ratio": cand.ratio,
                          "rms_X": cand.held["X"]["rms"], "rms_F": cand.held["F"]["rms"],
                          "parameters": cand.values[c.effect], "confounded": dm["p_value"] >= ALPHA})
        inside = sorted((t for t in tests if t["confounded"]), key=lambda t: float(readings[t["effect"]].loss.mean()))
        if inside:  # the weakest evidence that the group belongs together
            weakest = min(inside, key=lambda t: t["p_value"])
        elif tests:  # the strongest rival the data still tell apart
            weakest = max(tests, key=lambda t: t["p_value"])
        else:
            weakest = None
        groups.append(Group(effects=(a, *[t["effect"] for t in inside]),
                            statistic=None if weakest is None else weakest["statistic"],
                            p_value=None if weakest is None else weakest["p_value"],
                            tests=tuple(tests), readings=readings))
    return groups


def _params(values: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in values.items())


def markdown_lines(doc: dict) -> list[str]:
    """The report's section on what the data leave open, from ``report.json``'s ``confounded`` and
    ``separating``."""
    lines = ["## What the data leave open (held-out window)", ""]
    if not doc["selected"]:
        return lines + ["No effect was selected, so there is no reading to single out.", ""]
    lines += [f"Each selected effect is compared with every rival, refitted in its place; the Diebold–Mariano test "
              f"on their held-out losses, whose variance allows for the residuals' autocorrelation, says whether "
              f"this record can tell the two apart (p ≥ {ALPHA:g}: it cannot; the terms are defined at the end).",
              ""]
    designs = {tuple(d["effects"]): d for d in doc.get("separating", [])}
    for g in doc["confounded"]:
        a, rest = g["effects"][0], g["effects"][1:]
        tests = g["tests"]
        if not tests:
            lines += [f"- `{a}` has no rival: no other candidate that explains the same kind of structure lowers "
                      f"the held-out error on its own."]
        elif not rest:
            worst = ", ".join(f"`{t['effect']}` (DM statistic {t['statistic']:+.2f}, p = {t['p_value']:.2g})"
                              for t in tests)
            lines += [f"- The data single out `{a}`: every rival is told apart from it: {worst}."]
        else:
            names = " or ".join(f"`{n}`" for n in g["effects"])
            lines += [f"- The data leave open whether the record shows {names}: in `{a}`'s place, "
                      + "; ".join(f"`{t['effect']}` ({_params(t['parameters'])}) gives held-out RMS X "
                                  f"{t['rms_X']:.2f} %, F {t['rms_F']:.2f} % (DM statistic {t['statistic']:+.2f}, "
                                  f"p = {t['p_value']:.2g})" for t in tests if t["effect"] in rest)
                      + ". Over this record's operating range they explain the data equally well."]
            for b in rest:
                d = designs.get((a, b))
                if d:
                    s = d["separation"]
                    lines += [f"  The test run [`{d['file']}`]({d['file']}) ({d['excitation']}, "
                              f"{d['duration_s']:g} s at P1 {d['operating_point']['P1'] / 1e3:.0f} kPa, P2 "
                              f"{d['operating_point']['P2'] / 1e3:.0f} kPa, T1 {d['operating_point']['T1']:.0f} °C) "
                              f"tells `{a}` from `{b}`: after either reading refits its own parameters, their outputs "
                              f"are predicted to differ by "
                              f"{s['sigma']:.2f} noise σ RMS (X {s['signals']['X']['rms']:.2f} σ, F "
                              f"{s['signals']['F']['rms']:.2f} σ; σ = the held-out residual RMS, X "
                              f"{d['noise_pct']['X']:.2f} %, F {d['noise_pct']['F']:.2f} % of span). A "
                              f"calibration on that run would find a DM statistic near "
                              f"{s['expected_statistic']:.1f} over its held-out half, were the noise white."]
    rows = [(g["effects"][0], t["effect"], _params(t["parameters"]), f"{t['rms_X']:.2f}", f"{t['rms_F']:.2f}",
             f"{t['held_out_ratio']:.3f}", f"{t['statistic']:+.2f}", f"{t['p_value']:.2g}",
             "cannot be told apart" if t["confounded"] else "told apart")
            for g in doc["confounded"] for t in g["tests"]]
    if rows:
        from .._text import markdown_table

        lines += ["", *markdown_table(("selected", "rival", "rival refitted", "held-out RMS X [%]",
                                        "held-out RMS F [%]", "held-out ratio", "DM statistic", "p", "verdict"),
                                       rows).splitlines()]
    return lines + [""]
