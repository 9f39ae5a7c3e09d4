"""Regenerate the README's table of the shipped baselines on Step I.

Generates (or resumes) the Step I and nominal datasets, evaluates each baseline with ``damadics evaluate``, and
writes a compact Markdown summary between the ``<!-- baselines:start -->`` and ``<!-- baselines:end -->`` markers
of README.md. Usage: ``python docs/make_baselines_table.py [WORK_DIR]`` (default: ./out/baselines).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from damadics_bench.faults.catalogue import STEP1_MODES

REPO = Path(__file__).resolve().parents[1]
BASELINES = {"residual_threshold.py": "ResidualThreshold (CV − X residual, debounce)", "pca_t2_spe.py": "PCA T²/SPE"}
MODES = STEP1_MODES


def damadics(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "damadics_bench.cli", *args], check=True, cwd=REPO,
                   stdout=subprocess.DEVNULL)


def main(work: Path) -> None:
    data, train = work / "step1", work / "nominal"
    damadics("generate", "step1", "--out", str(data))
    damadics("generate", "nominal", "--out", str(train))
    lines = ["| detector | detected | isolated " + " ".join(f"| median t_dt {m} [s]" for m in MODES) + " |",
             "|---|---|---|" + "---|" * len(MODES)]
    for file, title in BASELINES.items():
        out = work / Path(file).stem
        damadics("evaluate", str(REPO / "baselines" / file), "--data", str(data), "--train", str(train),
                 "--out", str(out))
        summary = json.loads((out / "results.json").read_text())["summary"]
        medians = summary.get("median_t_dt_by_mode", {})
        cells = " | ".join(f"{medians[m]:.0f}" if medians.get(m) is not None else "–" for m in MODES)
        isolated = "–" if summary["isolated"] is None else f"{summary['isolated']}/{summary['total']}"
        lines.append(f"| {title} | {summary['detected']}/{summary['total']} | {isolated} | {cells} |")
    readme = REPO / "README.md"
    text = readme.read_text()
    start, end = "<!-- baselines:start -->", "<!-- baselines:end -->"
    head, rest = text.split(start)
    _, tail = rest.split(end)
    readme.write_text(head + start + "\n" + "\n".join(lines) + "\n" + end + tail)
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "out" / "baselines")
