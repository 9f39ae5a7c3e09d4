"""The regression gate: compare new results with a stored baseline, per scenario and in summary.

Per scenario (the runs of one scenario id, over noise seeds, taken together), a change is a regression when

* a run that finished (status ok) now fails (error or timeout), or the scenario is missing from the new results;
* the fault was detected in every run and no longer is (detected -> missed);
* the median detection time t_dt grew by more than ``t_dt_s`` (default 5 s);
* the false-alarm rate grew by more than ``r_fd`` (default 0.01): the mean r_fd of a faulty scenario, or the mean
  false-alarm fraction (r_fd without PICALC's mask) of a fault-free one;
* the fault was isolated in every run and no longer is (isolation lost).

A t_dt of a scenario is the median over its runs, and the table says how many runs that is. When one side isolates
faults and the other only detects them, isolation is not compared scenario by scenario: one summary change says so,
a regression when the baseline isolated any scenario.

In the summary, fewer scenarios detected, detected at the bounded false-alarm rate or isolated, more detections of
scenarios the suite's detectability calls undetectable (the method reacts to something other than the fault), a
per-mode median t_dt worse by more than ``t_dt_s``, and (for detectors that return a score) a mean ROC-AUC, average
precision, PR-AUC or range PR-AUC lower by more than :data:`AUC_TOLERANCE`, are regressions too. Changes the other
way are listed as improvements. Default tolerances: 5 s is five samples of the benchmark's 1 s sampling (first alarms
move by a few samples with the noise of a changed seed or platform); 0.01 is one percentage point of the fault-free
benchmark time.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

from .._text import markdown_table
from ..errors import ScoreError
from ..score import is_determined, is_isolated
from .defaults import DEFAULT_R_FD, DEFAULT_T_DT_S
from .tables import NONE, fault_label, fmt_median, fmt_rate, t_dt_basis, truth_withheld

SUMMARY = "(summary)"  # the scenario column of a change in the summary
#: Change of a mean threshold-free score beyond which compare lists it: 0.01 is well above the spread of a mean over
#: 44 runs between noise seeds that leave every decision alike, and one unit of the tables' second decimal.
AUC_TOLERANCE = 0.01
#: The threshold-free means compared, and their names in the table.
AUC_KEYS = {"roc_auc_mean": "mean ROC-AUC", "average_precision_mean": "mean AP",
            "pr_auc_mean": "mean PR-AUC (TimeEval)", "range_pr_auc_mean": "mean range PR-AUC (TimeEval)"}


@dataclass(frozen=True)
class Tolerances:
    t_dt_s: float = DEFAULT_T_DT_S  # allowed growth of t_dt [s]
    r_fd: float = DEFAULT_R_FD  # allowed growth of the false-alarm rate [-]

    def __post_init__(self):
        for name in ("t_dt_s", "r_fd"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ScoreError(f"tolerance {name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class Change:
    scenario: str
    fault: str | None
    what: str  # status | detection | t_dt | false alarms | isolation | missing | new | summary keys
    old: str
    new: str
    regression: bool


@dataclass
class Comparison:
    old_label: str
    new_label: str
    tolerances: Tolerances
    changes: list[Change] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    suites: list = field(default_factory=list)  # the suite versions of the new results (step1-v2)

    @property
    def regressions(self) -> list[Change]:
        return [c for c in self.changes if c.regression]

    @property
    def regressed_scenarios(self) -> list[str]:
        return sorted({c.scenario for c in self.regressions if c.scenario != SUMMARY})

    def regressions_text(self) -> str:
        """Every regression, by where it is: ``3 regressions: f1-AM (detection), f16-IS (t_dt), the summary
        (scenarios detected)``. Each change is named once, so the count is the number of names in brackets (a lost
        detection is also one fewer scenario detected in the summary: two regressions, one scenario)."""
        n = len(self.regressions)
        if not n:
            return "no regression"
        where: dict[str, list[str]] = {}
        for c in self.regressions:
            where.setdefault(c.scenario, []).append(c.what)
        parts = [f"{'the summary' if sid == SUMMARY else sid} ({', '.join(whats)})"
                 for sid, whats in sorted(where.items(), key=lambda item: (item[0] == SUMMARY, item[0]))]
        return f"{n} regression{'s' if n != 1 else ''}: " + ", ".join(parts)

    def to_markdown(self) -> str:
        n = len(self.regressions)
        scenarios, in_summary = len(self.regressed_scenarios), sum(c.scenario == SUMMARY for c in self.regressions)
        parts = ([f"in {scenarios} scenario{'s' if scenarios != 1 else ''}"] if scenarios else []) + \
            ([f"{in_summary} in the summary"] if in_summary else [])
        head = f"## damadics compare: {n} regression{'s' if n != 1 else ''} ({', '.join(parts)})" if n else \
            "## damadics compare: no regression"
        tol = self.tolerances
        on = f" on {_versions_text(self.suites)}" if self.suites else ""
        lines = [head, "", f"Baseline `{self.old_label}`, new `{self.new_label}`{on}; tolerances: t_dt "
                 f"+{tol.t_dt_s:g} s, false-alarm rate +{tol.r_fd:g}.", ""]
        lines += [f"> warning: {w}" for w in self.warnings] + ([""] if self.warnings else [])
        if self.changes:
            rows = [[c.scenario, c.fault or "", c.what, c.old, c.new,
                     "**regression**" if c.regression else "improvement"] for c in self.changes]
            lines += [markdown_table(["scenario", "fault", "change", "baseline", "new", ""], rows), ""]
        else:
            lines += ["No scenario changed beyond the tolerances.", ""]
        return "\n".join(lines)


def suite_versions(results) -> list:
    """The versioned shipped suites results were scored on (``["step1-v2"]``; empty for data of no shipped suite,
    and for results written before suites had versions)."""
    return list((results.dataset or {}).get("suites") or [])


def _versions_text(names: list) -> str:
    return ", ".join(str(n) if n is not None else "unversioned runs" for n in names) or "no suite version"


def _why_unpaired(results) -> str:
    """Why ``results`` scored no faulty run against its fault-free twin, as its own record tells."""
    settings = results.settings or {}
    if "twins" not in settings:
        return "its results do not record whether twins were used"
    if settings["twins"] is False:
        return "evaluated with --no-twins"
    twins = (results.summary or {}).get("twins")
    if not twins:
        return "its dataset has no fault-free twins"
    alone = twins.get("scored_alone") or []
    if alone:
        return f"the twins of its {len(alone)} faulty run(s) were not scored: see their status"
    if twins.get("unpaired_twins") and not twins.get("pairs"):
        return f"its {len(twins['unpaired_twins'])} twin run(s) match no faulty run of its dataset"
    return "no faulty run was scored together with its twin: see the runs' status"


def compare_results(old, new, tolerances: Tolerances | None = None, *, across_versions: bool = False) -> Comparison:
    """Compare two :class:`~damadics_bench.evaluate.results.Results` (baseline first). Results scored on different
    versions of a suite (:mod:`damadics_bench.scenario.versions`) are refused with a ScoreError unless
    ``across_versions``: their numbers differ for reasons other than the detector."""
    tol = tolerances or Tolerances()
    if old.mode != new.mode:
        raise ScoreError(f"cannot compare {old.mode}-mode results ({old.source or 'baseline'}) with {new.mode}-mode "
                         f"results; evaluate both with the same --mode")
    versions = suite_versions(old), suite_versions(new)
    if versions[0] != versions[1] and not across_versions:
        raise ScoreError(f"cannot compare results scored on {_versions_text(versions[0])} ({old.source or 'baseline'})"
                         f" with results scored on {_versions_text(versions[1])}: a new suite version moves the "
                         f"numbers for reasons other than the detector; evaluate both on the same version, or "
                         f"compare anyway with --across-versions")
    cmp = Comparison(_label(old), _label(new), tol)
    if versions[0] != versions[1]:
        cmp.warnings.append(f"compared across suite versions, as asked: {_versions_text(versions[0])} (baseline) "
                            f"against {_versions_text(versions[1])}; differences may come from the suite")
    cmp.suites = versions[1]
    paired = bool((old.summary or {}).get("paired_runs")), bool((new.summary or {}).get("paired_runs"))
    if paired[0] != paired[1]:
        cmp.warnings.append(f"{'the baseline' if paired[0] else 'the new results'} scored faulty runs against their "
                            f"fault-free twins and {'the new results' if paired[0] else 'the baseline'} did not "
                            f"({_why_unpaired(new if paired[0] else old)}): a detection a twin voids counts in one and "
                            f"not in the other")
    old_hash, new_hash = old.dataset.get("index_sha256"), new.dataset.get("index_sha256")
    if old_hash != new_hash:
        cmp.warnings.append(f"the datasets differ (index sha256 {str(old_hash)[:12]} vs {str(new_hash)[:12]}); "
                            f"scenarios are matched by id")
    withheld = [name for name, res in (("baseline", old), ("new", new)) if truth_withheld(res)]
    if withheld:
        cmp.warnings.append(f"the {' and the '.join(withheld)} results are of a hidden dataset evaluated without its "
                            f"key: no run of {'them' if len(withheld) > 1 else 'it'} is scored, so only statuses and "
                            f"missing runs are compared; score them with the key (damadics score) and compare those")
    isolating = _isolates(old), _isolates(new)
    same_kind = isolating[0] == isolating[1]
    before, after = _by_scenario(old.runs, truth_withheld(old)), _by_scenario(new.runs, truth_withheld(new))
    for sid, a in before.items():
        if sid not in after:
            cmp.changes.append(Change(sid, a["fault"], "missing", f"{a['runs']} run(s)", "absent", True))
            continue
        cmp.changes += _scenario_changes(sid, a, after[sid], tol, isolation=same_kind)
    cmp.changes += [Change(sid, b["fault"], "new", "absent", f"{b['runs']} run(s)", False)
                    for sid, b in after.items() if sid not in before]
    if not same_kind:
        cmp.changes.append(_kind_change(old, new, isolating[0]))
    cmp.changes += _summary_changes(old, new, tol, isolation=same_kind)
    return cmp


def _isolates(results) -> bool:
    """Whether the detector of ``results`` isolates faults (declares diagnoses), as its results record it."""
    flag = results.detector.get("isolates")
    return bool(flag) if flag is not None else results.summary.get("isolated") is not None


def _kind_change(old, new, old_isolates: bool) -> Change:
    """The one change that says an isolating detector is compared with a detection-only one."""
    def isolating(results):
        s = results.summary
        return f"isolates faults ({s.get('isolated')}/{s.get('total')} scenarios isolated)"

    if old_isolates:
        return Change(SUMMARY, None, "isolation", isolating(old), "detection only: isolation not compared",
                      bool(old.summary.get("isolated")))
    return Change(SUMMARY, None, "isolation", "detection only", f"{isolating(new)}: isolation not compared", False)


def _label(results) -> str:
    name = results.detector.get("name", "?")
    return f"{results.source} ({name})" if results.source else name


def _by_scenario(runs: list[dict], withheld: bool = False) -> dict[str, dict]:
    """Per scenario: fault (its label: ``none`` fault-free, ``hidden`` when ``withheld``), status, detected, median
    t_dt, false-alarm rate, isolated."""
    groups: dict[str, list[dict]] = {}
    for r in runs:
        groups.setdefault(str(r["scenario_id"]), []).append(r)
    out = {}
    for sid, rs in groups.items():
        faulty = rs[0].get("fault") is not None
        failed = [r for r in rs if r.get("status") != "ok"]
        t_dt = [float(r["t_dt"]) for r in rs if is_determined(r.get("t_dt"))]
        fa_key = "r_fd" if faulty else "false_alarm_fraction"
        fa = [float(r[fa_key]) for r in rs if is_determined(r.get(fa_key))]
        out[sid] = {
            "fault": fault_label(rs[0], withheld),
            "faulty": faulty,
            "runs": len(rs),
            "t_dt_runs": len(t_dt),
            "status": failed[0]["status"] if failed else "ok",
            "error": failed[0].get("error") if failed else None,
            "detected": faulty and len(t_dt) == len(rs),
            "t_dt": statistics.median(t_dt) if t_dt else math.nan,
            "false_alarms": statistics.fmean(fa) if fa else math.nan,
            "isolated": faulty and all(is_isolated(r) for r in rs),
        }
    return out


def _t_dt(s: dict) -> str:
    return fmt_median(s["t_dt"], 1, s["t_dt_runs"])


def _scenario_changes(sid: str, a: dict, b: dict, tol: Tolerances, *, isolation: bool = True) -> list[Change]:
    fault = a["fault"]
    changes = []

    def add(what, old, new, regression):
        changes.append(Change(sid, fault, what, old, new, regression))

    if a["status"] != b["status"]:
        add("status", a["status"], b["status"] + (f": {b['error']}" if b["error"] else ""), b["status"] != "ok")
    if a["faulty"]:
        if a["detected"] and not b["detected"]:
            add("detection", f"detected, t_dt {_t_dt(a)}", "missed", True)
        elif b["detected"] and not a["detected"]:
            add("detection", "missed", f"detected, t_dt {_t_dt(b)}", False)
        elif a["detected"] and b["detected"]:
            delta = b["t_dt"] - a["t_dt"]
            if abs(delta) > tol.t_dt_s:
                add("t_dt", _t_dt(a), f"{_t_dt(b)}, {delta:+.1f} s", delta > 0)
        if isolation and a["isolated"] and not b["isolated"]:
            add("isolation", "isolated", "lost", True)
        elif isolation and b["isolated"] and not a["isolated"]:
            add("isolation", "not isolated", "isolated", False)
    fa_old, fa_new = a["false_alarms"], b["false_alarms"]
    if not (math.isnan(fa_old) or math.isnan(fa_new)) and abs(fa_new - fa_old) > tol.r_fd:
        label = "r_fd" if a["faulty"] else "false-alarm fraction"
        add(label, fmt_rate(fa_old), f"{fmt_rate(fa_new)} ({fa_new - fa_old:+.3f})", fa_new > fa_old)
    return changes


def _summary_changes(old_results, new_results, tol: Tolerances, *, isolation: bool = True) -> list[Change]:
    old, new = old_results.summary, new_results.summary
    changes = []
    keys = ("detected", "detected_at_bounded_far") + (("isolated",) if isolation else ())
    for key in keys:
        a, b = old.get(key), new.get(key)
        if isinstance(a, int) and isinstance(b, int) and a != b:
            what = ("scenarios detected at the bounded false-alarm rate" if key == "detected_at_bounded_far"
                    else f"scenarios {key}")
            changes.append(Change(SUMMARY, None, what, f"{a}/{old.get('total')}", f"{b}/{new.get('total')}", b < a))
    a, b = old.get("detected_undetectable"), new.get("detected_undetectable")
    if isinstance(b, list) and len(b) != len(a or []):
        changes.append(Change(SUMMARY, None, "detections of undetectable scenarios",
                              _listed(a or []), _listed(b), len(b) > len(a or [])))
    a, b = old.get("isolation_size_mean"), new.get("isolation_size_mean")
    if isolation and is_determined(a) and is_determined(b) and abs(b - a) > 0.005:  # the table shows 2 decimals
        changes.append(Change(SUMMARY, None, "mean isolation size", f"{a:.2f}", f"{b:.2f}", b > a))
    ma, mb = old.get("median_t_dt_by_mode") or {}, new.get("median_t_dt_by_mode") or {}
    for mode in ma:
        a, b = ma.get(mode), mb.get(mode)
        shown_a = fmt_median(a, *t_dt_basis(old_results.runs, mode))
        shown_b = fmt_median(b, *t_dt_basis(new_results.runs, mode))
        if is_determined(a) and is_determined(b) and abs(b - a) > tol.t_dt_s:
            changes.append(Change(SUMMARY, None, f"median t_dt {mode}", shown_a, f"{shown_b}, {b - a:+.1f} s", b > a))
        elif is_determined(a) and not is_determined(b):
            changes.append(Change(SUMMARY, None, f"median t_dt {mode}", shown_a, shown_b, True))
    return changes + _score_changes(old.get("threshold_free") or {}, new.get("threshold_free") or {})


def _listed(ids: list) -> str:
    return f"{len(ids)}" + (f" ({', '.join(map(str, ids))})" if ids else "")


def _score_changes(old: dict, new: dict) -> list[Change]:
    """Changes of the mean threshold-free scores (a score that is gone counts as a regression)."""
    changes = []
    for key, label in AUC_KEYS.items():
        a, b = old.get(key), new.get(key)
        if is_determined(a) and is_determined(b) and abs(b - a) > AUC_TOLERANCE:
            changes.append(Change(SUMMARY, None, label, fmt_rate(a), f"{fmt_rate(b)} ({b - a:+.3f})", b < a))
        elif is_determined(a) and not is_determined(b):
            changes.append(Change(SUMMARY, None, label, fmt_rate(a), NONE, True))
    return changes
