"""A quick look at one run file (matplotlib)."""

from __future__ import annotations

from pathlib import Path

from ..errors import DamadicsError
from .parquet import read_run


def plot_run(run_file, output) -> Path:
    """Plot CV and X, F, P1 and P2, and the fault strength of a run to ``output``."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise DamadicsError("plotting needs matplotlib: pip install 'damadics-bench[plot]'") from None
    frame, meta = read_run(run_file)
    t = frame["t_s"]
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(10, 8), constrained_layout=True)
    axes[0].plot(t, frame["CV"], label="CV")
    axes[0].plot(t, frame["X"], label="X'")
    axes[1].plot(t, frame["F"], label="F'")
    axes[2].plot(t, frame["P1"], label="P1'")
    axes[2].plot(t, frame["P2"], label="P2'")
    if "fault_strength" in frame:
        axes[3].plot(t, frame["fault_strength"], label="fault strength", color="tab:red")
    for ax in axes:
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{meta.get('scenario_id', Path(run_file).stem)} (normalised to the transducer spans)")
    output = Path(output)
    try:
        fig.savefig(output, dpi=110)
    except (OSError, ValueError) as exc:
        raise DamadicsError(f"cannot write {output}: {exc}") from None
    finally:
        plt.close(fig)
    return output
