"""The workers' answer format: what a worker writes reads back exactly, and any other bytes are refused with
ChannelError (never another exception, never an object built from them)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from damadics_bench.evaluate import channel
from damadics_bench.evaluate.channel import ChannelError


def test_parts_and_the_final_message_read_back():
    data = channel.encode("part", b"one") + channel.encode("part", b"") + channel.encode(
        "ok", b"\x00payload", elapsed_s=1.5)
    messages, complete = channel.decode(data)
    assert complete and [m.kind for m in messages] == ["part", "part", "ok"]
    assert [m.payload for m in messages] == [b"one", b"", b"\x00payload"] and messages[-1].elapsed_s == 1.5
    # cut anywhere inside the last message: the parts before it, not complete
    cut = data[:-3]
    messages, complete = channel.decode(cut)
    assert not complete and [m.payload for m in messages] == [b"one", b""]


def test_an_error_message_carries_its_text():
    [m], complete = channel.decode(channel.encode("error", error="ValueError: x", traceback="Traceback ..."))
    assert complete and m.kind == "error" and m.error == "ValueError: x" and m.traceback == "Traceback ..."


@pytest.mark.parametrize("data, message", [
    (b"\x80\x04K\x07.", "does not start with the harness's marker"),  # pickle.dumps(7)
    (channel.encode("ok") + channel.encode("ok"), "follow the final message"),
    (b"DMDX" + (2**31).to_bytes(4, "big") + (0).to_bytes(8, "big"), "has a header of 2147483648 bytes"),
    (b"DMDX" + (5).to_bytes(4, "big") + (0).to_bytes(8, "big") + b"[1,2]", "invalid header (header: Input should be"),
    (b"DMDX" + (2).to_bytes(4, "big") + (0).to_bytes(8, "big") + b"{}", "invalid header (kind: Field required"),
    (b"DMDX" + (3).to_bytes(4, "big") + (0).to_bytes(8, "big") + b"\xff\xfe\x00", "invalid header"),
    # the keeper's mark is taken off before the job's messages are decoded: a job that sends one sends no message
    (channel.STARTED, "invalid header (kind: Input should be 'part', 'ok' or 'error'"),
], ids=["pickle", "two-finals", "huge-header", "list-header", "empty-header", "not-utf8", "a-job-s-start-mark"])
def test_malformed_answers_are_refused(data, message):
    with pytest.raises(ChannelError, match=message.replace("(", r"\(")):
        channel.decode(data)


def test_a_deeply_nested_header_is_refused_cleanly():
    head = b"[" * 100_000 + b"]" * 100_000
    with pytest.raises(ChannelError, match="invalid header"):
        channel.decode(b"DMDX" + len(head).to_bytes(4, "big") + (0).to_bytes(8, "big") + head)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_any_bytes_decode_or_are_refused(data):
    try:
        channel.decode(data)
    except ChannelError:
        pass


VALID = channel.encode("part", b"x") + channel.encode("ok", channel.decisions_bytes(
    {"detected": np.array([True, False, True]), "score": np.array([0.5, 0.1, 2.0])}))


@settings(max_examples=300, deadline=None)
@given(st.integers(0, len(VALID) - 1), st.integers(0, 255))
def test_a_valid_answer_with_one_byte_changed_decodes_or_is_refused(where, value):
    data = bytearray(VALID)
    data[where] = value
    try:
        messages, complete = channel.decode(bytes(data))
    except ChannelError:
        return
    if complete and messages[-1].kind == "ok":
        try:
            channel.read_decisions(messages[-1].payload, 3, ())
        except ChannelError:
            pass


def test_decisions_read_back_with_a_score():
    cols = {"detected": np.array([True, False]), "DGN1": np.array([False, True]), "score": np.array([0.0, 1.0])}
    got = channel.read_decisions(channel.decisions_bytes(cols), 2, ("DGN1", "DGN0"))
    assert list(got) == ["detected", "DGN1", "score"]
    assert got["score"].dtype == np.float64 and got["detected"].dtype == bool
    assert all(np.array_equal(got[k], cols[k]) for k in cols)


@pytest.mark.parametrize("cols, message", [
    ({"DGN1": np.ones(2, bool)}, "must start with 'detected'"),
    ({"detected": np.ones(2, bool), "DGN2": np.ones(2, bool)}, "'DGN2', which is not a declared diagnosis"),
    ({"detected": np.ones(3, bool)}, "3 rows for a run of 2"),
    ({"detected": np.ones(2, bool), "score": np.array([1.0, np.inf])}, "1 value(s) that are not finite"),
], ids=["no-detected", "undeclared", "length", "infinite-score"])
def test_decisions_that_break_the_layout_are_refused(cols, message):
    with pytest.raises(ChannelError, match=message.replace("(", r"\(").replace(")", r"\)")):
        channel.read_decisions(channel.decisions_bytes(cols), 2, ("DGN1",))


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=500))
def test_any_bytes_as_decisions_are_refused(data):
    with pytest.raises(ChannelError):
        channel.read_decisions(data, 3, ())
