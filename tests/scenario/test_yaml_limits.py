"""Reading YAML costs little for a small file: alias bombs and deep nesting are refused before anything is built,
messages quote values in a bounded form, and only regular text files are read."""

from __future__ import annotations

import os

import pytest

from damadics_bench._validation import MAX_QUOTE, describe, short_repr
from damadics_bench._yaml import MAX_DEPTH, MAX_NODES, parse_yaml, read_yaml_file
from damadics_bench.errors import ScenarioError
from damadics_bench.scenario import load_scenario
from damadics_bench.scenario.suites import load_suite


def alias_bomb(levels: int, field: str = "duration_s") -> str:
    """A scenario whose ``field`` is a list of 9 aliases of a list of 9 aliases of ... (9**levels strings)."""
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + f"\n{field}: *a{levels - 1}\n"


def test_a_small_alias_bomb_is_refused_before_it_is_built():
    text = alias_bomb(9)  # 9**9 = 387 million strings
    assert len(text) < 461
    with pytest.raises(ScenarioError) as info:
        parse_yaml(text, "bomb.yaml")
    assert str(info.value) == (f"scenario bomb.yaml: the document holds more than {MAX_NODES:,} values once its "
                               "aliases are expanded; refusing to read it")


def test_aliases_below_the_limit_are_read_and_shared():
    doc = parse_yaml("a: &x [1, 2, {b: 3}]\nc: *x\nd: [*x, *x]\n")
    assert doc["c"] == [1, 2, {"b": 3}] and doc["d"] == [doc["c"], doc["c"]]
    assert parse_yaml(alias_bomb(5))["a4"][0][0][0][0] == ["lol"] * 9  # 9**5 = 59,049 values: under the limit


def test_a_scenario_quoting_an_expanded_value_gets_a_short_message(tmp_path):
    # below the node limit but large: the message describes the value instead of printing it
    path = tmp_path / "big.yaml"
    path.write_text(alias_bomb(5) + "id: x\ninputs: {}\n")  # 9**5 = 59,049 strings under duration_s
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "duration_s must be a number, got a list of 9 items" in msg and len(msg) < 2000


@pytest.mark.parametrize("depth, ok", [(MAX_DEPTH, True), (MAX_DEPTH + 1, False), (1000, False), (100_000, False)])
def test_nesting_deeper_than_the_limit_is_one_message(depth, ok):
    text = "[" * depth + "]" * depth
    if ok:
        assert parse_yaml(text) is not None
        return
    with pytest.raises(ScenarioError) as info:
        parse_yaml(text, "deep.yaml")
    assert str(info.value) == f"scenario deep.yaml: mappings and lists are nested more than {MAX_DEPTH} levels deep"


def test_an_alias_counts_the_depth_of_what_it_names():
    inner = "[" * (MAX_DEPTH - 3) + "]" * (MAX_DEPTH - 3)
    assert parse_yaml(f"a: &a {inner}\nb: *a\n")  # mapping + list levels = MAX_DEPTH - 2
    with pytest.raises(ScenarioError, match="nested more than"):
        parse_yaml(f"a: &a {inner}\nb: [[[*a]]]\n")


def test_messages_quote_values_in_bounded_form():
    huge = ["lol"] * 9
    for _ in range(8):
        huge = [huge] * 9  # 9**9 items once expanded; repr() of it would never end
    assert describe(huge) == "a list of 9 items"
    assert describe({"k": huge}).startswith("a mapping with keys k")
    assert len(short_repr(huge)) <= MAX_QUOTE
    assert describe(10**5000) == "an integer of about 5001 digits"  # 1 and 5000 zeros
    assert describe("x" * 10_000) == f"the string {'x' * 37 + '...'!r}"
    assert describe([1, 2]) == "the list [1, 2]" and describe({"a": 1}) == "the mapping {'a': 1}"
    assert describe(list(range(30))) == "a list of 30 items"


def test_a_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError) as info:
        read_yaml_file(fifo)
    assert str(info.value) == f"scenario {fifo}: not a regular file (a FIFO, socket or device); expected a YAML file"


def test_a_folder_and_a_device_are_refused(tmp_path):
    with pytest.raises(ScenarioError, match="a folder; expected a YAML file"):
        read_yaml_file(tmp_path)
    with pytest.raises(ScenarioError, match="not a regular file"):
        read_yaml_file("/dev/zero")  # would never end


def test_a_binary_suite_file_is_one_message(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xd6\xff\x00binary")
    with pytest.raises(ScenarioError) as info:
        load_suite(path)
    assert str(info.value) == f"scenario {path}: not a text file (byte 0 is not UTF-8); expected a YAML file"


@pytest.mark.parametrize("text", ["seed: " + "9" * 5000, "t: 2001-13-45", "a: !!float ", "a: !!bool x",
                                  "a: !!timestamp x"],
                         ids=["5000 digits", "month 13", "empty float", "bool x", "timestamp x"])
def test_scalars_the_constructors_cannot_build_are_one_message(text):
    with pytest.raises(ScenarioError, match=r"^scenario s.yaml: invalid YAML: a value cannot be read \("):
        parse_yaml(text, "s.yaml")


def test_an_integer_of_thousands_of_hex_digits_is_described_not_printed(tmp_path):
    # YAML reads 0x... of any length; quoting it in a message must neither hang nor fail
    path = tmp_path / "hex.yaml"
    path.write_text("id: x\nduration_s: 10\nseed: 0x" + "f" * 5000 + "\ninputs: {CV: {steps: [[0x" + "f" * 5000 +
                    "]]}}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    lines = str(info.value).splitlines()
    assert f"scenario {path}: inputs.CV.steps[0] must be a [time_s, value] pair, got the list [<about 6021 digits>]" \
        in lines
    assert f"scenario {path}: seed must be <= 18446744073709551615, got an integer of about 6021 digits" in lines
