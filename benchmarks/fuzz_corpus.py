"""Run a large fuzzing corpus over every file format and print the outcome counts per format.

    PYTHONPATH=. python benchmarks/fuzz_corpus.py [EXAMPLES_PER_KIND]   # default 300

Each format gets EXAMPLES_PER_KIND mutated documents and as many mangled byte strings (see tests/fuzz/formats.py);
the scenario format also goes through ``damadics simulate`` for a tenth of them (short runs only), to look for
partial output files. A case that takes more than 20 s counts as a hang. Columns: tried, valid result, clean
error, traceback, hang, silent wrong result, partial file. The first few failures of each kind are printed below.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.fuzz.formats import FORMATS, mangled_text, mutated, outcome  # noqa: E402

HANG_S = 20
KINDS = ("tried", "valid", "clean", "traceback", "hang", "wrong", "partial")


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


def _serialised(fmt) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"base{fmt.suffix}"
        fmt.write(path, fmt.base())
        return path.read_bytes()


def classify(fmt, doc) -> tuple[str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzzed{fmt.suffix}"
        fmt.write(path, doc)
        signal.alarm(HANG_S)
        try:
            return outcome(fmt, path)
        except Hang:
            return "hang", ""
        finally:
            signal.alarm(0)


def simulate_case(doc) -> tuple[str, str]:
    from typer.testing import CliRunner

    from damadics_bench.cli import app

    fmt = FORMATS["scenario"]
    with tempfile.TemporaryDirectory() as tmp:
        scenario, out = Path(tmp) / "s.yaml", Path(tmp) / "out"
        fmt.write(scenario, doc)
        kind, _ = outcome(fmt, scenario)
        if kind == "valid" and fmt.read(scenario).duration_s > 100:
            return "skip", ""
        out.mkdir()
        signal.alarm(HANG_S)
        try:
            res = CliRunner().invoke(app, ["simulate", str(scenario), "-o", str(out / "r.parquet")])
        except Hang:
            return "hang", ""
        finally:
            signal.alarm(0)
        left = sorted(os.listdir(out))
        if res.exit_code == 0:
            return ("valid", "") if left == ["r.parquet"] else ("partial", str(left))
        if res.exit_code != 1 or not res.output.startswith("error: "):
            return "traceback", res.output[-300:]
        return ("clean", "") if not left else ("partial", str(left))


def main(n: int) -> None:
    signal.signal(signal.SIGALRM, _alarm)
    counts: dict[str, Counter] = defaultdict(Counter)
    failures: dict[str, list] = defaultdict(list)
    run = settings(max_examples=n, deadline=None, database=None, suppress_health_check=list(HealthCheck))

    def record(name, kind, detail, how):
        counts[name]["tried"] += 1
        counts[name][kind] += 1
        if kind not in ("valid", "clean") and len(failures[name]) < 5:
            failures[name].append(f"{kind}: {how}: {detail}")

    for fmt in FORMATS.values():  # imports and first reads outside the timed cases
        classify(fmt, fmt.base())
    t0 = time.perf_counter()
    for name, fmt in FORMATS.items():
        @run
        @given(data=st.data())
        def docs(data):
            doc, how = data.draw(mutated(fmt.base()))
            record(name, *classify(fmt, doc), how)

        @run
        @given(data=st.data())
        def raw(data):
            text, how = data.draw(mangled_text(_serialised(fmt)))
            record(name, *classify(fmt, text), how)

        docs()
        raw()

    @settings(max_examples=max(1, n // 10), deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def simulated(data):
        doc, how = data.draw(mutated(FORMATS["scenario"].base()))
        kind, detail = simulate_case(doc)
        if kind != "skip":
            record("simulate", kind, detail, how)

    simulated()
    print(f"{'format':<10}" + "".join(f"{k:>10}" for k in KINDS))
    total = Counter()
    for name, c in counts.items():
        total.update(c)
        print(f"{name:<10}" + "".join(f"{c[k]:>10}" for k in KINDS))
    print(f"{'all':<10}" + "".join(f"{total[k]:>10}" for k in KINDS))
    print(f"({time.perf_counter() - t0:.0f} s)")
    for name, items in failures.items():
        for line in items:
            print(f"{name}: {line}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)
