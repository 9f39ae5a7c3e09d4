"""Plant-like suites: scenario files whose inputs look like a measured record's and whose model is calibrated.

``damadics suite from-record`` writes such a suite. Its runs are driven by multivariate IAAFT surrogates
(:mod:`.surrogates`) of the record's four inputs (CV, P1, P2, T1) over a chosen range, so that they have the
record's operating point, ranges, spectra and cross-correlation without repeating the record. They run under a
calibrated model file, whose effects and disturbance every noisy run replays. Optionally they carry the Step I
fault table (fault, mode, strength, development time and benchmark zone), so that a detector can be scored on the
plant's inputs as on DGen's.

The suite folder holds:

- ``<id>.yaml``, one scenario per run, naming its input file and the model file by relative path;
- ``inputs/<id>.parquet``, the run's input trajectories (``t_s`` and the four inputs in model units);
- ``model.yaml``, a copy of the calibrated model, so the folder is complete on its own;
- ``suite.json``, the provenance: the record and its SHA-256, the range, the column map, the seed, the method.

A folder suite is then generated, evaluated and analysed as any other (``damadics generate DIR``).
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd
import yaml

from .._files import atomic_folder, atomic_write, atomic_write_text, missing
from ..errors import InputDataError
from ..faults.catalogue import STEP1_T_ON_S
from ..signals import INPUTS as INPUT_SIGNALS, TIME
from .surrogates import DEFAULT_ITERATIONS, end_mismatch, long_surrogate

PLANT_SUITE_FORMAT = "damadics-plant-suite/1"
#: a fault-free plant run lasts this long unless the record's range is shorter
NOMINAL_RUN_S = 3600.0
#: at most this fraction of the range is trimmed at either end to make its two ends meet (see end_mismatch)
MAX_TRIM = 0.1
FAULT_CHOICES = ("none", "step1", "training")
#: ``--faults training``: every fault at these strengths, abrupt at TRAINING_ONSET_S in runs of TRAINING_RUN_S, twice
#: (two surrogates), as the learned isolator's own training sweep has it on DGen inputs
TRAINING_STRENGTHS = (0.2, 0.45, 0.8)
TRAINING_RUN_S, TRAINING_ONSET_S, TRAINING_REPLICAS = 1200.0, 400.0, 2


class _Record(Protocol):
    """What the suite needs of a measured record: a regular grid from 0 and complete inputs in model units."""

    source: str
    map_id: str
    t: np.ndarray
    sample_time_s: float
    inputs: dict[str, np.ndarray]


@dataclass(frozen=True)
class PlantSuite:
    folder: Path
    scenario_files: list[Path]
    hours: float
    trimmed: tuple[int, int]


def matched_range(x: np.ndarray, max_trim: int) -> tuple[int, int]:
    """``(i0, i1)``: the sub-range ``x[i0:i1]`` that trims at most ``max_trim`` samples from either end and whose
    first and last samples are closest, summed over the signals in units of each signal's standard deviation.

    A Fourier surrogate treats its record as periodic; ends that do not meet become a jump spread over the whole
    surrogate (Schreiber and Schmitz 2000, section 4.4, "end-point mismatch")."""
    x = np.atleast_2d(np.asarray(x, dtype=float).T).T
    n = x.shape[0]
    sd = x.std(axis=0)
    z = x / np.where(sd > 0, sd, 1.0)
    m = int(max(0, min(max_trim, (n - 4) // 2)))
    heads, tails = z[: m + 1], z[n - 1 - m:][::-1]  # tails[j] is sample n - 1 - j
    cost = np.abs(heads[:, None, :] - tails[None, :, :]).sum(axis=2)
    i0, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return int(i0), int(n - j)


def _refuse_bridged_gaps(record) -> None:
    """Refuse a range that holds an input gap longer than the column map allows.

    The record reader bridges such a gap by a straight line and keeps the outputs there out of its error measures
    (``usable`` is False where the outputs are finite); a surrogate would copy that line's values and spectrum into
    every run. Records without ``usable`` (built in code) are taken as they are."""
    usable, outputs = getattr(record, "usable", None), getattr(record, "outputs", None)
    if not usable or not outputs:
        return
    bridged = np.zeros(len(record.t), dtype=bool)
    for name, ok in usable.items():
        bridged |= ~np.asarray(ok, dtype=bool) & np.isfinite(np.asarray(outputs[name], dtype=float))
    if bridged.any():
        first = float(record.t[np.argmax(bridged)] + getattr(record, "t_offset_s", 0.0))
        raise InputDataError(f"record {record.source}: the range holds an input gap longer than the column map's "
                             f"max_input_gap_s, bridged by a straight line ({int(bridged.sum())} samples with their "
                             f"settling time, the first at {first:g} s); a plant-like suite would copy it into "
                             f"every run: choose a --range without it")


def _step1_faults() -> list[dict]:
    from .suites import step1_documents  # the one Step I table

    return step1_documents()


def plant_documents(record: _Record, *, model_file: str, faults: str = "none", hours: float = 1.0,
                    seed: int = 0, iterations: int = DEFAULT_ITERATIONS):
    """Yield ``(scenario document, input frame)`` per run of a plant-like suite drawn from ``record``.

    ``faults="none"``: equal fault-free runs, each at most ``NOMINAL_RUN_S`` and the record's length, that add up to
    ``hours``.
    ``faults="step1"``: one run per Step I scenario, with its fault, strength, development time, duration and
    benchmark zone; ``faults="training"``: every fault at each of TRAINING_STRENGTHS, abrupt, in short runs (a
    training sweep for a learned isolator); ``hours`` is then not used. Every run gets its own surrogate, drawn from ``seed``."""
    if faults not in FAULT_CHOICES:
        raise InputDataError(f"--faults must be one of {', '.join(FAULT_CHOICES)}, got {faults!r}")
    dt = float(record.sample_time_s)
    x = np.column_stack([np.asarray(record.inputs[s], dtype=float) for s in INPUT_SIGNALS])
    if x.shape[0] < 64:
        raise InputDataError(f"record {record.source}: {x.shape[0]} samples in the range; a plant-like suite needs "
                             f"at least 64 (widen --range)")
    _refuse_bridged_gaps(record)
    i0, i1 = matched_range(x, int(MAX_TRIM * x.shape[0]))
    base = x[i0:i1]
    if faults == "none":
        if not hours > 0:
            raise InputDataError(f"--hours must be > 0, got {hours:g}")
        runs = max(1, math.ceil(hours * 3600.0 / min(NOMINAL_RUN_S, base.shape[0] * dt) - 1e-9))
        run_s = round(hours * 3600.0 / runs / dt) * dt  # equal runs that add up to the hours asked
        plans = [{
            "id": f"plant-nominal-{k + 1:03d}",
            "description": f"fault-free run on surrogate inputs of {record.source}",
            "duration_s": run_s,
            "faults": [],
            # the start-up from rest is left out of the zone, as in Step I
            "benchmark": {"t_on_s": min(STEP1_T_ON_S, run_s / 4), "t_hor_s": run_s},
        } for k in range(runs)]
    elif faults == "training":
        from ..faults.catalogue import FAULTS

        plans = [{
            "id": f"plant-learn-{fault.id}-{strength:g}-{rep + 1}",
            "description": f"plant-like training run: {fault.description} at {strength:g}",
            "duration_s": TRAINING_RUN_S,
            "faults": [{"fault": fault.id, "start_s": TRAINING_ONSET_S, "strength": strength, "development_s": 0.0,
                        "direction": fault.direction}],
            "benchmark": {"t_on_s": 0.0, "t_hor_s": TRAINING_RUN_S},
        } for fault in FAULTS for strength in TRAINING_STRENGTHS for rep in range(TRAINING_REPLICAS)]
    else:
        plans = []
        for doc in _step1_faults():
            plans.append({
                "id": "P-" + doc["id"][len("S1-"):],
                "description": doc["description"].replace("Step I", "plant-like Step I", 1),
                "mode": doc["mode"],
                "duration_s": doc["duration_s"],
                "faults": doc["faults"],
                "benchmark": doc["benchmark"],
            })
    streams = np.random.SeedSequence(seed).spawn(len(plans))
    for k, (plan, stream) in enumerate(zip(plans, streams)):
        n = int(round(plan["duration_s"] / dt)) + 1
        y = long_surrogate(base, n, np.random.default_rng(stream), iterations=iterations)
        frame = pd.DataFrame({TIME: np.arange(n) * dt, **{s: y[:, j] for j, s in enumerate(INPUT_SIGNALS)}})
        doc = {
            "id": plan["id"],
            "description": plan["description"],
            **({"mode": plan["mode"]} if "mode" in plan else {}),
            "duration_s": float(plan["duration_s"]),
            "sample_time_s": dt,
            "seed": int(np.random.SeedSequence(seed, spawn_key=(1, k)).generate_state(1)[0]),
            "noise": True,
            "model": model_file,
            "inputs": {s: {"file": {"path": f"inputs/{plan['id']}.parquet", "column": s}} for s in INPUT_SIGNALS},
            "faults": plan["faults"],
            "benchmark": plan["benchmark"],
        }
        yield doc, frame


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_plant_suite(record: _Record, out_dir: str | Path, model_path: str | Path, *, faults: str = "none",
                      hours: float = 1.0, seed: int = 0, provenance: dict[str, Any] | None = None,
                      progress=None) -> PlantSuite:
    """Write a plant-like suite into ``out_dir`` (a new or empty folder), whole or not at all."""
    out = Path(out_dir)
    model_path = Path(model_path)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputDataError(f"{out} is not empty; a plant suite is written into a new or empty folder")
    if not model_path.is_file():
        raise InputDataError(f"model file {model_path} {missing(model_path)}")
    docs = list(plant_documents(record, model_file="model.yaml", faults=faults, hours=hours, seed=seed))
    x = np.column_stack([np.asarray(record.inputs[s], dtype=float) for s in INPUT_SIGNALS])
    i0, i1 = matched_range(x, int(MAX_TRIM * x.shape[0]))
    hours_total = sum(d["duration_s"] for d, _ in docs) / 3600.0
    names = []
    t0 = float(getattr(record, "t_offset_s", 0.0)) + float(record.t[0])
    try:  # the whole suite or nothing: written into a temporary sibling, renamed into place (a full disk leaves none)
        with atomic_folder(out, replaceable=lambda folder: not any(folder.iterdir())) as tmp:
            (tmp / "inputs").mkdir()
            shutil.copyfile(model_path, tmp / "model.yaml")
            for k, (doc, frame) in enumerate(docs):
                atomic_write(tmp / "inputs" / f"{doc['id']}.parquet",
                             lambda f, fr=frame: fr.to_parquet(f, index=False))
                atomic_write_text(tmp / f"{doc['id']}.yaml",
                                  "# plant-like scenario written by `damadics suite from-record` (see suite.json)\n"
                                  + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110))
                names.append(f"{doc['id']}.yaml")
                if progress is not None:
                    progress(k + 1, len(docs))
            meta = {
                "format": PLANT_SUITE_FORMAT,
                "record": record.source,
                "column_map": record.map_id,
                "model_sha256": _sha256(tmp / "model.yaml"),
                "faults": faults,
                "seed": seed,
                "runs": len(docs),
                "hours": hours_total,
                # the record's time span the surrogates drew on (file seconds), whatever --range asked for
                "record_window_s": [t0 + i0 * float(record.sample_time_s), t0 + i1 * float(record.sample_time_s)],
                "range_samples_used": [i0, i1],
                "end_mismatch_sd": [float(v) for v in end_mismatch(x[i0:i1])],
                "method": "multivariate IAAFT surrogates of CV, P1, P2, T1 (Schreiber and Schmitz 1996, 2000)",
                **(provenance or {}),
            }
            atomic_write_text(tmp / "suite.json", json.dumps(meta, indent=2) + "\n")
    except OSError as exc:
        raise InputDataError(f"cannot write the suite {out} ({exc.strerror or exc}); nothing was written") from None
    files = [out / name for name in names]
    return PlantSuite(out, files, hours_total, (i0, i1))
