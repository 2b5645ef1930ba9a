"""The drive project's report figures: every iteration's PSA against the target's ±10 % band, the acceleration
histories, and the utilisation of each limit by every drive (``shaketable drive status``)."""

from __future__ import annotations

import numpy as np

from ..metrics import PSA_TOLERANCE, psa_pair
from .style import panel_grid, png_bytes


def iteration_figures(t_s: np.ndarray, target_m_s2: np.ndarray, accelerations: dict[int, np.ndarray],
                      band_hz: tuple[float, float], utilisation: list[dict[str, float]]) -> dict[str, bytes]:
    """PNG images of a drive project's iterations.

    Parameters
    ----------
    t_s, target_m_s2 : numpy.ndarray
        The target's sample times (s) and acceleration (m/s²).
    accelerations : dict of int to numpy.ndarray
        The aligned table acceleration (m/s²) of every iteration whose response was read, by its index.
    band_hz : (float, float)
        The scored band, Hz (the spectra's).
    utilisation : list of dict
        Every drive's utilisation of each limit, in order.

    Returns
    -------
    dict
        ``"psa"``, ``"histories"`` and ``"utilisation"``: PNG bytes.
    """
    dt = float(t_s[1] - t_s[0])
    out = {}
    fig, (ax,) = panel_grid(1, 9.0, 5.0, 1)
    for k, acc in accelerations.items():
        periods, psa_w, psa_y = psa_pair(target_m_s2, acc, dt, band_hz)
        if k == min(accelerations):
            f = 1.0 / periods
            ax.fill_between(f, (1 - PSA_TOLERANCE) * psa_w, (1 + PSA_TOLERANCE) * psa_w, color="0.85",
                            label=f"target ±{PSA_TOLERANCE:.0%}")
            ax.loglog(f, psa_w, "k", lw=1.2, label="target")
        ax.loglog(1.0 / periods, psa_y, lw=0.9, label=f"iteration {k}")
    ax.set_xlabel("oscillator frequency (Hz)")
    ax.set_ylabel("PSA, 5 % damping (m/s²)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    out["psa"] = png_bytes(fig)
    fig, axes = panel_grid(max(1, len(accelerations)), 11.0, 2.2, 1)
    for ax, (k, acc) in zip(axes, accelerations.items()):
        ax.plot(t_s, acc, "C0", lw=0.6, label=f"table, iteration {k}")
        ax.plot(t_s, target_m_s2, "k", lw=0.7, label="target")
        ax.set_ylabel("acc. (m/s²)")
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("model time (s)")
    out["histories"] = png_bytes(fig)
    fig, (ax,) = panel_grid(1, 9.0, 3.5, 1)
    limits = list(utilisation[0]) if utilisation else []
    width = 0.8 / max(1, len(limits))
    for j, limit in enumerate(limits):
        ax.bar(np.arange(len(utilisation)) + j * width, [u[limit] for u in utilisation], width, label=limit)
    ax.axhline(1.0, color="C3", lw=0.8, ls="--", label="the limit")
    ax.set_xticks(np.arange(len(utilisation)) + 0.4 - width / 2, [f"drive {k}" for k in range(len(utilisation))])
    ax.set_ylabel("utilisation")
    ax.legend(fontsize=8)
    out["utilisation"] = png_bytes(fig)
    return out
