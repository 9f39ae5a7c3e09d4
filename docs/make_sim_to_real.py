"""Regenerate the README's sim-to-real table: the shipped baselines on DABLib's Step I, on a plant-like Step I, and
on the real, fault-free second half of the Lublin hour.

The split is honest: the calibration, the plant-like suites and every training run see only the first half of the
hour (t < 1800 s); false alarms are counted on the second half (1800-3600 s), which nothing was fitted to.

Steps, each a ``damadics`` command as a user would type it (the work folder keeps every output):

1. ``calibrate`` on the first half -> ``cal/model.yaml``;
2. ``suite from-record`` on the first half: 8 fault-free plant hours, a plant-like Step I (``--faults step1``) and
   a plant-like training sweep for the learned isolator (``--faults training``), each with its own seed;
3. ``generate`` them, and the shipped ``step1``, ``nominal`` and learned-isolator training suites;
4. ``ingest`` the second half as a fault-free dataset;
5. ``detectability`` of the plant-like Step I: which of its scenarios any method could detect under the plant's
   disturbance;
6. ``evaluate`` every baseline: on Step I and the real half fitted on the shipped nominal suite, and on the
   plant-like Step I and the real half fitted on the plant-like nominal runs.

The table goes between the ``<!-- sim-to-real:start -->`` and ``<!-- sim-to-real:end -->`` markers of README.md.

Usage: ``python docs/make_sim_to_real.py [WORK_DIR] [--reuse]`` (default ./out/sim-to-real, which must be new or
empty). ``--reuse`` keeps what WORK_DIR already holds: the calibration, the suites, the real half, the detectability
table and every results folder are taken as they are, so reuse only what the current code would make again;
``generate`` always resumes, redoing a run whose scenario or kernel changed. The record is read from $DAMADICS_DATA
(default ../shared/data).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RECORD = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"
MAP = "lublin-actuator3"
FIRST, SECOND = "0:1800", "1800:3600"
BASELINES = {
    "residual_threshold.py": "ResidualThreshold",
    "pca_t2_spe.py": "PCA T²/SPE",
    "model_residual.py": "ModelResidual",
    "learned_isolator.py": "LearnedIsolator",
}


def damadics(*args, reuse_if: Path | None = None) -> None:
    if reuse_if is not None and reuse_if.exists():
        return
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "damadics_bench.cli", *map(str, args)], check=True, cwd=REPO,
                   stdout=subprocess.DEVNULL)
    print(f"  {' '.join(map(str, args[:2]))} ... {time.perf_counter() - t0:.0f} s", file=sys.stderr)


def evaluate(work: Path, baseline: str, data: Path, train: Path, name: str, training_faults: Path,
             reuse: bool) -> dict:
    out = work / "results" / f"{Path(baseline).stem}-{name}"
    params = ["-p", f"training_data={training_faults}"] if baseline == "learned_isolator.py" else []
    damadics("evaluate", REPO / "baselines" / baseline, "--data", data, "--train", train, "--out", out, *params,
             reuse_if=out / "results.json" if reuse else None)
    return json.loads((out / "results.json").read_text())


def _revision() -> str:
    """The short commit of the code that made the table, marked -dirty when the work tree has changes."""
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True,
                           text=True)
    return (rev.stdout.strip() or "unknown") + ("-dirty" if dirty.stdout.strip() else "")


def detectable(path: Path) -> set[str]:
    """The scenarios the twin runs call detectable."""
    return {r["scenario"] for r in json.loads(path.read_text())["scenarios"] if r["verdict"] == "detectable"}


def detected_ids(res: dict, bounded: bool = False) -> set[str]:
    """The faulty scenarios a result detected (a determined detection time); with ``bounded``, only those detected
    with at most one false alarm per fault-free hour and r_td >= 0.05 (``score.detected_at_bounded_far``), so that
    an alarm that happens to fall after the onset of a detector that alarms every few minutes does not count."""
    from damadics_bench.score import detected_at_bounded_far, is_determined

    keep = detected_at_bounded_far if bounded else (lambda r: is_determined(r.get("t_dt")))
    return {r["scenario_id"] for r in res["runs"] if r.get("fault") and keep(r)}


def real_alarms_per_hour(res: dict) -> float:
    """False alarms (alarm episodes) per hour on the fault-free real half."""
    (run,) = res["runs"]
    return 3600.0 * run["false_alarm_episodes"] / run["fault_free_s"]


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    work = Path(args[0] if args else "out/sim-to-real").resolve()
    reuse = "--reuse" in sys.argv
    if not reuse and work.is_dir() and any(work.iterdir()):
        sys.exit(f"{work} is not empty: give a new folder, or --reuse to keep what it holds")
    work.mkdir(parents=True, exist_ok=True)
    data = work / "data"
    keep = (lambda p: p) if reuse else (lambda p: None)
    damadics("calibrate", RECORD, "--map", MAP, "--stop", "1800", "--out", work / "cal",
             reuse_if=keep(work / "cal" / "model.yaml"))
    model = work / "cal" / "model.yaml"
    for name, extra in (("plant-nominal", ["--hours", "8", "--seed", "11"]),
                        ("plant-step1", ["--faults", "step1", "--seed", "12"]),
                        ("plant-training", ["--faults", "training", "--seed", "13"])):
        damadics("suite", "from-record", RECORD, "--map", MAP, "--model", model, "--range", FIRST,
                 "--out", work / name, *extra, reuse_if=keep(work / name / "suite.json"))
    for suite, out in ((work / "plant-nominal", "plant-nominal"), (work / "plant-step1", "plant-step1"),
                       (work / "plant-training", "plant-training"), ("step1", "step1"), ("nominal", "nominal"),
                       (REPO / "baselines" / "learned-training.yaml", "learned-training")):
        damadics("generate", suite, "--out", data / out)  # resumes what is there
    damadics("ingest", RECORD, "--map", MAP, "--range", SECOND, "--out", data / "real-second-half",
             reuse_if=keep(data / "real-second-half" / "index.json"))
    damadics("detectability", work / "plant-step1", "--out", work / "detect-plant", "--no-strengths",
             reuse_if=keep(work / "detect-plant" / "detectability.json"))
    ceiling = detectable(work / "detect-plant" / "detectability.json")
    rows, goal = [], []
    for baseline, label in BASELINES.items():
        dab = evaluate(work, baseline, data / "step1", data / "nominal", "step1", data / "learned-training", reuse)
        real_a = evaluate(work, baseline, data / "real-second-half", data / "nominal", "real-dablib",
                          data / "learned-training", reuse)
        plant = evaluate(work, baseline, data / "plant-step1", data / "plant-nominal", "plant-step1",
                         data / "plant-training", reuse)
        real_b = evaluate(work, baseline, data / "real-second-half", data / "plant-nominal", "real-plant",
                          data / "plant-training", reuse)
        hit, hit_bounded = detected_ids(plant), detected_ids(plant, bounded=True)
        goal.append((label, real_b["summary"]["mean_false_alarm_fraction"], len(ceiling - hit),
                     len(ceiling - hit_bounded)))
        rows.append(f"| {label} | {dab['summary']['detected']}/{dab['summary']['total']} "
                    f"| {plant['summary']['detected']}/{plant['summary']['total']} "
                    f"| {len(hit & ceiling)}/{len(ceiling)} "
                    f"| {len(hit_bounded & ceiling)}/{len(ceiling)} "
                    f"| {real_a['summary']['mean_false_alarm_fraction']:.3f} "
                    f"| {real_b['summary']['mean_false_alarm_fraction']:.3f} "
                    f"| {real_alarms_per_hour(real_b):.0f} |")
    table = "\n".join([
        "| baseline | Step I (DABLib) detected | plant-like Step I detected | of its detectable | of its detectable, "
        "at ≤ 1 false alarm/h | false-alarm fraction, real 2nd half, fitted on `nominal` | ... fitted on plant-like "
        "nominal | false alarms per hour there |",
        "|---|---|---|---|---|---|---|---|", *rows, "",
        f"Made by `python docs/make_sim_to_real.py` at commit {_revision()};\n{len(ceiling)} of the "
        f"{len(json.loads((work / 'detect-plant' / 'detectability.json').read_text())['scenarios'])} plant-like "
        f"Step I scenarios are detectable under the plant's disturbance."])
    readme = REPO / "README.md"
    text = readme.read_text()
    start, end = "<!-- sim-to-real:start -->", "<!-- sim-to-real:end -->"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        text = head + start + "\n" + table + "\n" + end + rest.split(end, 1)[1]
        readme.write_text(text)
    print(table)
    # the goal: two baselines at FA <= 0.01 on the real half when fitted on plant-like runs, and the best of
    # them missing at most 3 of the detectable plant scenarios
    low = [g for g in goal if g[1] <= 0.01]
    print(f"fitted on plant-like nominal runs, {len(low)} baseline(s) at a false-alarm fraction <= 0.01 on the real "
          f"held-out half: {', '.join(f'{g[0]} {g[1]:.3f}' for g in low) or 'none'}")
    for k, what in ((2, "detected"), (3, "detected at <= 1 false alarm per hour")):
        if low:
            best = min(low, key=lambda g: g[k])
            print(f"counting {what}: the best of them, {best[0]}, misses {best[k]} of the {len(ceiling)} detectable "
                  f"plant-like scenarios (goal: at most 3)")


if __name__ == "__main__":
    main()
