"""Plots of an identification: measured against identified frequency responses with their coherence, and the
refitted time histories over the measured ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .style import save_figure

_LABELS = {"acceleration_m_s2": "acceleration / current ((m/s²)/A)", "load_pressure_pa": "pressure / current (Pa/A)"}


def draw_frf(identification, path: Path) -> list[Path]:
    """Gain, phase and coherence of each measured response of each test (valve current → acceleration, → load
    pressure), with the identified machine's linearised response (:func:`shaketable.identify.frf.model_frf`)."""
    import matplotlib.pyplot as plt

    from ..identify.frf import model_frf

    channels = [c for c in _LABELS if any(c in frf.response for frf in identification.frf)]
    fig, axes = plt.subplots(3, len(channels), figsize=(5.5 * len(channels), 8), sharex=True, squeeze=False)
    for col, name in enumerate(channels):
        for frf in identification.frf:
            if name not in frf.response:
                continue
            f = frf.f_hz[1:]
            h, coh = frf.response[name][1:], frf.coherence[name][1:]
            label = Path(frf.source).name
            axes[0, col].loglog(f, np.abs(h), lw=0.7, label=f"measured, {label}")
            axes[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(h))), lw=0.7)
            axes[2, col].semilogx(f, coh, lw=0.7)
        f = identification.frf[0].f_hz[1:]
        fitted = model_frf(identification.params, identification.model, f)[name]
        axes[0, col].loglog(f, np.abs(fitted), "k", lw=1.2, label="identified (linearised)")
        axes[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(fitted))), "k", lw=1.2)
        axes[0, col].set_title(_LABELS[name], fontsize=9)
        axes[0, col].legend(fontsize=7)
        axes[2, col].set_xlabel("frequency (Hz)")
    axes[0, 0].set_ylabel("gain")
    axes[1, 0].set_ylabel("phase (deg)")
    axes[2, 0].set_ylabel("coherence")
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
    return [save_figure(fig, path)]


def draw_refit(run, replayed, path: Path, seconds: float = 2.0) -> list[Path]:
    """The measured and the refitted acceleration, load pressure and displacement of a test over its first
    ``seconds`` after its fade-in (``replayed``: :func:`shaketable.identify.fit.replay` of the identified
    machine)."""
    import matplotlib.pyplot as plt

    names = [n for n in ("acceleration_m_s2", "load_pressure_pa", "displacement_m") if n in run]
    n = replayed.t_s.size
    k0 = min(n - 1, int(round(1.0 / run.dt_s)))
    k1 = min(n, k0 + int(round(seconds / run.dt_s)))
    t = replayed.t_s[k0:k1]
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.3 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        measured, model = np.asarray(run.channel(name)), getattr(replayed, name)
        if name != "displacement_m":
            measured, model = measured - measured.mean(), model - model.mean()
        ax.plot(t, measured[k0:k1], "k", lw=0.7, label="measured")
        ax.plot(t, model[k0:k1], lw=0.7, label="identified model")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title(Path(run.source).name, fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    return [save_figure(fig, path)]
