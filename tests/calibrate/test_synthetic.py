"""Records with an undeclared effect: made by the simulator with one effect on (noise on, the Lublin inputs), handed
to the calibration without saying which. The injected effect must come out first and remove at least half of the
held-out error; two effects must both be found; a disturbance outside the library must be reported, not
attributed; a record of the reference model itself must select nothing."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.calibrate import calibrate

from .synthetic import (
    DURATION_S,
    FINDING_ONLY,
    INJECTED,
    finding,
    measured_frame,
    measured_record,
)

#: A held-out RMS above this [% of span] is an error the effect made visible: 3.5x the transducer noise
#: (sigma 0.14 %, model-spec §8.26), which is all that remains once the right effect is fitted.
VISIBLE_PCT = 0.5

def _visible(cal):
    return [s for s in ("X", "F") if cal.reference.held[s]["rms"] > VISIBLE_PCT]


#: Friction of a few hundred N is left out of INJECTED: with the chamber pressure from the gas law (README, "The
#: model"), the positioner overcomes it within a fraction of a second, and the record changes by less than the
#: noise (0.18 % of span on X for 700/400 N over the held-out half of this record or of a 15-min one; 0.47 % under the DABLib wiring, whose clipped volume rate let the
#: stem overshoot at every slip). The test below keeps that fact checked.
FRICTION = {"static_n": 700.0, "coulomb_n": 400.0}


def test_realistic_friction_stays_below_the_noise():
    base = measured_frame({}, duration_s=DURATION_S)
    rubbing = measured_frame({"stick_slip_friction": FRICTION}, duration_s=DURATION_S)
    held_out = base["t_s"] >= DURATION_S / 2
    change = (rubbing["X_percent"] - base["X_percent"])[held_out]
    assert 0 < np.sqrt(np.mean(change**2)) < VISIBLE_PCT


@pytest.mark.slow
@pytest.mark.parametrize("name", list(INJECTED))
def test_an_undeclared_effect_is_found(name, pool, shared_folder):
    cal = finding(shared_folder, pool, {name: INJECTED[name]})
    visible = _visible(cal)
    assert visible, f"{name} at {INJECTED[name]} should change the record beyond the noise"
    assert cal.ranking[0].effect == name, [(r.effect, round(r.ratio, 3)) for r in cal.ranking[:3]]
    assert cal.selected == [name]
    for s in visible:  # the criterion: the held-out RMS falls by at least half
        assert cal.calibrated.held[s]["rms"] <= 0.5 * cal.reference.held[s]["rms"], s


@pytest.mark.slow
def test_two_effects_are_both_selected(pool):
    effects = {n: INJECTED[n] for n in ("positioner_parameters", "valve_characteristic")}
    cal = calibrate(measured_record(effects, duration_s=DURATION_S), executor=pool, **FINDING_ONLY)
    assert sorted(cal.selected) == sorted(effects)
    for s in _visible(cal):
        assert cal.calibrated.held[s]["rms"] <= 0.5 * cal.reference.held[s]["rms"], s


@pytest.mark.slow
def test_a_disturbance_outside_the_library_is_reported_not_attributed(pool):
    # a 2 % amplitude oscillation at 0.05 Hz on the flow reading (a pulsating pump, say): no effect models it
    disturbance = lambda t: 0.02 * np.sin(2 * np.pi * 0.05 * t)
    cal = calibrate(measured_record({}, duration_s=DURATION_S, f_disturbance=disturbance), executor=pool, **FINDING_ONLY)
    assert cal.selected == []
    summary = cal.residual_summary()
    assert not summary["white"]
    lines = [p for p in summary["peaks"] if p["signal"] == "F"]
    assert lines, summary["peaks"]
    top = lines[0]
    # within one frequency step of the held-out window (1/T, T = 360 s); the line carries 2 %/sqrt(2) = 1.41 % RMS
    # (least squares in 0.14 % noise over 360 samples: scatter 0.14 % * sqrt(2 / 360) = 0.01 %; 5 % leaves room for what the selection's
    # effects take up of the line)
    step = 1 / (cal.windows.held_s[1] - cal.windows.held_s[0])
    assert top["frequency_hz"] == pytest.approx(0.05, abs=step)
    assert top["rms"] == pytest.approx(2 / np.sqrt(2), rel=0.05)
    assert not top["in_inputs"]
    assert not [p for p in summary["peaks"] if p["signal"] == "X"]
    assert any(f["id"] == "F_peak" and "not in the inputs" in f["text"] for f in summary["findings"])


@pytest.mark.slow
def test_the_reference_model_itself_selects_nothing(pool, shared_folder):
    # the calibration of the adequacy corpus's clean record (tests/calibrate/test_adequacy.py): with nothing
    # selected, the identifiability test and the separating runs have nothing to work on
    cal = finding(shared_folder, pool, {})
    assert cal.selected == [] and cal.model.effects == {}
    # what is left is the transducer noise: sigma 0.14 % of span (model-spec §8.26); 360 samples estimate it
    # to +-3.7 % (1/sqrt(2n)), 15 % leaves room for the CV noise the positioner passes on
    for s in ("X", "F"):
        assert cal.calibrated.held[s]["rms"] == pytest.approx(0.1414, rel=0.15)
    assert cal.residual_summary()["peaks"] == []
    # and the disturbance model is white noise at the transducers' level, without a line or band
    assert cal.residual_summary()["bands"] == []
    for s in ("X", "F"):
        d = cal.model.disturbance.signals[s]
        assert d.components == () and d.white_rms == pytest.approx(0.1414, rel=0.15)


@pytest.mark.slow
def test_each_stage_is_reported_as_it_starts(pool):
    stages = []
    names = ["x_sensor_gain_bias", "f_sensor_gain_bias"]  # two candidates that share the reference model's run
    calibrate(measured_record({}, duration_s=DURATION_S), executor=pool, effects=names,
              progress=lambda name, done, total: stages.append((name.split()[0], done, total)))
    # each stage is reported as it starts, in order, for a progress bar; each candidate fit as it ends
    assert [(n, d) for n, d, _ in stages] == [("reference", 0)] + [("fitting", 1)] * (1 + len(names)) + [
        ("selecting", 2), ("identifiability", 3), ("disturbance", 4), ("separating", 5)]
    assert {t for _, _, t in stages} == {6}
