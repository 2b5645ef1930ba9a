"""Shared output helpers of the figures: one place for the PNG and CSV conventions.

Figures are files, never windows. The library leaves matplotlib's backend to
the user (a library module must not call ``matplotlib.use``); the command
line, which only writes files, runs with ``MPLBACKEND=Agg`` (:mod:`shaketable.cli`).
"""

from __future__ import annotations

import io
import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..export import write_columns
from ..output import atomic_path

#: Resolution of the figures embedded in the HTML reports (:func:`png_bytes`), dots per inch.
REPORT_DPI = 110


def import_pyplot() -> None:
    """Import matplotlib's pyplot (1.5 s) ahead of the drawing: a process that forks those that draw imports it once
    for them all (``shaketable paper``, while its study computes)."""
    import matplotlib.pyplot  # noqa: F401


def save_figure(fig, path: Path) -> Path:
    """Save a matplotlib figure as PNG (150 dpi, tight) and close it."""
    import matplotlib.pyplot as plt

    if fig.get_layout_engine() is None:
        fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    plt.close(fig)
    return path


def literal(text: str) -> str:
    """``text`` for a title or a label, shown as written: a ``$`` (in a record's or a controller's name, say) is no
    mathtext to parse."""
    return str(text).replace("$", r"\$")


def drawn(path: Path, draw: Callable[..., list[Path]], *args, **kwargs) -> tuple[list[Path], list[str]]:
    """``draw(*args, path, **kwargs)``'s files and no warning, or no file and the warning why: a figure that cannot be
    drawn or written costs a run its figure, never its results."""
    try:
        return draw(*args, path, **kwargs), []
    except Exception as exc:  # whatever matplotlib or the file system raises: the caller goes on without the figure
        plt = sys.modules.get("matplotlib.pyplot")
        if plt is not None:
            plt.close("all")
        reason = str(exc).strip().splitlines()
        return [], [f"{path} was not drawn ({type(exc).__name__}{': ' + reason[0] if reason else ''})"]


def save_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    """Write equal-length columns as CSV with a header of their names (units in the names), atomically."""
    return write_columns(columns, path, "csv")


def panel_grid(n_panels: int, width_in: float = 11.0, panel_height_in: float = 3.0, columns: int = 2):
    """A matplotlib figure (no pyplot) with ``n_panels`` axes in a grid of ``columns``; returns (figure, axes)."""
    from matplotlib.figure import Figure

    ncols = max(1, min(columns, n_panels))
    nrows = math.ceil(n_panels / ncols)
    fig = Figure(figsize=(width_in, panel_height_in * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]



def png_bytes(fig, dpi: int = REPORT_DPI) -> bytes:
    """A matplotlib figure as PNG bytes (to embed in a report, :class:`shaketable.htmlreport.HtmlDocument`)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
