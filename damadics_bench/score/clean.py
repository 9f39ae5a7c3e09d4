"""Clean-mode indexes: the PICALC rules with nominal fault times, NaN plus a reason, |fs| and the four moments.

Clean mode differs from :func:`~damadics_bench.score.picalc_indexes` only where benchmark-spec §1.7 says it should:

* the fault is active on [t_from, t_to) given by the caller (the scenario's nominal times), not where fs != 0,
  so on 1 s data an abrupt fault at 900 s starts at 900 s rather than at 901 s;
* DD / PID high time counts as true from the first valid leading edge on (running t_dt >= 0, no 0.5 s gate);
* an undetermined index is NaN with a reason code from :data:`REASONS` instead of -1; dacc is NaN when nothing
  is indicated;
* fs_d and fs_i are |fs|;
* the moments t_dm, t_drm, t_im, t_irm are the absolute time stamps of the edges behind t_dt, t_drt, t_it, t_irt.

Everything else is kept as PICALC does it, including the masks: a failed detection voids r_fd, r_td, fs_d, t_drt
and the isolation rates (reason ``masked_no_detection``). The unmasked false-alarm view is in
:func:`~damadics_bench.score.event_metrics`.

Clean mode scores one fault episode; runs with several episodes are scored episode by episode with the event
metrics (spec §1.8-11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ScoreError
from .indexes import BOUNDARY_TOL, REASONS, at_or_after, check_trace, check_zone, compute_indexes
from .picalc import INDEX_NAMES

#: The four absolute-time twins of t_dt, t_drt, t_it, t_irt (BD's Step II/III indexes).
MOMENT_NAMES = ("t_dm", "t_drm", "t_im", "t_irm")

#: Gate on the running t_dt / t_it in clean mode [s]: count true time from the first valid leading edge.
CLEAN_GATE_S = 0.0


@dataclass(frozen=True)
class CleanIndexes:
    """Clean-mode result: ``values`` (NaN where undetermined) and a reason code for every NaN."""

    values: dict[str, float]
    reasons: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def reason(self, name: str) -> str | None:
        """The reason code of a NaN index, None for a determined one."""
        return self.reasons.get(name)


def clean_indexes(
    time_s, fault_strength, dd, pid, cid, ffid, fault_vector, *, t_on_s, t_hor_s, t_from_s, t_to_s=None
) -> CleanIndexes:
    """Clean-mode indexes of one run with nominal fault times.

    Takes the same arrays as :func:`~damadics_bench.score.picalc_indexes`, plus the fault's nominal start
    ``t_from_s`` [s] (None for a fault-free run) and stop ``t_to_s`` [s] (None when the fault does not end,
    as in Step I). Returns the 12 PICALC indexes and the 4 moments (:data:`MOMENT_NAMES`) in a
    :class:`CleanIndexes`.
    """
    tr = check_trace(time_s, np.abs(np.asarray(fault_strength, dtype=float)), dd, pid, cid, ffid, fault_vector)
    in_bz = check_zone(tr.t, tr.dt, t_on_s, t_hor_s)
    t, dt = tr.t, tr.dt
    nan = np.full(t.size, np.nan)
    if t_from_s is None:
        if t_to_s is not None:
            raise ScoreError(f"t_to_s ({t_to_s} s) is given but t_from_s is None; a fault cannot end without starting")
        fault = np.zeros(t.size, dtype=bool)
        t_from_run, t_to_run, start_reason = nan, nan, "no_fault"
    else:
        _check_instant("t_from_s", t_from_s)
        if t_to_s is not None:
            _check_instant("t_to_s", t_to_s)
            if t_to_s <= t_from_s:
                raise ScoreError(f"t_to_s ({t_to_s} s) must be later than t_from_s ({t_from_s} s)")
        started = at_or_after(t, t_from_s, dt)
        ended = at_or_after(t, t_to_s, dt) if t_to_s is not None else np.zeros(t.size, dtype=bool)
        fault = started & ~ended

        def inside_bz(instant):
            return instant is not None and t_on_s - BOUNDARY_TOL * dt <= instant < t_hor_s - BOUNDARY_TOL * dt

        # Like PICALC's latches, a fault instant exists only if it falls inside BZ, and only from its sample on.
        t_from_run = np.where(started, float(t_from_s), np.nan) if inside_bz(t_from_s) else nan
        t_to_run = np.where(ended, float(t_to_s), np.nan) if inside_bz(t_to_s) else nan
        start_reason = "fault_outside_bz"
    values, reasons = compute_indexes(
        tr, in_bz, fault, t_from_run, t_to_run,
        t_on_s=t_on_s, t_hor_s=t_hor_s, gate_s=CLEAN_GATE_S, start_reason=start_reason,
    )
    names = INDEX_NAMES + MOMENT_NAMES
    return CleanIndexes(
        values={name: float(values[name]) for name in names},
        reasons={name: reasons[name] for name in names if name in reasons},
    )


def _check_instant(name: str, value) -> None:
    if not isinstance(value, (int, float, np.integer, np.floating)) or not math.isfinite(value):
        raise ScoreError(f"{name} must be a finite time in seconds or None, got {value!r}")


__all__ = ["CLEAN_GATE_S", "MOMENT_NAMES", "REASONS", "CleanIndexes", "clean_indexes"]
