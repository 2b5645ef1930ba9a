"""Response spectra of target and achieved motions, as the HTML reports show them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..metrics import PSA_TOLERANCE
from .style import panel_grid


def spectra_figure(spectra: Sequence[Mapping]):
    """PSA target against achieved, one panel per spectrum, the target's ±10 % band shaded.

    Each spectrum is a mapping with ``label``, ``period_s``, ``target`` and
    ``achieved`` (PSA, m/s²).
    """
    fig, axes = panel_grid(len(spectra))
    for ax, s in zip(axes, spectra):
        period, target, achieved = (np.asarray(s[k], dtype=float) for k in ("period_s", "target", "achieved"))
        ax.fill_between(period, target * (1 - PSA_TOLERANCE), target * (1 + PSA_TOLERANCE), color="0.85",
                        label=f"target ±{PSA_TOLERANCE:.0%}")
        ax.loglog(period, target, "k", lw=1.2, label="target")
        ax.loglog(period, achieved, "C1", lw=1.0, marker=".", ms=3, label="achieved")
        ax.set_title(str(s["label"]), fontsize=9)
        ax.set_xlabel("period (s)")
        ax.set_ylabel("PSA, 5 % damped (m/s²)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    return fig

