"""Plots of a strong-motion record (``shaketable record plot``): its histories and its spectra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..motion.processing import ProcessedMotion
from ..motion.spectra import fourier_amplitude, response_spectrum, smoothed
from ..units import STANDARD_GRAVITY
from .style import literal, save_figure


def draw_record(processed: ProcessedMotion, out_dir: Path, stem: str) -> list[Path]:
    """Write ``<stem>-histories.png`` and ``<stem>-spectra.png`` of a processed record into ``out_dir``; return
    their paths.

    The histories: acceleration as recorded and processed (g), velocity
    (cm/s) and displacement (cm) with their peaks; the spectra: the Fourier
    amplitude (raw and 1/3-octave smoothed, the processing band dashed) and
    the 5 %-damped PSA (g).
    """
    import matplotlib.pyplot as plt

    record = processed.record
    title = literal(record.label())
    paths = []

    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, constrained_layout=True)
    t = processed.time_s
    axes[0].plot(record.time_s, record.acceleration_m_s2 / STANDARD_GRAVITY, lw=0.6, color="0.6", label="as recorded")
    axes[0].plot(t, processed.acceleration_m_s2 / STANDARD_GRAVITY, lw=0.6, color="C0", label="processed")
    axes[0].set_ylabel("acceleration (g)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(t, processed.velocity_m_s * 100.0, lw=0.8, color="C1")
    axes[1].set_ylabel("velocity (cm/s)")
    axes[2].plot(t, processed.displacement_m * 100.0, lw=0.8, color="C2")
    axes[2].set_ylabel("displacement (cm)")
    axes[2].set_xlabel("time (s)")
    for ax, peak, unit in ((axes[1], processed.peak_velocity_m_s * 100, "cm/s"),
                           (axes[2], processed.peak_displacement_m * 100, "cm")):
        ax.text(0.01, 0.92, f"peak {peak:.3g} {unit}", transform=ax.transAxes, fontsize=8, va="top")
    axes[0].text(0.01, 0.92, f"PGA {record.peak_acceleration_m_s2 / STANDARD_GRAVITY:.4g} g", transform=axes[0].transAxes,
                 fontsize=8, va="top")
    for ax in axes:
        ax.grid(True, lw=0.3)
    fig.suptitle(title, fontsize=10)
    paths.append(save_figure(fig, out_dir / f"{stem}-histories.png"))

    fig, (ax_f, ax_r) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    f, amp = fourier_amplitude(processed.acceleration_m_s2, processed.dt_s)
    keep = f > 0
    ax_f.loglog(f[keep], amp[keep], lw=0.4, color="0.7", label="|A(f)|")
    ax_f.loglog(f[keep], smoothed(f, amp)[keep], lw=1.2, color="C0", label="1/3-octave smoothed")
    lo, hi = processed.band_hz
    for edge in (lo, hi):
        if edge > 0:
            ax_f.axvline(edge, color="C3", lw=0.8, ls="--")
    ax_f.set_xlabel("frequency (Hz)")
    ax_f.set_ylabel("Fourier amplitude (m/s)")
    ax_f.set_xlim(max(f[1], 0.01), f[-1])
    ax_f.legend(fontsize=8)
    ax_f.grid(True, which="both", lw=0.3)
    rs = response_spectrum(processed.acceleration_m_s2, processed.dt_s, np.logspace(-2, 1, 120))
    ax_r.semilogx(rs.periods_s, rs.psa_m_s2 / STANDARD_GRAVITY, color="C0")
    ax_r.set_xlabel("period (s)")
    ax_r.set_ylabel("PSA, 5 % damping (g)")
    ax_r.grid(True, which="both", lw=0.3)
    fig.suptitle(title, fontsize=10)
    paths.append(save_figure(fig, out_dir / f"{stem}-spectra.png"))
    return paths
