"""Analytic test signals shared by the motion, metric and command-line tests."""

from __future__ import annotations

import math

import numpy as np


def wavelet(t, d0=0.1, f0=1.0, tc=10.0, width=2.0):
    """Gaussian-windowed sine displacement d = D exp(-(τ/s)²) sin(ωτ) and its closed-form derivatives."""
    tau, w = t - tc, 2.0 * math.pi * f0
    g = np.exp(-((tau / width) ** 2))
    g1 = -2.0 * tau / width**2 * g
    g2 = (4.0 * tau**2 / width**4 - 2.0 / width**2) * g
    s, c = np.sin(w * tau), np.cos(w * tau)
    disp = d0 * g * s
    vel = d0 * (g1 * s + w * g * c)
    acc = d0 * (g2 * s + 2.0 * w * g1 * c - w**2 * g * s)
    return disp, vel, acc
