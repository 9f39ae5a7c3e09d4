"""The 19 DAMADICS faults as data (model-spec §5 and §6.3).

Each entry holds what the rest of the package needs to know about a fault: its group, nature, the clip limits the
model applies to its signed value f = direction · strength, the benchmark direction DGen uses, where it enters the
model, and which Step I modes the benchmark defines for it. The physics reads faults only through their index in
the 19-vector; nothing else about a fault is written anywhere else.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ScenarioError, did_you_mean

#: Development time [s] and benchmark horizon t_hor [s] of each incipient Step I mode (model-spec §6.5, §8.19).
INCIPIENT_MODES = {"IS": (900.0, 2400.0), "IM": (3600.0, 5100.0), "IL": (86400.0, 85500.0)}
#: Maximum strength of each abrupt Step I mode; the abrupt horizon is the same for all.
ABRUPT_MODES = {"AS": 0.25, "AM": 0.5, "AB": 0.75}
ABRUPT_T_HOR_S = 1500.0
#: Step I modes in the benchmark's order (abrupt small/medium/big, incipient short/medium/long).
STEP1_MODES = tuple(ABRUPT_MODES) + tuple(INCIPIENT_MODES)
#: Name of the fault-free diagnosis: "OK" and every fault a method cannot detect (benchmark-spec §1).
FAULT_FREE_DIAGNOSIS = "DGN0"
STEP1_T_ON_S = 300.0
STEP1_FAULT_START_S = 900.0


@dataclass(frozen=True)
class Fault:
    number: int  # 1..19, the position in the fault vector
    group: str  # valve | servomotor | positioner | external
    description: str
    nature: str  # abrupt | slowly developing | rapidly developing (DABLib help)
    limits: tuple[float, float]  # clip range of the signed value f in the model
    direction: int  # benchmark direction fd (DGen)
    enters: str  # where the fault acts in the model
    step1_modes: tuple[str, ...]  # Step I modes the benchmark defines (AS, AM, AB, IS, IM, IL)
    observable: bool = True  # False when no Act output can show it (f14)

    @property
    def id(self) -> str:
        return f"f{self.number}"

    @property
    def index(self) -> int:
        """Zero-based position in the fault vector."""
        return self.number - 1

    def allows_direction(self, direction: int) -> bool:
        lo, hi = self.limits
        return (direction > 0 and hi > 0) or (direction < 0 and lo < 0)


def _f(number, group, description, nature, limits, direction, enters, modes, observable=True):
    return Fault(number, group, description, nature, limits, direction, enters, tuple(modes.split()), observable)


_UNIT = (0.0, 1.0)
_SIGNED = (-1.0, 1.0)

FAULTS: tuple[Fault, ...] = (
    _f(1, "valve", "valve clogging (blocked rod travel)", "abrupt", _UNIT, 1,
       "servomotor upper travel bound Hb", "AS AM AB"),
    _f(2, "valve", "valve plug or seat sedimentation", "slowly developing", _UNIT, 1,
       "upper travel bound, plug travel offset, Kv", "AB IL"),
    _f(3, "valve", "valve plug or seat erosion", "slowly developing", _UNIT, 1,
       "upper travel bound, plug travel offset, Kv", "IL"),
    _f(4, "valve", "increased valve or bushing friction", "slowly developing", _SIGNED, 1,
       "stem backlash width Db", "IM"),
    _f(5, "valve", "external leakage", "slowly developing", _UNIT, 1,
       "main valve outflow", "IL"),
    _f(6, "valve", "internal leakage (valve tightness)", "slowly developing", _UNIT, 1,
       "additive Kv term", "IL"),
    _f(7, "valve", "medium evaporation or critical flow", "abrupt", _UNIT, 1,
       "medium temperature T1", "AS AM AB"),
    _f(8, "servomotor", "twisted servomotor piston rod", "abrupt", _UNIT, 1,
       "stem backlash width Db (position dependent)", "AS AM AB"),
    _f(9, "servomotor", "servomotor housing or terminals tightness", "slowly developing", _UNIT, 1,
       "chamber air leak", "IL"),
    _f(10, "servomotor", "servomotor diaphragm perforation", "abrupt", _UNIT, 1,
       "chamber air leak and effective diaphragm area", "AS AM AB"),
    _f(11, "servomotor", "servomotor spring fault", "abrupt", _UNIT, 1,
       "spring force", "AB IL"),
    _f(12, "positioner", "electro-pneumatic transducer fault", "abrupt", _SIGNED, -1,
       "E/P transducer output", "AS AM AB"),
    _f(13, "positioner", "rod displacement sensor fault", "slowly developing", _SIGNED, 1,
       "stem position sensor (feedback and X measurement)", "AS AM AB IS"),
    _f(14, "positioner", "pressure sensor fault", "abrupt", _SIGNED, -1,
       "chamber pressure sensor (not an Act output)", "AS AM AB", observable=False),
    _f(15, "positioner", "positioner feedback fault", "abrupt", _UNIT, 1,
       "backlash in the positioner feedback", "AB"),
    _f(16, "external", "positioner supply pressure drop", "rapidly developing", _UNIT, 1,
       "positioner supply pressure Pz", "AS AM AB"),
    _f(17, "external", "unexpected pressure change across the valve", "rapidly developing", _SIGNED, 1,
       "valve pressures P1 (f < 0) or P2 (f > 0)", "AB IM"),
    _f(18, "external", "fully or partly opened bypass valve", "abrupt", _UNIT, 1,
       "bypass valve opening", "AS AM AB IL"),
    _f(19, "external", "flow rate sensor fault", "abrupt", _SIGNED, -1,
       "flow transducer", "AS AM AB"),
)

N_FAULTS = len(FAULTS)
GROUPS = ("valve", "servomotor", "positioner", "external")
_BY_ID = {f.id: f for f in FAULTS}


def get_fault(fault: str | int) -> Fault:
    """Look a fault up by id (``"f13"``, ``"F13"``, ``13``); unknown ids raise with a did-you-mean."""
    key = f"f{fault}" if isinstance(fault, int) else str(fault).strip().lower()
    if key in _BY_ID:
        return _BY_ID[key]
    hint = did_you_mean(key, list(_BY_ID))
    raise ScenarioError(f"unknown fault {fault!r}{hint}; faults are f1 to f19")


def step1_mode(fault: Fault, mode: str) -> tuple[float, float, float, float]:
    """(strength, development_s, t_on_s, t_hor_s) of a Step I mode, or ScenarioError saying why it is excluded."""
    if mode not in ABRUPT_MODES and mode not in INCIPIENT_MODES:
        raise ScenarioError(f"unknown Step I mode {mode!r}; modes are {', '.join([*ABRUPT_MODES, *INCIPIENT_MODES])}")
    if mode not in fault.step1_modes:
        raise ScenarioError(
            f"{fault.id} {mode} is not a Step I scenario: the benchmark defines {fault.id} only as "
            f"{', '.join(fault.step1_modes)} (model-spec §6.5; DGen rejects the other combinations)"
        )
    if mode in ABRUPT_MODES:
        return ABRUPT_MODES[mode], 0.0, STEP1_T_ON_S, ABRUPT_T_HOR_S
    dev, hor = INCIPIENT_MODES[mode]
    return 1.0, dev, STEP1_T_ON_S, hor
