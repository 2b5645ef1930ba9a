"""A seeded stochastic ground motion, so that every command works without records.

Gaussian white noise is coloured by the Kanai-Tajimi filter (ground
frequency ω_g, damping ζ_g: a soil layer over bedrock, Kanai 1957, Tajimi
1960) in series with the Clough-Penzien high-pass (ω_f, ζ_f, Clough & Penzien
1975), which removes the unbounded low-frequency content that makes the
velocity and displacement of pure Kanai-Tajimi noise drift. It is then shaped
by the Saragoni-Hart envelope (Saragoni & Hart 1974), with the
parametrisation of Boore (2003, SMSIM): ``w(t) = a (t/t_n)^b exp(-c t/t_n)``,
reaching its peak at ``ε t_n`` and ``η`` of it at ``t_n``. Finally it is
scaled to the requested PGA.
"""

from __future__ import annotations

import math

import numpy as np

from ..units import STANDARD_GRAVITY
from .records import Record


def saragoni_hart_envelope(t_s: np.ndarray, tn_s: float, eps: float = 0.2, eta: float = 0.05) -> np.ndarray:
    """Saragoni-Hart envelope, peak 1 at ``eps * tn_s`` and ``eta`` at ``tn_s`` (Boore 2003)."""
    b = -eps * math.log(eta) / (1.0 + eps * (math.log(eps) - 1.0))
    c = b / eps
    a = (math.e / eps) ** b
    x = np.clip(np.asarray(t_s, dtype=float) / tn_s, 0.0, None)
    return a * x**b * np.exp(-c * x)


def kanai_tajimi_clough_penzien(f_hz: np.ndarray, fg_hz: float, zeta_g: float, ff_hz: float,
                                zeta_f: float) -> np.ndarray:
    """Complex frequency response of the Kanai-Tajimi filter times the Clough-Penzien high-pass."""
    w = 2.0 * math.pi * np.asarray(f_hz, dtype=float)
    wg, wf = 2.0 * math.pi * fg_hz, 2.0 * math.pi * ff_hz
    kt = (wg**2 + 2j * zeta_g * wg * w) / (wg**2 - w**2 + 2j * zeta_g * wg * w)
    cp = -(w**2) / (wf**2 - w**2 + 2j * zeta_f * wf * w)
    return kt * cp


def synthetic_record(
    seed: int = 0,
    *,
    duration_s: float = 30.0,
    dt_s: float = 0.01,
    peak_acceleration_g: float = 0.2,
    fg_hz: float = 2.5,
    zeta_g: float = 0.6,
    ff_hz: float = 0.25,
    zeta_f: float = 0.6,
    eps: float = 0.2,
    eta: float = 0.05,
) -> Record:
    """A seeded stochastic acceleration record (prototype scale).

    Parameters
    ----------
    seed : int
        Seed of the white noise (``numpy.random.default_rng``): the same seed
        gives the same record.
    duration_s : float
        Record length, s (default 30); the envelope decays to ``eta`` of its
        peak at the end.
    dt_s : float
        Time step, s (default 0.01).
    peak_acceleration_g : float
        Peak ground acceleration, g (default 0.2).
    fg_hz, zeta_g : float
        Kanai-Tajimi ground frequency (default 2.5 Hz, firm soil) and damping
        (0.6).
    ff_hz, zeta_f : float
        Clough-Penzien high-pass frequency (default 0.25 Hz) and damping (0.6).
    eps, eta : float
        Envelope shape: peak at ``eps * duration_s``, ``eta`` of the peak at
        the end.

    Returns
    -------
    Record
        In m/s², ``source`` describing the model and seed.
    """
    n = int(round(duration_s / dt_s)) + 1
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(n)
    f = np.fft.rfftfreq(n, dt_s)
    coloured = np.fft.irfft(np.fft.rfft(noise) * kanai_tajimi_clough_penzien(f, fg_hz, zeta_g, ff_hz, zeta_f), n)
    acc = coloured * saragoni_hart_envelope(dt_s * np.arange(n), (n - 1) * dt_s, eps, eta)
    acc *= peak_acceleration_g * STANDARD_GRAVITY / np.max(np.abs(acc))
    params = (f"seed={seed}, duration_s={duration_s:g}, dt_s={dt_s:g}, peak_acceleration_g={peak_acceleration_g:g}, "
              f"fg_hz={fg_hz:g}, zeta_g={zeta_g:g}, ff_hz={ff_hz:g}, zeta_f={zeta_f:g}")
    return Record(
        dt_s=dt_s,
        acceleration_m_s2=acc,
        event="synthetic (Kanai-Tajimi/Clough-Penzien noise, Saragoni-Hart envelope)",
        station="synthetic",
        component=f"seed {seed}",
        source=f"synthetic({params})",
        file_units="m/s^2",
    )
