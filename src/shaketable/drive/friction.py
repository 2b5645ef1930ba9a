"""Friction feedforward: the valve's break-away current added where the spool must reverse.

The spool friction of eq. 2 opposes the spool's velocity; a resting spool
moves only once the current leaves the one that holds it by the break-away
current ``i_b`` (:func:`~shaketable.controllers.dither.breakaway_current_a`).
The spool opening follows the flow the table needs, ``x_v ∝ Q_L ≈ A ẏ``
(eqs. 3-5), so the spool moves in the direction of the table's acceleration
and reverses where the acceleration changes sign. A drive prepared before the
test therefore tells when the spool will reverse, and the valve amplifier can
add the current the friction will take::

    i_ff(t) = i_b tanh(ÿ_d(t) / (w max |ÿ_d|))

(``ÿ_d`` the drive's acceleration, ``w`` the width of the smoothed sign as a
fraction of its peak). :class:`FrictionCompensation` is a valve-current add-on
like :class:`~shaketable.controllers.dither.Dither` (both are
:class:`~shaketable.controllers.dither.ValveCurrent`), so
:func:`shaketable.simulate.simulate` adds it to the valve current like a dither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..controllers.dither import ValveCurrent, breakaway_current_a
from ..errors import SimulationError
from ..metrics import acceleration_from_displacement
from ..params import ShakerParameters


@dataclass(frozen=True, eq=False)
class FrictionCompensation(ValveCurrent):
    """A valve-current history (A) on a uniform grid from t = 0, played like a dither (a :class:`ValveCurrent`).

    Attributes
    ----------
    sample_time_s : float
        Grid step, s.
    current_a : numpy.ndarray
        The current at every sample, A.
    """

    sample_time_s: float
    current_a: np.ndarray

    def current(self, t_s: np.ndarray) -> np.ndarray:
        """The feedforward current (A) at times ``t_s`` (s); 0 beyond the history."""
        grid = np.arange(self.current_a.size) * self.sample_time_s
        return np.interp(np.asarray(t_s, dtype=float), grid, self.current_a, left=0.0, right=0.0)

    def on_grid(self, n_samples: int, sample_time_s: float) -> np.ndarray:
        """The feedforward current (A) at the first ``n_samples`` samples of its own grid (``sample_time_s``,
        :meth:`check_sampling`); 0 beyond the history."""
        self.check_sampling(sample_time_s)
        out = np.zeros(n_samples)
        kept = min(n_samples, self.current_a.size)
        out[:kept] = self.current_a[:kept]
        return out

    def check_sampling(self, sample_time_s: float) -> None:
        """Raise :class:`SimulationError` unless evaluated on its own grid."""
        if not math.isclose(sample_time_s, self.sample_time_s, rel_tol=1e-9):
            raise SimulationError(f"friction feedforward: built on a {self.sample_time_s:g} s grid, "
                                  f"evaluated on {sample_time_s:g} s")


def friction_compensation(params: ShakerParameters, drive_m: np.ndarray, dt_s: float, *, margin: float = 1.0,
                          width: float = 0.05) -> FrictionCompensation:
    """The break-away current at each reversal of the spool the drive asks for (module docstring).

    Parameters
    ----------
    params : ShakerParameters
        The shaker at its g-level (the break-away current).
    drive_m : ndarray
        Drive displacement, m, on the simulation grid.
    dt_s : float
        Its sample time, s.
    margin : float
        Amplitude over the break-away current.
    width : float
        Width of the smoothed sign, fraction of the drive's peak acceleration.
    """
    if not (math.isfinite(margin) and margin >= 0.0):
        raise SimulationError(f"friction feedforward margin: must be >= 0, got {margin!r}")
    if not 0.0 < width <= 1.0:
        raise SimulationError(f"friction feedforward width: must be in (0, 1], got {width!r}")
    acc = acceleration_from_displacement(np.asarray(drive_m, dtype=float), dt_s)
    peak = float(np.max(np.abs(acc)))
    shape = np.tanh(acc / (width * peak)) if peak > 0.0 else np.zeros_like(acc)
    return FrictionCompensation(float(dt_s), margin * breakaway_current_a(params) * shape)
