"""What the README shows a newcomer stays true: the scenario hash its `damadics simulate` example prints, the size
of the `examples` suite, and the columns of the reference CSV files it describes."""

from __future__ import annotations

import re
from pathlib import Path

from damadics_bench import load_scenario

REPO = Path(__file__).resolve().parents[2]
README = (REPO / "README.md").read_text()


def test_the_simulate_example_prints_the_scenario_hash_of_today():
    m = re.search(r"\$ damadics simulate (\S+\.yaml) .*\n.*\(sha256 ([0-9a-f]{12})\)", README)
    assert m, "the README's simulate example is gone"
    assert load_scenario(REPO / m.group(1)).content_hash()[:12] == m.group(2)


def test_the_examples_suite_is_as_the_readme_says():
    files = sorted((REPO / "scenarios" / "examples").glob("*.yaml"))
    assert len(files) == 4 and "`examples` (four scenarios:" in " ".join(README.split())
    assert any(f.name.startswith("example4") for f in files) and "Example IV" in README


def test_the_reference_csv_columns_are_all_described():
    from tests.conftest import shared_data

    for name in ("dablib-example3-f13-incipient.csv", "lublin-actuator3-2001-10-11.csv"):
        header = shared_data(name).read_text().splitlines()[0].split(",")
        section = re.search(rf"- `{re.escape(name)}`.*?(?=\n- |\n\n)", README, re.S).group(0)
        assert [c for c in header if f"`{c}`" not in section] == [], name
