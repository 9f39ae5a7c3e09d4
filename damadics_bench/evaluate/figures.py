"""Figures of an evaluation: a detector's decisions on one run (for ``damadics plot --decisions``), and the
detection delay per fault and mode over a suite (written beside the results)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from .._plot import pyplot
from .._text import natural_key
from ..dataset.figures import Decisions
from ..detect.base import DETECTED, SCORE
from ..errors import DatasetError, ScoreError
from ..faults.catalogue import STEP1_MODES
from ..score import is_detected
from .results import DECISIONS, RESULTS_JSON, Results, _finite, read_decisions, read_results

DELAY_FIGURE = "delays.png"


def run_id_of(run_file: str | os.PathLike) -> str:
    """The run id of a run file: as its dataset's index lists it, else the file name without its suffix."""
    from ..dataset import INDEX_NAME, read_index

    path = Path(run_file)
    if (path.parent / INDEX_NAME).is_file():
        try:
            runs = read_index(path.parent, check_hashes=False)["runs"]
        except DatasetError:
            runs = []
        for rec in runs:
            if rec["file"] == path.name:
                return str(rec["run_id"])
    return path.stem


def run_decisions(results_dir: str | os.PathLike, run_file: str | os.PathLike) -> Decisions:
    """The decisions an evaluation wrote for ``run_file`` (``damadics evaluate --out RESULTS_DIR``)."""
    results_dir = Path(results_dir)
    results = read_results(results_dir)
    folder = results_dir if results_dir.is_dir() else results_dir.parent
    run_id = run_id_of(run_file)
    record = next((r for r in results.runs if str(r.get("run_id")) == run_id), None)
    if record is None:
        listed = ", ".join(sorted((str(r.get("run_id")) for r in results.runs), key=natural_key)[:5])
        raise ScoreError(f"{folder / RESULTS_JSON} has no run {run_id!r} (the run of {run_file}); it holds "
                         f"{len(results.runs)} runs, e.g. {listed}")
    path = folder / DECISIONS
    if not path.is_file():
        raise ScoreError(f"{folder} holds no {DECISIONS}: no run of that evaluation finished")
    columns = read_decisions(path).get(run_id)
    if columns is None:
        status = record.get("status")
        why = f" ({record.get('error')})" if record.get("error") else ""
        raise ScoreError(f"{path} holds no decisions for run {run_id!r}: its status is {status}{why}")
    frame = pd.DataFrame(columns)
    members = results.detector.get("diagnoses") or {}
    diagnoses = {_diagnosis_label(name, members.get(name)): frame[name].to_numpy(bool) for name in frame.columns
                 if name not in ("run_id", "t_s", DETECTED, SCORE)}
    t_dt = record.get("t_dt")
    start = _fault_start(record, run_file)
    detected_at = start + t_dt if _finite(t_dt) and start is not None else None
    note = f"t_dt = {t_dt:g} s" if _finite(t_dt) else ("not detected" if record.get("scored") and record.get("fault")
                                                          else "")
    if _finite(t_dt) and record.get("twin_alarm_at_detection"):
        twin = record.get("twin_run_id")
        note += f", not a detection: its fault-free twin{' ' + twin if twin else ''} alarms at the same moment"
    return Decisions(label=f"{results.detector.get('name', 'detector')} ({results.mode} mode)",
                     t_s=frame["t_s"].to_numpy(float), detected=frame[DETECTED].to_numpy(bool),
                     diagnoses=diagnoses, detected_at_s=detected_at, note=note)


def _diagnosis_label(name: str, faults) -> str:
    """A diagnosis with the faults it names: "DGN3 (f3 f9 f16)", shortened past four faults."""
    faults = sorted(faults or (), key=natural_key)
    if not faults:
        return name
    shown = " ".join(faults[:4]) + (f" +{len(faults) - 4}" if len(faults) > 4 else "")
    return f"{name} ({shown})"


def _fault_start(record: dict, run_file) -> float | None:
    """The first fault's start [s], from the run file's provenance (None for a hidden or fault-free run)."""
    from ..dataset import read_metadata
    from ..dataset.parquet import fault_events

    faults = fault_events(read_metadata(run_file), run_file)
    return float(min(ev["start_s"] for ev in faults)) if faults else None


def delay_table(results: Results) -> tuple[list[str], list[str], dict]:
    """(faults, modes, cells) of the scored faulty runs: each cell (fault, mode) holds the t_dt [s] of its runs
    (None for a run not detected, or whose detection its fault-free twin voids: :func:`~damadics_bench.score.is_detected`,
    as the summary counts it)."""
    cells: dict[tuple[str, str], list] = {}
    for r in results.runs:
        if not r.get("scored") or not r.get("fault"):
            continue
        key = (str(r["fault"]), str(r.get("mode") or "-"))
        cells.setdefault(key, []).append(r.get("t_dt") if _finite(r.get("t_dt")) and is_detected(r) else None)
    faults = sorted({f for f, _ in cells}, key=natural_key)
    found = {m for _, m in cells}
    # Step I's modes in the benchmark's order, then other mode labels in natural order
    modes = [m for m in STEP1_MODES if m in found] + sorted(found - set(STEP1_MODES), key=natural_key)
    return faults, modes, cells


def write_delay_figure(results: Results, out_dir: str | os.PathLike) -> Path | None:
    """Draw the detection delay t_dt per fault (rows) and mode (columns) into ``out_dir/delays.png``: the median
    over the cell's runs, coloured on a log scale, with the count detected. None when no faulty run was scored.
    Raises PlottingUnavailable (an ImportError) when matplotlib is not installed."""
    faults, modes, cells = delay_table(results)
    if not cells:
        return None
    plt = pyplot()
    from matplotlib.colors import LogNorm

    grid = np.full((len(faults), len(modes)), np.nan)
    for (f, m), values in cells.items():
        hits = [v for v in values if v is not None]
        if hits:
            grid[faults.index(f), modes.index(m)] = max(float(np.median(hits)), 1.0)  # log scale: 1 s floor
    fig, ax = plt.subplots(figsize=(0.9 * len(modes) + 2.6, 0.36 * len(faults) + 1.6), constrained_layout=True)
    finite = grid[np.isfinite(grid)]
    norm = LogNorm(vmin=max(1.0, finite.min()), vmax=max(10.0, finite.max())) if finite.size else None
    image = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis_r", norm=norm, aspect="auto")
    ax.set_facecolor("white")
    for (f, m), values in cells.items():
        i, j = faults.index(f), modes.index(m)
        hits = [v for v in values if v is not None]
        if hits:
            text = f"{np.median(hits):.0f}"
            dark = norm is not None and norm(grid[i, j]) > 0.55  # viridis_r: long delays are dark
            colour = "white" if dark else "black"
        else:
            text, colour = "missed", "tab:red"
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="//", ec="0.75", lw=0))
        if len(values) > 1:
            text += f"\n{len(hits)}/{len(values)}"
        ax.text(j, i, text, ha="center", va="center", fontsize=9, color=colour)
    ax.set_xticks(range(len(modes)), modes)
    ax.set_yticks(range(len(faults)), faults)
    ax.set_xticks(np.arange(len(modes) + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(len(faults) + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="white", lw=1.5)
    ax.tick_params(which="minor", length=0)
    ax.set_xlabel("mode")
    ax.set_ylabel("fault")
    several = any(len(v) > 1 for v in cells.values())
    ax.set_title(f"{results.detector.get('name', 'detector')}: detection delay t_dt [s]"
                 + (" (median; detected/runs)" if several else "")
                 + f"\n{results.dataset.get('path', '')}, {results.mode} mode; blank: no such run", fontsize=9)
    if norm is not None:
        fig.colorbar(image, ax=ax, label="t_dt [s]", shrink=0.8)
    path = Path(out_dir) / DELAY_FIGURE
    try:
        fig.savefig(path, dpi=110)
    except (OSError, ValueError) as exc:
        raise ScoreError(f"cannot write {path}: {exc}") from None
    finally:
        plt.close(fig)
    return path
