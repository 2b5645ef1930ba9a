"""Offline inverse compensation of the reference: beyond the paper's controllers.

An earthquake test plays a record known in advance, so the drive signal can
be corrected before the run, as shaking-table practice does (transfer
function / off-line iteration compensation). Given the closed loop's
reference-to-displacement response ``T(e^{jωT_s})`` on the linear model
(:func:`~shaketable.controllers.analysis.tracking_response`), the compensated
reference is::

    R'(f) = R(f) [ W(f) H(f) + 1 - W(f) ],    H = min(1, g_max |T|) / T

the inverse of ``T``, exact where ``|T| ≥ 1/g_max`` and limited to the gain
``g_max`` where the loop has rolled off further, applied inside the band
where ``W = 1`` and faded out by a cosine taper to the cut-off, above which
the reference is left as it is. The filter is applied once to the whole
record (zero-phase, non-causal: legitimate for a drive file prepared before
the test), and it works for any :class:`DiscreteController` since it only
changes the reference input. It corrects the loop's gain and phase (its
delay) in the band; the nonlinear plant's departures from the linear model
remain for the feedback to handle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..controllers.analysis import tracking_response
from ..controllers.base import DiscreteController
from ..fftfilter import fft_filter
from ..params import ShakerParameters
from ..settings import Settings, setting


@dataclass(frozen=True)
class InverseSettings(Settings):
    """Settings of the inverse compensation."""

    cutoff_hz: float | None = setting(120.0, low=0.0, low_open=True,
                                      doc="Upper end of the compensated band, Hz: the taper runs from half of it to "
                                          "it. Default: twice the hydraulic (oil-column) resonance of the default "
                                          "shaker's class, capped at 80 % of the controller's Nyquist frequency.")
    max_gain: float = setting(4.0, low=1.0, doc="Largest amplification g_max of the inverse.")


def compensate_reference(reference_m: np.ndarray, dt_s: float, controller: DiscreteController,
                         params: ShakerParameters, settings: InverseSettings = InverseSettings()) -> np.ndarray:
    """The compensated drive reference (m), same length and sample time as ``reference_m``.

    Parameters
    ----------
    reference_m : ndarray
        Desired table displacement, m, sampled at ``dt_s`` (at rest at both ends).
    dt_s : float
        Its sample time, s.
    controller : DiscreteController
        The feedback controller the drive is compensated for.
    params : ShakerParameters
        The shaker (its g-level sets the linear model).
    settings : InverseSettings
        Band and regularisation.
    """
    return fft_filter(reference_m, dt_s, lambda f: compensation_filter(f, controller, params, settings, dt_s))


def compensation_filter(f_hz: np.ndarray, controller: DiscreteController, params: ShakerParameters,
                        settings: InverseSettings = InverseSettings(), dt_s: float | None = None) -> np.ndarray:
    """The zero-phase filter ``W H + 1 − W`` applied to the reference spectrum at frequencies ``f_hz``.

    The band ends at ``settings.cutoff_hz``, at most 80 % of the controller's
    Nyquist frequency and, when ``dt_s`` is given, at most the reference's
    Nyquist frequency ``0.5/dt_s``.
    """
    f = np.asarray(f_hz, dtype=float)
    limits = [0.8 * 0.5 / controller.Ts_s] + ([0.5 / dt_s] if dt_s else [])
    cutoff = min([settings.cutoff_hz] + limits) if settings.cutoff_hz else min(limits)
    out = np.ones(f.shape, dtype=complex)
    band = np.abs(f) <= cutoff
    taper = np.ones(band.sum())
    fade = np.abs(f[band]) > 0.5 * cutoff
    taper[fade] = 0.5 * (1.0 + np.cos(np.pi * (np.abs(f[band][fade]) - 0.5 * cutoff) / (0.5 * cutoff)))
    t = tracking_response(controller, params, f[band])
    mag = np.abs(t)
    h = np.minimum(1.0, settings.max_gain * mag) / np.where(mag > 0.0, t, 1.0)
    out[band] = taper * h + 1.0 - taper
    return out


@dataclass(frozen=True)
class InverseDrive:
    """Drive shaper (:class:`~shaketable.drive.DriveShaper`, registered as ``inverse``): one offline correction by
    the loop's inverse.

    The first drive is :func:`compensate_reference` of the desired motion;
    being model-based and one-shot, it ignores any previous run.
    """

    controller: DiscreteController
    params: ShakerParameters
    dt_s: float
    settings: InverseSettings = field(default_factory=InverseSettings)

    def next_drive(self, desired_m: np.ndarray, previous_drive_m: np.ndarray | None,
                   previous_result) -> np.ndarray:
        """The compensated drive (m) for ``desired_m``."""
        return compensate_reference(desired_m, self.dt_s, self.controller, self.params, self.settings)
