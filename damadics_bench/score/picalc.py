"""The 12 DAMADICS indexes exactly as PICALC (DABLib.mdl v1.22) computes them, on sampled data.

Benchmark-spec §1.4 gives the block-by-block semantics and §1.8 the sample-level reading used here. What makes
this mode "PICALC" rather than "clean":

* t_from and t_to are measured from the fault signal: the first rising edge and the last falling edge of
  fs != 0 that fall inside the benchmark zone (BZ), each -1 until it happens. With FGen's fs(t_from) = 0, a fault
  nominally starting at 900 s is seen at 901 s on 1 s data.
* DD / PID high time counts as true only once the running t_dt / t_it has reached 0.5 s.
* a failed detection (t_dt = -1) voids fs_d, t_drt, r_fd, r_td and, through the enable of the isolation blocks,
  r_fi, r_ti, t_irt; a failed isolation (t_it = -1) voids fs_i, t_irt, r_fi, r_ti and r_mi.
* fs_d and fs_i keep the sign of fs (negative for f12, f14, f19).
* dacc is instantaneous, taken at the last sample of the arrays, and +inf when nothing is indicated.
* several fault episodes in one run are scored as PICALC does, so a rate can exceed 1 (spec §1.8-11).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ScoreError
from ..faults import N_FAULTS
from .indexes import check_trace, check_zone, compute_indexes, falling, hold, rising

#: The PICALC outputs, in the calculator's order.
INDEX_NAMES = ("t_dt", "t_drt", "r_fd", "r_td", "fs_d", "t_it", "t_irt", "r_fi", "r_ti", "r_mi", "fs_i", "dacc")

#: Threshold [s] on the running t_dt / t_it before DD / PID high time counts as true (the `Treshold2` block).
PICALC_GATE_S = 0.5


def picalc_indexes(time_s, fault_strength, dd, pid, cid, ffid, fault_vector, *, t_on_s, t_hor_s) -> dict:
    """PICALC's 12 indexes for one run, -1 where the calculator cannot determine a value.

    Parameters
    ----------
    time_s : (n,) uniform time grid [s]
    fault_strength : (n,) signed fault value f(i) of the generator [-]; the fault is active where it is != 0
    dd, pid, ffid : (n,) detection, primary-isolation and fault-free-isolation decisions (high when >= 0.5)
    cid : (n,) number of complementary diagnoses indicated (not thresholded)
    fault_vector : (n, 19) faults the current decision points at (each high when >= 0.5)
    t_on_s, t_hor_s : start and end of the benchmark zone [s]

    Returns
    -------
    dict with the keys of :data:`INDEX_NAMES`: times in [s], rates and strengths in [-]; -1.0 marks an index that
    cannot be determined and ``dacc`` is ``inf`` when nothing is indicated at the last sample.
    """
    tr = check_trace(time_s, fault_strength, dd, pid, cid, ffid, fault_vector)
    in_bz = check_zone(tr.t, tr.dt, t_on_s, t_hor_s)
    fault = tr.fs != 0
    onsets = rising(fault) & in_bz
    first_onset = np.zeros_like(onsets)
    first_onset[np.flatnonzero(onsets)[:1]] = True  # the t_from latch is one-shot
    t_from_run = hold(first_onset, tr.t)
    t_to_run = hold(falling(fault) & in_bz, tr.t)
    values, _ = compute_indexes(
        tr, in_bz, fault, t_from_run, t_to_run,
        t_on_s=t_on_s, t_hor_s=t_hor_s, gate_s=PICALC_GATE_S, start_reason="fault_outside_bz",
    )
    out = {}
    for name in INDEX_NAMES:
        value = values[name]
        if math.isnan(value):
            value = math.inf if name == "dacc" else -1.0
        out[name] = float(value)
    return out


def dacc_trace(fault_vector, ffid) -> np.ndarray:
    """PICALC's instantaneous diagnosis accuracy per sample: 1 / (#faults indicated + FFID), inf where 0."""
    fv = np.asarray(fault_vector, dtype=float) >= 0.5
    ff = np.asarray(ffid, dtype=float) >= 0.5
    if fv.ndim != 2 or fv.shape[1] != N_FAULTS or ff.shape != fv.shape[:1]:
        raise ScoreError(f"fault_vector must be (n, {N_FAULTS}) and ffid (n,), got {fv.shape} and {ff.shape}")
    count = fv.sum(axis=1) + ff
    with np.errstate(divide="ignore"):
        return 1.0 / count

