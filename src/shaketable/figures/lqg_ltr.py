"""Figures 3 and 4 of the paper: the Kalman loop's S and T, and loop transfer recovery.

Each figure is written as a PNG (matplotlib, Agg backend) and a CSV of the
plotted curves (first row the column names, SI units in the names), so that
the numbers can be checked without the picture. Frequencies are plotted in
rad/s as in the paper (its target is "100 rad/s"); the CSV carries Hz too.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..controllers.analysis import frequency_response
from ..controllers.lqg_ltr import LqgLtrSettings, continuous_design
from ..errors import DesignError
from ..params import ShakerParameters
from .style import save_csv, save_figure

#: ρ values of Figure 4 (m²/A²): the default, the paper's other value, and two more expensive ones.
FIGURE4_RHOS = (1e-4, 1e-6, 1e-8, 1e-10)


def _settings(opts: dict) -> LqgLtrSettings:
    base = opts.pop("settings", None) or LqgLtrSettings()
    names = {f.name for f in dataclasses.fields(LqgLtrSettings)}
    unknown = sorted(set(opts) - names - {"w"})
    if unknown:
        raise DesignError(f"unknown figure option {unknown[0]!r} (known: settings, w, {', '.join(sorted(names))})")
    return dataclasses.replace(base, **{k: v for k, v in opts.items() if k in names})


def _grid(opts: dict) -> np.ndarray:
    w = opts.get("w")
    return np.logspace(0, 4.5, 600) if w is None else np.asarray(w, dtype=float)


def figure3(out_dir, params: ShakerParameters, **opts) -> list[Path]:
    """Figure 3: Bode magnitude of S(s) and T(s) of the Kalman filter loop ``G(s) K_f``.

    Parameters
    ----------
    out_dir : path
        Directory to write ``figure3.png`` and ``figure3.csv`` into (created).
    params : ShakerParameters
        The shaker, at its g-level.
    **opts
        ``settings`` (an :class:`LqgLtrSettings`), any of its fields (e.g.
        ``target_bandwidth_hz=16``), or ``w`` (frequency grid, rad/s).

    Returns
    -------
    list of Path
        The PNG and the CSV.
    """
    w = _grid(opts)
    settings = _settings(dict(opts))
    design = continuous_design(params, settings)
    s_sys, t_sys = design.kalman_sensitivities()
    s = np.abs(frequency_response(s_sys, w))
    t = np.abs(frequency_response(t_sys, w))
    out = Path(out_dir)
    csv = save_csv(out / "figure3.csv", {"omega_rad_s": w, "frequency_hz": w / (2 * math.pi), "abs_S": s,
                                          "abs_T": t, "S_db": 20 * np.log10(s), "T_db": 20 * np.log10(t)})
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    ax.semilogx(w, 20 * np.log10(s), label="S(s) = 1/(1 + G K_f)")
    ax.semilogx(w, 20 * np.log10(t), label="T(s) = G K_f/(1 + G K_f)")
    target = 2 * math.pi * settings.target_bandwidth_hz
    ax.axvline(target, color="0.6", ls=":", label=f"target bandwidth {settings.target_bandwidth_hz:g} Hz")
    ax.axhline(-3.0, color="0.8", ls="--", lw=0.8)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("magnitude (dB)")
    ax.set_ylim(-60, 10)
    ax.set_title(f"Kalman filter loop, {params.centrifuge.g_level:g} g (q = {design.q:.4g})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left")
    return [save_figure(fig, out / "figure3.png"), csv]


def figure4(out_dir, params: ShakerParameters, rhos=FIGURE4_RHOS, **opts) -> list[Path]:
    """Figure 4: magnitude of the loop gain ``G(jω) K_f`` against ``G(jω) K(jω)`` for several ρ.

    Parameters
    ----------
    out_dir : path
        Directory to write ``figure4.png`` and ``figure4.csv`` into (created).
    params : ShakerParameters
        The shaker, at its g-level.
    rhos : sequence of float
        LQ weights ρ (m²/A²) to draw. Default :data:`FIGURE4_RHOS`.
    **opts
        As for :func:`figure3` (``rho`` is ignored: ``rhos`` sets it).

    Returns
    -------
    list of Path
        The PNG and the CSV.
    """
    w = _grid(opts)
    opts = {k: v for k, v in opts.items() if k != "rho"}
    settings = _settings(dict(opts))
    rhos = [float(r) for r in rhos]
    kalman = None
    loops = []
    for rho in rhos:
        design = continuous_design(params, dataclasses.replace(settings, rho=rho))
        if kalman is None:
            kalman = np.abs(frequency_response(design.kalman_loop(), w))
        loops.append(np.abs(frequency_response(design.loop(), w)))
    out = Path(out_dir)
    columns = {"omega_rad_s": w, "frequency_hz": w / (2 * math.pi), "abs_G_Kf": kalman}
    columns.update({f"abs_G_K_rho_{r:g}": mag for r, mag in zip(rhos, loops)})
    csv = save_csv(out / "figure4.csv", columns)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    ax.loglog(w, kalman, "k", lw=2.0, label="G K_f (Kalman loop)")
    for rho, mag in zip(rhos, loops):
        ax.loglog(w, mag, ls="--", label=f"G K, rho = {rho:g} m²/A²")
    ax.axhline(1.0, color="0.8", lw=0.8)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("|loop gain|")
    ax.set_ylim(1e-4, 1e5)
    ax.set_title(f"Loop transfer recovery, {params.centrifuge.g_level:g} g")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    return [save_figure(fig, out / "figure4.png"), csv]
