"""Fitting the candidate effects, ranking them and choosing a combination.

Each candidate's parameters are fitted on the fit window, in coordinates normalised to [0, 1] over the effect's
bounds: a scrambled Sobol design of 4-16 points (plus the switched-off point) picks the start, then bounded
Nelder-Mead refines it (derivative-free, because backlash, dead zones and friction make the error surface kinked).

The objective is the Gaussian log-likelihood of the fit-window residuals with one variance per signal, written
relative to the reference model: ``J = sum_s (n_s / N) ln(MSE_s / MSE_s,ref)`` (0 for the reference model, -0.1
for 10 % less mean-square error). The same likelihood gives AIC and BIC with the effect's parameter count.

Candidates are judged on the held-out window by the geometric mean over X and F of RMS / RMS_ref (1 for the
reference model) and ranked by it. Selection is greedy and forward: the candidates that improved on their own are
tried in rank order; each trial fits the new effect with the chosen ones held (these refitted jointly first, with
tighter tolerances), and the new effect is kept when the held-out ratio falls by at least
``MARGIN`` and BIC falls too (then everything kept is refitted jointly). An effect that does not improve the
held-out error is never selected.
"""

from __future__ import annotations

import math
import os
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from ..effects import EFFECTS, get_effect
from ..physics.parameters import ActuatorParams, get_model
from .records import OUTPUT_SIGNALS, Record
from .residuals import Windows, error_stats, residuals, simulate_record

#: A candidate (or the next effect of a combination) must lower the held-out error ratio by this fraction. Noise
#: alone moves the ratio of a fitted effect by well under 1 % on half-hour windows (test_synthetic's effect-free
#: record), real improvements on the Lublin hour are 3-20 %.
MARGIN = 0.02


@dataclass
class Problem:
    """Everything a worker needs (picklable): the record, its windows, the reference model's errors."""

    record: Record
    windows: Windows
    base: str = "dablib-1.22"
    ref_mse_fit: dict = field(default_factory=dict)  # per signal, fit window [%^2]
    ref_rms_held: dict = field(default_factory=dict)  # per signal, held-out window [%]
    token: str = field(default_factory=lambda: uuid.uuid4().hex)  # identifies the problem in worker processes


#: Nelder-Mead stops when the simplex spans less than 0.5 % of every parameter's range and the objective varies by
#: less than 0.01 % of mean-square error across it (a quarter of both for the refits of the selection).
XATOL, FATOL = 5e-3, 1e-4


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


def model_params(base: ActuatorParams, values: dict[str, dict[str, float]]) -> ActuatorParams:
    overrides = {}
    for name, vals in values.items():
        overrides.update(get_effect(name).overrides(vals))
    return base._replace(**overrides)


class Evaluator:
    """Runs the model for effect parameter values and scores it on the windows."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.record = problem.record
        self.terms = problem.record.terms()
        self.base = get_model(problem.base)
        w = problem.windows
        self.fit_stop = w.fit_s[1]
        n_fit = int(round(self.fit_stop / self.record.sample_time_s))
        self.fit_mask = {s: w.mask(self.record, "fit", s)[:n_fit] for s in OUTPUT_SIGNALS}
        self.held_mask = {s: w.mask(self.record, "held", s) for s in OUTPUT_SIGNALS}
        n = {s: int(self.fit_mask[s].sum()) for s in OUTPUT_SIGNALS}
        self.n_fit = n
        self.weights = {s: n[s] / sum(n.values()) for s in OUTPUT_SIGNALS}
        self.evaluations = 0

    def fit_mse(self, values) -> dict[str, float]:
        self.evaluations += 1
        model = simulate_record(self.record, model_params(self.base, values), self.fit_stop, self.terms)
        res = residuals(self.record, model)
        return {s: float(np.mean(res[s][self.fit_mask[s]] ** 2)) for s in OUTPUT_SIGNALS}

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
        model = simulate_record(self.record, model_params(self.base, values), None, self.terms)
        res = residuals(self.record, model)
        stats = {s: error_stats(res[s][self.held_mask[s]]) for s in OUTPUT_SIGNALS}
        ratio = held_ratio(stats, self.problem.ref_rms_held)
        return stats, res, ratio


def held_ratio(stats: dict, ref_rms: dict) -> float:
    """Geometric mean over X and F of held-out RMS / reference RMS."""
    logs = [math.log(max(stats[s]["rms"], 1e-9) / max(ref_rms[s], 1e-9)) for s in OUTPUT_SIGNALS]
    return float(math.exp(sum(logs) / len(logs)))


def fit(ev: Evaluator, names, *, fixed=None, start=None, screen=True, step=0.2, tight=False) -> dict:
    """Fit the parameters of effects ``names`` (others in ``fixed`` held) on the fit window."""
    fixed = fixed or {}
    space = Space(names)
    k = len(space)
    cache: dict[tuple, tuple[float, dict]] = {}

    def f(u):
        u = np.clip(u, 0.0, 1.0)
        key = tuple(np.round(u, 6))
        if key not in cache:
            values = {**fixed, **space.values(u)}
            mse = ev.fit_mse(values)
            cache[key] = (ev.objective(mse), mse)
        return cache[key][0]

    u0 = space.unit(start)
    best_u, best_j = u0, f(u0)
    if screen:
        design = qmc.Sobol(d=k, scramble=True, seed=12345).random_base2(int(math.ceil(math.log2(4 * k))))
        for u in design:
            j = f(u)
            if j < best_j:
                best_u, best_j = u, j
    simplex = [best_u]
    for i in range(k):  # steps into the box, towards its wider side
        v = best_u.copy()
        v[i] = v[i] + step if v[i] + step <= 1.0 or v[i] < 0.5 else v[i] - step
        simplex.append(np.clip(v, 0.0, 1.0))
    opt = minimize(f, best_u, method="Nelder-Mead", bounds=[(0.0, 1.0)] * k,
                   options={"initial_simplex": np.array(simplex), "xatol": XATOL / (4 if tight else 1),
                            "fatol": FATOL / (4 if tight else 1), "maxfev": (25 if tight else 20) * (1 + k)})
    u = np.clip(opt.x, 0.0, 1.0) if opt.fun <= best_j else best_u
    f(u)
    j, mse = cache[tuple(np.round(u, 6))]
    values = {**fixed, **space.values(u)}
    return {"values": values, "objective": j, "mse_fit": mse, "evaluations": len(cache)}


def evaluate_candidate(ev: Evaluator, names, fit_result: dict, k_total: int) -> dict:
    stats, res, ratio = ev.held_out(fit_result["values"])
    info = ev.information(fit_result["mse_fit"], k_total)
    return {**fit_result, "held": stats, "ratio": ratio, **info, "residuals": res}


# -- candidates in worker processes ------------------------------------------------------------------------------

_WORKER: dict = {}


def _evaluator(problem: Problem) -> Evaluator:
    """The worker's evaluator of ``problem`` (built once per problem and process)."""
    if _WORKER.get("token") != problem.token:
        _WORKER.update(token=problem.token, ev=Evaluator(problem))
    return _WORKER["ev"]


def _fit_one(problem: Problem, name: str) -> dict:
    ev = _evaluator(problem)
    t0 = time.perf_counter()
    result = evaluate_candidate(ev, [name], fit(ev, [name]), len(get_effect(name).parameters))
    result.pop("residuals")
    result["effect"] = name
    result["fit_time_s"] = time.perf_counter() - t0
    result["worker"] = os.getpid()
    return result


def worker_pool(jobs: int | None = None) -> ProcessPoolExecutor:
    """Processes for the candidate fits, started with 'spawn' (safe with numba and threads); reusable."""
    return ProcessPoolExecutor(max_workers=max(1, jobs or os.cpu_count() or 1), mp_context=get_context("spawn"))


def fit_candidates(problem: Problem, names=None, jobs: int | None = None, executor=None) -> list[dict]:
    """Fit every candidate effect on its own, in ``jobs`` processes (or on ``executor``), and rank them."""
    names = list(names or [e.name for e in EFFECTS])
    # the costliest (most parameters) first, so the processes finish together
    order = sorted(names, key=lambda n: -len(get_effect(n).parameters))
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(order)))
    if executor is not None:
        results = list(executor.map(_fit_one, [problem] * len(order), order))
    elif jobs == 1:
        results = [_fit_one(problem, n) for n in order]
    else:
        with worker_pool(jobs) as pool:
            results = list(pool.map(_fit_one, [problem] * len(order), order))
    return rank(results)


def rank(results: list[dict]) -> list[dict]:
    return sorted(results, key=lambda r: (r["ratio"], r["bic"]))


def select(problem: Problem, ranking: list[dict], reference: dict, margin: float = MARGIN) -> dict:
    """Greedy combination of the ranked candidates; returns the chosen values, the steps and the final state.

    Only candidates that improved on their own (held-out ratio <= 1 - margin, lower BIC) are tried, in rank order.
    Before a next candidate is tried, the chosen effects are refitted jointly with tight tolerances, so that a trial
    is never credited with what a better fit of the effects already chosen would have given; a trial fits the new
    effect with the chosen ones held, and once kept, all parameters are refitted jointly again.
    """
    ev = Evaluator(problem)
    steps = []
    useful = [c for c in ranking if c["ratio"] <= 1.0 - margin and c["bic"] < reference["bic"]]
    for cand in ranking:
        if not any(cand is u for u in useful):
            steps.append({"effect": cand["effect"], "accepted": False,
                          "reason": f"on its own, held-out ratio {cand['ratio']:.3f} (needs <= {1 - margin:.3f}) "
                                    f"and BIC {cand['bic'] - reference['bic']:+.1f} vs the reference model"})
    if not useful:
        return {"values": {}, "steps": steps, "final": {"ratio": 1.0, "values": {}}}
    first = useful[0]
    current = first
    steps.append({"effect": first["effect"], "accepted": True, "ratio": first["ratio"],
                  "delta_bic": first["bic"] - reference["bic"], "time_s": 0.0,
                  "reason": f"best candidate: held-out ratio {first['ratio']:.3f}, "
                            f"BIC {first['bic'] - reference['bic']:+.1f} vs the reference model"})
    polished = False
    for cand in useful[1:]:
        t0 = time.perf_counter()
        chosen = current["values"]
        if not polished:  # a fair baseline for the comparison
            current = _refit(ev, list(chosen), chosen, current)
            chosen, polished = current["values"], True
        name = cand["effect"]
        names = [*chosen, name]
        k = sum(len(get_effect(n).parameters) for n in names)
        trial = evaluate_candidate(ev, names, fit(ev, [name], fixed=chosen, start=cand["values"], screen=False,
                                                  step=0.1), k)
        ok = trial["ratio"] <= current["ratio"] * (1.0 - margin) and trial["bic"] < current["bic"]
        if ok:
            trial = _refit(ev, names, trial["values"], trial)
        steps.append({"effect": name, "accepted": bool(ok), "ratio": trial["ratio"],
                      "delta_bic": trial["bic"] - current["bic"], "time_s": time.perf_counter() - t0,
                      "reason": (f"added to {'+'.join(chosen)}: held-out ratio {current['ratio']:.3f} -> "
                                 f"{trial['ratio']:.3f} (needs <= {current['ratio'] * (1 - margin):.3f}), "
                                 f"BIC {trial['bic'] - current['bic']:+.1f}")})
        if ok:
            current, polished = trial, True
    return {"values": {n: dict(v) for n, v in current["values"].items()}, "steps": steps, "final": current}


def _refit(ev: Evaluator, names, start, previous: dict) -> dict:
    """Joint refit of ``names`` from ``start`` with tight tolerances; the previous state if it is not better."""
    k = sum(len(get_effect(n).parameters) for n in names)
    result = fit(ev, names, start=start, screen=False, step=0.03, tight=True)
    if result["objective"] >= previous["objective"]:
        return previous
    return evaluate_candidate(ev, names, result, k)
