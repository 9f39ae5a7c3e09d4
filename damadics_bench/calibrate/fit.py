"""Fitting the candidate effects, ranking them and choosing a combination.

Each candidate's parameters are fitted on the fit window, in coordinates normalised to [0, 1] over the effect's
bounds: a scrambled Sobol design of 4-16 points (plus the switched-off point) picks the start, a few Gauss-Newton
steps (scipy least_squares, fast where the error surface is smooth) and bounded Nelder-Mead (derivative-free, for
the kinks that backlash, dead zones and friction put in the surface) refine it.
Scan periods are profiled over multiples of the record's sample time (:data:`ON_SAMPLE_GRID`), quantisation steps on
the lattice the record's readings lie on (:data:`FROM_LATTICE`); saturation limits start at the record's extreme
readings (:data:`FROM_EXTREMES`). The reading effects (drift, quantisation, saturation) and the sensors' gains and
biases act on the kernel's outputs, so the kernel is not re-run while only they change (:meth:`Evaluator.model`).

The objective is the Gaussian log-likelihood of the fit-window residuals with one variance per signal, written
relative to the reference model: ``J = sum_s (n_s / N) ln(MSE_s / MSE_s,ref)`` (0 for the reference model, -0.1
for 10 % less mean-square error). The same likelihood gives AIC and BIC with the effect's parameter count.

Candidates are judged on the held-out window by the geometric mean over X and F of RMS / RMS_ref (1 for the
reference model) and ranked by it. Selection is greedy forward selection (:func:`select`): starting from the best
candidate, each round fits every remaining candidate with the chosen ones held and keeps the one that lowers the
held-out error most, if the held-out ratio falls by at least ``MARGIN``, the held-out RMS of X or F by at least
``ABS_MARGIN_PCT`` and BIC falls. Joint refits (Gauss-Newton with scipy's least_squares) keep the comparisons
fair. An effect that does not improve the held-out error is never selected.
"""

from __future__ import annotations

import itertools
import math
import os
import time
import uuid
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, minimize
from scipy.stats import qmc

from .._pool import Pool, worker_count
from ..effects import EFFECTS, get_effect, with_effects
from ..physics.parameters import STEP_S, get_model
from ..simulate.driver import steps_per_row
from .records import OUTPUT_SIGNALS, Record
from .residuals import Windows, error_stats, residuals, simulate_record

#: A candidate (or the next effect of a combination) must lower the held-out error ratio by this fraction. On a
#: record of the reference model with noise (test_synthetic, 6-min windows) fitted effects move it by under 0.5 %;
#: the effects kept on the Lublin hour lower it by 3.5 % each.
MARGIN = 0.02
#: ... and lower the held-out RMS of X or F by at least this much [% of span]: a fifth of the transducer noise
#: (sigma 0.14 %), so that refitting what is left near the noise floor never counts as an effect.
ABS_MARGIN_PCT = 0.03


@dataclass
class Problem:
    """Everything a worker needs (picklable): the record, its windows, the reference model's errors."""

    record: Record
    windows: Windows
    base: str = "dablib-1.22"
    ref_mse_fit: dict = field(default_factory=dict)  # per signal, fit window [%^2]
    ref_rms_held: dict = field(default_factory=dict)  # per signal, held-out window [%]
    token: str = field(default_factory=lambda: uuid.uuid4().hex)  # identifies the problem in worker processes


@dataclass(frozen=True)
class Fit:
    """Effect parameters fitted on the fit window."""

    values: dict[str, dict[str, float]]  # effect -> parameter -> value (the held effects included)
    objective: float  # J of the module docstring: 0 for the reference model, lower is better
    mse_fit: dict[str, float]  # per signal, fit window [%^2]
    evaluations: int  # model runs spent


@dataclass(frozen=True)
class Candidate(Fit):
    """A fit judged on the held-out window."""

    held: dict[str, dict] = field(default_factory=dict)  # per signal, error measures (residuals.error_stats)
    ratio: float = 1.0  # held-out error ratio (held_ratio)
    aic: float = math.nan
    bic: float = math.nan
    effect: str = ""  # the effect this candidate adds
    time_s: float = 0.0  # time spent fitting and judging it
    worker: int | None = None  # the process that did


@dataclass(frozen=True)
class Step:
    """One decision of the greedy selection."""

    effect: str
    accepted: bool
    reason: str
    ratio: float | None = None
    delta_bic: float | None = None
    time_s: float | None = None


@dataclass(frozen=True)
class Selection:
    values: dict[str, dict[str, float]]  # the chosen effects' parameters, in the order they were added
    steps: tuple[Step, ...]
    final: Candidate | None  # the chosen combination judged on the held-out window (None: nothing chosen)


#: Nelder-Mead stops when the simplex spans less than 0.5 % of every parameter's range and the objective varies by
#: less than 0.01 % of mean-square error across it.
XATOL, FATOL = 5e-3, 1e-4


#: Gauss-Newton iterations (scipy least_squares 'trf', forward differences) between the screen and Nelder-Mead.
GN_STEPS = 5
#: Sobol points of the start screen per fitted parameter (rounded up to a power of two).
SCREEN_PER_PARAMETER = 4
#: ActuatorParams fields whose values are scan periods: fitted only on multiples of the record's sample time. A
#: hold period that is not commensurate with the logging grid aliases, so the error surface is a needle at the true
#: period (cv_sample_timing injected with a 2 s hold: J = -7.9 at 2.0 s, -1.1 at 1.9 s and 2.1 s) that no
#: continuous search finds.
ON_SAMPLE_GRID = frozenset({"cv_hold_s"})
#: ActuatorParams fields of quantisation steps and the reading each belongs to: profiled on the step of the
#: record's own lattice (:func:`lattice_step`) and 0. A step a hair off the true one moves most lattice points by
#: whole steps, so the error surface is a needle there too.
FROM_LATTICE = {"x_quantum": "X", "f_quantum": "F"}
#: Fields profiled (not searched continuously, not moved by the joint refits).
PROFILED = ON_SAMPLE_GRID | frozenset(FROM_LATTICE)
#: Saturation limits and the reading each belongs to: a search starts with them at the record's extreme readings
#: where at least SATURATED_SHARE of the samples sit there (within LEVEL_TOLERANCE); the others stay off.
FROM_EXTREMES = {"x_sat_low": ("X", np.min), "x_sat_high": ("X", np.max), "f_sat_low": ("F", np.min),
                 "f_sat_high": ("F", np.max)}
SATURATED_SHARE = 0.01
#: Two readings closer than this [span units] sit on the same level: far below the transducer noise (1.4e-3) and
#: far above the rounding of a logged percentage (1e-12).
LEVEL_TOLERANCE = 1e-9
#: A quantisation is selected when at least this share of the held-out readings lie on its lattice. Under squared
#: error it cannot win: where the noise is not far below the step, the best prediction of a rounded noisy reading
#: is the unrounded value (rounding the model's noise-free output raises the error: 0.333 -> 0.335 % for a 1 %
#: step in 0.14 % noise). Its evidence is the likelihood: a continuous reading lands on a lattice with probability
#: 0, so readings that all lie on one are explained only by a model that puts them there. One reading in a
#: thousand off the lattice is allowed for a value the logger wrote otherwise.
LATTICE_SHARE = 0.999


def on_lattice(y: np.ndarray, step: float) -> float:
    """The share of the finite readings ``y`` [span units] that lie on the lattice of multiples of ``step``."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if not len(y) or step <= 0:
        return 0.0
    return float(np.mean(np.abs(y / step - np.round(y / step)) * step <= 10 * LEVEL_TOLERANCE))


def lattice_step(y: np.ndarray, max_levels_share: float = 0.25) -> float | None:
    """The step [span units] of the lattice a reading ``y`` lies on (every value a whole multiple of it), or None
    when it lies on none: fewer distinct levels than ``max_levels_share`` of the samples, each a multiple of the
    smallest gap between them."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if len(y) < 20:
        return None
    levels = np.unique(np.round(y / LEVEL_TOLERANCE) * LEVEL_TOLERANCE)
    if len(levels) < 2 or len(levels) > max_levels_share * len(y):
        return None
    step = float(np.min(np.diff(levels)))
    on = np.abs(levels / step - np.round(levels / step)) * step
    return step if float(on.max()) <= 10 * LEVEL_TOLERANCE else None


def saturation_start(y: np.ndarray, field: str) -> float | None:
    """Where a saturation limit ``field`` (of FROM_EXTREMES) starts on a reading ``y``: its extreme, when at least
    SATURATED_SHARE of the samples sit there; else None (the limit starts off)."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if not len(y):
        return None
    level = float(FROM_EXTREMES[field][1](y))
    return level if np.mean(np.abs(y - level) <= LEVEL_TOLERANCE) >= SATURATED_SHARE else None


class Space:
    """The parameters of a list of effects as one vector, normalised to [0, 1] over their bounds."""

    def __init__(self, names):
        self.names = tuple(names)
        self.params = [(name, p) for name in self.names for p in get_effect(name).parameters]
        self.lower = np.array([p.lower for _, p in self.params])
        self.width = np.array([p.upper - p.lower for _, p in self.params])

    def __len__(self):
        return len(self.params)

    def values(self, u) -> dict[str, dict[str, float]]:
        x = self.lower + np.clip(np.asarray(u, float), 0.0, 1.0) * self.width
        out: dict[str, dict[str, float]] = {name: {} for name in self.names}
        for (name, p), v in zip(self.params, x):
            out[name][p.name] = float(v)
        return out

    def unit(self, values: dict[str, dict[str, float]] | None = None) -> np.ndarray:
        """Normalised coordinates of ``values`` (the switched-off values where absent)."""
        values = values or {}
        x = np.array([values.get(name, {}).get(p.name, p.off) for name, p in self.params])
        return np.clip((x - self.lower) / self.width, 0.0, 1.0)


class Evaluator:
    """Runs the model for effect parameter values and scores it on the windows."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.record = problem.record
        self.base = get_model(problem.base)
        w = problem.windows
        self.fit_stop = w.fit_s[1]
        n_fit = round(self.fit_stop / self.record.sample_time_s)
        self.fit_mask = {s: w.mask(self.record, "fit", s)[:n_fit] for s in OUTPUT_SIGNALS}
        self.held_mask = {s: w.mask(self.record, "held", s) for s in OUTPUT_SIGNALS}
        n = {s: int(self.fit_mask[s].sum()) for s in OUTPUT_SIGNALS}
        self.n_fit = n
        self.weights = {s: n[s] / sum(n.values()) for s in OUTPUT_SIGNALS}
        self.evaluations = 0

    def model(self, values, duration_s: float | None = None) -> dict[str, np.ndarray]:
        """The model's X and F (span units, noise off) with the effects ``values``, over the first ``duration_s``.

        The kernel runs only for the effects that act inside it: the reading effects (drift, quantisation,
        saturation) and a sensor's gain and bias are applied to its outputs, so a fit that moves only those re-runs
        nothing (:func:`simulate_record`)."""
        return simulate_record(self.record, with_effects(self.base, values), duration_s)

    def fit_residuals(self, values) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """Residuals [% of span] of the usable fit-window samples, per signal, and their mean squares."""
        self.evaluations += 1
        model = self.model(values, self.fit_stop)
        res = residuals(self.record, model)
        e = {s: res[s][self.fit_mask[s]] for s in OUTPUT_SIGNALS}
        return e, {s: float(np.mean(e[s] ** 2)) for s in OUTPUT_SIGNALS}

    def fit_mse(self, values) -> dict[str, float]:
        return self.fit_residuals(values)[1]

    def objective(self, mse: dict[str, float]) -> float:
        ref = self.problem.ref_mse_fit
        return sum(self.weights[s] * math.log(max(mse[s], 1e-12) / max(ref[s], 1e-12)) for s in OUTPUT_SIGNALS)

    def information(self, mse: dict[str, float], k: int) -> dict[str, float]:
        """-2 log-likelihood of the fit-window residuals (one variance per signal), AIC and BIC."""
        m2ll = sum(self.n_fit[s] * (math.log(2 * math.pi * max(mse[s], 1e-12)) + 1) for s in OUTPUT_SIGNALS)
        n = sum(self.n_fit.values())
        return {"aic": m2ll + 2 * k, "bic": m2ll + k * math.log(n)}

    def held_out(self, values) -> tuple[dict, dict, float]:
        """Held-out error measures, the full-record residuals, and the held-out error ratio."""
        model = self.model(values)
        res = residuals(self.record, model)
        stats = {s: error_stats(res[s][self.held_mask[s]]) for s in OUTPUT_SIGNALS}
        params = with_effects(self.base, values)
        for s in OUTPUT_SIGNALS:
            step = getattr(params, f"{s.lower()}_quantum")
            if step > 0:
                stats[s]["on_lattice"] = on_lattice(self.record.outputs[s][self.held_mask[s]], step)
        ratio = held_ratio(stats, self.problem.ref_rms_held)
        return stats, res, ratio


def held_ratio(stats: dict, ref_rms: dict) -> float:
    """Geometric mean over X and F of held-out RMS / reference RMS."""
    logs = [math.log(max(stats[s]["rms"], 1e-9) / max(ref_rms[s], 1e-9)) for s in OUTPUT_SIGNALS]
    return float(math.exp(sum(logs) / len(logs)))


def fit(ev: Evaluator, names, *, fixed=None, start=None, screen=True, step=0.2) -> Fit:
    """Fit the parameters of effects ``names`` (others in ``fixed`` held) on the fit window.

    Parameters in :data:`PROFILED` are profiled: with ``screen`` every multiple of the record's sample time within
    their bounds is tried for a scan period, 0 and the record's own lattice step for a quantisation step (the
    others fitted for each); without it they stay at their ``start`` values. Without ``start`` the search starts
    where the record points (:func:`data_start`).
    """
    fixed = fixed or {}
    space = Space(names)
    cache: dict[tuple, tuple[float, dict]] = {}

    scale = {s: 1.0 / math.sqrt(max(ev.problem.ref_mse_fit[s], 1e-12)) for s in OUTPUT_SIGNALS}

    def run(u):
        u = np.clip(u, 0.0, 1.0)
        key = tuple(np.round(u, 6))
        if key not in cache:
            e, mse = ev.fit_residuals({**fixed, **space.values(u)})
            cache[key] = (ev.objective(mse), mse, np.concatenate([e[s] * scale[s] for s in OUTPUT_SIGNALS]))
        return cache[key]

    def f(u):
        return run(u)[0]

    def r(u):
        return run(u)[2]

    u0 = space.unit(start if start is not None else data_start(ev, names, fixed))
    grid = [i for i, (_, p) in enumerate(space.params) if p.field in PROFILED]
    free = [i for i in range(len(space)) if i not in grid]
    combos = [()]
    if grid and screen:
        dt = ev.record.sample_time_s
        levels = []
        for i in grid:
            lo, hi = space.lower[i], space.lower[i] + space.width[i]
            field_ = space.params[i][1].field
            if field_ in FROM_LATTICE:
                step_ = lattice_step(ev.record.outputs[FROM_LATTICE[field_]])
                # the record's own step where it has one (the likelihood's choice, see LATTICE_SHARE), else off
                values = np.array([step_] if step_ is not None and lo < step_ <= hi else [0.0])
            else:
                values = dt * np.arange(math.ceil(lo / dt - 1e-9), math.floor(hi / dt + 1e-9) + 1)
            levels.append((values - lo) / space.width[i])
        combos = list(itertools.product(*levels))
    best_u, best_j = None, math.inf
    for combo in combos:
        base = u0.copy()
        for i, v in zip(grid, combo):
            base[i] = v
        u, j = _search(f, r, base, free, screen=screen, step=step)
        if j < best_j:
            best_u, best_j = u, j
    j, mse, _ = cache[tuple(np.round(np.clip(best_u, 0.0, 1.0), 6))]
    return Fit(values={**fixed, **space.values(best_u)}, objective=j, mse_fit=mse, evaluations=len(cache))


#: Periods [s] a drift's oscillation is screened on (log-spaced over the effect's range): for each, the drift is
#: linear in its rate and the oscillation's two quadratures, a least-squares fit to the residual.
DRIFT_PERIODS = 32


def drift_start(ev: Evaluator, name: str, fixed: dict) -> dict[str, float]:
    """Rate, amplitude, period and phase of a reading's drift (effect ``name``) fitted by least squares to what the
    model with the ``fixed`` effects leaves in that reading on the fit window, the best of DRIFT_PERIODS periods;
    the drift surface has a local minimum at every period, so a search needs a start near the right one."""
    effect = get_effect(name)
    signal = effect.signals[0]
    e, _mse = ev.fit_residuals(fixed)
    mask = ev.fit_mask[signal]
    t = (np.arange(len(mask)) * (steps_per_row(ev.record.sample_time_s) * STEP_S))[mask]
    y = e[signal] / 100.0  # span units
    period = {p.name: p for p in effect.parameters}["period_s"]
    best = (math.inf, {})
    for tp in np.geomspace(period.lower, period.upper, DRIFT_PERIODS):
        w = 2.0 * math.pi / tp
        basis = np.column_stack([t / 3600.0, np.sin(w * t), np.cos(w * t)])  # a drift is 0 at t = 0
        coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
        sse = float(np.sum((y - basis @ coef) ** 2))
        if sse < best[0]:
            amplitude = math.hypot(coef[1], coef[2])
            best = (sse, {"rate_per_h": float(coef[0]), "amplitude": amplitude, "period_s": float(tp),
                          "phase_rad": math.atan2(coef[2], coef[1])})
    bounds = {p.name: (p.lower, p.upper) for p in effect.parameters}
    return {k: min(max(v, bounds[k][0]), bounds[k][1]) for k, v in best[1].items()}


def data_start(ev: Evaluator, names, fixed: dict | None = None) -> dict[str, dict[str, float]]:
    """Where the fit of effects ``names`` starts, read off the record: saturation limits at its extreme readings
    where it sits there (:func:`saturation_start`), a drift from a least-squares screen of the residual
    (:func:`drift_start`); every other parameter off."""
    out: dict[str, dict[str, float]] = {}
    for name in names:
        if name.endswith("_sensor_drift"):
            out[name] = drift_start(ev, name, fixed or {})
        for p in get_effect(name).parameters:
            if p.field in FROM_EXTREMES:
                level = saturation_start(ev.record.outputs[FROM_EXTREMES[p.field][0]], p.field)
                if level is not None and p.lower <= level <= p.upper:
                    out.setdefault(name, {})[p.name] = level
    return out


def _search(f, r, base, free, *, screen, step):
    """Minimise ``f`` over the coordinates ``free`` of ``base``: Sobol screen, a few Gauss-Newton steps on the
    residual vector ``r`` (fast where the surface is smooth), then bounded Nelder-Mead (for the kinks)."""
    k = len(free)
    if k == 0:
        return base, f(base)

    def full(v):
        u = base.copy()
        u[free] = np.clip(v, 0.0, 1.0)
        return u

    best_v = base[free].copy()
    best_j = f(full(best_v))
    if screen:
        for v in qmc.Sobol(d=k, scramble=True, seed=12345).random_base2(
                math.ceil(math.log2(SCREEN_PER_PARAMETER * k))):
            j = f(full(v))
            if j < best_j:
                best_v, best_j = v, j
    nm_fev = 20 * (1 + k)
    sol = least_squares(lambda v: r(full(v)), best_v, bounds=(0.0, 1.0), method="trf", diff_step=2e-3,
                        max_nfev=GN_STEPS)
    j = f(full(sol.x))
    if j < best_j:
        best_v, best_j = np.clip(sol.x, 0.0, 1.0), j
        nm_fev, step = nm_fev // 4, min(step, 0.05)  # Nelder-Mead only polishes what Gauss-Newton found
    simplex = [best_v]
    for i in range(k):  # steps into the box, towards its wider side
        v = best_v.copy()
        v[i] = v[i] + step if v[i] + step <= 1.0 or v[i] < 0.5 else v[i] - step
        simplex.append(np.clip(v, 0.0, 1.0))
    opt = minimize(lambda v: f(full(v)), best_v, method="Nelder-Mead", bounds=[(0.0, 1.0)] * k,
                   options={"initial_simplex": np.array(simplex), "xatol": XATOL, "fatol": FATOL, "maxfev": nm_fev})
    if opt.fun < best_j:
        best_v, best_j = np.clip(opt.x, 0.0, 1.0), f(full(opt.x))
    return full(best_v), best_j


def evaluate_candidate(ev: Evaluator, fitted: Fit, k_total: int, **labels) -> Candidate:
    """``fitted`` judged on the held-out window, with AIC and BIC for ``k_total`` parameters."""
    stats, _res, ratio = ev.held_out(fitted.values)
    info = ev.information(fitted.mse_fit, k_total)
    return Candidate(**vars(fitted), held=stats, ratio=ratio, aic=info["aic"], bic=info["bic"], **labels)


# -- candidates in worker processes ------------------------------------------------------------------------------

_evaluator: Evaluator | None = None  # the worker process's evaluator, built by its initializer


def _start_worker(problem: Problem) -> None:
    """Executor initializer: build the worker's evaluator once (the record, its windows and masks)."""
    global _evaluator
    _evaluator = Evaluator(problem)


def _worker_evaluator(problem: Problem) -> Evaluator:
    """The evaluator of this process: the initializer's, or (run in the calling process) a new one."""
    return _evaluator if _evaluator is not None and _evaluator.problem.token == problem.token else Evaluator(problem)


def _fit_one(problem: Problem, name: str) -> Candidate:
    return _fit_with(_worker_evaluator(problem), name)


def _fit_with(ev: Evaluator, name: str) -> Candidate:
    t0 = time.perf_counter()
    fitted = fit(ev, [name])
    return evaluate_candidate(ev, fitted, len(get_effect(name).parameters), effect=name,
                              time_s=time.perf_counter() - t0, worker=os.getpid())


def worker_pool(jobs: int | None = None, problem: Problem | None = None) -> Pool:
    """Processes for the candidate fits (the package's :class:`~damadics_bench._pool.Pool`: spawned, safe with numba
    and threads, killed on an interruption). With ``problem``, each builds that problem's evaluator once, at its
    start; a pool without one (kept for several calibrations) builds an evaluator per task."""
    init = {"initializer": _start_worker, "initargs": (problem,)} if problem is not None else {}
    return Pool(worker_count(jobs), name="damadics-calibrate", **init)


def fit_candidates(problem: Problem, names=None, jobs: int | None = None, executor=None) -> list[Candidate]:
    """Fit every candidate effect on its own, in ``jobs`` processes (or on ``executor``), and rank them."""
    names = list(names or [e.name for e in EFFECTS])
    # the costliest (most parameters) first, so the processes finish together
    order = sorted(names, key=lambda n: -len(get_effect(n).parameters))
    jobs = worker_count(jobs, len(order))
    if executor is not None:
        results = list(executor.map(_fit_one, [problem] * len(order), order))
    elif jobs == 1:
        ev = Evaluator(problem)
        results = [_fit_with(ev, n) for n in order]
    else:
        with worker_pool(jobs, problem) as pool:
            results = list(pool.map(_fit_one, [problem] * len(order), order))
    return rank(results)


def rank(results: list[Candidate]) -> list[Candidate]:
    return sorted(results, key=lambda r: (r.ratio, r.bic))


def improves(trial: Candidate, current: Candidate, margin: float = MARGIN) -> tuple[bool, str]:
    """Whether ``trial`` beats ``current`` by the selection's margins with physically plausible parameters, and
    the numbers that decided it. A fit that pushes a parameter onto a bound of its range (other than its off value)
    is not plausible: the data asked for more than the effect can give, so the effect would stand in for something
    else, and it is not selected however much it lowers the error."""
    drop = max(current.held[s]["rms"] - trial.held[s]["rms"] for s in OUTPUT_SIGNALS)
    pushed = pushed_to_bounds(trial.values)
    lattice = [s for s in OUTPUT_SIGNALS if "on_lattice" in trial.held[s] and "on_lattice" not in current.held[s]]
    if lattice:  # a quantisation added: judged by the likelihood of the readings (LATTICE_SHARE)
        share = min(trial.held[s]["on_lattice"] for s in lattice)
        ok = share >= LATTICE_SHARE and not pushed
        why = (f"{100 * share:.1f} % of the held-out {' and '.join(lattice)} readings lie on its lattice (needs >= "
               f"{100 * LATTICE_SHARE:g} %: a continuous reading lands on a lattice with probability 0), held-out "
               f"ratio {current.ratio:.3f} -> {trial.ratio:.3f}")
        if pushed:
            why += f"; {', '.join(pushed)} on a bound of its range (needs none)"
        return ok, why
    ok = (trial.ratio <= current.ratio * (1.0 - margin) and drop >= ABS_MARGIN_PCT
          and trial.bic < current.bic and not pushed)
    why = (f"held-out ratio {current.ratio:.3f} -> {trial.ratio:.3f} (needs <= "
           f"{current.ratio * (1 - margin):.3f}), largest RMS drop {drop:+.3f} % (needs >= "
           f"{ABS_MARGIN_PCT:g}), BIC {trial.bic - current.bic:+.1f}")
    if pushed:
        why += f"; {', '.join(pushed)} on a bound of its range (needs none)"
    return ok, why


def pushed_to_bounds(values: dict[str, dict[str, float]]) -> list[str]:
    """``effect.parameter`` for every parameter of ``values`` fitted onto a bound of its range (other than its off
    value: :meth:`~damadics_bench.effects.library.Effect.pushed_to_bound`)."""
    return [f"{name}.{p}" for name, v in values.items() for p in get_effect(name).pushed_to_bound(v)]


def _trial(problem: Problem, name: str, chosen: dict, start: dict) -> Candidate:
    """Effect ``name`` fitted with the ``chosen`` effects held, judged on the held-out window (in a worker)."""
    return _trial_with(_worker_evaluator(problem), name, chosen, start)


def _trial_with(ev: Evaluator, name: str, chosen: dict, start: dict) -> Candidate:
    t0 = time.perf_counter()
    k = sum(len(get_effect(n).parameters) for n in [*chosen, name])
    fitted = fit(ev, [name], fixed=chosen, start={name: start}, screen=False, step=0.1)
    return evaluate_candidate(ev, fitted, k, effect=name, time_s=time.perf_counter() - t0)


def select(problem: Problem, ranking: list[Candidate], reference: Candidate, margin: float = MARGIN,
           executor=None) -> Selection:
    """Greedy combination of the ranked candidates, measured against the ``reference`` model.

    Only candidates that improved on their own (by the margins of :func:`improves`) are tried. The best is kept
    and refitted (Gauss-Newton), so that a trial is never credited with what a better fit of the effects already
    chosen would have given. Then, round by round, every remaining candidate is fitted with the chosen effects held
    (the trials of a round are independent and run on ``executor`` when given); the one that lowers the held-out
    error most is kept if it passes the margins, everything kept is refitted jointly, and the next round starts.
    """
    ev = Evaluator(problem)
    steps: list[Step] = []
    useful = []
    for cand in ranking:
        ok, why = improves(cand, reference, margin)
        if ok:
            useful.append(cand)
        else:
            steps.append(Step(cand.effect, False, f"on its own: {why}"))
    if not useful:
        return Selection(values={}, steps=tuple(steps), final=None)
    t0 = time.perf_counter()
    first = useful[0]
    current, refit_note = _refit(ev, [first.effect], first.values, first)
    steps.append(Step(first.effect, True, f"best candidate on its own: {improves(first, reference, margin)[1]}; "
                                          f"{refit_note}",
                      ratio=current.ratio, delta_bic=current.bic - reference.bic, time_s=time.perf_counter() - t0))
    pending = useful[1:]
    while pending:
        chosen = current.values
        args = ([c.effect for c in pending], [chosen] * len(pending), [c.values[c.effect] for c in pending])
        if executor is not None:
            trials = list(executor.map(_trial, [problem] * len(pending), *args))
        else:
            trials = list(map(_trial_with, [ev] * len(pending), *args))
        verdicts = [improves(trial, current, margin) for trial in trials]
        passing = [i for i, (ok, _) in enumerate(verdicts) if ok]
        best = min(passing, key=lambda i: trials[i].ratio) if passing else None
        if best is not None:
            t0 = time.perf_counter()
            refitted, refit_note = _refit(ev, list(trials[best].values), trials[best].values, trials[best])
            refit_s = time.perf_counter() - t0
        for i, (cand, trial) in enumerate(zip(pending, trials)):
            ok, why = verdicts[i]
            reason = f"added to {'+'.join(chosen)}: {why}"
            if i == best:
                reason += f"; all jointly: {refit_note}"
            elif ok:
                reason += f"; passes, but {pending[best].effect} does better"
            steps.append(Step(cand.effect, i == best, reason, ratio=trial.ratio, delta_bic=trial.bic - current.bic,
                              time_s=trial.time_s + (refit_s if i == best else 0.0)))
        if best is None:
            break
        current = refitted
        pending = [c for i, c in enumerate(pending) if i != best]
    return Selection(values={n: dict(v) for n, v in current.values.items()}, steps=tuple(steps), final=current)


def _refit(ev: Evaluator, names, start, previous: Candidate) -> tuple[Candidate, str]:
    """Joint refit of ``names`` from ``start`` (Gauss-Newton), and what became of it for the selection's steps: the
    previous state if the refit is not better, or if it pushes a parameter onto a bound of its range (the
    selection refuses such a fit, :func:`improves`, and a refit must not bring one in after that test)."""
    k = sum(len(get_effect(n).parameters) for n in names)
    result = polish(ev, names, start)
    if result.objective >= previous.objective:
        return previous, f"the refit (Gauss-Newton) found nothing better: ratio {previous.ratio:.3f}"
    pushed = pushed_to_bounds(result.values)
    if pushed:
        return previous, (f"the refit (Gauss-Newton) was not taken, as it put {', '.join(pushed)} on a bound of its "
                          f"range: ratio {previous.ratio:.3f}")
    refitted = evaluate_candidate(ev, result, k, effect=previous.effect)
    return refitted, f"refitted (Gauss-Newton): ratio {refitted.ratio:.3f}"


def polish(ev: Evaluator, names, start, *, iterations: int = 6) -> Fit:
    """A few bounded Gauss-Newton steps (scipy least_squares, 'trf') from ``start`` on the fit-window residuals,
    each signal scaled by its RMS at the start, so that the sum of squares is the objective's local quadratic form.
    Long correlated valleys (kvs against the exponent, gain against supply) are where Nelder-Mead crawls."""
    space = Space(names)
    u0 = space.unit(start)
    free = [i for i, (_, p) in enumerate(space.params) if p.field not in PROFILED]
    _e0, mse0 = ev.fit_residuals(space.values(u0))
    scale = {s: 1.0 / math.sqrt(max(mse0[s], 1e-12)) for s in OUTPUT_SIGNALS}
    seen: dict[tuple, dict] = {}

    def unit(v):
        u = u0.copy()
        u[free] = np.clip(v, 0.0, 1.0)
        return u

    def fun(v):
        e, mse = ev.fit_residuals(space.values(unit(v)))
        seen[tuple(np.round(v, 9))] = mse
        return np.concatenate([e[s] * scale[s] for s in OUTPUT_SIGNALS])

    values, mse = space.values(u0), mse0
    if free:
        sol = least_squares(fun, u0[free], bounds=(0.0, 1.0), method="trf", diff_step=2e-3, x_scale=1.0,
                            max_nfev=iterations)
        mse1 = seen.get(tuple(np.round(sol.x, 9))) or ev.fit_mse(space.values(unit(sol.x)))
        if ev.objective(mse1) < ev.objective(mse):
            values, mse = space.values(unit(sol.x)), mse1
    return Fit(values=values, objective=ev.objective(mse), mse_fit=mse, evaluations=len(seen) + 1)
