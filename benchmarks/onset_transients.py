"""How far the chamber's gas law moves the onset of each abrupt fault from the DABLib wiring.

The chamber pressure of this package follows the isothermal gas law of the air mass in the chamber (the README's
departures section). DABLib instead integrates the pressure with a volume rate taken from the stem velocity clipped
to +-0.02 m/s. The two agree wherever the stem moves slower than the clip, and part where an abrupt fault throws the
stem faster than it. This script measures by how much, for each of the 19 faults.

The reference is the package as it was before the gas law (git revision ``GAS_LAW_COMMIT^``, which integrated the
pressure as DABLib wires it), checked out into a temporary folder and run in its own process. Both versions simulate
the same scenario, noise off: the Step I DGen inputs, the fault abrupt at t = 900 s with the benchmark direction and
the Step I "big" strength (0.574 as well for f11, the case of the issue that found this), sampled every 0.1 s.

Printed per fault: the largest |difference| of X and F [fraction of span] and the RMS of the difference over the
10 s after the onset, and the RMS over the rest of the run. Run from the repository root:

    python benchmarks/onset_transients.py [--markdown]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the commit that replaced DABLib's clipped volume rate by the gas law
GAS_LAW_COMMIT = "1dc8752"
ONSET_S = 900.0
WINDOW_S = 10.0

_CHILD = r"""
import json, sys
import numpy as np
from damadics_bench.scenario import load_scenario
try:
    from damadics_bench.simulate import RunSpec, run
    simulate = lambda scenario: run(scenario.spec())
except ImportError:  # a tree from before the run spec
    from damadics_bench.simulate.driver import simulate
cases = json.loads(sys.argv[1]); out = {}
for name, path in cases.items():
    res = simulate(load_scenario(path))
    out[name] = {c: np.asarray(res[c]).tolist() for c in ("t_s", "X", "F")}
json.dump(out, open(sys.argv[2], "w"))
"""


def _cases(folder: Path) -> dict[str, str]:
    sys.path.insert(0, str(ROOT))
    from damadics_bench.faults.catalogue import ABRUPT_MODES, FAULTS

    strength = ABRUPT_MODES["AB"]
    cases = {}
    for fault in FAULTS:
        for s in [strength] + ([0.574] if fault.id == "f11" else []):
            name = f"{fault.id}@{s:g}"
            text = f"""
id: onset-{fault.id}-{s:g}
duration_s: 960.0
sample_time_s: 0.1
seed: 1
noise: false
model: dablib-1.22
inputs:
  CV: {{sine: {{mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}}}
  P1: {{sine: {{mean: 3500000.0, amplitude: 175000.0, frequency_hz: 0.1}}}}
  P2: {{sine: {{mean: 2600000.0, amplitude: 26000.0, frequency_hz: 0.3183098861837907}}}}
  T1: {{constant: 43.0}}
faults:
- {{fault: {fault.id}, start_s: {ONSET_S}, strength: {s}, development_s: 0.0, direction: {fault.direction}}}
benchmark: {{t_on_s: 300.0, t_hor_s: 960.0}}
"""
            path = folder / f"{name}.yaml"
            path.write_text(text)
            cases[name] = str(path)
    return cases


def _simulate(tree: Path, cases: dict[str, str], out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(out.parent / f"numba-{tree.name}")}
    subprocess.run([sys.executable, "-c", _CHILD, json.dumps(cases), str(out)], env=env, check=True, cwd=tree)
    return json.loads(out.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / "dablib-wiring"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(old), f"{GAS_LAW_COMMIT}^"],
                       check=True)
        try:
            cases = _cases(tmp)
            new = _simulate(ROOT, cases, tmp / "new.json")
            ref = _simulate(old, cases, tmp / "old.json")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)
    rows = []
    for name in cases:
        t = np.asarray(new[name]["t_s"])
        inside = (t >= ONSET_S) & (t < ONSET_S + WINDOW_S)
        row = [name]
        for sig in ("X", "F"):
            d = np.asarray(new[name][sig]) - np.asarray(ref[name][sig])
            row += [np.max(np.abs(d[inside])), np.sqrt(np.mean(d[inside] ** 2)), np.sqrt(np.mean(d[~inside] ** 2))]
        rows.append(row)
    head = ["fault@strength", "X max|d|", "X RMS 10 s", "X RMS rest", "F max|d|", "F RMS 10 s", "F RMS rest"]
    if args.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for r in rows:
            print("| " + " | ".join([r[0]] + [f"{v:.4f}" for v in r[1:]]) + " |")
    else:
        print("  ".join(f"{h:>12}" for h in head))
        for r in rows:
            print("  ".join([f"{r[0]:>12}"] + [f"{v:12.4f}" for v in r[1:]]))


if __name__ == "__main__":
    main()
