"""Lines at their true frequency and the measured disturbance model, on records made with the simulator: the
reference model driven by the Lublin inputs (noise on), with a known disturbance added to a reading. The residuals
are computed against the same model without noise and handed to the disturbance analysis of the held-out window,
as the calibration does after its selection (the effect fits are not needed for these questions)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from damadics_bench.calibrate.diagnose import peaks
from damadics_bench.calibrate.disturbance_fit import (CHECK_MAX_RUNS, CHECK_RUNS, REPLAY_TOLERANCE, check_runs,
                                                      find_lines, measure, replay)
from damadics_bench.calibrate.residuals import residuals, simulate_record, split_windows
from damadics_bench.effects import Component, SignalDisturbance
from damadics_bench.physics.parameters import DABLIB_1_22

from .synthetic import measured_record

#: 25 min: fit 60-500 s, held out 500-1500 s; the held-out window (T = 1000 s) holds 3.3 periods of a 300 s line,
#: above the third of a window that lines are sought from.
DURATION_S = 1500.0
FIT_FRACTION = 1 / 3
#: The transducer noise, sigma 0.14 % of span (model-spec §8.26).
NOISE_PCT = 0.1414


@pytest.fixture(scope="module")
def reference_outputs():
    """The noise-free reference model on the record's inputs (the same for every record below)."""
    return simulate_record(measured_record({}, duration_s=DURATION_S), DABLIB_1_22)


def _measure(record, outputs):
    w = split_windows(record, FIT_FRACTION)
    res = residuals(record, outputs)
    masks = {s: w.mask(record, "held", s) for s in ("X", "F")}
    cv = 100.0 * record.inputs["CV"]
    return measure(res, masks, record.sample_time_s, w.held_s, {"CV": cv}), res, masks, w


@pytest.mark.parametrize("period_s", [300.0, 4.0])
def test_a_line_on_x_is_reported_at_its_frequency(period_s, reference_outputs):
    amplitude = 0.015  # 1.5 % of span
    rec = measured_record({}, duration_s=DURATION_S,
                          x_disturbance=lambda t: amplitude * np.sin(2 * np.pi * t / period_s + 0.4))
    found, res, masks, w = _measure(rec, reference_outputs)
    step = 1.0 / (w.held_s[1] - w.held_s[0])  # one frequency step of the held-out window, 1/T
    lines = [d for d in found["lines"] if d["signal"] == "X"]
    assert len(lines) == 1, lines
    assert lines[0]["frequency_hz"] == pytest.approx(1 / period_s, abs=step)
    # RMS of the sine: 1.5 / sqrt(2) = 1.06 %; 5 %: the least-squares amplitude in 0.14 % noise over 1000 samples
    # scatters by 0.14 * sqrt(2 / 1000) = 0.006 %, and the rounding to 4 digits is far below that
    assert lines[0]["rms"] == pytest.approx(100 * amplitude / np.sqrt(2), rel=0.05)
    assert not lines[0]["in_inputs"]
    assert [d for d in found["lines"] if d["signal"] == "F"] == []
    # the model file's component and the diagnosis say the same
    assert found["model"].signals["X"].components == (
        Component("line", lines[0]["frequency_hz"], 0.0, lines[0]["rms"]),)
    top = peaks(np.where(masks["X"], res["X"], np.nan), 1.0, "X")[0]
    assert top["frequency_hz"] == pytest.approx(lines[0]["frequency_hz"], rel=1e-3)


@pytest.mark.parametrize("period_s", [2.0, 2.5, 4.0, 60.0, 300.0, 600.0])
def test_lines_from_two_samples_to_a_third_of_the_window(period_s):
    # the search range: from the Nyquist frequency (2 s at 1 s sampling) to 3 periods per window (600 s of 1800 s)
    t = np.arange(1800.0)
    rng = np.random.default_rng(int(period_s * 10))
    phase = 0.7
    e = NOISE_PCT * rng.standard_normal(len(t)) + 1.5 * np.sin(2 * np.pi * t / period_s + phase)
    (line,) = find_lines(e, 1.0, "X")[0]
    assert line["frequency_hz"] == pytest.approx(1 / period_s, abs=1 / 1800)
    # at the Nyquist frequency the samples show only the cosine part of the phase: 1.5 sin(0.7) / sqrt(2)
    rms = 1.5 * (abs(np.sin(phase)) if period_s == 2.0 else 1.0) / np.sqrt(2)
    assert line["rms"] == pytest.approx(rms, rel=0.05)  # least squares in 0.14 % noise: scatter 0.005 %


def test_a_narrow_band_disturbance_is_recovered(reference_outputs):
    # a resonance at 0.18 Hz, 0.02 Hz wide, 2 % RMS on the flow reading (a pulsating line, say), drawn once
    band = SignalDisturbance(0.0, (Component("band", 0.18, 0.02, 2.0),))
    drawn = band.sample(int(DURATION_S), 1.0, np.random.default_rng(5)) / 100.0
    rec = measured_record({}, duration_s=DURATION_S, f_disturbance=lambda t: drawn[np.asarray(t, int)])
    found, _res, _masks, w = _measure(rec, reference_outputs)
    model = found["model"].signals["F"]
    assert [c.kind for c in model.components] == ["band"], model
    (c,) = model.components
    held = slice(int(w.held_s[0]), int(w.held_s[1]))
    drawn_rms = 100.0 * float(np.sqrt(np.mean((drawn[held] - drawn[held].mean()) ** 2)))
    # the criterion: centre and RMS within 10 % (of the band the record holds: the RMS of the draw over
    # the held-out window, which scatters about the process's 2 % by 1 / sqrt(2 B T) ~ 16 %)
    assert c.frequency_hz == pytest.approx(0.18, rel=0.1)
    assert c.rms == pytest.approx(drawn_rms, rel=0.1)
    assert 0.5 * 0.02 < c.width_hz < 2 * 0.02  # the width: the right order (20 bins of the window)
    # the white part is at most the transducer noise: the resonance's tails (which fall as 1/f^2) carry part of
    # the flat floor far from 0.18 Hz; nothing on X
    assert model.white_rms < 1.3 * NOISE_PCT
    assert found["model"].signals["X"].components == ()
    assert [b["signal"] for b in found["bands"]] == ["F"] and found["lines"] == []


def test_a_clean_record_gives_white_noise_only(reference_outputs):
    rec = measured_record({}, duration_s=DURATION_S)
    found, *_ = _measure(rec, reference_outputs)
    assert found["lines"] == [] and found["bands"] == []
    for s in ("X", "F"):
        d = found["model"].signals[s]
        assert d.components == ()
        # 1000 samples estimate sigma to +-2.2 % (1/sqrt(2n)); 15 % leaves room for the CV noise the positioner
        # passes on
        assert d.white_rms == pytest.approx(NOISE_PCT, rel=0.15)


def test_the_replay_check_warns_beyond_20_percent(reference_outputs):
    """A disturbance model whose simulations miss the measured RMS by more than REPLAY_TOLERANCE is said to; the
    one measured on the record is not."""
    rec = measured_record({}, duration_s=DURATION_S)
    found, _res, masks, _w = _measure(rec, reference_outputs)
    fitted = found["model"]
    # two seeds: the RMS of 1000 white samples scatters by 2.2 % (1/sqrt(2n)), far inside the 20 %
    check = replay(rec, DABLIB_1_22, fitted, reference_outputs, masks, [], seeds=[1, 2])
    assert check["warnings"] == []
    assert check["seeds"] == [1, 2]
    for s in ("X", "F"):
        assert check["signals"][s]["rms"]["ratio"] == pytest.approx(1.0, abs=REPLAY_TOLERANCE)
    # F's white part 1.3 times too wide (+30 %, beyond the 20 %); X's as measured
    loud = dataclasses.replace(fitted, signals={**fitted.signals, "F": SignalDisturbance(
        1.3 * fitted.signals["F"].white_rms)})
    check = replay(rec, DABLIB_1_22, loud, reference_outputs, masks, [], seeds=[1, 2])
    (w,) = check["warnings"]
    assert w["signal"] == "F" and w["ratio"] == pytest.approx(1.3, abs=0.05)
    assert "beyond ±20 %" in w["text"]


def test_the_check_pools_enough_runs_for_its_narrowest_part():
    """The number of replays: enough that the pooled share of the narrowest compared part scatters by 3 % (a part
    of B Hz over T s scatters by 1/sqrt(B T) per run), between the bounds."""
    rng = np.random.default_rng(0)
    e = rng.standard_normal(1800)
    broad = {"signal": "X", "kind": "band", "from_hz": 0.05, "to_hz": 0.45}
    narrow = {"signal": "X", "kind": "low-pass", "from_hz": 0.0, "to_hz": 0.0218}
    assert check_runs({"X": e}, [broad], 1.0) == CHECK_RUNS  # B T = 720: 2 runs would do; at least CHECK_RUNS
    # B T = 39: 1 / (0.03^2 * 39) = 28.5 -> 29 runs, as on the Lublin X
    assert check_runs({"X": e}, [broad, narrow], 1.0) == 29
    line = {"signal": "X", "kind": "line", "from_hz": 0.1, "to_hz": 0.1}
    assert check_runs({"X": e}, [line], 1.0) == CHECK_RUNS  # a line's share is no band's
    tiny = {"signal": "X", "kind": "band", "from_hz": 0.1, "to_hz": 0.1001}
    assert check_runs({"X": e}, [tiny], 1.0) == CHECK_RUNS  # a part with < 2 % of the variance is not compared
    held = e + 2.0 * np.sin(2 * np.pi * 0.1 * np.arange(1800))  # ... one with most of it is, and caps the count
    assert check_runs({"X": held}, [tiny], 1.0) == CHECK_MAX_RUNS


@pytest.mark.slow
def test_the_replays_made_on_worker_processes_are_the_replays_made_here(reference_outputs, pool):
    # each replay is a run of its own seed: the same bits in any process, so the check is the same
    rec = measured_record({}, duration_s=DURATION_S)
    found, _res, masks, _w = _measure(rec, reference_outputs)
    parts = found["lines"] + found["bands"]
    here = replay(rec, DABLIB_1_22, found["model"], reference_outputs, masks, parts, seeds=[1, 2, 3])
    asked = []

    class Watched:  # the session's pool, counting what it is given
        def map(self, fn, *iterables):
            asked.append(len(iterables[0]))
            return pool.map(fn, *iterables)

    there = replay(rec, DABLIB_1_22, found["model"], reference_outputs, masks, parts, seeds=[1, 2, 3],
                   executor=Watched())
    assert asked == [3]  # the three runs went to the workers
    np.testing.assert_equal(there, here)  # exact, arrays and NaN included
