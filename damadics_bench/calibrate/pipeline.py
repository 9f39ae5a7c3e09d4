"""Calibration of the model against one measured record: reference residuals, diagnosis, candidate fits, greedy
selection, the readings the data leave open and the runs that separate them, the calibrated model and the
residuals it leaves."""

from __future__ import annotations

import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

import numpy as np

from .._pool import DIED_STARTING, PoolError, worker_count
from ..effects import EFFECTS, CalibratedModel, get_effect, with_effects
from ..errors import DamadicsError, InputDataError
from ..measured.sanity import check_record
from ..physics.parameters import get_model
from .adequacy import assess
from .diagnose import diagnose
from .discover import discover
from .disturbance_fit import measure, replay
from .fit import MARGIN, Candidate, Evaluator, Problem, Selection, fit_candidates, select, worker_pool
from .identify import Group, identify
from .separate import Design, design, noise_sigma
from .records import OUTPUT_SIGNALS, Record
from .residuals import Windows, residuals, simulate_record, split_windows, window_stats

STARTUP_S = 60.0


@dataclass(frozen=True)
class Assessment:
    """One model against the record: its outputs, residuals, error measures and the diagnosis of its residuals."""

    outputs: dict[str, np.ndarray]  # model X and F over the whole record (span units)
    residuals: dict[str, np.ndarray]  # measured - model [% of span]
    held: dict[str, dict]  # per signal, error measures on the held-out window (residuals.error_stats)
    fit: dict[str, dict]  # ... on the fit window
    diagnosis: dict  # of the residuals (diagnose.diagnose): reference model on the fit window, calibrated on the
    # held-out window


@dataclass(frozen=True)
class Calibration:
    record: Record
    windows: Windows
    base: str
    reference: Assessment  # the base model
    calibrated: Assessment  # the base model with the selected effects
    ranking: tuple[Candidate, ...]  # each effect fitted alone, best first
    selection: Selection
    model: CalibratedModel
    reference_fit: Candidate  # the base model's scores (BIC on the fit window)
    timing: dict = field(default_factory=dict)
    margin: float = MARGIN
    disturbance: dict = field(default_factory=dict)  # disturbance.measure on the held-out window, and its replay
    confounded: tuple[Group, ...] = ()  # per selected effect, the rivals the data cannot tell from it
    separating: tuple[Design, ...] = ()  # per confounded pair, the test run that tells them apart
    adequacy: dict = field(default_factory=dict)  # adequacy.assess: adequate, unexplained, the tests' numbers
    discovered: dict = field(default_factory=dict)  # discover.discover: a sparse term for what remains

    noise_sigma: float = 0.0  # the transducer noise of the calibrated model [span units]

    @property
    def adequate(self) -> bool:
        """Whether the calibrated model leaves nothing the adequacy tests find (:mod:`.adequacy`)."""
        return bool(self.adequacy.get("adequate", False))

    @property
    def selected(self) -> list[str]:
        """The selected effects, in the order the greedy selection added them."""
        return list(self.model.effects)

    def residual_summary(self) -> dict:
        """What the calibrated model leaves on the held-out window: whiteness, spectral lines, unexplained parts."""
        diagnosis = self.calibrated.diagnosis
        sig = diagnosis["signals"]
        lb = {s: {k: sig[s]["whiteness"][k] for k in ("q", "lags", "p_value", "white")} for s in OUTPUT_SIGNALS}
        peaks = sorted(self.disturbance.get("lines", []), key=lambda p: -p["rms"])
        bands = sorted(self.disturbance.get("bands", []), key=lambda p: -p["rms"])
        significant = [f for f in diagnosis["findings"] if f["significant"] and f["id"] != "valve_alone"]
        return {"window": "held-out", "white": all(lb[s]["white"] for s in OUTPUT_SIGNALS),
                "statistic": {s: lb[s]["q"] for s in OUTPUT_SIGNALS}, "ljung_box": lb, "peaks": peaks,
                "bands": bands, "findings": significant}


#: The stages a calibration reports to its ``progress`` callback, in order.
STAGES = ("reference model", "fitting", "selecting", "identifiability", "disturbance", "separating runs")


def _stages(progress):
    """A function that reports the next stage to ``progress`` (stage name, stages done, all stages)."""
    done = [0]

    def step(name: str) -> None:
        if progress is not None:
            progress(name, done[0], len(STAGES))
        done[0] += 1

    return step


class _Counting:
    """An executor whose ``map`` reports each result as it arrives (``tick(results so far)``), for the progress
    of the candidate fits; everything else is the wrapped executor's."""

    def __init__(self, executor, tick):
        self._executor, self._tick = executor, tick

    def map(self, fn, *iterables):
        for k, result in enumerate(self._executor.map(fn, *iterables), start=1):
            self._tick(k)
            yield result

    def __getattr__(self, name):
        return getattr(self._executor, name)


def _assess(record: Record, windows: Windows, params, diagnosis_window: str, outputs=None) -> Assessment:
    outputs = simulate_record(record, params) if outputs is None else outputs
    res = residuals(record, outputs)
    masks = {w: {s: windows.mask(record, w, s) for s in OUTPUT_SIGNALS} for w in ("fit", "held")}
    stats = {w: {s: window_stats(res, masks[w][s])[s] for s in OUTPUT_SIGNALS} for w in masks}
    return Assessment(outputs=outputs, residuals=res, held=stats["held"], fit=stats["fit"],
                      diagnosis=diagnose(record, outputs, res, masks[diagnosis_window], params))


def calibrate(record: Record, *, fit_fraction: float = 0.5, jobs: int | None = None, effects=None,
              margin: float = MARGIN, base: str = "dablib-1.22", model_id: str | None = None,
              startup_s: float = STARTUP_S, executor=None, identifiability: bool = True,
              separate: bool = True, checks: bool = True, progress=None) -> Calibration:
    """Fit the candidate effects (default: every effect of the catalogue) to ``record`` and choose a model.

    The candidates are fitted in ``jobs`` processes (default: one per core), or on ``executor`` (e.g. a
    :func:`~damadics_bench.calibrate.fit.worker_pool` kept for several calibrations). Each selected effect gets
    its group of rivals the data cannot tell from it (:mod:`.identify`; skipped without ``identifiability``); with
    ``separate``, each selected effect and rival of a group get the test run that tells them apart
    (:mod:`.separate`).

    With ``checks`` (the default) the record is first checked for wrong units, swapped or constant signals and a
    size beyond what calibration works on (:func:`damadics_bench.measured.sanity.check_record`), before any fit.
    ``progress(stage, done, total)`` is called as each of the :data:`STAGES` starts.
    """
    t_start = time.perf_counter()
    step = _stages(progress)
    names = list(effects) if effects else [e.name for e in EFFECTS]
    for name in names:
        get_effect(name)
    if checks:
        check_record(record)
    windows = split_windows(record, fit_fraction, startup_s=startup_s)
    params0 = get_model(base)
    step("reference model")
    ref = _assess(record, windows, params0, "fit")
    for s in OUTPUT_SIGNALS:
        if ref.held[s]["rms"] == 0.0 or ref.fit[s]["rms"] == 0.0:
            raise InputDataError(f"record {record.source}: measured {s} equals the model exactly; "
                                 f"there is nothing to calibrate")
    problem = Problem(record=record, windows=windows, base=base,
                      ref_mse_fit={s: ref.fit[s]["rms"] ** 2 for s in OUTPUT_SIGNALS},
                      ref_rms_held={s: ref.held[s]["rms"] for s in OUTPUT_SIGNALS})
    info = Evaluator(problem).information(problem.ref_mse_fit, 0)
    reference = Candidate(values={}, objective=0.0, mse_fit=problem.ref_mse_fit, evaluations=1, held=ref.held,
                          ratio=1.0, aic=info["aic"], bic=info["bic"])

    t_fit = time.perf_counter()
    n_jobs = worker_count(jobs, len(names))
    own_pool = worker_pool(n_jobs, problem) if executor is None and n_jobs > 1 else None
    pool = executor if executor is not None else own_pool
    try:
        fitting = f"fitting {len(names)} candidate effect{'s' * (len(names) != 1)}"
        step(fitting)
        counted = pool if pool is None or progress is None else _Counting(
            pool, lambda k: progress(f"{fitting} ({k} done)", STAGES.index("fitting"), len(STAGES)))
        ranking = fit_candidates(problem, names, jobs=n_jobs, executor=counted)
        t_select = time.perf_counter()
        step("selecting")
        selection = select(problem, ranking, reference, margin=margin, executor=pool)
        t_identify = time.perf_counter()
        groups = []
        step("identifiability")
        if identifiability:
            selection, groups = identify(problem, ranking, reference, selection, margin=margin, executor=pool)
        t_done = time.perf_counter()

        values = selection.values
        step("disturbance")
        params1 = with_effects(params0, values)
        calibrated = _assess(record, windows, params1, "held", outputs=None if values else ref.outputs)
        t_disturbance = time.perf_counter()
        masks = {s: windows.mask(record, "held", s) for s in OUTPUT_SIGNALS}
        inputs = {"CV": 100.0 * record.inputs["CV"], "P1-P2": record.inputs["P1"] - record.inputs["P2"]}
        disturbance = measure(calibrated.residuals, masks, record.sample_time_s, windows.held_s, inputs,
                              white_floor=100.0 * params1.noise_sigma)
        disturbance["check"] = replay(record, params1, disturbance["model"], calibrated.outputs, masks,
                                      disturbance["lines"] + disturbance["bands"], executor=pool)
    except (BrokenProcessPool, PoolError) as exc:
        why = "" if getattr(exc, "starting", False) else "; it may have run out of memory or been killed"
        raise DamadicsError(f"calibration: a worker process died ({exc}){why}; {DIED_STARTING} (or calibrate with "
                            "jobs=1, --jobs 1)") from None
    finally:
        if own_pool is not None:
            own_pool.close()
    t_adequacy = time.perf_counter()
    adequacy = assess(record, windows, calibrated.outputs, calibrated.residuals, disturbance, calibrated.diagnosis,
                      100.0 * params1.noise_sigma)
    discovered = discover(record, windows, calibrated.outputs, calibrated.residuals)
    t_separate = time.perf_counter()
    designs = []
    step("separating runs")
    if separate:
        noise = noise_sigma(calibrated.held)
        for g in groups:
            for rival in g.effects[1:]:
                designs.append(design(record, params0, values, g.readings[rival].candidate.values, noise,
                                      g.effects[0], rival, fit_fraction=fit_fraction))
    model = CalibratedModel(id=model_id or f"{record.map_id}-calibrated", base=base,
                            effects={n: dict(v) for n, v in values.items()}, disturbance=disturbance["model"])
    timing = {"total_s": time.perf_counter() - t_start, "candidates_s": t_select - t_fit,
              "selection_s": t_identify - t_select, "identify_s": t_done - t_identify,
              "disturbance_s": t_adequacy - t_disturbance, "adequacy_s": t_separate - t_adequacy,
              "separate_s": time.perf_counter() - t_separate,
              "jobs": getattr(executor, "workers", getattr(executor, "_max_workers", None)) if executor is not None
              else n_jobs}
    return Calibration(record=record, windows=windows, base=base, reference=ref, calibrated=calibrated,
                       ranking=tuple(ranking), selection=selection, model=model, reference_fit=reference,
                       timing=timing, margin=margin, disturbance=disturbance, confounded=tuple(groups),
                       separating=tuple(designs), adequacy=adequacy, discovered=discovered,
                       noise_sigma=float(params1.noise_sigma))
