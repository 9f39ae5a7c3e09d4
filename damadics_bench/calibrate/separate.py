"""The test run that separates two readings of a record that the record itself cannot tell apart.

Two readings fitted to the same record agree on it: they differ where the record did not go. A short test run that
drives the valve there tells them apart. The candidate excitations are the ones a valve engineer runs: steps (up
from the typical opening, down, and back), ramps, and the valve-signature sweep (CV slowly from 5 % to 95 % and
back, and the same as a staircase). Each starts at the record's typical opening, held for the start-up time that
calibration skips, and repeats its pattern to the end, so that both the fit and the held-out half of a calibration
on the measured run see it. Every change of CV is a ramp between knots on the sample grid (a step takes
``SLEW_S``): a record logged at the sample time then holds the input exactly. P1, P2 and T1 stay at the record's
operating point (their medians).

Both readings are simulated (noise off) with their fitted parameters over every candidate; the difference of
their outputs, in units of the record's noise (the held-out residual RMS the calibrated model leaves, per signal),
is what the run would show. A calibration on the measured run refits each reading, though, and a reading absorbs
whatever part of the difference its own parameters can produce: a flow-meter gain and bias match any valve law at
two openings, so steps between two levels separate nothing once refitted. The separation is therefore what is left
of the difference after either reading refits the parameters of its effect to the other's outputs (least squares
on the finite-difference sensitivities, the smaller of the two remainders). The excitation kept is the one with
the largest separation in the weaker of the two halves. The separation is stated as the RMS over the samples
after start-up of ``sqrt(sum_s (dy_s / sigma_s)^2)``: by how many noise sigma the two readings' outputs differ at
a typical sample of the run. With white noise, a calibration on the measured run would find the Diebold-Mariano
statistic of the wrong reading near ``sqrt(n) * separation / 2`` over its ``n`` held-out samples (the wrong
reading's loss exceeds the right one's by ``d = 2 e delta + delta^2``: mean ``delta^2``, sd ``2 sigma delta``);
the design states it as ``expected_statistic``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .._files import atomic_write_text
from ..effects import get_effect, with_effects
from ..scenario import load_scenario, scenario_from_dict
from ..simulate import run
from .records import OUTPUT_SIGNALS, Record
from .residuals import PCT

#: The test run: at most 15 minutes (a test an operator grants between batches).
DURATION_S = 900.0
#: The opening stays within these fractions, away from the travel stops.
CV_LOW, CV_HIGH = 0.05, 0.95
#: The run's first part is held at the record's typical opening: the start-up transient that calibration skips.
HOLD_S = 60.0
#: A step of CV takes this long [s]: a ramp over a few samples, so that the logged CV (interpolated between 1 s
#: samples) is the input the positioner saw, and the stem follows without slamming into its stops.
SLEW_S = 3.0
#: Sensitivities to a parameter are taken over this fraction of its range (finite differences).
JACOBIAN_STEP = 0.01
#: Seed of the written scenario.
SEED = 1


@dataclass(frozen=True)
class Excitation:
    name: str  # e.g. "signature sweep, period 420 s"
    kind: str  # steps | ramps | signature
    cv: dict  # the CV trajectory, as a scenario writes it


@dataclass(frozen=True)
class Design:
    """The separating run of two readings: its scenario, and what each candidate excitation would separate."""

    a: str  # the selected effect
    b: str  # the rival
    scenario: dict  # the scenario (without its model), ready to write
    excitation: Excitation
    separation: dict  # of the kept excitation: sigma, per-signal RMS and max [noise sigma], per-half
    candidates: tuple[dict, ...] = field(default=())  # name, kind, separation [sigma], weaker half [sigma]
    noise_pct: dict = field(default_factory=dict)  # the noise sigma used, per signal [% of span]
    time_s: float = 0.0

    @property
    def file_name(self) -> str:
        return f"separate-{self.a}-{self.b}.yaml"

    def to_dict(self) -> dict:
        return {"effects": [self.a, self.b], "file": self.file_name, "excitation": self.excitation.name,
                "kind": self.excitation.kind, "duration_s": self.scenario["duration_s"],
                "operating_point": {k: self.scenario["inputs"][k]["constant"] for k in ("P1", "P2", "T1")},
                "noise_pct": self.noise_pct, "separation_sigma": self.separation["sigma"],
                "separation": self.separation, "candidates": [dict(c) for c in self.candidates],
                "design_time_s": self.time_s}


def operating_point(record: Record) -> dict[str, float]:
    """The record's typical inputs: medians of P1 [Pa], P2 [Pa], T1 [degC] and CV [-]."""
    return {k: float(np.nanmedian(record.inputs[k])) for k in ("CV", "P1", "P2", "T1")}


def _knots(pattern, period: float, cv0: float, duration_s: float, dt: float) -> list[list[float]]:
    """CV knots: ``cv0`` held to ``HOLD_S``, then ``pattern`` (``[t, cv]`` within one period, from ``cv0`` back to
    it) repeated to the end, every time on a multiple of the sample time ``dt``, so that a record logged at ``dt``
    and interpolated linearly between its samples is the very input the plant saw."""
    out = [[0.0, cv0], [HOLD_S, cv0]]
    k = 0
    while HOLD_S + k * period < duration_s:
        for t, v in pattern:
            tt = round((HOLD_S + k * period + t) / dt) * dt
            if tt <= duration_s and tt > out[-1][0]:
                out.append([round(tt, 6), round(float(v), 4)])
        k += 1
    return out


def _square(a: float, b: float, cv0: float, dwell: float) -> tuple[list, float]:
    """One period of steps from ``cv0`` to ``b``, ``a`` and back, each level held ``dwell`` after a ``SLEW_S``
    ramp."""
    return [[0.0, cv0], [SLEW_S, b], [dwell, b], [dwell + SLEW_S, a], [2 * dwell, a],
            [2 * dwell + SLEW_S, cv0]], 2 * dwell + SLEW_S


def _triangle(a: float, b: float, cv0: float, period: float) -> tuple[list, float]:
    """One period of ramps from ``cv0`` up to ``b``, down to ``a`` and back to ``cv0`` at one rate."""
    up = period * (b - cv0) / (2 * (b - a))
    return [[0.0, cv0], [up, b], [up + period / 2, a], [period, cv0]], period


def _staircase(a: float, b: float, cv0: float, levels: int, dwell: float) -> tuple[list, float]:
    """One period of a staircase from ``a`` up to ``b`` in ``levels`` levels and down again, each held ``dwell``
    after a ``SLEW_S`` ramp."""
    values = np.linspace(a, b, levels)
    values = np.concatenate([values, values[-2::-1], [cv0]])
    pattern, t = [[0.0, cv0]], 0.0
    for v in values:
        pattern += [[t + SLEW_S, v], [t + dwell, v]]
        t += dwell
    return pattern, t


def candidate_excitations(cv0: float, duration_s: float = DURATION_S, dt: float = 1.0) -> list[Excitation]:
    """Steps, ramps and signature sweeps over ``duration_s``, each after ``HOLD_S`` at the opening ``cv0``."""
    lo, hi = CV_LOW, CV_HIGH
    cv0 = float(np.clip(cv0, lo, hi))
    pct = lambda v: f"{100 * v:.0f}"
    wide, mid, narrow = (lo, hi), (max(lo, cv0 - 0.3), min(hi, cv0 + 0.3)), (max(lo, cv0 - 0.15), min(hi, cv0 + 0.15))
    out = []
    for a, b in (wide, mid, narrow):
        for dwell in (15.0, 30.0, 60.0):
            pattern, period = _square(a, b, cv0, dwell)
            out.append(Excitation(f"steps {pct(a)}-{pct(b)} %, each held {dwell:g} s", "steps",
                                  {"piecewise_linear": {"points": _knots(pattern, period, cv0, duration_s, dt)}}))
    for a, b in (wide, mid):
        for period in (60.0, 140.0):
            pattern, period = _triangle(a, b, cv0, period)
            out.append(Excitation(f"ramps {pct(a)}-{pct(b)} %, period {period:g} s", "ramps",
                                  {"piecewise_linear": {"points": _knots(pattern, period, cv0, duration_s, dt)}}))
    for period in (210.0, 420.0):  # full-range sweeps: two or four in each half of the run
        pattern, period = _triangle(lo, hi, cv0, period)
        out.append(Excitation(f"signature sweep {pct(lo)}-{pct(hi)} %, period {period:g} s", "signature",
                              {"piecewise_linear": {"points": _knots(pattern, period, cv0, duration_s, dt)}}))
    for dwell in (10.0, 20.0):
        pattern, period = _staircase(lo, hi, cv0, 10, dwell)
        out.append(Excitation(f"signature staircase {pct(lo)}-{pct(hi)} % in 10 levels, each held {dwell:g} s",
                              "signature",
                              {"piecewise_linear": {"points": _knots(pattern, period, cv0, duration_s, dt)}}))
    return out


def scenario_doc(excitation: Excitation, point: dict, sample_time_s: float, a: str, b: str,
                 duration_s: float = DURATION_S) -> dict:
    return {"id": f"separate-{a}-{b}", "description": f"test run that tells {a} from {b}: {excitation.name}",
            "duration_s": duration_s, "sample_time_s": sample_time_s, "seed": SEED, "noise": True,
            "inputs": {"CV": excitation.cv, "P1": {"constant": round(point["P1"], 1)},
                       "P2": {"constant": round(point["P2"], 1)}, "T1": {"constant": round(point["T1"], 2)}}}


def _stacked(result, sigma: dict, keep: np.ndarray) -> np.ndarray:
    """X and F of a run [span units] after ``HOLD_S``, in noise sigma, one signal after the other."""
    return np.concatenate([PCT * np.asarray(result[s])[keep] / max(sigma[s], 1e-9) for s in OUTPUT_SIGNALS])


def _nudged(values: dict, effect: str) -> list[dict]:
    """``values`` with each parameter of ``effect`` moved by ``JACOBIAN_STEP`` of its range, away from the nearer
    bound."""
    out = []
    for p in get_effect(effect).parameters:
        v = values[effect][p.name]
        h = JACOBIAN_STEP * (p.upper - p.lower)
        moved = v + h if v + h <= p.upper and (v - p.lower >= p.upper - v or v - h < p.lower) else v - h
        out.append({**values, effect: {**values[effect], p.name: moved}})
    return out


def _left_after_refit(d: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """What remains of the output difference ``d`` when the reading whose sensitivities are the columns of
    ``jacobian`` refits its parameters to it (least squares, linearised)."""
    if jacobian.size == 0:
        return d
    coef, *_ = np.linalg.lstsq(jacobian, d, rcond=None)
    return d - jacobian @ coef


def separation(d: np.ndarray, jacobians: list[np.ndarray], t: np.ndarray, split_s: float) -> dict:
    """How far apart two readings' outputs lie, in noise sigma, once either refits its own parameters to the
    other's outputs (the smaller of the two): overall (after ``HOLD_S``), per signal, and in the two halves
    before and after ``split_s``; and the test statistic that separation leads to over the second half. ``d``: the stacked output difference (:func:`_stacked`); ``jacobians``: each
    reading's sensitivities to its own parameters, stacked the same way."""
    keep = t >= HOLD_S
    n = int(keep.sum())
    left = min((_left_after_refit(d, j) for j in jacobians), key=lambda r: float(r @ r))
    per_signal = left.reshape(len(OUTPUT_SIGNALS), n)
    z2 = (per_signal**2).sum(axis=0)
    tk = t[keep]
    half = [float(np.sqrt(np.mean(z2[h]))) if h.any() else 0.0 for h in (tk < split_s, tk >= split_s)]
    n_held = int((tk >= split_s).sum())
    return {"sigma": float(np.sqrt(np.mean(z2))),
            "expected_statistic": half[1] * math.sqrt(n_held) / 2.0,
            "signals": {s: {"rms": float(np.sqrt(np.mean(r**2))), "max": float(np.abs(r).max())}
                        for s, r in zip(OUTPUT_SIGNALS, per_signal)},
            "halves": half, "weaker_half": min(half),
            "before_refit_sigma": float(np.sqrt(np.mean((d.reshape(len(OUTPUT_SIGNALS), n) ** 2).sum(axis=0))))}


def design(record: Record, base, values_a: dict, values_b: dict, noise_pct: dict, a: str, b: str, *,
           fit_fraction: float = 0.5, duration_s: float = DURATION_S) -> Design:
    """The excitation that separates reading ``a`` (the effects ``values_a`` on the model ``base``) from ``b``
    (``values_b``) most, relative to the record's noise ``noise_pct`` (per signal, % of span), after either
    reading refits the parameters of its effect ``a`` or ``b``."""
    t0 = time.perf_counter()
    point = operating_point(record)
    dt = record.sample_time_s
    split = round(fit_fraction * duration_s / dt) * dt
    models = [with_effects(base, values_a), with_effects(base, values_b)]
    nudges = [[with_effects(base, v) for v in _nudged(values, e)] for values, e in ((values_a, a), (values_b, b))]
    steps = [[JACOBIAN_STEP * (p.upper - p.lower) for p in get_effect(e).parameters] for e in (a, b)]
    rows, best = [], None
    for exc in candidate_excitations(point["CV"], duration_s, dt):
        doc = scenario_doc(exc, point, dt, a, b, duration_s)
        sc = scenario_from_dict(doc, source=f"separating run {exc.name}")
        spec = sc.spec().replace(noise=False, label=sc.id)
        sim = lambda p: run(spec.replace(params=p))
        first = sim(models[0])
        t = first.time_s
        keep = t >= HOLD_S
        y = [_stacked(first, noise_pct, keep), _stacked(sim(models[1]), noise_pct, keep)]
        jacobians = [np.column_stack([(_stacked(sim(m), noise_pct, keep) - y[i]) / h
                                      for m, h in zip(nudges[i], steps[i])]) for i in (0, 1)]
        sep = separation(y[0] - y[1], jacobians, t, split)
        rows.append({"excitation": exc.name, "kind": exc.kind, "separation_sigma": sep["sigma"],
                     "weaker_half_sigma": sep["weaker_half"], "before_refit_sigma": sep["before_refit_sigma"]})
        if best is None or sep["weaker_half"] > best[2]["weaker_half"]:
            best = (exc, doc, sep)
    exc, doc, sep = best
    rows.sort(key=lambda r: -r["weaker_half_sigma"])
    return Design(a=a, b=b, scenario=doc, excitation=exc, separation=sep, candidates=tuple(rows),
                  noise_pct=dict(noise_pct), time_s=time.perf_counter() - t0)


def write_design(d: Design, out_dir: str | Path, model_file: str | None = "model.yaml") -> Path:
    """Write ``d``'s scenario as ``separate-<a>-<b>.yaml`` into ``out_dir``, naming ``model_file`` (the calibrated
    model beside it) as its model, and check that it loads."""
    path = Path(out_dir) / d.file_name
    doc = dict(d.scenario)
    if model_file:
        doc = {**{k: v for k, v in doc.items() if k != "inputs"}, "model": model_file, "inputs": doc["inputs"]}
    s = d.separation
    header = (f"# Test run that separates {d.a} from {d.b}: {d.excitation.name}.\n"
              f"# Predicted separation of the two readings' outputs, after either refits its parameters: "
              f"{s['sigma']:.2f} noise sigma RMS\n# "
              f"(X {s['signals']['X']['rms']:.2f}, F {s['signals']['F']['rms']:.2f}; noise sigma X "
              f"{d.noise_pct['X']:.2f} %, F {d.noise_pct['F']:.2f} % of span).\n"
              f"# Run it on the plant at this operating point, record CV, P1, P2, T1, X, F, and calibrate again.\n")
    atomic_write_text(path, header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=118,
                                                      allow_unicode=True))
    load_scenario(path)
    return path


def noise_sigma(held_stats: dict) -> dict[str, float]:
    """The record's noise per signal [% of span]: the held-out residual RMS of the calibrated model."""
    return {s: float(held_stats[s]["rms"]) for s in OUTPUT_SIGNALS if math.isfinite(held_stats[s]["rms"])}
