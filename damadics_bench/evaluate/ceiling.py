"""What the suite's detectability says of each scenario, for the evaluation's summary.

``damadics detectability SUITE --out DIR`` writes ``detectability.json``: per faulty scenario its fault, strength,
development time and verdict (``detectable``, ``marginal``, ``undetectable``; see
:mod:`damadics_bench.evaluate.detectability`). The table of the Step I suite ships with the package
(``scenarios/step1/detectability.json``, made by ``damadics detectability step1``), and the evaluation uses it by
default. A verdict applies to a run only when the run's scenario id, fault, strength and development time are the
table's: a scenario edited under the same id is not judged by the table of another.

A detection of a scenario the table calls undetectable is a finding about the method, not a score: no method can
tell that fault from the noise on the measurements, so the method reacts to something else (the time, the run's
length, the absence of other faults).
"""

from __future__ import annotations

import json
import math
import os
from importlib import resources
from pathlib import Path

from ..errors import DatasetError

#: The kind of file ``damadics detectability`` writes.
DETECTABILITY_KIND = "damadics-detectability/1"
VERDICTS = ("detectable", "marginal", "undetectable")
#: Relative tolerance on a strength or development time read back from JSON (written with Python's repr: exact).
_SAME = 1e-12


def shipped_step1_path() -> Path:
    """The detectability table of the shipped Step I suite."""
    return Path(str(resources.files("damadics_bench.scenarios"))) / "step1" / "detectability.json"


def read_detectability(path: str | os.PathLike) -> dict[str, dict]:
    """Scenario id -> {fault, strength, development_s, verdict} from a ``detectability.json``; one clear error for
    a file that is not one."""
    path = Path(path)
    try:
        doc = json.loads(path.read_bytes())
    except OSError as exc:
        raise DatasetError(f"cannot read the detectability file {path}: {exc.strerror or exc}") from None
    except (ValueError, RecursionError) as exc:
        raise DatasetError(f"{path}: not a detectability file (not readable as JSON: {str(exc)[:100]})") from None
    if not isinstance(doc, dict) or doc.get("kind") != DETECTABILITY_KIND:
        found = doc.get("kind") if isinstance(doc, dict) else type(doc).__name__
        raise DatasetError(f"{path}: kind must be {DETECTABILITY_KIND!r} (a file written by damadics detectability "
                           f"--out), found {found!r}")
    table = {}
    for i, entry in enumerate(doc.get("scenarios") or []):
        try:
            sid, verdict = str(entry["scenario"]), str(entry["verdict"])
            row = {"fault": str(entry["fault"]), "strength": float(entry["strength"]),
                   "development_s": float(entry.get("development_s") or 0.0), "verdict": verdict}
        except (KeyError, TypeError, ValueError):
            raise DatasetError(f"{path}: scenarios[{i}] must have scenario, fault, strength and verdict") from None
        if verdict not in VERDICTS:
            raise DatasetError(f"{path}: scenarios[{i}].verdict must be one of {', '.join(VERDICTS)}, got "
                               f"{verdict!r}")
        table[sid] = row
    return table


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=_SAME, abs_tol=_SAME)


def verdicts_for(runs, table: dict[str, dict]) -> dict[str, str]:
    """Scenario id -> verdict for the runs whose scenario the table describes (same id, fault, strength and
    development time of the first fault event); runs without truth (a hidden dataset without its key) get none."""
    out = {}
    for run in runs:
        row = table.get(run.scenario_id)
        if row is None or run.truth is None or not run.truth.faults:
            continue
        event = run.truth.events[0]
        if event.fault == row["fault"] and _same(float(event.strength), row["strength"]) \
                and _same(float(event.development_s or 0.0), row["development_s"]):
            out[run.scenario_id] = row["verdict"]
    return out


def detectability_for(runs, path: str | os.PathLike | None = None) -> dict | None:
    """What the summary records: the table's ``source``, the scenarios it ``matched`` and their ``verdicts``; from
    ``path``, or the shipped Step I table when None. None when no scenario of the runs is in the table."""
    source = Path(path) if path is not None else shipped_step1_path()
    if path is None and not source.is_file():
        return None
    verdicts = verdicts_for(runs, read_detectability(source))
    if not verdicts:
        if path is not None:
            raise DatasetError(f"{source}: describes none of the dataset's scenarios (ids, faults and strengths "
                               f"differ); make it with damadics detectability on the suite the dataset was "
                               f"generated from")
        return None
    return {"source": "shipped Step I table" if path is None else str(source), "matched": len(verdicts),
            "undetectable": sorted(s for s, v in verdicts.items() if v == "undetectable"), "verdicts": verdicts}
