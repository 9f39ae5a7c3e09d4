"""The file formats under fuzzing: a valid document of each, how it is written and read, and how an outcome is
judged. Shared by the fuzz tests (a small corpus, in CI) and ``benchmarks/fuzz_corpus.py`` (a large one).

An outcome of reading a mutated file is one of

* ``valid``: it was read and the result keeps the format's guarantees (:func:`check_valid`);
* ``clean``: one :class:`~damadics_bench.errors.DamadicsError` whose message names the file, in our words, of
  bounded length;
* ``traceback``: any other exception; ``wrong``: read, but a guarantee is broken (a silent wrong result);
* ``partial``: an error that left a file behind (only for the formats that write one).
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import pyarrow as pa
import pyarrow.parquet as pq
import yaml
from hypothesis import strategies as st

from damadics_bench.errors import DamadicsError

#: Longest message a clean error may have: one line per problem of a small file.
MAX_MESSAGE = 4000

SCENARIO = {
    "id": "fz", "duration_s": 20.0, "sample_time_s": 1.0, "seed": 3, "noise": True, "model": "dablib-1.22",
    "inputs": {"CV": {"sum": [{"constant": 0.5}, {"sine": {"mean": 0.0, "amplitude": 0.1, "frequency_hz": 0.05}}]},
               "P1": {"steps": [[0, 3.5e6], [10, 3.4e6]]},
               "P2": {"piecewise_linear": {"points": [[0, 2.6e6], [20, 2.5e6]]}},
               "T1": {"ramp": {"start_s": 5, "slope": 0.1, "initial": 20}}},
    "faults": [{"fault": "f13", "start_s": 5.0, "strength": 0.5, "development_s": 5.0, "direction": -1,
                "stop_s": 15.0}],
    "benchmark": {"t_on_s": 0.0, "t_hor_s": 20.0},
}
MODEL = {"kind": "damadics-model/1", "id": "fz-model", "base": "dablib-1.22", "description": "fuzz",
         "effects": {"stick_slip_friction": {"static_n": 420.0, "coulomb_n": 300.0},
                     "f_sensor_gain_bias": {"gain": 1.04, "bias": 0.01}}}
MAP = {"kind": "damadics-column-map/1", "id": "fz-map", "format": "csv", "time": {"column": "t_s"},
       "signals": {"CV": {"column": "CV_percent", "scale": 0.01}, "P1": {"column": "P1_kPa", "scale": 1000},
                   "P2": {"column": "P2_kPa", "scale": 1000}, "T1": "T1_degC", "X": {"column": "X", "offset": 0.0},
                   "F": {"column": "F", "scale": 0.025}},
       "gaps": {"max_input_gap_s": 10, "settle_s": 60}}
SWEEP = {"sweep": "fz-sweep", "id": "fz-{fault}-s{strength}-{op}-seed{seed}",
         "matrix": {"fault": ["f1", "f7"], "strength": [0.25, 0.5], "seed": [1, 2],
                    "op": {"low": {"inputs": {"CV": {"constant": 0.3}}},
                           "high": {"inputs": {"CV": {"constant": 0.7}}}}},
         "template": {"duration_s": 20, "seed": "{seed}", "description": "{fault} at {strength}",
                      "inputs": {"CV": {"constant": 0.5}, "P1": {"constant": 3.5e6}, "P2": {"constant": 2.6e6},
                                 "T1": {"constant": 20}},
                      "faults": [{"fault": "{fault}", "start_s": 5, "strength": "{strength}"}]}}


def _run(sid, fault, mode, t_dt, r_fd, status="ok"):
    return {"run_id": sid, "scenario_id": sid, "fault": fault, "mode": mode, "seed": 1, "status": status,
            "error": None, "elapsed_s": 0.5, "scored": True, "t_dt": t_dt, "t_it": None, "r_fd": r_fd,
            "r_td": 0.9, "false_alarm_fraction": 0.0, "declared": None, "r_ti": None, "diagnosis": None,
            "diagnosis_size": None, "reasons": {"t_it": "not isolating"}, "t_on_s": 0.0, "t_hor_s": 20.0}


def results_doc() -> dict:
    """A results.json document as an evaluation writes it (three runs, one fault-free)."""
    from damadics_bench.evaluate import Results
    from damadics_bench.evaluate.results import summarize

    runs = [_run("S-f1", "f1", "AB", 10.0, 0.0), _run("S-f13", "f13", "IS", 300.0, 0.01),
            _run("S-ok", None, None, None, None)]
    res = Results(detector={"name": "D", "isolates": False, "source": "d.py", "params": {}},
                  dataset={"path": "data", "index_sha256": "abc", "hidden": False}, train={"path": "train"},
                  mode="clean", settings={"timeout_s": 60}, package_version="0", runs=runs,
                  summary=summarize(runs, isolating=False))
    return res.to_dict()


def metadata_doc() -> dict:
    return {"scenario_id": "fz", "scenario_sha256": "0" * 64, "seed": 3, "model": "dablib-1.22", "noise": True,
            "sample_time_s": 1.0, "kernel_revision": 2, "package": "damadics-bench", "package_version": "0",
            "integrator": {"method": "rk4", "step_s": 0.0025},
            "scenario": {"id": "fz", "faults": [{"fault": "f13", "start_s": 5.0, "strength": 0.5,
                                                  "development_s": 5.0, "direction": -1, "stop_s": None}],
                         "benchmark": {"t_on_s": 0.0, "t_hor_s": 20.0}}}


# -- hostile values and mutations --------------------------------------------------------------------------------

def _deep(n: int):
    node: Any = 1
    for _ in range(n):
        node = [node]
    return node


HOSTILE = [None, "", "abc", "{}", "{seed:d}", "{0}", "{x.y}", "{", "}", [], {}, [1], [[1, 2]], {"a": 1}, 0, -1,
           0.5, 1e300, -1e300, 1e308, 1e-300, 1e30, 100.0, True, False, 10**30, "1e3", "NaN", ".inf", "x" * 500,
           "f99", "F13", 13, _deep(80), [None] * 3]


def paths(doc, prefix=()) -> list[tuple]:
    """Every location in ``doc`` (mapping keys and list indexes), the root first."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += paths(v, prefix + (i,))
    return out


def mutate(doc, path: tuple, action: str, value=None):
    """A copy of ``doc`` with the node at ``path`` replaced by ``value``, deleted, or given an unknown sibling."""
    doc = copy.deepcopy(doc)
    if not path:
        return value if action == "set" else doc
    parent = doc
    for part in path[:-1]:
        parent = parent[part]
    last = path[-1]
    if action == "set":
        parent[last] = value
    elif action == "delete":
        del parent[last]
    elif action == "unknown" and isinstance(parent, dict):
        parent[f"{last}_x"] = value
    return doc


@st.composite
def mutated(draw, base: dict):
    """``(document, description)``: ``base`` with one or two nodes replaced, deleted or doubled by an unknown key."""
    doc = base
    steps = []
    for _ in range(draw(st.integers(1, 2))):
        where = draw(st.sampled_from(paths(doc)))
        action = draw(st.sampled_from(["set", "set", "set", "delete", "unknown"]))
        value = draw(st.sampled_from(HOSTILE) | st.floats(allow_nan=True) | st.integers() | st.text(max_size=8))
        doc = mutate(doc, where, action, value)
        steps.append(f"{action} {'.'.join(map(str, where)) or '<root>'}" + (f" = {value!r:.40}" if action != "delete"
                                                                             else ""))
    return doc, "; ".join(steps)


@st.composite
def mangled_text(draw, text: bytes):
    """``text`` truncated, or with a few bytes replaced or inserted (binary garbage, braces, anchors)."""
    kind = draw(st.sampled_from(["truncate", "replace", "insert"]))
    at = draw(st.integers(0, max(0, len(text) - 1)))
    if kind == "truncate":
        return text[:at], f"truncated at {at}"
    junk = draw(st.binary(min_size=1, max_size=6) | st.sampled_from([b"{", b"[", b"&a ", b"*a", b"\x00", b"\xff\xfe",
                                                                     b": :", b"- ", b"\t", b"!!python/object ",
                                                                     b" 2001-13-45", b" " + b"9" * 5000, b"!!float ",
                                                                     b" 0x" + b"f" * 5000, b"<<: *a", b"9" * 5000]))
    if kind == "replace":
        return text[:at] + junk + text[at + len(junk):], f"replaced at {at} by {junk!r}"
    return text[:at] + junk + text[at:], f"inserted {junk!r} at {at}"


# -- the formats ---------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Format:
    name: str
    base: Callable[[], Any]
    write: Callable[[Path, Any], None]  # writes a document (or raw bytes) to a file
    read: Callable[[Path], Any]  # reads it with the package; returns the loaded object
    check: Callable[[Any], str | None]  # None when the loaded object keeps the format's guarantees, else why not
    suffix: str


def _write_yaml(path: Path, doc) -> None:
    path.write_bytes(doc if isinstance(doc, bytes) else yaml.safe_dump(doc, sort_keys=False).encode())


def _write_json(path: Path, doc) -> None:
    path.write_bytes(doc if isinstance(doc, bytes) else json.dumps(doc).encode())


def _write_run(path: Path, doc) -> None:
    """A run file of three rows whose provenance metadata is ``doc`` (as JSON, or the raw bytes given)."""
    from damadics_bench.dataset.parquet import METADATA_KEY, arrow_schema

    schema = arrow_schema()
    raw = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
    arrays = [pa.array([0, 0, 0], type=f.type) if f.name == "fault_id" else pa.array([0.0, 1.0, 2.0], type=f.type)
              for f in schema]
    table = pa.Table.from_arrays(arrays, schema=schema.with_metadata({METADATA_KEY: raw}))
    pq.write_table(table, path)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _read_scenario(path):
    from damadics_bench.scenario import load_scenario

    return load_scenario(path)


def _check_scenario(sc) -> str | None:
    from damadics_bench.scenario.schema import CV_RANGE, CV_SLACK, MAX_DURATION_S

    for name in ("duration_s", "sample_time_s"):
        if not (_finite(getattr(sc, name)) and 0 < getattr(sc, name) <= MAX_DURATION_S):
            return f"{name} = {getattr(sc, name)!r}"
    (_, lo), (_, hi) = sc.inputs.CV.extremes(sc.duration_s)
    if lo < CV_RANGE[0] - CV_SLACK or hi > CV_RANGE[1] + CV_SLACK:
        return f"CV spans [{lo}, {hi}]"
    for ev in sc.faults:
        if not (_finite(ev.start_s) and ev.start_s < sc.duration_s and _finite(ev.strength) and ev.strength >= 0):
            return f"fault event {ev}"
    if sc.benchmark and not sc.benchmark.t_on_s <= sc.benchmark.t_hor_s <= sc.duration_s:
        return f"zone {sc.benchmark}"
    sc.content_hash()  # provenance must be computable
    return None


def _read_model(path):
    from damadics_bench.effects.model_file import load_model_file

    model = load_model_file(path)
    model.params()
    return model


def _check_model(model) -> str | None:
    for name, params in model.effects.items():
        for key, value in params.items():
            if not _finite(value):
                return f"effects.{name}.{key} = {value!r}"
    return None


def _read_map(path):
    from damadics_bench.calibrate.records import load_column_map

    return load_column_map(path)


def _check_map(cmap) -> str | None:
    from damadics_bench.calibrate.records import SIGNALS

    specs = {"time": cmap.time, **cmap.signals}
    if set(cmap.signals) != set(SIGNALS):
        return f"signals {sorted(cmap.signals)}"
    for name, spec in specs.items():
        if not (isinstance(spec.column, str) and _finite(spec.scale) and spec.scale != 0 and _finite(spec.offset)):
            return f"{name}: {spec}"
    if not (_finite(cmap.max_input_gap_s) and _finite(cmap.settle_s)):
        return "gap policy"
    return None


def _read_sweep(path):
    from damadics_bench.scenario.suites import load_suite

    return load_suite(path)


def _check_sweep(scenarios) -> str | None:
    from damadics_bench.scenario.suites import MAX_SCENARIOS

    if not 0 < len(scenarios) <= MAX_SCENARIOS:
        return f"{len(scenarios)} scenarios"
    if len({sc.id for sc in scenarios}) != len(scenarios):
        return "duplicate ids"
    for sc in scenarios:
        why = _check_scenario(sc)
        if why:
            return f"{sc.id}: {why}"
    return None


def _read_metadata(path):
    from damadics_bench.dataset import read_metadata
    from damadics_bench.dataset.parquet import fault_events

    meta = read_metadata(path)
    return meta, fault_events(meta, path)


def _check_metadata(loaded) -> str | None:
    meta, events = loaded
    if not (isinstance(meta.get("scenario_id"), str) and isinstance(meta.get("scenario_sha256"), str)):
        return "scenario id or hash"
    for ev in events:
        if not (_finite(ev["start_s"]) and _finite(ev["strength"]) and isinstance(ev["direction"], int)):
            return f"fault {ev}"
    return None


def _read_results(path):
    from damadics_bench.evaluate import compare_results, read_results

    res = read_results(path)
    compare_results(res, res)
    return res


def _check_results(res) -> str | None:
    from damadics_bench.evaluate.results import RUN_NUMBER_FIELDS

    for r in res.runs:
        for name in RUN_NUMBER_FIELDS:
            value = r.get(name)
            if value is not None and not _finite(value):
                return f"run {r.get('run_id')}: {name} = {value!r}"
        if not isinstance(r.get("scenario_id"), str):
            return f"scenario_id {r.get('scenario_id')!r}"
    for key in ("detected", "isolated", "total"):
        value = res.summary.get(key)
        if value is not None and not (isinstance(value, int) and not isinstance(value, bool)):
            return f"summary.{key} = {value!r}"
    return None


FORMATS = {
    "scenario": Format("scenario", lambda: SCENARIO, _write_yaml, _read_scenario, _check_scenario, ".yaml"),
    "model": Format("model", lambda: MODEL, _write_yaml, _read_model, _check_model, ".yaml"),
    "map": Format("map", lambda: MAP, _write_yaml, _read_map, _check_map, ".yaml"),
    "sweep": Format("sweep", lambda: SWEEP, _write_yaml, _read_sweep, _check_sweep, ".yaml"),
    "metadata": Format("metadata", metadata_doc, _write_run, _read_metadata, _check_metadata, ".parquet"),
    "results": Format("results", results_doc, _write_json, _read_results, _check_results, ".json"),
}


def outcome(fmt: Format, path: Path) -> tuple[str, str]:
    """``(kind, detail)`` of reading ``path`` as ``fmt``: valid, clean, wrong or traceback (see the module)."""
    try:
        loaded = fmt.read(path)
    except DamadicsError as exc:
        msg = str(exc)
        if not msg or len(msg) > MAX_MESSAGE or path.name not in msg.splitlines()[0]:
            return "traceback", f"unclear message: {msg[:300]!r}"
        if "Input should" in msg or "pydantic" in msg or "Traceback" in msg:
            return "traceback", f"message in pydantic's words: {msg[:300]!r}"
        return "clean", msg
    except Exception as exc:  # noqa: BLE001 - any other exception is what the fuzzing looks for
        return "traceback", f"{type(exc).__name__}: {str(exc)[:300]}"
    why = fmt.check(loaded)
    return ("wrong", why) if why else ("valid", "")
