"""Plot of one closed-loop run: reference and output, tracking error, valve current."""

from __future__ import annotations

from pathlib import Path

from .style import save_figure


def draw_run(result, desired_m, path: Path) -> list[Path]:
    """Three stacked panels of a :class:`~shaketable.simulate.SimulationResult` against the desired
    displacement ``desired_m`` (m; the drive given to the loop may differ when compensated); returns the PNG."""
    import matplotlib.pyplot as plt

    t = result.t_s
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(t, desired_m * 1e3, "k", lw=0.8, label="desired")
    axes[0].plot(t, result.displacement_m * 1e3, lw=0.8, label="table")
    axes[0].set_ylabel("displacement (mm)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(t, (result.displacement_m - desired_m) * 1e3, lw=0.8)
    axes[1].set_ylabel("error (mm)")
    axes[2].plot(t, result.current_a * 1e3, lw=0.6)
    axes[2].set_ylabel("valve current (mA)")
    axes[2].set_xlabel("model time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return [save_figure(fig, path)]
