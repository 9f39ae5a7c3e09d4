"""The effect library: data only; the physics of each effect is in the kernel and physics functions that read
the parameter fields named here."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ModelError, did_you_mean
from ..physics.parameters import DABLIB_1_22

#: A fitted value this close to a bound, as a fraction of the parameter's range, counts as on the bound.
BOUND_TOLERANCE = 0.005

#: The kinds of structure a residual can show (the adequacy tests of the calibration name what remains by these);
#: each effect and disturbance component says which of them it explains (:attr:`Effect.explains`).
STRUCTURE_KINDS = ("dependence", "hysteresis", "saturation", "quantisation", "outliers", "drift", "line", "band")


@dataclass(frozen=True)
class EffectParameter:
    name: str  # as written in model files and reports
    field: str  # the ActuatorParams field it sets
    lower: float  # fitting bounds, physical units
    upper: float
    unit: str
    periodic: bool = False  # an angle: its range is one turn, and its ends are no physical limit
    active_with: str = ""  # the parameter (of the same effect) without which this one does nothing

    @property
    def off(self) -> float:
        """The value of the reference model (the effect switched off)."""
        return float(getattr(DABLIB_1_22, self.field))


@dataclass(frozen=True)
class Effect:
    name: str
    physics: str
    parameters: tuple[EffectParameter, ...]
    #: the kinds of residual structure (STRUCTURE_KINDS) the effect explains, the most typical first: what a
    #: calibration that finds such structure left over should try
    explains: tuple[str, ...] = ()
    #: the readings it changes directly (X, F, or both)
    signals: tuple[str, ...] = ("X", "F")

    def __post_init__(self):
        unknown = [k for k in self.explains if k not in STRUCTURE_KINDS]
        if unknown or not self.explains:
            raise ValueError(f"effect {self.name}: explains must name kinds of {STRUCTURE_KINDS}, got {self.explains}")

    def pushed_to_bound(self, values: dict[str, float]) -> list[str]:
        """The parameters fitted onto a bound of their range (within 0.5 % of it) other than their switched-off
        value: the data asked for more than the effect can physically give."""
        out = []
        known = {p.name: p for p in self.parameters}
        for p in self.parameters:
            tol = BOUND_TOLERANCE * (p.upper - p.lower)
            v = values[p.name]
            if p.periodic:
                continue
            if p.active_with:
                q = known[p.active_with]
                if abs(values[q.name] - q.off) <= BOUND_TOLERANCE * (q.upper - q.lower):
                    continue  # without it this one does nothing: where it sits says nothing
            if min(v - p.lower, p.upper - v) <= tol and abs(v - p.off) > tol:
                out.append(p.name)
        return out

    def overrides(self, values: dict[str, float]) -> dict[str, float]:
        """ActuatorParams field values for the given effect parameter values (missing ones stay off)."""
        known = {p.name: p for p in self.parameters}
        out = {}
        for name, value in values.items():
            if name not in known:
                hint = did_you_mean(name, list(known))
                raise ModelError(f"effect {self.name}: unknown parameter {name!r}{hint}; "
                                 f"parameters: {', '.join(known)}")
            p = known[name]
            if not p.lower <= float(value) <= p.upper:
                raise ModelError(f"effect {self.name}: {name} must be in [{p.lower:g}, {p.upper:g}] {p.unit}, "
                                 f"got {value}")
            out[p.field] = float(value)
        return out


def _p(name, field, lower, upper, unit, **kw):
    return EffectParameter(name, field, lower, upper, unit, **kw)


def _saturation(s: str, what: str) -> Effect:
    # the limits' ranges meet at 40 % of span, so a lower limit never lies above an upper one
    return Effect(f"{s}_saturation",
                  f"The {what} reading saturates: it is held within [low, high] (span units), as a transmitter or "
                  "an input card whose range ends inside the transducer's span.",
                  (_p("low", f"{s}_sat_low", 0.0, 0.4, "1"), _p("high", f"{s}_sat_high", 0.4, 1.0, "1")),
                  explains=("saturation",), signals=(s.upper(),))


def _quantisation(s: str, what: str) -> Effect:
    return Effect(f"{s}_quantisation",
                  f"The {what} reading is quantised: it lies on the lattice of whole multiples of a step (span "
                  "units), as the output of a converter of few bits or a logger that rounds.",
                  (_p("step", f"{s}_quantum", 0.0, 0.05, "1"),),
                  explains=("quantisation",), signals=(s.upper(),))


def _drift(s: str, what: str) -> Effect:
    return Effect(f"{s}_sensor_drift",
                  f"The zero of the {what} reading drifts slowly from the start of the run: at a steady rate, plus "
                  "a slow oscillation (the daily or thermal cycle of the transmitter's surroundings).",
                  (_p("rate_per_h", f"{s}_drift_rate", -0.1, 0.1, "1/h"),
                   _p("amplitude", f"{s}_drift_amplitude", 0.0, 0.1, "1"),
                   _p("period_s", f"{s}_drift_period_s", 600.0, 14400.0, "s", active_with="amplitude"),
                   _p("phase_rad", f"{s}_drift_phase_rad", -math.pi, math.pi, "rad", periodic=True,
                      active_with="amplitude")),
                  explains=("drift",), signals=(s.upper(),))


EFFECTS: tuple[Effect, ...] = (
    Effect("stick_slip_friction",
           "Static and Coulomb friction on the stem (Karnopp): at rest the stem stays put until the net force "
           "exceeds the breakaway force; moving, a constant friction force opposes the velocity.",
           (_p("static_n", "static_friction_n", 0.0, 2000.0, "N"),
            _p("coulomb_n", "coulomb_friction_n", 0.0, 2000.0, "N")),
           explains=("hysteresis", "dependence"), signals=("X", "F")),
    Effect("positioner_parameters",
           "The positioner's P gain, its air supply pressure, and the spring's bench set (preload and stiffness).",
           (_p("gain", "controller_gain", 10.0, 300.0, "1"),
            _p("supply_pa", "supply_pa", 140e3, 700e3, "Pa"),  # positioners take 1.4-7 bar
            _p("spring_preload_m", "spring_preload_m", 0.0, 0.03, "m"),
            _p("spring_n_per_m", "spring_n_per_m", 20e3, 150e3, "N/m")),
           explains=("dependence",), signals=("X", "F")),
    Effect("valve_characteristic",
           "The valve's flow coefficient Kvs and the exponent of its equal-percentage characteristic.",
           (_p("kvs_m3_per_h", "kvs_m3_per_h", 40.0, 250.0, "m3/h"),
            _p("exponent", "kv_exponent", 2.0, 8.0, "1")),
           explains=("dependence",), signals=("F",)),
    Effect("x_transmitter_dynamics",
           "The stem-position transmitter as a first-order lag followed by a pure delay.",
           (_p("lag_s", "x_lag_s", 0.0, 30.0, "s"), _p("delay_s", "x_delay_s", 0.0, 10.0, "s")),
           explains=("dependence", "hysteresis"), signals=("X",)),
    Effect("f_transmitter_dynamics",
           "The flow transmitter as a first-order lag followed by a pure delay.",
           (_p("lag_s", "f_lag_s", 0.0, 30.0, "s"), _p("delay_s", "f_delay_s", 0.0, 10.0, "s")),
           explains=("dependence", "hysteresis"), signals=("F",)),
    Effect("x_sensor_gain_bias",
           "A linear calibration error of the stem-position reading: gain * X' + bias (span units).",
           (_p("gain", "x_gain", 0.8, 1.2, "1"), _p("bias", "x_bias", -0.1, 0.1, "1")),
           explains=("dependence",), signals=("X",)),
    Effect("f_sensor_gain_bias",
           "A linear calibration error of the flow reading: gain * F' + bias (span units).",
           (_p("gain", "f_gain", 0.5, 1.5, "1"), _p("bias", "f_bias", -0.2, 0.2, "1")),
           explains=("dependence",), signals=("F",)),
    Effect("cv_sample_timing",
           "The logged controller output reaches the positioner held on a coarser grid and later than logged.",
           (_p("hold_s", "cv_hold_s", 0.0, 5.0, "s"), _p("shift_s", "cv_shift_s", -5.0, 5.0, "s")),
           explains=("dependence", "hysteresis"), signals=("X", "F")),
    Effect("positioner_dead_zone",
           "A dead zone on the positioner's control error: errors smaller than it give no correction.",
           (_p("dead_zone", "controller_dead_zone", 0.0, 0.05, "1"),),
           explains=("hysteresis", "dependence"), signals=("X", "F")),
    _saturation("x", "stem-position"),
    _saturation("f", "flow"),
    _quantisation("x", "stem-position"),
    _quantisation("f", "flow"),
    _drift("x", "stem-position"),
    _drift("f", "flow"),
    Effect("seat_leakage",
           "The closed seat lets water through: a standing internal leakage, fault f6's law held at a constant "
           "strength (the flow coefficient rises by 0.1 Kvs per unit), so the flow grows with the square root of "
           "the pressure drop P1 - P2 at every travel.",
           (_p("strength", "seat_leak_f6", 0.0, 1.0, "1"),),
           explains=("dependence",), signals=("F",)),
    Effect("thermal_stem_play",
           "The stem play (DABLib's 1 % of stroke at 20 degC) widens with the medium temperature T1, as packing "
           "and bushing clearances grow with heat: a fraction of the stroke per degC above 20 degC.",
           (_p("per_c", "play_per_c", -1e-4, 2e-3, "1/degC"),),
           explains=("hysteresis", "dependence"), signals=("X", "F")),
)

_BY_NAME = {e.name: e for e in EFFECTS}


def get_effect(name: str) -> Effect:
    if name in _BY_NAME:
        return _BY_NAME[name]
    hint = did_you_mean(name, list(_BY_NAME))
    raise ModelError(f"unknown effect {name!r}{hint}; effects: {', '.join(_BY_NAME)}")


def with_effects(base, effects: dict):
    """``base`` (:class:`~damadics_bench.physics.parameters.ActuatorParams`) with the parameters of ``effects``,
    a mapping of effect name to its parameter values, checked against their bounds."""
    overrides = {}
    for name, values in effects.items():
        overrides.update(get_effect(name).overrides(values))
    return base._replace(**overrides)


def explained_by(kind: str) -> list[str]:
    """The effects that explain structure of ``kind`` (one of STRUCTURE_KINDS), those for which it is the most
    typical first."""
    if kind not in STRUCTURE_KINDS:
        raise ModelError(f"unknown kind of structure {kind!r}{did_you_mean(kind, list(STRUCTURE_KINDS))}; "
                         f"kinds: {', '.join(STRUCTURE_KINDS)}")
    found = [e for e in EFFECTS if kind in e.explains]
    return [e.name for e in sorted(found, key=lambda e: e.explains.index(kind))]
