"""A look at one run file (matplotlib): the signals, where the fault is, what it changes, and what a detector said.

The figure stacks, over a shared time axis: CV and X, F, the pressures and T1, the fault strength, the residual
of every measurement against the run's fault-free twin, and a detector's decisions. The fault's onset, the end of
its development and its stop are marked on every panel, and the time outside the benchmark zone [t_on, t_hor) is
greyed. A panel appears only when its data is there: a hidden run (no truth in the file) shows the signals alone.

The twin is the run's own scenario (from the file's provenance) simulated without its faults: same seed, so the
same transducer noise, and the same inputs. Measured minus twin is then the fault's effect with the noise taken
out, exactly zero before the onset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._plot import pyplot
from ..errors import DamadicsError
from ..signals import FAULT_STRENGTH, MEASUREMENT_NAMES, TIME
from .parquet import read_run

#: Colours of the fault markers and of the zone outside the benchmark zone.
FAULT_COLOUR, ZONE_COLOUR = "tab:red", "0.85"
#: Longest window [samples] drawn sample by sample; a longer one is drawn as the means and ranges of BINS bins,
#: each then long enough (over 6000 s / 400 = 15 s) to span a good part of a benchmark sine's period.
MAX_POINTS, BINS = 6000, 400
#: The residual panel's band: an ideal single-sample test at 5 noise sigma (as the detectability report uses).
RESIDUAL_SIGMA = 5.0


@dataclass(frozen=True)
class Decisions:
    """A detector's per-sample output on one run, as drawn under the signals.

    ``detected`` is the detection decision DD; ``diagnoses`` the indicated diagnoses by name (each a boolean
    array on ``t_s``); ``detected_at_s`` the time the scorer counted as the detection, if any.
    """

    label: str
    t_s: np.ndarray
    detected: np.ndarray
    diagnoses: dict[str, np.ndarray] = field(default_factory=dict)
    detected_at_s: float | None = None
    note: str = ""


def fault_free_twin(meta: dict, *, until_s: float | None = None, where: str = "run"):
    """The measurements of the run's fault-free twin, as a DataFrame, simulated up to ``until_s`` (the whole run
    by default; the samples before it are the same either way, since the simulation is causal and the noise is
    drawn in time order). Raises DamadicsError when the file's scenario cannot be rebuilt as it was."""
    from ..scenario import scenario_from_dict
    from ..scenario.suites import run_twin

    doc = _scenario_input(meta.get("scenario") or {})
    scenario = scenario_from_dict(doc, source=f"{where} (its provenance)")
    if meta.get("scenario_sha256") and scenario.content_hash() != meta["scenario_sha256"]:
        raise DamadicsError(f"{where}: the scenario in its provenance does not hash to its scenario_sha256 (the "
                            f"file was edited, or a data or model file the scenario names has changed)")
    return run_twin(scenario, until_s=until_s).to_pandas()


def _scenario_input(node):
    """Resolved scenario data (as stored in a run file) back to scenario input: without the hashes that
    :meth:`~damadics_bench.scenario.Scenario.resolved` adds beside a file's path and a calibrated model."""
    if isinstance(node, dict):
        return {k: _scenario_input(v) for k, v in node.items()
                if not (k == "sha256" and "path" in node) and k not in ("model_sha256", "map_sha256")}
    if isinstance(node, list):
        return [_scenario_input(v) for v in node]
    return node


def run_figure(run_file, *, start_s: float | None = None, stop_s: float | None = None, residual: bool = True,
               decisions: Decisions | None = None):
    """(matplotlib Figure, notes) of a run file between ``start_s`` and ``stop_s`` [s]; ``notes`` say what could
    not be drawn and why."""
    plt = pyplot()
    frame, meta = read_run(run_file)
    where = str(run_file)
    t_all = frame[TIME].to_numpy()
    if start_s is not None and stop_s is not None and stop_s <= start_s:
        raise DamadicsError(f"--stop ({stop_s:g} s) must be after --start ({start_s:g} s)")
    keep = np.ones(t_all.size, bool)
    if start_s is not None:
        keep &= t_all >= start_s
    if stop_s is not None:
        keep &= t_all < stop_s
    if not keep.any():
        raise DamadicsError(f"{where} has no samples in [{start_s if start_s is not None else t_all[0]:g}, "
                            f"{stop_s if stop_s is not None else t_all[-1]:g}) s; it covers {t_all[0]:g} .. "
                            f"{t_all[-1]:g} s")
    view = frame[keep]
    t = view[TIME].to_numpy()
    scenario = meta.get("scenario") or {}
    faults = scenario.get("faults") or []
    zone = scenario.get("benchmark") or meta.get("benchmark") or {}  # a hidden run publishes its zone alone
    notes: list[str] = []

    residuals = None
    if residual and faults and scenario.get("measured"):  # written by ingest: nothing to simulate a twin from
        notes.append("no residual panel: a measured record has no simulated fault-free twin")
    elif residual and faults:
        try:
            twin = fault_free_twin(meta, until_s=float(t[-1]), where=where)
        except DamadicsError as exc:
            notes.append(f"no residual panel: {exc}")
        else:
            twin = twin[twin[TIME].isin(t)]
            residuals = {name: 100.0 * (view[name].to_numpy() - twin[name].to_numpy()) for name in MEASUREMENT_NAMES}

    panels = ["loop", "flow", "pressures"]
    if FAULT_STRENGTH in view and faults:
        panels.append("fault")
    if residuals is not None:
        panels.append("residual")
    if decisions is not None:
        panels.append("decisions")
    rows = 1 + len(decisions.diagnoses) if decisions is not None else 0
    heights = [1.0] * len(panels)
    if decisions is not None:
        heights[-1] = max(0.45, 0.13 * rows)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(11, 1.9 * sum(heights) + 0.9),
                             gridspec_kw={"height_ratios": heights}, constrained_layout=True, squeeze=False)
    axes = dict(zip(panels, axes[:, 0]))
    bin_s = _bin_width(t)

    ax = axes["loop"]
    _trace(ax, t, view["CV"], "CV", "tab:blue", bin_s)
    _trace(ax, t, view["X"], "X", "tab:orange", bin_s)
    ax.set_ylabel("CV, X [span]")
    ax = axes["flow"]
    _trace(ax, t, view["F"], "F", "tab:green", bin_s)
    ax.set_ylabel("F [span]")
    ax = axes["pressures"]
    for name, colour in (("P1", "tab:purple"), ("P2", "tab:brown"), ("T1", "tab:gray")):
        _trace(ax, t, view[name], name, colour, bin_s)
    ax.set_ylabel("P1, P2, T1 [span]")
    if "fault" in axes:
        ax = axes["fault"]
        ax.plot(t, view[FAULT_STRENGTH], color=FAULT_COLOUR, lw=1.2, label="fault strength")
        ax.set_ylabel("fault strength")
        ax.axhline(0, color="0.5", lw=0.6)
    if residuals is not None:
        _residual_panel(axes["residual"], t, residuals, meta, bin_s)
    if decisions is not None:
        _decision_panel(axes["decisions"], decisions, t[0], t[-1])

    for name, ax in axes.items():
        _mark_zone(ax, zone, t[0], t[-1])
        _mark_faults(ax, faults)
        ax.grid(alpha=0.3)
        if name != "decisions":  # beside the panel, never over the data
            ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False, borderaxespad=0)
    last = axes[panels[-1]]
    last.set_xlabel("t [s]")
    last.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    fig.suptitle(_title(meta, run_file, faults, zone, bin_s), fontsize=10)
    return fig, notes


def plot_run(run_file, output, **options) -> tuple[Path, list[str]]:
    """Draw :func:`run_figure` (same options) into ``output`` (.png, .svg, .pdf): (path, notes)."""
    plt = pyplot()
    fig, notes = run_figure(run_file, **options)
    output = Path(output)
    try:
        fig.savefig(output, dpi=110)
    except (OSError, ValueError) as exc:
        raise DamadicsError(f"cannot write {output}: {exc}") from None
    finally:
        plt.close(fig)
    return output, notes


def _title(meta: dict, run_file, faults: list, zone: dict, bin_s: float | None) -> str:
    from ..faults import get_fault

    head = f"{meta.get('scenario_id', Path(run_file).stem)}"
    parts = []
    for ev in faults:
        f = get_fault(ev["fault"])
        text = f"{f.id} {f.description}, strength {ev['strength'] * ev.get('direction', f.direction):+g} from " \
               f"{ev['start_s']:g} s"
        if ev.get("development_s"):
            text += f" over {ev['development_s']:g} s"
        if ev.get("stop_s") is not None:
            text += f", stops at {ev['stop_s']:g} s"
        parts.append(text)
    if zone.get("t_on_s") is not None:
        parts.append(f"zone [{zone['t_on_s']:g}, {zone['t_hor_s']:g}) s")
    if not meta.get("scenario"):
        parts.insert(0, "hidden run, its faults are in the key file")
    elif not faults:
        parts.insert(0, "fault-free")
    tail = "; ".join(parts)
    key = "measurements as fractions of the transducer spans"
    if bin_s is not None:
        key += f"; lines: means over {bin_s:g} s, bands: their min to max"
    legend = []
    if faults:
        lines = ["fault onset (solid)"]
        if any(ev.get("development_s") for ev in faults):
            lines.append("full strength (dotted)")
        if any(ev.get("stop_s") is not None for ev in faults):
            lines.append("stop (dashed)")
        legend.append("red: " + ", ".join(lines))
    if zone.get("t_on_s") is not None:
        legend.append("grey: outside the benchmark zone")
    return f"{head}: {tail}\n{key}" + ("\n" + "; ".join(legend) if legend else "")


def _mark_zone(ax, zone: dict, t0: float, t1: float) -> None:
    """Grey the time outside the benchmark zone."""
    t_on, t_hor = zone.get("t_on_s"), zone.get("t_hor_s")
    if t_on is not None and t_on > t0:
        ax.axvspan(t0, min(t_on, t1), color=ZONE_COLOUR, alpha=0.5, lw=0, zorder=0)
    if t_hor is not None and t_hor < t1:
        ax.axvspan(max(t_hor, t0), t1, color=ZONE_COLOUR, alpha=0.5, lw=0, zorder=0)


def _mark_faults(ax, faults: list) -> None:
    """The onset (solid), the end of the development (dotted) and the stop (dashed) of every fault."""
    for ev in faults:
        ax.axvline(ev["start_s"], color=FAULT_COLOUR, lw=1.0, ls="-", zorder=3)
        if ev.get("development_s"):
            ax.axvline(ev["start_s"] + ev["development_s"], color=FAULT_COLOUR, lw=0.9, ls=":", zorder=3)
        if ev.get("stop_s") is not None:
            ax.axvline(ev["stop_s"], color=FAULT_COLOUR, lw=1.0, ls="--", zorder=3)


def _residual_panel(ax, t, residuals: dict[str, np.ndarray], meta: dict, bin_s: float | None) -> None:
    from ..physics.parameters import get_model

    moved = {name: r for name, r in residuals.items() if np.any(r != 0.0)}
    colours = {"CV": "tab:blue", "X": "tab:orange", "F": "tab:green", "P1": "tab:purple", "P2": "tab:brown",
               "T1": "tab:gray"}
    for name, r in moved.items():
        _trace(ax, t, r, name, colours[name], bin_s)
    if meta.get("noise", True):
        model = meta.get("model", "")
        sigma = get_model(model if not str(model).endswith((".yaml", ".yml")) else "dablib-1.22").noise_sigma
        band = 100.0 * RESIDUAL_SIGMA * sigma
        ax.axhspan(-band, band, color="tab:cyan", alpha=0.2, lw=0, label=f"±{RESIDUAL_SIGMA:g} noise σ")
    if not moved:
        ax.text(0.5, 0.5, "no measured signal differs from the fault-free twin here", transform=ax.transAxes,
                ha="center", va="center", fontsize=9)
    ax.set_ylabel("measured − twin\n[% of span]")


def _decision_panel(ax, dec: Decisions, t0: float, t1: float) -> None:
    """DD and each indicated diagnosis as a row of bars where it is on."""
    keep = (dec.t_s >= t0) & (dec.t_s <= t1)
    t = dec.t_s[keep]
    step = float(np.median(np.diff(dec.t_s))) if dec.t_s.size > 1 else 1.0
    rows = [("DD", dec.detected)] + list(dec.diagnoses.items())
    for k, (name, on) in enumerate(rows):
        y = len(rows) - 1 - k
        spans = _runs(np.asarray(on, bool)[keep])
        ax.broken_barh([(t[a], t[b - 1] - t[a] + step) for a, b in spans], (y - 0.35, 0.7),
                       color="tab:blue" if name == "DD" else "tab:olive", lw=0)
    ax.set_yticks(range(len(rows)), [name for name, _ in reversed(rows)], fontsize=8)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    if dec.detected_at_s is not None and t0 <= dec.detected_at_s <= t1:
        ax.plot([dec.detected_at_s], [len(rows) - 1], marker="v", color="black", ms=7, zorder=4)
    title = dec.label + (f": {dec.note}" if dec.note else "")
    ax.set_title(title, fontsize=9, loc="left")


def _bin_width(t: np.ndarray) -> float | None:
    """Width [s] of the bins a long window is summarised in (None: every sample is drawn)."""
    if t.size <= MAX_POINTS:
        return None
    step = float(t[1] - t[0])
    return float(np.ceil(t.size / BINS)) * step


def _trace(ax, t: np.ndarray, y, label: str, colour: str, bin_s: float | None) -> None:
    """``y`` over ``t``; over a long window the mean of each bin as a line, its min to max as a band, so that
    a slow change shows instead of a solid block of oscillations."""
    y = np.asarray(y, dtype=float)
    if bin_s is None:
        ax.plot(t, y, label=label, lw=0.8, color=colour)
        return
    every = int(round(bin_s / float(t[1] - t[0])))
    starts = np.arange(0, t.size, every)
    counts = np.diff(np.append(starts, t.size))
    centre = t[starts] + 0.5 * (counts - 1) * float(t[1] - t[0])
    ax.fill_between(centre, np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts), color=colour,
                    alpha=0.25, lw=0)
    ax.plot(centre, np.add.reduceat(y, starts) / counts, label=label, lw=1.0, color=colour)


def _runs(on: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the runs of True in ``on``."""
    edges = np.diff(np.concatenate(([0], on.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))
