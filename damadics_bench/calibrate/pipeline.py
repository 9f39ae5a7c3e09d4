"""Calibration of the model against one measured record: reference residuals, diagnosis, candidate fits, greedy
selection, the calibrated model and the residuals it leaves."""

from __future__ import annotations

import os
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from ..effects import EFFECTS, CalibratedModel, get_effect, with_effects
from ..errors import DamadicsError, InputDataError
from ..physics.parameters import get_model
from .diagnose import diagnose
from .fit import (
    MARGIN,
    Evaluator,
    Problem,
    fit_candidates,
    select,
    worker_pool,
)
from .records import OUTPUT_SIGNALS, Record
from .residuals import Windows, residuals, simulate_record, split_windows, window_stats

STARTUP_S = 60.0


@dataclass
class Calibration:
    record: Record
    windows: Windows
    base: str
    before: dict  # held-out window error measures of the reference model
    after: dict  # ... of the calibrated model
    before_fit: dict  # fit window
    after_fit: dict
    model_before: dict  # model outputs over the whole record (span units)
    model_after: dict
    res_before: dict  # residuals [% of span]
    res_after: dict
    diagnosis_before: dict  # fit window, reference model
    diagnosis_after: dict  # held-out window, calibrated model
    ranking: list
    selection: dict
    selected: list
    parameters: dict
    model: CalibratedModel
    timing: dict = field(default_factory=dict)
    margin: float = MARGIN
    reference_bic: float = float("nan")  # BIC of the reference model on the fit window

    def residual_summary(self) -> dict:
        """What the calibrated model leaves on the held-out window: whiteness, spectral lines, unexplained parts."""
        sig = self.diagnosis_after["signals"]
        lb = {s: {k: sig[s]["whiteness"][k] for k in ("q", "lags", "p_value", "white")} for s in OUTPUT_SIGNALS}
        peaks = [{"signal": p["signal"], "frequency_hz": p["frequency_hz"], "rms": p["rms"],
                  "ratio": p["ratio"], "in_inputs": p.get("in_inputs", False)}
                 for s in OUTPUT_SIGNALS for p in sig[s]["peaks"]]
        peaks.sort(key=lambda p: -p["rms"])
        found = {f["id"]: f for f in self.diagnosis_after["findings"]}
        bands = [{"signal": s, **{k: sig[s]["band"][k] for k in ("frequency_hz", "from_hz", "to_hz", "rms", "share")}}
                 for s in OUTPUT_SIGNALS if sig[s]["band"] and found[f"{s}_band"]["significant"]]
        unexplained = [f for f in self.diagnosis_after["findings"] if f["significant"] and f["id"] != "valve_alone"]
        return {"window": "held-out", "white": all(lb[s]["white"] for s in OUTPUT_SIGNALS),
                "statistic": {s: lb[s]["q"] for s in OUTPUT_SIGNALS}, "ljung_box": lb, "peaks": peaks,
                "bands": bands, "unexplained": unexplained}


def calibrate(record: Record, *, fit_fraction: float = 0.5, jobs: int | None = None, effects=None,
              margin: float = MARGIN, base: str = "dablib-1.22", model_id: str | None = None,
              startup_s: float = STARTUP_S, executor=None) -> Calibration:
    """Fit the candidate effects (default: every effect of the catalogue) to ``record`` and choose a model.

    The candidates are fitted in ``jobs`` processes (default: one per core), or on ``executor`` (e.g. a
    :func:`~damadics_bench.calibrate.fit.worker_pool` kept for several calibrations).
    """
    t_start = time.perf_counter()
    names = list(effects) if effects else [e.name for e in EFFECTS]
    for name in names:
        get_effect(name)
    windows = split_windows(record, fit_fraction, startup_s=startup_s)
    params0 = get_model(base)
    model_before = simulate_record(record, params0)
    res_before = residuals(record, model_before)
    fit_mask = {s: windows.mask(record, "fit", s) for s in OUTPUT_SIGNALS}
    held_mask = {s: windows.mask(record, "held", s) for s in OUTPUT_SIGNALS}
    before = {s: window_stats(res_before, held_mask[s])[s] for s in OUTPUT_SIGNALS}
    before_fit = {s: window_stats(res_before, fit_mask[s])[s] for s in OUTPUT_SIGNALS}
    for s in OUTPUT_SIGNALS:
        if before[s]["rms"] == 0.0 or before_fit[s]["rms"] == 0.0:
            raise InputDataError(f"record {record.source}: measured {s} equals the model exactly; "
                                 f"there is nothing to calibrate")
    problem = Problem(record=record, windows=windows, base=base,
                      ref_mse_fit={s: before_fit[s]["rms"] ** 2 for s in OUTPUT_SIGNALS},
                      ref_rms_held={s: before[s]["rms"] for s in OUTPUT_SIGNALS})
    ev = Evaluator(problem)
    reference = {"bic": ev.information(problem.ref_mse_fit, 0)["bic"], "held": before}
    diagnosis_before = diagnose(record, model_before, res_before, fit_mask, params0)

    t_fit = time.perf_counter()
    n_jobs = max(1, min(jobs or os.cpu_count() or 1, len(names)))
    own_pool = worker_pool(n_jobs) if executor is None and n_jobs > 1 else None
    pool = executor if executor is not None else own_pool
    try:
        ranking = fit_candidates(problem, names, jobs=n_jobs, executor=pool)
        t_select = time.perf_counter()
        selection = select(problem, ranking, reference, margin=margin, executor=pool)
    except BrokenProcessPool as exc:
        raise DamadicsError(f"calibration: a worker process died ({exc}); it may have run out of memory or been "
                            f"killed, or the main module cannot be re-imported by 'spawn' (a script read from "
                            f"stdin); run with jobs=1 (--jobs 1)") from None
    finally:
        if own_pool is not None:
            own_pool.shutdown()
    t_done = time.perf_counter()

    values = selection["values"]
    selected = list(values)  # in the order the greedy selection added them
    params1 = with_effects(params0, values)
    model_after = simulate_record(record, params1) if values else model_before
    res_after = residuals(record, model_after)
    after = {s: window_stats(res_after, held_mask[s])[s] for s in OUTPUT_SIGNALS}
    after_fit = {s: window_stats(res_after, fit_mask[s])[s] for s in OUTPUT_SIGNALS}
    diagnosis_after = diagnose(record, model_after, res_after, held_mask, params1)
    stem = model_id or f"{record.map_id}-calibrated"
    model = CalibratedModel(id=stem, base=base, effects={n: dict(values[n]) for n in selected})
    timing = {"total_s": time.perf_counter() - t_start, "candidates_s": t_select - t_fit,
              "selection_s": t_done - t_select,
              "jobs": getattr(executor, "_max_workers", None) if executor is not None else n_jobs}
    return Calibration(record=record, windows=windows, base=base, before=before, after=after,
                       before_fit=before_fit, after_fit=after_fit, model_before=model_before,
                       model_after=model_after, res_before=res_before, res_after=res_after,
                       diagnosis_before=diagnosis_before, diagnosis_after=diagnosis_after, ranking=ranking,
                       selection=selection, selected=selected, parameters={n: values[n] for n in selected},
                       model=model, timing=timing, margin=margin,
                       reference_bic=reference["bic"])

