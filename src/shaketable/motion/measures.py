"""Ground-motion intensity measures of a record: what ``shaketable record info`` prints.

* PGA of the record as stored (it is what the data sources quote), and PGA,
  PGV, PGD after processing (:func:`~shaketable.motion.processing.process`):
  velocity and displacement of raw records drift, so only processed values
  mean anything;
* Arias intensity ``I_a = π / (2 g) ∫ a² dt`` (Arias 1970) and the
  significant duration D5-95, the time between 5 % and 95 % of it
  (Trifunac & Brady 1975);
* dominant frequency: the peak of the Fourier amplitude spectrum of the
  processed acceleration smoothed over 1/3 octave; mean period
  ``T_m = Σ C_i² / f_i / Σ C_i²`` over 0.25-20 Hz (Rathje et al. 1998);
* predominant period: the period of the peak 5 %-damped PSA.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..units import STANDARD_GRAVITY
from .processing import ProcessedMotion, ProcessingSettings, process
from .records import Record
from .spectra import fourier_amplitude, response_spectrum, smoothed


def arias_intensity(acceleration_m_s2: np.ndarray, dt_s: float) -> np.ndarray:
    """Cumulative Arias intensity ``π / (2 g) ∫₀ᵗ a² dt``, m/s (trapezoidal rule)."""
    a2 = np.asarray(acceleration_m_s2, dtype=float) ** 2
    cum = np.concatenate([[0.0], np.cumsum(0.5 * dt_s * (a2[:-1] + a2[1:]))])
    return math.pi / (2.0 * STANDARD_GRAVITY) * cum


def significant_duration(acceleration_m_s2: np.ndarray, dt_s: float, start: float = 0.05,
                         end: float = 0.95) -> tuple[float, float, float]:
    """Significant duration from the Husid plot: ``(duration, t_start, t_end)``, s from the first sample.

    The times at which the cumulative Arias intensity reaches ``start`` and
    ``end`` of its total are linearly interpolated.
    """
    husid = arias_intensity(acceleration_m_s2, dt_s)
    total = husid[-1]
    if total <= 0.0:
        return 0.0, 0.0, 0.0
    t = dt_s * np.arange(husid.size)
    t1, t2 = np.interp([start * total, end * total], husid, t)
    return float(t2 - t1), float(t1), float(t2)


def mean_period(acceleration_m_s2: np.ndarray, dt_s: float, band_hz: tuple[float, float] = (0.25, 20.0)) -> float:
    """Mean period T_m of Rathje et al. (1998), s."""
    f, amp = fourier_amplitude(acceleration_m_s2, dt_s)
    keep = (f >= band_hz[0]) & (f <= band_hz[1])
    if not np.any(keep) or not np.any(amp[keep] > 0.0):
        return float("nan")
    c2 = amp[keep] ** 2
    return float(np.sum(c2 / f[keep]) / np.sum(c2))


def dominant_frequency(acceleration_m_s2: np.ndarray, dt_s: float) -> float:
    """Frequency of the peak of the 1/3-octave-smoothed Fourier amplitude spectrum, Hz."""
    f, amp = fourier_amplitude(acceleration_m_s2, dt_s)
    smooth = smoothed(f, amp)
    smooth[0] = 0.0
    return float(f[int(np.argmax(smooth))])


def summary(record: Record, settings: ProcessingSettings = ProcessingSettings(),
            processed: ProcessedMotion | None = None) -> dict[str, Any]:
    """Intensity measures of a record (module docstring), SI units, JSON-ready.

    Keys: ``source, event, station, component, dt_s, npts, duration_s,
    t0_s, peak_acceleration_m_s2, peak_acceleration_g, peak_acceleration_time_s,
    peak_acceleration_processed_m_s2, peak_velocity_m_s, peak_displacement_m,
    arias_m_s, significant_duration_s, significant_duration_start_s,
    dominant_frequency_hz, mean_period_s, predominant_period_s, processing``.
    """
    processed = process(record, settings) if processed is None else processed
    k = int(np.argmax(np.abs(record.acceleration_m_s2)))
    d595, t5, _ = significant_duration(record.acceleration_m_s2, record.dt_s)
    rs = response_spectrum(processed.acceleration_m_s2, processed.dt_s)
    return {
        "source": record.source,
        "event": record.event,
        "station": record.station,
        "component": record.component,
        "dt_s": record.dt_s,
        "npts": record.npts,
        "duration_s": record.duration_s,
        "t0_s": record.t0_s,
        "peak_acceleration_m_s2": record.peak_acceleration_m_s2,
        "peak_acceleration_g": record.peak_acceleration_m_s2 / STANDARD_GRAVITY,
        "peak_acceleration_time_s": float(record.time_s[k]),
        "peak_acceleration_processed_m_s2": processed.peak_acceleration_m_s2,
        "peak_velocity_m_s": processed.peak_velocity_m_s,
        "peak_displacement_m": processed.peak_displacement_m,
        "arias_m_s": float(arias_intensity(record.acceleration_m_s2, record.dt_s)[-1]),
        "significant_duration_s": d595,
        "significant_duration_start_s": record.t0_s + t5,
        "dominant_frequency_hz": dominant_frequency(processed.acceleration_m_s2, processed.dt_s),
        "mean_period_s": mean_period(processed.acceleration_m_s2, processed.dt_s),
        "predominant_period_s": float(rs.periods_s[int(np.argmax(rs.psa_m_s2))]),
        "processing": [str(step) for step in processed.report],
    }
