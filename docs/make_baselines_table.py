"""Regenerate the README's table of the shipped baselines on Step I, over three noise seeds.

Generates (or resumes) Step I with noise seeds 1, 2 and 3 and their fault-free twins (132 runs and 132 twins), the
nominal training suite, and the learned isolator's training sweep; evaluates every baseline with ``damadics
evaluate``; and writes the table between the ``<!-- baselines:start -->`` and ``<!-- baselines:end -->`` markers of
README.md. A scenario counts as detected (isolated) when it is in all three seeds; a figure with a range gives the
median over the scenarios and, in brackets, the lowest and highest of the three seeds taken alone. "detected" is
DABLib's Step I scoring (each run alone), "vs twins" the same against the fault-free twins, "bounded" at most 1
false alarm per fault-free hour and r_td >= 0.05 against the twins, and "undetectable" the detections (DABLib's
scoring) of scenarios the shipped detectability table calls undetectable. ROC-AUC, AP and TimeEval's PR-AUC of the
baselines' scores are the means over the 132 faulty runs (AP with its chance level, ROC-AUC and PR-AUC with the
pooled figure in brackets); the range PR-AUC is a mean over the runs, with its chance level.

It also lists, from the shipped Step I table ``scenarios/step1/detectability.json`` (``damadics detectability step1
--out DIR`` writes it as DIR/detectability.json), every scenario a baseline misses with what the twin runs say of
it, and any scenario a baseline detects that the table calls undetectable (there should be none), between the
``<!-- misses:start -->`` and ``<!-- misses:end -->`` markers.

Usage: ``python docs/make_baselines_table.py [WORK_DIR] [--reuse]`` (default: ./out/baselines; ``--reuse`` keeps
results already in WORK_DIR).
"""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

from damadics_bench.faults.catalogue import STEP1_MODES
from damadics_bench.score import is_determined, is_isolated, suite_summary

REPO = Path(__file__).resolve().parents[1]
SEEDS = (1, 2, 3)
BASELINES = {
    "residual_threshold.py": ("ResidualThreshold (CV − X, debounce)", []),
    "pca_t2_spe.py": ("PCA T²/SPE", []),
    "model_residual.py": ("ModelResidual (neighbour regression, residual patterns)", []),
    "learned_isolator.py": ("LearnedIsolator (gradient boosting)", ["training_data"]),
}
#: The published breadth reference (benchmark-spec §3, paper 2): a dynamic GMDH residual detector.
PUBLISHED = ("| Dynamic GMDH, Mrugalski et al. 2003 (published, one run each) | 31/44 | – | – | – | none | – | – | – "
             "| – | – | – | – | – | – | – | – | – |")


def damadics(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "damadics_bench.cli", *args], check=True, cwd=REPO,
                   stdout=subprocess.DEVNULL)


def _fmt(x, spec=".0f") -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _median(values) -> float:
    values = [float(v) for v in values if is_determined(v)]
    return statistics.median(values) if values else math.nan


def _mean(values) -> float:
    values = [float(v) for v in values if is_determined(v)]
    return statistics.fmean(values) if values else math.nan


#: The fields a run has against its twin; without them a record is scored as DABLib scores it, alone.
TWIN_FIELDS = ("twin_false_alarm_episodes", "twin_fault_free_s", "twin_alarm_at_detection")


def _records(runs, *, twins: bool = True) -> list[dict]:
    keys = ("t_dt", "t_it", "r_ti", "r_fd", "r_td", "first_alarm_delay_s", "diagnosis", "diagnosis_size",
            "false_alarm_episodes", "fault_free_s") + (TWIN_FIELDS if twins else ())
    return [{"scenario": r["scenario_id"], "fault": r["fault"], "mode": r["mode"], "seed": r["seed"],
             **{k: r.get(k) for k in keys}} for r in runs if r.get("scored")]


def _threshold_free(tf: dict | None) -> list[str]:
    """ROC-AUC as "mean over the runs (all samples pooled)", AP as "mean (chance)", TimeEval's PR-AUC as "mean
    (pooled)", and the mean range PR-AUC with its chance level."""
    if not tf:
        return ["–"] * 4
    return [f"{_fmt(tf['roc_auc_mean'], '.3f')} ({_fmt(tf['roc_auc_pooled'], '.3f')})",
            f"{_fmt(tf['average_precision_mean'], '.3f')} ({_fmt(tf['average_precision_chance'], '.3f')})",
            f"{_fmt(tf['pr_auc_mean'], '.3f')} ({_fmt(tf['pr_auc_pooled'], '.3f')})",
            f"{_fmt(tf['range_pr_auc_mean'], '.3f')} ({_fmt(tf['range_pr_auc_chance'], '.3f')})"]


def row(title: str, doc: dict, verdicts: dict) -> tuple[str, dict]:
    records = _records(doc["runs"])
    alone = _records(doc["runs"], twins=False)
    per_seed = {s: suite_summary([r for r in records if r["seed"] == s]) for s in SEEDS}
    per_seed_alone = {s: suite_summary([r for r in alone if r["seed"] == s]) for s in SEEDS}
    total = suite_summary(records)
    total_alone = suite_summary(alone, verdicts=verdicts)

    def spread(key, summary=total, seeds=per_seed):
        values = [seeds[s][key] for s in SEEDS]
        return f"{summary[key]} ({min(values)}–{max(values)})"

    by_scenario: dict[str, list[dict]] = {}
    for r in records:
        by_scenario.setdefault(r["scenario"], []).append(r)
    small = sum(all(is_isolated(r) and r["diagnosis_size"] <= 3 for r in rs)
                for rs in by_scenario.values() if rs[0]["fault"])
    isolating = bool(doc["detector"].get("isolates"))
    delays = {m: _median(r["first_alarm_delay_s"] for r in records if r["mode"] == m) for m in STEP1_MODES}
    cells = [
        title,
        spread("detected", total_alone, per_seed_alone),
        spread("detected"),
        spread("detected_at_bounded_far"),
        str(len(total_alone["detected_undetectable"])),
        spread("isolated") if isolating else "–",
        str(small) if isolating else "–",
        _fmt(total["isolation_size_mean"], ".2f") if isolating else "–",
        " / ".join(_fmt(total["median_t_dt_by_mode"].get(m)) for m in STEP1_MODES),
        " / ".join(_fmt(delays[m]) for m in STEP1_MODES),
        f"{_mean(r['r_fd'] for r in records):.3f} / {_mean(r['r_td'] for r in records):.3f}",
        (f"{_fmt(_median(r['t_it'] for r in records))} / {_mean(r['r_ti'] for r in records):.3f}"
         if isolating else "–"),
        *_threshold_free(doc["summary"].get("threshold_free")),
        f"{doc['timing']['fit_s']:.0f} / {doc['timing']['runs_s']:.0f}",
    ]
    return "| " + " | ".join(cells) + " |", total


def misses(title: str, doc: dict, signatures: dict) -> str:
    records = _records(doc["runs"])
    by_scenario: dict[str, list[dict]] = {}
    for r in records:
        if r["fault"]:
            by_scenario.setdefault(r["scenario"], []).append(r)
    missed = [sc for sc, rs in by_scenario.items() if not all(is_determined(r["t_dt"]) for r in rs)]  # DABLib's
    claimed = [sc for sc, rs in by_scenario.items() if any(is_determined(r["t_dt"]) for r in rs)
               and signatures.get(sc, {}).get("verdict") == "undetectable"]

    def why(sc):
        sig = signatures.get(sc)
        return f"{sc} ({sig['verdict']}, {sig['largest']:.1f} σ)" if sig else sc

    text = f"- **{title}** misses {len(missed)}: " + (", ".join(why(sc) for sc in missed) or "none") + "."
    if claimed:
        text += " It detects, in some seed, what the twin runs call undetectable: " + ", ".join(claimed) + "."
    return text


def _replace(text: str, name: str, lines: list[str]) -> str:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    head, rest = text.split(start)
    _, tail = rest.split(end)
    return head + start + "\n" + "\n".join(lines) + "\n" + end + tail


def main(work: Path, reuse: bool = False) -> None:
    data, train, learn = work / "step1-seeds", work / "nominal", work / "learned-training"
    damadics("generate", "step1", "--twins", "--seeds", ",".join(map(str, SEEDS)), "--out", str(data))
    damadics("generate", "nominal", "--out", str(train))
    damadics("generate", str(REPO / "baselines" / "learned-training.yaml"), "--out", str(learn))
    header = ("| detector | detected (DABLib) | detected vs twins | at ≤ 1 FA/h, r_td ≥ 0.05 | "
              "undetectable detected | isolated | isolated, ≤ 3 faults | mean isolation size | median t_dt "
              f"{'/'.join(STEP1_MODES)} [s] | median first alarm {'/'.join(STEP1_MODES)} [s] | mean r_fd / r_td | "
              "median t_it [s] / mean r_ti | ROC-AUC, mean (pooled) | AP, mean (chance) | PR-AUC (TimeEval), mean "
              "(pooled) | range PR-AUC (TimeEval), mean (chance) | fit / 264 runs, 2 jobs [s] |")
    lines = [header, "|" + "---|" * 17]
    detectability = json.loads((REPO / "scenarios" / "step1" / "detectability.json").read_text())
    signatures = {s["scenario"]: s for s in detectability["scenarios"]}
    verdicts = {sid: sig["verdict"] for sid, sig in signatures.items()}
    missed = []
    for file, (title, needs) in BASELINES.items():
        out = work / Path(file).stem
        params = ["-p", f"training_data={json.dumps(str(learn))}"] if "training_data" in needs else []
        if not (reuse and (out / "results.json").is_file()):
            damadics("evaluate", str(REPO / "baselines" / file), "--data", str(data), "--train", str(train),
                     "--out", str(out), *params)
        doc = json.loads((out / "results.json").read_text())
        lines.append(row(title, doc, verdicts)[0])
        missed.append(misses(title.split(" (")[0], doc, signatures))
    lines.append(PUBLISHED)
    readme = REPO / "README.md"
    readme.write_text(_replace(_replace(readme.read_text(), "baselines", lines), "misses", missed))
    print("\n".join(lines + [""] + missed))


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--reuse"]
    main(Path(args[0]) if args else REPO / "out" / "baselines", reuse="--reuse" in sys.argv[1:])
