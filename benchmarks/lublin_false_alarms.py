"""The gap from simulation to the plant: each baseline's false alarms on the real, fault-free Lublin hour.

(a) fitted on simulated fault-free runs (the nominal suite), run on the whole record;
(b) fitted on the record's first half (as two runs of 15 min), run on its second half.

The record (Actuator 3, 11 Oct 2001; fault-free by the official fault index) is read through the shipped column map
and put in the units of the run files (CV, X, F as they are; P1, P2 over 4 MPa; T1 over 200 degC). The figure is
the share of samples with ``detected`` high. Usage:

    python benchmarks/lublin_false_alarms.py NOMINAL_DIR [LEARNED_TRAINING_DIR]

(``damadics generate nominal --out NOMINAL_DIR``; the learned isolator's training runs as in its docstring.)
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from damadics_bench.calibrate.records import read_record
from damadics_bench.detect import find_detector
from damadics_bench.signals import BY_NAME, DETECTOR_COLUMNS

REPO = Path(__file__).resolve().parents[1]
RECORD = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"
BASELINES = ("residual_threshold.py", "pca_t2_spe.py", "model_residual.py", "learned_isolator.py")


def record_frame() -> pd.DataFrame:
    rec = read_record(RECORD, "lublin-actuator3")
    frame = {"t_s": rec.t}
    for name in ("CV", "P1", "P2", "T1"):
        span = BY_NAME[name].span if name in ("P1", "P2", "T1") else 1.0
        frame[name] = rec.inputs[name] / span
    for name in ("X", "F"):
        frame[name] = pd.Series(rec.outputs[name]).ffill().bfill().to_numpy()  # gaps held: causal enough here
    return pd.DataFrame(frame)[list(DETECTOR_COLUMNS)]


def false_alarms(detector, train: list[pd.DataFrame], test: pd.DataFrame) -> float:
    fitted = detector.clone().fit([t.reset_index(drop=True) for t in train])
    out = fitted.detect(test.reset_index(drop=True))
    return float(np.mean(out["detected"].to_numpy(dtype=bool)))


def main(nominal: Path, learned: Path | None) -> None:
    frame = record_frame()
    n = len(frame)
    half, quarter = n // 2, n // 4
    simulated = [pd.read_parquet(p, columns=list(DETECTOR_COLUMNS)) for p in sorted(nominal.glob("*.parquet"))]
    own = [frame.iloc[:quarter], frame.iloc[quarter:half]]
    rows = []
    for file in BASELINES:
        _, det = find_detector(str(REPO / "baselines" / file))
        if file == "learned_isolator.py" and learned is not None:
            det = det.clone().set_params(training_data=str(learned))
        a = false_alarms(det, simulated, frame)
        b = false_alarms(det, own, frame.iloc[half:])
        rows.append((type(det).__name__, a, b))
    print("| detector | false-alarm fraction, fitted on simulation | fitted on the record's first half |")
    print("|---|---|---|")
    for name, a, b in rows:
        print(f"| {name} | {a:.3f} | {b:.3f} |")


if __name__ == "__main__":
    if not 2 <= len(sys.argv) <= 3:
        sys.exit("usage: python benchmarks/lublin_false_alarms.py NOMINAL_DIR [LEARNED_TRAINING_DIR] (the record is "
                 "read from $DAMADICS_DATA, default ../shared/data)")
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else None)
