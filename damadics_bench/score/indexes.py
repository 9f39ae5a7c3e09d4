"""Input checks and the sample-level machinery shared by the PICALC and clean scorers.

Conventions (benchmark-spec §1.8), applied identically by both modes:

* sample k stands for [t_k, t_k + dt) on a uniform grid, integrals are dt times a count (left rectangles);
* DD, PID, FFID and the fault-vector entries are high when >= 0.5 (NaN is therefore low), CID is used as given;
* a rising edge is stamped at the first high sample, a falling edge at the first low one, and sample 0 has no edge;
* a sample is inside a zone by its time stamp; a stamp within ``BOUNDARY_TOL`` steps of a zone or fault time
  counts as lying on it, so float grids such as ``0.1 * k`` hit 25 s and 75 s exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ScoreError
from ..faults import N_FAULTS

#: Relative step tolerance for a uniform grid and for boundary comparisons: 1e-6 of dt, far below any real
#: sampling jitter of interest and far above float rounding of k * dt.
BOUNDARY_TOL = 1e-6

#: Reason codes that replace a -1 in clean mode, with what each means.
REASONS = {
    "no_fault": "the run has no fault, so the index has no meaning",
    "fault_outside_bz": "the fault does not start inside the sampled benchmark zone [t_on, t_hor)",
    "no_detection": "DD has no rising edge while the fault is active inside the benchmark zone",
    "no_isolation": "PID has no rising edge while the fault is active inside the benchmark zone",
    "fault_not_ended": "the fault does not end inside the benchmark zone, so there is nothing to recover from",
    "no_recovery": "the last falling edge inside the enabled zone is not after the end of the fault",
    "zero_denominator": "the time span the rate is divided by is zero",
    "masked_no_detection": "voided because detection failed (t_dt undefined)",
    "masked_no_isolation": "voided because isolation failed (t_it undefined)",
    "nothing_indicated": "no fault and no fault-free diagnosis is indicated at the last sample (L = 0)",
    "no_fault_free_samples": "the benchmark zone holds no fault-free sample for a score to be ranked against",
    "no_scikit_learn": "ROC-AUC and PR-AUC need scikit-learn, which is not installed (pip install -e '.[ml]')",
}


def check_time(time_s) -> tuple[np.ndarray, float]:
    """The time axis as a float array and its step; ScoreError unless 1-D, finite, increasing and uniform."""
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1:
        raise ScoreError(f"time_s must be 1-D, got shape {t.shape}")
    if t.size < 2:
        raise ScoreError(f"time_s needs at least 2 samples to define the step, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ScoreError("time_s contains NaN or infinite values")
    steps = np.diff(t)
    dt = float(steps[0])
    if dt <= 0:
        raise ScoreError(f"time_s must increase, but its first step is {dt} s")
    worst = int(np.argmax(np.abs(steps - dt)))
    if abs(steps[worst] - dt) > BOUNDARY_TOL * dt:
        raise ScoreError(
            f"time_s must be a uniform grid: the first step is {dt} s but the step at t = {t[worst]} s is "
            f"{steps[worst]} s"
        )
    return t, dt


def check_series(name: str, values, n: int) -> np.ndarray:
    """A 1-D float array of length n; ScoreError naming the input otherwise."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1:
        raise ScoreError(f"{name} must be 1-D, got shape {x.shape}")
    if x.size != n:
        raise ScoreError(f"{name} has {x.size} samples but time_s has {n}")
    return x


def check_zone(t: np.ndarray, dt: float, t_on_s: float, t_hor_s: float) -> np.ndarray:
    """Boolean mask of the benchmark zone t_on <= t_k < t_hor; ScoreError for bad or uncovered zone times."""
    for name, value in (("t_on_s", t_on_s), ("t_hor_s", t_hor_s)):
        if value is None or not math.isfinite(value):
            raise ScoreError(f"{name} must be a finite time in seconds, got {value!r}")
    if t_hor_s <= t_on_s:
        raise ScoreError(f"t_hor_s ({t_hor_s} s) must be later than t_on_s ({t_on_s} s)")
    in_bz = at_or_after(t, t_on_s, dt) & ~at_or_after(t, t_hor_s, dt)
    if not in_bz.any():
        raise ScoreError(
            f"no sample lies in the benchmark zone [{t_on_s}, {t_hor_s}) s; the run covers "
            f"[{t[0]}, {t[-1]}] s"
        )
    return in_bz


def at_or_after(t: np.ndarray, instant: float, dt: float) -> np.ndarray:
    """t_k >= instant, with stamps within the boundary tolerance counted as equal."""
    return t >= instant - BOUNDARY_TOL * dt


@dataclass(frozen=True)
class Trace:
    """One run's scorer inputs, checked and binarised."""

    t: np.ndarray  # time stamps [s]
    dt: float  # sample step [s]
    fs: np.ndarray  # fault strength as given (signed)
    dd: np.ndarray  # bool
    pid: np.ndarray  # bool
    cid: np.ndarray  # float, not thresholded
    ffid: np.ndarray  # bool
    fv: np.ndarray  # bool, shape (n, 19)


def check_trace(time_s, fault_strength, dd, pid, cid, ffid, fault_vector) -> Trace:
    t, dt = check_time(time_s)
    n = t.size
    fs = check_series("fault_strength", fault_strength, n)
    if not np.all(np.isfinite(fs)):
        raise ScoreError("fault_strength contains NaN or infinite values; the fault zone would be undefined")
    cid_f = check_series("cid", cid, n)
    if not np.all(np.isfinite(cid_f)) or np.any(cid_f < 0):
        raise ScoreError("cid must hold finite, non-negative counts of complementary diagnoses")
    fv = np.asarray(fault_vector, dtype=float)
    if fv.shape != (n, N_FAULTS):
        raise ScoreError(f"fault_vector must have shape ({n}, {N_FAULTS}), got {fv.shape}")
    return Trace(
        t=t,
        dt=dt,
        fs=fs,
        dd=check_series("dd", dd, n) >= 0.5,
        pid=check_series("pid", pid, n) >= 0.5,
        cid=cid_f,
        ffid=check_series("ffid", ffid, n) >= 0.5,
        fv=fv >= 0.5,
    )


def rising(b: np.ndarray) -> np.ndarray:
    """True at the first high sample of every high stretch, except at sample 0."""
    out = np.zeros_like(b)
    out[1:] = b[1:] & ~b[:-1]
    return out


def falling(b: np.ndarray) -> np.ndarray:
    """True at the first low sample after every high stretch."""
    out = np.zeros_like(b)
    out[1:] = ~b[1:] & b[:-1]
    return out


def hold(events: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Sample-and-hold: values[k] at every event k, held until the next event; NaN before the first event."""
    n = events.size
    last = np.where(events, np.arange(n), -1)
    np.maximum.accumulate(last, out=last)
    out = np.full(n, np.nan)
    seen = last >= 0
    out[seen] = values[last[seen]]
    return out


def reached(x: np.ndarray | float, threshold: float):
    """x >= threshold, with NaN (an index still at "-1") never reaching it."""
    return np.nan_to_num(x, nan=-np.inf) >= threshold


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 else math.nan


def compute_indexes(
    tr: Trace,
    in_bz: np.ndarray,
    fault: np.ndarray,
    t_from_run: np.ndarray,
    t_to_run: np.ndarray,
    *,
    t_on_s: float,
    t_hor_s: float,
    gate_s: float,
    start_reason: str,
) -> tuple[dict[str, float], dict[str, str]]:
    """The 12 indexes plus the 4 moments, NaN where PICALC would give -1, and a reason for each NaN.

    ``fault`` says where the fault is active; ``t_from_run`` / ``t_to_run`` are the running fault instants
    (NaN until they have occurred). ``gate_s`` is the threshold on the running t_dt / t_it that lets DD / PID
    high time count as true (0.5 s in PICALC, 0 in clean mode).
    """
    t, dt = tr.t, tr.dt
    bz_fault = in_bz & fault
    bz_free = in_bz & ~fault
    last_bz = int(np.flatnonzero(in_bz)[-1])
    # The fault instants only latch inside BZ, so their values at the last BZ sample are the final ones.
    t_end = t[last_bz] + dt
    t_from, t_to = t_from_run[last_bz], t_to_run[last_bz]
    from_known, to_known = not math.isnan(t_from), not math.isnan(t_to)

    def leading(b):
        """Running time since t_from of the last rising edge in BZ-Fault, its final value, fs and stamp there."""
        edges = rising(b) & bz_fault
        running = hold(edges, t - t_from_run)
        idx = np.flatnonzero(edges)
        if idx.size == 0:
            return running, math.nan, math.nan, math.nan
        k = idx[-1]
        value = running[k]
        if math.isnan(value):  # the edge came while t_from was still -1
            return running, math.nan, math.nan, math.nan
        return running, float(value), float(tr.fs[k]), float(t[k])

    def trailing(b, enabled):
        """Time since t_to of the last falling edge inside ``enabled``, and its stamp."""
        idx = np.flatnonzero(falling(b) & enabled)
        if idx.size == 0 or math.isnan(t_to_run[idx[-1]]):
            return math.nan, math.nan
        k = idx[-1]
        return float(t[k] - t_to_run[k]), float(t[k])

    # Denominators at t_end (spec §1.4-4/5, §1.8-7).
    den_false = ((t_from if from_known else t_end) - t_on_s) + ((t_end - t_to) if to_known else 0.0)
    den_true = ((t_to if to_known else t_end) - t_from) if from_known else math.nan

    det_run, t_dt, fs_d, t_dm = leading(tr.dd)
    t_drt, t_drm = trailing(tr.dd, in_bz)
    r_fd = _ratio(dt * np.count_nonzero(tr.dd & bz_free), den_false)
    r_td = _ratio(dt * np.count_nonzero(tr.dd & bz_fault & reached(det_run, gate_s)), den_true)

    # The isolation recovery and rate blocks run only while the running t_dt >= 0. Once t_dt is valid it stays
    # valid (t_from is latched once), so the enabled samples are a tail of BZ that ends at the last BZ sample:
    # the held rates equal the totals over BZ, with the same t_end.
    iso_enabled = in_bz & reached(det_run, 0.0)
    iso_run, t_it, fs_i, t_im = leading(tr.pid)
    t_irt, t_irm = trailing(tr.pid, iso_enabled)
    r_fi = _ratio(dt * np.count_nonzero(tr.pid & bz_free), den_false)
    r_ti = _ratio(dt * np.count_nonzero(tr.pid & bz_fault & reached(iso_run, gate_s)), den_true)
    r_mi = float(dt * tr.cid[in_bz].sum() / (t_hor_s - t_on_s))

    n_indicated = int(np.count_nonzero(tr.fv[-1])) + int(tr.ffid[-1])
    dacc = 1.0 / n_indicated if n_indicated else math.nan

    values = {
        "t_dt": t_dt, "t_drt": t_drt, "r_fd": r_fd, "r_td": r_td, "fs_d": fs_d,
        "t_it": t_it, "t_irt": t_irt, "r_fi": r_fi, "r_ti": r_ti, "r_mi": r_mi, "fs_i": fs_i,
        "dacc": dacc, "t_dm": t_dm, "t_drm": t_drm, "t_im": t_im, "t_irm": t_irm,
    }
    reasons: dict[str, str] = {}

    def void(names, reason):
        for name in names:
            if name not in reasons:
                values[name] = math.nan
                reasons[name] = reason

    # Masks first (they win over the index's own reason), detection before isolation.
    det_fail = "no_detection" if from_known else start_reason
    iso_fail = "no_isolation" if from_known else start_reason
    if math.isnan(t_dt):
        void(("t_dt", "fs_d", "t_dm"), det_fail)
        void(("t_drt", "t_drm", "r_fd", "r_td", "t_irt", "t_irm", "r_fi", "r_ti"), "masked_no_detection")
    if math.isnan(t_it):
        void(("t_it", "fs_i", "t_im"), iso_fail)
        void(("t_irt", "t_irm", "r_fi", "r_ti", "r_mi"), "masked_no_isolation")
    recovery = "no_recovery" if to_known else "fault_not_ended"
    void([n for n in ("t_drt", "t_drm", "t_irt", "t_irm") if math.isnan(values[n])], recovery)
    void([n for n in ("r_fd", "r_td", "r_fi", "r_ti") if math.isnan(values[n])], "zero_denominator")
    void(["dacc"] if math.isnan(dacc) else [], "nothing_indicated")
    return values, reasons
