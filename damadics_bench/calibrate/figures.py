"""The report's figures (PNG, matplotlib's Agg backend): measured vs model, residuals, X-CV loops, spectra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._plot import pyplot
from .diagnose import MOTION_PCT_PER_S
from .records import OUTPUT_SIGNALS
from .spectra import welch

#: Length of the zoomed stretch of the signal figure [s].
ZOOM_S = 300.0
_LABEL = {"X": "X' (closing travel) [-]", "F": "F' (flow / 40 t/h) [-]"}


def _split(ax, cal):
    ax.axvline(cal.windows.held_s[0], color="0.5", lw=0.8, ls="--")


def plot_all(cal, out_dir: Path) -> dict[str, str]:
    """Write every figure into ``out_dir``; returns {figure name: file name}."""
    plt = pyplot()
    t = cal.record.t
    files = {}

    first = int(np.flatnonzero(cal.windows.held)[0])
    zoom = slice(first, min(len(t), first + round(ZOOM_S / cal.record.sample_time_s)))
    fig, axes = plt.subplots(2, 2, figsize=(13, 6.5), gridspec_kw={"width_ratios": [2, 1]})
    for row, s in enumerate(OUTPUT_SIGNALS):
        for ax, part in ((axes[row, 0], slice(None)), (axes[row, 1], zoom)):
            ax.plot(t[part], cal.record.outputs[s][part], color="k", lw=0.7, label="measured")
            ax.plot(t[part], cal.reference.outputs[s][part], color="tab:red", lw=0.7, alpha=0.8,
                    label=f"model before ({cal.base})")
            ax.plot(t[part], cal.calibrated.outputs[s][part], color="tab:blue", lw=0.7, alpha=0.8,
                    label="model after calibration")
        axes[row, 0].set_ylabel(_LABEL[s])
        # the scale of the samples after the start-up, which the report judges (the model starts from rest)
        after = t >= cal.windows.fit_s[0]
        both = np.concatenate([cal.record.outputs[s][after], cal.reference.outputs[s][after],
                               cal.calibrated.outputs[s][after]])
        lo, hi = np.nanmin(both), np.nanmax(both)
        axes[row, 0].set_ylim(lo - 0.05 * (hi - lo), hi + 0.35 * (hi - lo))  # room for the legend above
        _split(axes[row, 0], cal)
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[0, 0].set_title(f"measured vs model (dashed: start of the held-out window; the scale is that after the "
                         f"{cal.windows.fit_s[0]:g}-s start-up)", fontsize=10)
    axes[0, 1].set_title(f"the first {ZOOM_S:g} s of the held-out window")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    files["signals"] = _save(fig, out_dir / "signals.png", plt)

    # residuals after the start-up transient (which would squash the scale): the windows the report judges
    after = t >= cal.windows.fit_s[0]
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax, s in zip(axes, OUTPUT_SIGNALS):
        eb, ea = cal.reference.residuals[s], cal.calibrated.residuals[s]
        ax.plot(t[after], eb[after], color="tab:red", lw=0.6, label="before")
        ax.plot(t[after], ea[after], color="tab:blue", lw=0.6, alpha=0.8, label="after")
        ax.axhline(0, color="k", lw=0.5)
        both = np.concatenate([eb[after], ea[after]])
        lo, hi = np.nanpercentile(both, [0.05, 99.95])
        pad = 0.1 * (hi - lo)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"{s} residual [% of span]")
        _split(ax, cal)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"residuals, measured - model, from the end of the start-up ({cal.windows.fit_s[0]:g} s; "
                      f"dashed: start of the held-out window; the scale leaves out the 0.05 % most extreme samples)",
                      fontsize=9)
    axes[-1].set_xlabel("t [s]")
    files["residuals"] = _save(fig, out_dir / "residuals.png", plt)

    files["loops"] = plot_loops(cal, out_dir, plt)

    held = cal.windows.held
    fig, axes = plt.subplots(2, 1, figsize=(9.5, 6.8), sharex=True)
    for ax, s in zip(axes, OUTPUT_SIGNALS):
        for res, color, label in ((cal.reference.residuals, "tab:red", "before"),
                                  (cal.calibrated.residuals, "tab:blue", "after")):
            f, p = welch(np.where(held, res[s], np.nan), cal.record.sample_time_s)
            ax.semilogy(f[1:], p[1:], color=color, lw=0.8, label=label)
        _mark(ax, cal.disturbance, s,
              lambda b: f"{b['kind']} {b['from_hz']:.3f}-{b['to_hz']:.3f} Hz, {100 * b['share']:.0f} %")
        ax.set_ylabel(f"{s} residual PSD [%²/Hz]")
    _legend(axes[0])
    axes[0].set_title("residual spectrum, held-out window (Welch, 256-s segments)", fontsize=10)
    axes[-1].set_xlabel("frequency [Hz]")
    files["spectrum"] = _save(fig, out_dir / "residual_spectrum.png", plt)
    if cal.disturbance.get("check"):
        files["disturbance"] = plot_disturbance(cal, out_dir, plt)
    return files


#: Shades of the bands named in the report, alternating so that adjacent bands stay apart.
_BAND_SHADES = ("tab:purple", "tab:cyan")


def _mark(ax, disturbance: dict, signal: str, band_label) -> None:
    """Shade the bands and mark the lines of ``signal`` that the report names, each labelled in a strip the
    y-axis leaves above the spectra (so that no label lies on a curve)."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi * (hi / lo) ** 0.3)  # log scale: the top quarter of the axes is free
    bands = sorted((d for d in disturbance.get("bands", []) if d["signal"] == signal), key=lambda d: d["from_hz"])
    for k, b in enumerate(bands):
        shade = _BAND_SHADES[k % 2]
        ax.axvspan(b["from_hz"], b["to_hz"], color=shade, alpha=0.13, lw=0)
        ax.annotate(band_label(b), (0.5 * (b["from_hz"] + b["to_hz"]), 0.99 - 0.07 * (k % 2)),
                    xycoords=("data", "axes fraction"), ha="center", va="top", fontsize=7,
                    color="tab:purple" if shade == "tab:purple" else "teal")
    for li in (d for d in disturbance.get("lines", []) if d["signal"] == signal):
        ax.axvline(li["frequency_hz"], color="tab:green", lw=0.9, ls=":")
        ax.annotate(f"line {li['frequency_hz']:.4f} Hz, {li['rms']:.2f} % RMS", (li["frequency_hz"], 0.85),
                    xycoords=("data", "axes fraction"), ha="left", va="top", fontsize=7, color="tab:green",
                    xytext=(3, 0), textcoords="offset points")


def _legend(ax, **kwargs):
    """The axes' own entries, and the shaded bands and dotted lines of the residual the report names."""
    import matplotlib.patches as mpatches
    from matplotlib.lines import Line2D

    handles, _labels = ax.get_legend_handles_labels()
    handles += [mpatches.Patch(color="tab:purple", alpha=0.25, label="bands named in the report (half-power width)"),
                Line2D([], [], color="tab:green", ls=":", label="lines named in the report")]
    ax.legend(handles=handles, fontsize=7, **kwargs)


#: Bins of CV for the direction-conditioned means of the X-CV figure, and the samples a bin needs.
LOOP_BINS, LOOP_MIN = 10, 15


def _binned(cv, y, sel):
    """Mean of ``y`` in quantile bins of ``cv`` over the samples ``sel``: (bin centres, means)."""
    ok = sel & np.isfinite(cv) & np.isfinite(y)
    if ok.sum() < 2 * LOOP_MIN:
        return np.array([]), np.array([])
    edges = np.unique(np.quantile(cv[ok], np.linspace(0, 1, LOOP_BINS + 1)))
    idx = np.clip(np.searchsorted(edges, cv[ok], side="right") - 1, 0, len(edges) - 2)
    xs, ys = [], []
    for i in range(len(edges) - 1):
        m = idx == i
        if m.sum() >= LOOP_MIN:
            xs.append(cv[ok][m].mean())
            ys.append(y[ok][m].mean())
    return np.array(xs), np.array(ys)


def plot_loops(cal, out_dir: Path, plt) -> str:
    """X against CV over the held-out window. At 1 s sampling the positioner settles within a sample, so the loops
    of single moves do not show; what shows is the mean deviation X - CV in bins of CV, apart while the measured X
    rises and while it falls: the gap between the two curves is the hysteresis the diagnosis reports."""
    rec = cal.record
    held = cal.windows.mask(rec, "held", "X")
    cv = 100.0 * rec.inputs["CV"]
    x = 100.0 * rec.outputs["X"]
    dx = np.gradient(x, rec.sample_time_s)
    rising, falling = held & (dx > MOTION_PCT_PER_S), held & (dx < -MOTION_PCT_PER_S)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.0))
    ax = axes[0]
    ax.plot(cv[held], x[held], ".", color="0.6", ms=2, label="measured samples")
    for sel, ls, label in ((rising, "-", "measured, X rising"), (falling, "--", "measured, X falling")):
        bx, by = _binned(cv, x, sel)
        ax.plot(bx, by, color="k", ls=ls, marker="o", ms=3, lw=1.2, label=label)
    lo, hi = np.nanpercentile(cv[held], [0, 100])
    ax.plot([lo, hi], [lo, hi], color="0.4", lw=0.8, ls=":", label="X = CV")
    ax.set_xlabel("CV [%]")
    ax.set_ylabel("X [% of travel]")
    ax.set_title("X against CV (held-out window)", fontsize=10)
    ax.legend(fontsize=7)
    ax = axes[1]
    for y, color, name in ((x, "k", "measured"), (100.0 * cal.reference.outputs["X"], "tab:red", "model before"),
                           (100.0 * cal.calibrated.outputs["X"], "tab:blue", "model after")):
        for sel, ls, way in ((rising, "-", "rising"), (falling, "--", "falling")):
            bx, by = _binned(cv, y - cv, sel)
            ax.plot(bx, by, color=color, ls=ls, marker="o", ms=3, lw=1.1, label=f"{name}, X {way}")
    ax.axhline(0, color="0.4", lw=0.6)
    ax.set_xlabel("CV [%]")
    ax.set_ylabel("mean X - CV [% of span]")
    ax.set_title(f"mean X - CV in {LOOP_BINS} bins of CV, while the measured X rises (solid) or falls (dashed)\n"
                 f"the gap the models share is the positioner's lag; the residual's hysteresis is what differs",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    return _save(fig, out_dir / "x_cv_loops.png", plt)


def plot_disturbance(cal, out_dir: Path, plt) -> str:
    """The measured residual's spectrum against the spectrum of simulations with the calibrated model and its
    disturbance (held-out window), with the disturbance model's own density, its bands shaded and its lines
    marked."""
    check = cal.disturbance["check"]
    fig, axes = plt.subplots(len(check["spectra"]), 1, figsize=(9.5, 6.8), sharex=True, squeeze=False)
    for ax, (s, sp) in zip(axes[:, 0], check["spectra"].items()):
        f = sp["f"]
        ax.semilogy(f[1:], sp["measured"][1:], color="k", lw=1.0, label="measured residual")
        ax.semilogy(f[1:], sp["simulated"][1:], color="tab:orange", lw=1.0,
                    label=f"simulated: calibrated model + disturbance ({len(check['seeds'])} seeds)")
        ax.semilogy(f[1:], sp["model"][1:], color="tab:blue", lw=1.0, ls="--", label="disturbance model")
        _mark(ax, cal.disturbance, s, lambda b: f"{b['kind']}, {b['rms']:.2f} % RMS")
        st = check["signals"][s]["rms"]
        ax.set_ylabel(f"{s} residual PSD [%²/Hz]")
        ax.set_title(f"{s}: residual RMS measured {st['measured']:.2f} %, simulated {st['simulated']:.2f} %",
                     fontsize=9)
    _legend(axes[0, 0], loc="lower left")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.suptitle("disturbance model against the measured residual (held-out window, Welch, 256-s segments)",
                 fontsize=10)
    return _save(fig, out_dir / "disturbance_spectrum.png", plt)


def _save(fig, path: Path, plt) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name
