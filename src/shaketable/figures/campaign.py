"""Figures of a campaign's report: the acceptance metrics' distributions and the sensitivity to each parameter."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .style import panel_grid


def criterion_figure(runs, criterion: Mapping, controllers: Sequence[str], g_levels: Sequence[float]):
    """ECDF of the criterion's metric per controller, one panel per g-level, with the threshold line.

    ``runs`` is a campaign's runs (a pandas DataFrame with ``controller``,
    ``g_level`` and the metric's column); ``criterion`` a checked acceptance
    criterion (``metric``, ``op``, ``threshold``).
    """
    fig, axes = panel_grid(len(g_levels), panel_height_in=3.2)
    metric = criterion["metric"]
    for ax, g in zip(axes, g_levels):
        for k, name in enumerate(controllers):
            sel = runs[(runs["controller"] == name) & (runs["g_level"] == g)]
            x = np.sort(sel[metric].to_numpy(dtype=float))
            finite = x[np.isfinite(x)]
            lost = x.size - finite.size
            label = f"{name} ({finite.size} runs" + (f", {lost} without a value)" if lost else ")")
            if finite.size:
                ax.step(finite, np.arange(1, finite.size + 1) / x.size, where="post", color=f"C{k}", label=label)
            else:
                ax.plot([], [], color=f"C{k}", label=label)
        ax.axvline(criterion["threshold"], color="k", ls="--", lw=1,
                   label=f"{criterion['op']} {criterion['threshold']:g}")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"{g:g} g", fontsize=9)
        ax.set_xlabel(metric)
        ax.set_ylabel("share of the runs ≤ x")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    return fig


def sensitivity_figure(sensitivity, metric: str):
    """Spearman rank correlation of ``metric`` with each varied parameter: one panel per (controller, g-level)."""
    sel = sensitivity[sensitivity["metric"] == metric]
    cases = sorted({(str(c), float(g)) for c, g in zip(sel["controller"], sel["g_level"])})
    parameters = sorted(sel["parameter"].astype(str).unique())
    fig, axes = panel_grid(len(cases), panel_height_in=max(2.2, 0.3 * len(parameters) + 1.2))
    y = np.arange(len(parameters))
    for ax, (name, g) in zip(axes, cases):
        part = sel[(sel["controller"] == name) & (sel["g_level"] == g)]
        rho = dict(zip(part["parameter"].astype(str), part["spearman"].to_numpy(dtype=float)))
        values = np.array([rho.get(p, math.nan) for p in parameters])
        ax.barh(y, np.nan_to_num(values), color=["C3" if v < 0 else "C0" for v in np.nan_to_num(values)])
        for yy, v in zip(y, values):
            ax.text(0.0, yy, " n/a" if math.isnan(v) else f" {v:+.2f}", va="center", fontsize=7)
        ax.set_yticks(y, parameters, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlim(-1.05, 1.05)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(f"{name}, {g:g} g", fontsize=9)
        ax.set_xlabel(f"Spearman correlation with {metric}")
        ax.grid(True, axis="x", alpha=0.3)
    return fig

