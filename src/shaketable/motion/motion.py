"""One motion type: a uniformly sampled displacement, velocity and acceleration, SI units.

:class:`Motion` is what every motion of the package is: the raw
:class:`~shaketable.motion.records.Record` (its velocity and displacement the
integrals of its acceleration, drifting as a raw record's do), the
:class:`~shaketable.motion.processing.ProcessedMotion` (drift-free) and the
model-scale :class:`~shaketable.motion.scaling.Reference` are each a
:class:`Motion` with what they add (metadata, processing report, scaling
facts); a drive displacement played as a motion (:meth:`Motion.from_displacement`)
and the motion a closed loop makes of a reference are plain ones. The capacity
check and the controllers read any of them alike (:meth:`Motion.channels`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: The channels of a motion a controller may read as its reference, in this order (m, m/s, m/s²).
CHANNELS = ("displacement_m", "velocity_m_s", "acceleration_m_s2")


@dataclass(frozen=True, eq=False)
class Motion:
    """A uniformly sampled motion: displacement, velocity and acceleration on one time grid.

    Parameters
    ----------
    dt_s : float
        Time step, s (for a reference, the controller's sample time).
    displacement_m, velocity_m_s, acceleration_m_s2 : numpy.ndarray
        Displacement (m), velocity (m/s) and acceleration (m/s²), one value
        a sample, all of one length.
    t0_s : float
        Time of the first sample, s (default 0).
    """

    dt_s: float
    displacement_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    t0_s: float = 0.0

    def __post_init__(self) -> None:
        sizes = {name: np.shape(getattr(self, name)) for name in CHANNELS}
        if len(set(sizes.values())) != 1 or len(next(iter(sizes.values()))) != 1:
            raise ParameterError(f"a motion's displacement, velocity and acceleration must be histories of one "
                                 f"length, got shapes {sizes}")

    @classmethod
    def from_displacement(cls, displacement_m: np.ndarray, dt_s: float) -> Motion:
        """A displacement history (e.g. a drive) as a motion: the velocity by central differences
        (``numpy.gradient``), the acceleration by second differences
        (:func:`acceleration_from_displacement`)."""
        d = np.asarray(displacement_m, dtype=float)
        return cls(dt_s, d, np.gradient(d, dt_s), acceleration_from_displacement(d, dt_s))

    @property
    def npts(self) -> int:
        """Number of samples."""
        return int(np.size(self.acceleration_m_s2))

    @property
    def duration_s(self) -> float:
        """Time spanned by the samples, ``(npts - 1) * dt_s``, s."""
        return (self.npts - 1) * self.dt_s

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, s, starting at :attr:`t0_s`."""
        return self.t0_s + self.dt_s * np.arange(self.npts)

    @property
    def peak_displacement_m(self) -> float:
        """Peak |displacement|, m (for a reference, the stroke the table needs one way)."""
        return float(np.max(np.abs(self.displacement_m)))

    @property
    def peak_velocity_m_s(self) -> float:
        """Peak |velocity|, m/s."""
        return float(np.max(np.abs(self.velocity_m_s)))

    @property
    def peak_acceleration_m_s2(self) -> float:
        """Peak |acceleration|, m/s²."""
        return float(np.max(np.abs(self.acceleration_m_s2)))

    def channels(self) -> dict[str, np.ndarray]:
        """The channels a controller may read as its reference (:data:`CHANNELS`: m, m/s, m/s²), exact and
        consistent with each other."""
        return {name: getattr(self, name) for name in CHANNELS}

    def scaled(self, factor: float) -> Motion:
        """The motion times ``factor`` (every channel), as a plain :class:`Motion` on the same grid."""
        return Motion(self.dt_s, factor * np.asarray(self.displacement_m, dtype=float),
                      factor * np.asarray(self.velocity_m_s, dtype=float),
                      factor * np.asarray(self.acceleration_m_s2, dtype=float), self.t0_s)


def integrate(acc: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and displacement of an acceleration linear between samples.

    Starting at rest (``v[0] = d[0] = 0``)::

        v[k+1] = v[k] + dt (a[k] + a[k+1]) / 2
        d[k+1] = d[k] + dt v[k] + dt² (2 a[k] + a[k+1]) / 6

    exact for piecewise-linear acceleration (the trapezoidal rule for v, and
    the exact integral of the resulting piecewise-quadratic v for d).

    Parameters
    ----------
    acc : array_like
        Acceleration, m/s².
    dt_s : float
        Time step, s.

    Returns
    -------
    velocity_m_s, displacement_m : numpy.ndarray
    """
    a = np.asarray(acc, dtype=float)
    vel = np.zeros_like(a)
    disp = np.zeros_like(a)
    if a.size < 2:
        return vel, disp
    vel[1:] = np.cumsum(0.5 * dt_s * (a[:-1] + a[1:]))
    disp[1:] = np.cumsum(dt_s * vel[:-1] + dt_s**2 / 6.0 * (2.0 * a[:-1] + a[1:]))
    return vel, disp


def acceleration_from_displacement(displacement_m: np.ndarray, dt_s: float) -> np.ndarray:
    """Acceleration by the central second difference ``(d[k+1] - 2 d[k] + d[k-1]) / dt²``, m/s².

    The two end values repeat their neighbours'.
    """
    d = np.asarray(displacement_m, dtype=float)
    if d.ndim != 1 or d.size < 3:
        raise ParameterError(f"an acceleration by second differences needs at least 3 samples, got shape {d.shape}")
    acc = np.empty_like(d)
    acc[1:-1] = (d[2:] - 2.0 * d[1:-1] + d[:-2]) / dt_s**2
    acc[0], acc[-1] = acc[1], acc[-2]
    return acc
