"""The report's figures (PNG, matplotlib's Agg backend): measured vs model, residuals, X-CV loops, spectra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .diagnose import spectrum
from .records import OUTPUT_SIGNALS

#: Length of the zoomed stretch of the signal figure [s].
ZOOM_S = 300.0
#: ... and of the X-CV loop figure [s]: the logged CV moves every second, so loops are legible over a minute.
LOOP_S = 60.0
_LABEL = {"X": "X' (closing travel) [-]", "F": "F' (flow / 40 t/h) [-]"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _split(ax, cal):
    ax.axvline(cal.windows.held_s[0], color="0.5", lw=0.8, ls="--")


def plot_all(cal, out_dir: Path) -> dict[str, str]:
    """Write every figure into ``out_dir``; returns {figure name: file name}."""
    plt = _pyplot()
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
        _split(axes[row, 0], cal)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title("measured vs model (dashed: start of the held-out window)")
    axes[0, 1].set_title(f"the first {ZOOM_S:g} s of the held-out window")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    files["signals"] = _save(fig, out_dir / "signals.png", plt)

    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax, s in zip(axes, OUTPUT_SIGNALS):
        ax.plot(t, cal.reference.residuals[s], color="tab:red", lw=0.6, label="before")
        ax.plot(t, cal.calibrated.residuals[s], color="tab:blue", lw=0.6, alpha=0.8, label="after")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel(f"{s} residual [% of span]")
        _split(ax, cal)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("residuals, measured - model")
    axes[-1].set_xlabel("t [s]")
    files["residuals"] = _save(fig, out_dir / "residuals.png", plt)

    # X against CV over a short stretch of the held-out window: the loops of the positioner are visible there
    held = cal.windows.held
    first = int(np.flatnonzero(held)[0])
    seg = slice(first, min(len(t), first + round(LOOP_S / cal.record.sample_time_s)))
    cv = cal.record.inputs["CV"][seg]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6), sharex=True, sharey=True)
    for ax, (x, color, title) in zip(axes, ((cal.record.outputs["X"], "k", "measured"),
                                            (cal.reference.outputs["X"], "tab:red", f"model before ({cal.base})"),
                                            (cal.calibrated.outputs["X"], "tab:blue", "model after calibration"))):
        ax.plot(cv, x[seg], color=color, lw=0.7, marker=".", ms=2)
        lo, hi = float(np.nanmin(cv)), float(np.nanmax(cv))
        ax.plot([lo, hi], [lo, hi], color="0.5", lw=0.8, ls=":")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("CV [-]")
    axes[0].set_ylabel("X' [-]")
    fig.suptitle(f"X against CV, {t[seg][0]:g}-{t[seg][-1]:g} s (held-out window)")
    files["loops"] = _save(fig, out_dir / "x_cv_loops.png", plt)

    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for ax, s in zip(axes, OUTPUT_SIGNALS):
        for res, color, label in ((cal.reference.residuals, "tab:red", "before"),
                                  (cal.calibrated.residuals, "tab:blue", "after")):
            f, p = spectrum(np.where(held, res[s], np.nan), cal.record.sample_time_s)
            ax.semilogy(f[1:], p[1:], color=color, lw=0.8, label=label)
        for pk in cal.calibrated.diagnosis["signals"][s]["peaks"]:
            ax.axvline(pk["frequency_hz"], color="tab:green", lw=0.8, ls="--")
        ax.set_ylabel(f"{s} residual PSD [%²/Hz]")
    axes[0].legend(fontsize=8)
    axes[0].set_title("residual spectrum, held-out window (dashed: remaining lines)")
    axes[-1].set_xlabel("frequency [Hz]")
    files["spectrum"] = _save(fig, out_dir / "residual_spectrum.png", plt)
    if cal.disturbance.get("check"):
        files["disturbance"] = plot_disturbance(cal, out_dir, plt)
    return files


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
        for b in (d for d in cal.disturbance["bands"] if d["signal"] == s):
            ax.axvspan(b["from_hz"], b["to_hz"], color="tab:blue", alpha=0.1, lw=0)
            ax.text(b["frequency_hz"], ax.get_ylim()[1], f"{b['kind']} {b['rms']:.2f} %", ha="center",
                    va="top", fontsize=7, color="tab:blue")
        for li in (d for d in cal.disturbance["lines"] if d["signal"] == s):
            ax.axvline(li["frequency_hz"], color="tab:green", lw=0.9, ls=":")
        st = check["signals"][s]["rms"]
        ax.set_ylabel(f"{s} residual PSD [%²/Hz]")
        ax.set_title(f"{s}: residual RMS measured {st['measured']:.2f} %, simulated {st['simulated']:.2f} %",
                     fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    import matplotlib.patches as mpatches
    from matplotlib.lines import Line2D

    handles += [mpatches.Patch(color="tab:blue", alpha=0.2, label="bands of the model (half-power width)"),
                Line2D([], [], color="tab:green", ls=":", label="lines of the model")]
    axes[0, 0].legend(handles=handles, fontsize=7, loc="lower left")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.suptitle("disturbance model against the measured residual (held-out window, Welch, 256-s segments)",
                 fontsize=10)
    return _save(fig, out_dir / "disturbance_spectrum.png", plt)


def _save(fig, path: Path, plt) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name
