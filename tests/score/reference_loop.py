"""A slow, sample-by-sample PICALC written straight from benchmark-spec §1.8 rules 1-9.

It keeps the calculator's own bookkeeping (-1 start values, a running t_dt, outputs held at the last enabled
sample, denominators re-evaluated at every enabled sample) and shares no code with the package, so a
comparison on random traces checks the vectorised scorer against the rules rather than against itself.
Grids must be exact in binary (integer or power-of-two steps): it compares time stamps without tolerance.
"""

from __future__ import annotations

import math


def picalc_loop(t, fs, dd, pid, cid, ffid, fv, t_on, t_hor):
    n = len(t)
    dt = t[1] - t[0]
    D = [x >= 0.5 for x in dd]
    P = [x >= 0.5 for x in pid]
    fault = [x != 0 for x in fs]
    t_from, t_to = -1.0, -1.0

    def div(num, den):
        return num / den if den > 0 else -1.0

    def den_false(t_end):
        return ((t_from if t_from != -1.0 else t_end) - t_on) + ((t_end - t_to) if t_to != -1.0 else 0.0)

    def den_true(t_end):
        return (t_to if t_to != -1.0 else t_end) - t_from

    det = {"t": -1.0, "fs": -1.0, "rec": -1.0, "false": 0.0, "true": 0.0, "r_f": -1.0, "r_t": -1.0}
    iso = dict(det)
    cid_int = 0.0
    for k in range(n):
        bz = t_on <= t[k] < t_hor
        # 1. the fault instants latch
        if bz and k > 0 and fault[k] and not fault[k - 1] and t_from == -1.0:
            t_from = t[k]
        if bz and k > 0 and not fault[k] and fault[k - 1]:
            t_to = t[k]
        # 2. rising edges inside BZ and the fault
        for ch, sig in ((det, D), (iso, P)):
            if bz and fault[k] and k > 0 and sig[k] and not sig[k - 1]:
                ch["t"] = t[k] - t_from if t_from != -1.0 else -1.0
                ch["fs"] = fs[k]
        # 3. falling edges inside the enabled zone
        iso_enabled = bz and det["t"] >= 0
        for ch, sig, enabled in ((det, D, bz), (iso, P, iso_enabled)):
            if enabled and k > 0 and not sig[k] and sig[k - 1]:
                ch["rec"] = t[k] - t_to if t_to != -1.0 else -1.0
        # 4. integrators, then the rate outputs of the enabled blocks
        if bz:
            for ch, sig in ((det, D), (iso, P)):
                if not fault[k]:
                    ch["false"] += dt * sig[k]
                elif ch["t"] >= 0.5:
                    ch["true"] += dt * sig[k]
            cid_int += dt * cid[k]
            det["r_f"], det["r_t"] = div(det["false"], den_false(t[k] + dt)), div(det["true"], den_true(t[k] + dt))
        if iso_enabled:
            iso["r_f"], iso["r_t"] = div(iso["false"], den_false(t[k] + dt)), div(iso["true"], den_true(t[k] + dt))

    out = {
        "t_dt": det["t"], "t_drt": det["rec"], "r_fd": det["r_f"], "r_td": det["r_t"], "fs_d": det["fs"],
        "t_it": iso["t"], "t_irt": iso["rec"], "r_fi": iso["r_f"], "r_ti": iso["r_t"],
        "r_mi": cid_int / (t_hor - t_on), "fs_i": iso["fs"],
    }
    if det["t"] < 0:
        for name in ("fs_d", "t_drt", "r_fd", "r_td"):
            out[name] = -1.0
    if iso["t"] < 0:
        for name in ("fs_i", "t_irt", "r_fi", "r_ti", "r_mi"):
            out[name] = -1.0
    count = sum(x >= 0.5 for x in fv[-1]) + (ffid[-1] >= 0.5)
    out["dacc"] = 1.0 / count if count else math.inf
    return out
