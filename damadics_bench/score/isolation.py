"""From a detector's indicated elementary diagnoses to PICALC's isolation inputs (benchmark-spec §1.2).

A detector declares its elementary diagnoses once, as a partition of the faults into sets it cannot tell apart,
and reports per sample which of them it indicates. Knowing the true fault, the scorer derives:

* PID  = the primary diagnosis (the one holding the true fault) is indicated;
* CID  = how many diagnoses other than the primary one and the fault-free one are indicated;
* FFID = the fault-free diagnosis is indicated;
* f    = every fault belonging to an indicated diagnosis (the fault-free one included, as in spec §1.6 A).

The fault-free diagnosis (named ``"DGN0"`` by default) holds "OK" plus every fault the method cannot detect; a
catalogue fault that no declared diagnosis lists is put there.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ScoreError
from ..faults import FAULTS, N_FAULTS
from ..faults.catalogue import FAULT_FREE_DIAGNOSIS
from .indexes import BOUNDARY_TOL, check_time

FAULT_IDS = tuple(f.id for f in FAULTS)
_INDEX = {fid: i for i, fid in enumerate(FAULT_IDS)}
#: Member of the fault-free diagnosis that stands for "no fault" (BD glossary); it is not a fault.
OK = "OK"


@dataclass(frozen=True)
class IsolationSignals:
    """Per-sample PICALC isolation inputs: pid, ffid (bool), cid (int) and fault_vector (bool, (n, 19))."""

    pid: np.ndarray
    cid: np.ndarray
    ffid: np.ndarray
    fault_vector: np.ndarray


def elementary_partition(diagnoses: Mapping[str, Iterable[str]], *, fault_free: str = FAULT_FREE_DIAGNOSIS) -> dict[str, frozenset]:
    """The declared diagnoses as a checked partition of f1..f19, unlisted faults added to the fault-free one.

    Raises ScoreError for an unknown fault id or a fault listed in two diagnoses.
    """
    owner: dict[str, str] = {}
    partition: dict[str, frozenset] = {}
    for name, members in diagnoses.items():
        if isinstance(members, str):
            raise ScoreError(f"diagnosis {name!r} must be a set of fault ids, got the string {members!r}")
        ids = set()
        for member in members:
            fid = str(member).strip()
            if fid == OK and name == fault_free:
                continue
            fid = fid.lower()
            if fid not in _INDEX:
                raise ScoreError(f"diagnosis {name!r} lists unknown fault {member!r}; faults are f1 to f19")
            if fid in owner and owner[fid] != name:
                raise ScoreError(
                    f"fault {fid} is in both diagnoses {owner[fid]!r} and {name!r}; elementary diagnoses must not "
                    f"overlap"
                )
            owner[fid] = name
            ids.add(fid)
        partition[name] = frozenset(ids)
    unlisted = frozenset(FAULT_IDS) - owner.keys()
    partition[fault_free] = partition.get(fault_free, frozenset()) | unlisted
    return partition


def primary_diagnosis(diagnoses: Mapping[str, Iterable[str]], true_fault: str | None, *,
                      fault_free: str = FAULT_FREE_DIAGNOSIS) -> tuple[str | None, int | None]:
    """The elementary diagnosis holding ``true_fault`` and its size (the number of faults it names); (None, None)
    for a fault-free run. A fault the method does not list is in the fault-free diagnosis."""
    if true_fault is None:
        return None, None
    partition = elementary_partition(diagnoses, fault_free=fault_free)
    name = next(n for n, members in partition.items() if true_fault in members)
    return name, len(partition[name])


def derive_isolation_signals(
    diagnoses: Mapping[str, Iterable[str]],
    indicated: Mapping[str, np.ndarray],
    true_fault: str | None,
    *,
    fault_free: str = FAULT_FREE_DIAGNOSIS,
) -> IsolationSignals:
    """PID, CID, FFID and the fault vector from the indicated diagnoses and the true fault.

    Parameters
    ----------
    diagnoses : name -> set of fault ids ("f1".."f19") the method declares non-isolable from each other
    indicated : name -> (n,) per-sample flag (high when >= 0.5); a declared diagnosis without a column is never
        indicated, a column for an undeclared name is an error
    true_fault : id of the simulated fault, or None for a fault-free run (PID is then always low)
    fault_free : name of the fault-free diagnosis DGN0
    """
    partition = elementary_partition(diagnoses, fault_free=fault_free)
    if not indicated:
        raise ScoreError("indicated holds no diagnosis column, so the number of samples is unknown")
    unknown = [name for name in indicated if name not in partition]
    if unknown:
        raise ScoreError(f"indicated diagnosis {unknown[0]!r} is not declared; declared: {', '.join(partition)}")
    names = list(partition)
    columns = {}
    n = None
    for name, flags in indicated.items():
        col = np.asarray(flags, dtype=float)
        if col.ndim != 1:
            raise ScoreError(f"indicated[{name!r}] must be 1-D, got shape {col.shape}")
        if n is None:
            n = col.size
        elif col.size != n:
            raise ScoreError(f"indicated[{name!r}] has {col.size} samples but the other columns have {n}")
        columns[name] = col >= 0.5
    on = np.zeros((n, len(names)), dtype=bool)  # on[k, j]: diagnosis j indicated at sample k
    for j, name in enumerate(names):
        if name in columns:
            on[:, j] = columns[name]
    membership = np.zeros((len(names), N_FAULTS), dtype=bool)
    for j, name in enumerate(names):
        membership[j, [_INDEX[f] for f in partition[name]]] = True

    if true_fault is None:
        primary = None
    else:
        fid = str(true_fault).strip().lower()
        if fid not in _INDEX:
            raise ScoreError(f"unknown true fault {true_fault!r}; faults are f1 to f19")
        primary = next(name for name in names if fid in partition[name])
    ff_col = names.index(fault_free)
    pid = on[:, names.index(primary)] if primary is not None else np.zeros(n, dtype=bool)
    others = [j for j, name in enumerate(names) if name not in (primary, fault_free)]
    return IsolationSignals(
        pid=pid.copy(),
        cid=on[:, others].sum(axis=1),
        ffid=on[:, ff_col].copy(),
        fault_vector=(on.astype(np.int64) @ membership.astype(np.int64)) > 0,
    )


def declared_diagnosis(time_s, indicated: Mapping[str, np.ndarray], *, t_hor_s: float, fault_free: str = FAULT_FREE_DIAGNOSIS) -> str:
    """The run-level declaration read at the last sample before t_hor: a diagnosis name, "OK" or "unknown".

    "OK" when only the fault-free diagnosis is indicated, the name when exactly one other diagnosis is indicated
    alone, "unknown" when nothing or several diagnoses are indicated.
    """
    t, dt = check_time(time_s)
    before = np.flatnonzero(t < t_hor_s - BOUNDARY_TOL * dt)
    if before.size == 0:
        raise ScoreError(f"no sample lies before t_hor_s = {t_hor_s} s; the run starts at {t[0]} s")
    k = int(before[-1])
    on = []
    for name, flags in indicated.items():
        col = np.asarray(flags, dtype=float)
        if col.shape != t.shape:
            raise ScoreError(f"indicated[{name!r}] has shape {col.shape} but time_s has {t.shape}")
        if col[k] >= 0.5:
            on.append(name)
    if on == [fault_free]:
        return OK
    return on[0] if len(on) == 1 else "unknown"
