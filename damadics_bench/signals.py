"""The one table of signal names, units and transducer spans.

Benchmark measurements are normalised to [0, 1] of the transducer span (model-spec §2.2): a physical value ``v``
appears in a dataset as ``clip(v / span, 0, 1)`` plus noise. Ground-truth columns carry the ``true_`` prefix and
their unit in the name; a detector never sees them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    name: str
    description: str
    unit: str  # physical unit of the span (for measurements) or of the column (for ground truth)
    span: float | None = None  # transducer span in `unit`; None for ground truth
    seed: int | None = None  # DABLib's transducer noise seed (model-spec §1)


TIME = "t_s"

#: Physical inputs of the actuator, in the units a scenario gives them.
INPUT_UNITS = {"CV": "1 (0..1 of 100 %)", "P1": "Pa", "P2": "Pa", "T1": "degC"}
INPUTS = tuple(INPUT_UNITS)

#: The benchmark measurements, in dataset column order. CV is the clean controller output.
MEASUREMENTS = (
    Signal("CV", "controller output (clean)", "1", 1.0, 435435431),
    Signal("P1", "valve inlet pressure", "Pa", 4.0e6, 123465),
    Signal("P2", "valve outlet pressure", "Pa", 4.0e6, 143534565),
    Signal("T1", "medium temperature", "degC", 200.0, 452543),
    Signal("X", "stem displacement (closing travel)", "m", 0.0381, 43543513),
    Signal("F", "medium flow", "t/h", 40.0, 324125),
)
MEASUREMENT_NAMES = tuple(s.name for s in MEASUREMENTS)
BY_NAME = {s.name: s for s in MEASUREMENTS}
#: A reading further than this many transducer spans from zero is no measurement: a simulated one lies in [0, 1] (the
#: transducers clip), a measured one a little outside at most (a sensor over its range).
PLAUSIBLE_SPANS = 10.0

#: Columns a detector may see.
DETECTOR_COLUMNS = (TIME,) + MEASUREMENT_NAMES

#: Fault labels: the active fault (0 = none, else 1..19) and its signed strength f(i).
FAULT_ID = "fault_id"
FAULT_STRENGTH = "fault_strength"
FAULT_COLUMNS = (FAULT_ID, FAULT_STRENGTH)

TRUTH_PREFIX = "true_"

#: Ground truth, physical units, in dataset column order.
TRUTH = (
    Signal("true_X_m", "stem displacement (closing) after backlash and travel bounds", "m"),
    Signal("true_F_t_per_h", "total flow through valve and bypass", "t/h"),
    Signal("true_Fv_t_per_h", "flow through the main valve (after external leakage)", "t/h"),
    Signal("true_Fbypass_m3_per_h", "flow through the bypass valve", "m3/h"),
    Signal("true_Ps_Pa", "servomotor chamber pressure (relative)", "Pa"),
    Signal("true_Pz_Pa", "positioner supply pressure after f16", "Pa"),
    Signal("true_CVI", "positioner P-controller output (held), -1..1", "1"),
    Signal("true_SP", "positioner set point after the input filter", "1"),
    Signal("true_P1_Pa", "valve inlet pressure after f17", "Pa"),
    Signal("true_P2_Pa", "valve outlet pressure after f17", "Pa"),
    Signal("true_T1_degC", "medium temperature after f7", "degC"),
    Signal("true_air_mass_kg", "air mass in the servomotor chamber", "kg"),
    Signal("true_Vchamber_m3", "servomotor chamber volume (dead volume + diaphragm area x piston position)", "m3"),
)
TRUTH_NAMES = tuple(s.name for s in TRUTH)

#: Every column of a run file, in order.
ALL_COLUMNS = (TIME,) + MEASUREMENT_NAMES + FAULT_COLUMNS + TRUTH_NAMES

#: Ground truth that a closed-loop run (DABLib Example IV) adds after ALL_COLUMNS.
LOOP_TRUTH = (
    Signal("true_level_m", "tank level", "m"),
    Signal("true_level_sp_m", "tank level set point", "m"),
)
LOOP_COLUMNS = tuple(s.name for s in LOOP_TRUTH)


def _measurement_unit(s: Signal) -> str:
    """A measurement's column unit: a fraction of the transducer span, and the span (CV is a fraction already)."""
    return INPUT_UNITS["CV"] if s.name == "CV" else f"1 (of {s.span:g} {s.unit})"


#: The unit of every column a run file can hold, as written into its Arrow field metadata.
COLUMN_UNITS = {
    TIME: "s",
    **{s.name: _measurement_unit(s) for s in MEASUREMENTS},
    FAULT_ID: "1..19 (0 = none)",
    FAULT_STRENGTH: "1 (signed)",
    **{s.name: s.unit for s in TRUTH + LOOP_TRUTH},
}
