"""Validation against real data (model-spec §9.2-2): the model driven by the measured inputs of the Lublin hour.

Prints the error table of X' and F' (measured minus model, in % of span, t >= 60 s) next to the acceptance
criteria. Usage: ``python benchmarks/validation_lublin.py [RECORD.csv]`` (default: $DAMADICS_DATA or
../shared/data).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import damadics_bench as db

REPO = Path(__file__).resolve().parents[1]
DEFAULT = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"


def main(record: Path) -> None:
    os.environ["DAMADICS_DATA"] = str(record.parent)
    scenario = db.load_scenario(REPO / "scenarios" / "examples" / "example2-lublin.yaml")
    measured = pd.read_csv(record)
    model = db.run(scenario.spec()).to_pandas()
    keep = measured["t_s"].to_numpy() >= 60
    rows = []
    for name, ref, criteria in (
        ("X", measured["X_percent"] / 100, "RMS <= 2.5, |mean| <= 1, share > 7.5 % <= 1"),
        ("F", measured["F_t_per_h"] / 40, "RMS <= 6"),
    ):
        e = 100 * (ref - model[name]).to_numpy()[keep]
        rows.append((name, e.mean(), np.sqrt(np.mean(e**2)), np.abs(e).max(), 100 * np.mean(np.abs(e) > 7.5),
                     np.corrcoef(ref[keep], model[name][keep])[0, 1], criteria))
    print(f"{record.name}: {keep.sum()} samples (t >= 60 s), error = measured - model, % of span")
    print(f"{'signal':6} {'mean':>7} {'RMS':>7} {'max':>7} {'>7.5%':>7} {'corr':>6}  criteria")
    for name, mean, rms, mx, share, corr, criteria in rows:
        print(f"{name:6} {mean:7.2f} {rms:7.2f} {mx:7.2f} {share:6.2f}% {corr:6.3f}  {criteria}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT)
