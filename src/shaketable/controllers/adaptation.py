"""Adaptive feedforward gain: the controller learns the valve's real flow gain during the test.

A feedforward that inverts the design model (:func:`~shaketable.controllers.three_variable.preview_inverse`)
is only as good as the model's gain: a valve delivering 10 % less than rated
(wear, a supply drop; the realistic bench of :mod:`shaketable.machine`) leaves
10 % of the motion to the feedback, which on a centrifuge shaker is a loop of
a few hertz (its gain is bounded by the oil column of the softest, heaviest
machine it must stay stable on) and corrects little of it at the record's
frequencies. A lab calibrates that gain by hand; :class:`ReferenceGainAdaptation`
does it on line, as the adaptive schemes of shaking-table control do
(Stoten & Gómez 2001's minimal control synthesis, MTS's adaptive inverse
control), with the simplest law that works: a normalised LMS on one scalar,
the gain ``θ`` on the feedforward's share of the command::

    u = u_fb + θ u_ff,    θ ← θ + (T_s / τ) e φ / (P_φ + ε),    P_φ ← P_φ + (T_s / τ) (φ² − P_φ)

with ``e = r − y`` the displacement error, ``φ = Ŝ r`` the displacement
reference ``r`` (the motion the feedforward is made to produce) filtered by
an estimate ``Ŝ`` of the feedback's sensitivity, and ``P_φ`` its running
power, started at the record's mean square of ``r`` (the record is known
before the test; started at 0, the first steps would divide by almost
nothing). The error a gain ``g`` of the real valve leaves is
``e ≈ S (1 − g θ) r``, so the average of ``e φ`` is
``Σ Re(S Ŝ*) (1 − g θ) |r|²``: it drives ``θ`` to ``1/g`` at every frequency
where ``Ŝ`` is within 90° of ``S`` ("filtered-x" LMS). The filter matters:
with integral action ``S ≈ s²/(s² + ω_c s + ω_c ω_i)`` has a phase near 180°
below ``√(ω_c ω_i)``, where ``φ = r`` would drive ``θ`` the wrong way. The
designs give ``Ŝ`` as a biquad (``regressor``: ``b0, b1, b2, a1, a2`` of
``(b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²)``; default 1). Noise, friction
and the rest of the error are uncorrelated with ``r`` and average out. ``θ``
starts at 1 (the design model) and stays within ``[theta_min, theta_max]`` (a
valve off by more than that is a fault to report, not to adapt to); the
history column ``feedforward_gain`` of every run shows it.

The linear analysis (margins, frequency responses) is that of ``θ = 1``: the
adaptation is slow (τ ≫ the loop's time constants) and acts outside the
feedback loop, on the feedforward only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import DesignError

#: Floor of the reference power in the normalisation, m² ((1 µm)²: the displacement noise's order).
POWER_FLOOR_M2 = 1e-12


@dataclass(frozen=True)
class ReferenceGainAdaptation:
    """The adaptation of the module docstring, as the compiled loop applies it.

    Attributes
    ----------
    feedforward_inputs : (int, int)
        Controller inputs ``[start, stop)`` whose D-matrix terms are the feedforward ``u_ff``
        (they must not feed the controller's states).
    reference_input, measured_input : int
        Controller inputs of the displacement reference and the measured displacement.
    time_constant_s : float
        τ of the law, s.
    theta_min, theta_max : float
        Bounds of θ.
    regressor : tuple of 5 floats
        ``(b0, b1, b2, a1, a2)``: the biquad ``Ŝ`` filtering the reference into the regressor (default 1).
    """

    feedforward_inputs: tuple[int, int]
    reference_input: int
    measured_input: int
    time_constant_s: float
    theta_min: float = 0.5
    theta_max: float = 2.0
    regressor: tuple[float, float, float, float, float] = (1.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "feedforward_inputs", tuple(int(i) for i in self.feedforward_inputs))
        object.__setattr__(self, "regressor", tuple(float(c) for c in self.regressor))
        if len(self.regressor) != 5 or not all(math.isfinite(c) for c in self.regressor) or \
                np.any(np.abs(np.roots([1.0, self.regressor[3], self.regressor[4]])) >= 1.0):
            raise DesignError(f"feedforward adaptation: regressor must be a stable biquad (b0, b1, b2, a1, a2), "
                              f"got {self.regressor}")
        lo, hi = self.feedforward_inputs
        if not 0 <= lo < hi:
            raise DesignError(f"feedforward adaptation: feedforward_inputs must be [start, stop) with "
                              f"0 <= start < stop, got {self.feedforward_inputs}")
        if not (math.isfinite(self.time_constant_s) and self.time_constant_s > 0.0):
            raise DesignError(f"feedforward adaptation: time_constant_s must be > 0 s, got {self.time_constant_s!r}")
        if not 0.0 < self.theta_min <= 1.0 <= self.theta_max:
            raise DesignError(f"feedforward adaptation: need 0 < theta_min <= 1 <= theta_max, got "
                              f"{self.theta_min!r}, {self.theta_max!r}")

    def check(self, controller) -> None:
        """Raise :class:`DesignError` if the inputs named do not fit ``controller`` (a DiscreteController)."""
        lo, hi = self.feedforward_inputs
        n = controller.n_inputs
        p = len(controller.references)
        if hi > p or not 0 <= self.reference_input < p or not p <= self.measured_input < n:
            raise DesignError(f"{controller.name}: the feedforward adaptation's inputs do not fit the controller's "
                              f"{p} reference and {n - p} measured channels")
        if controller.references[self.reference_input] != "displacement_m" or \
                controller.measurements[self.measured_input - p] != "displacement_m":
            raise DesignError(f"{controller.name}: the feedforward adaptation needs the displacement reference and "
                              "the measured displacement")
        if np.any(np.asarray(controller.B)[:, lo:hi] != 0.0):
            raise DesignError(f"{controller.name}: the adapted feedforward inputs must not feed the controller's states")

    def as_array(self, sample_time_s: float, initial_power_m2: float) -> np.ndarray:
        """``[start, stop, ref, meas, T_s/τ, ε, θ_min, θ_max, P(0), b0, b1, b2, a1, a2]`` for the compiled loop."""
        lo, hi = self.feedforward_inputs
        return np.array([lo, hi, self.reference_input, self.measured_input, sample_time_s / self.time_constant_s,
                         POWER_FLOOR_M2, self.theta_min, self.theta_max, initial_power_m2, *self.regressor],
                        dtype=float)

    def as_dict(self) -> dict:
        """Plain dict for the JSON export."""
        return {**asdict(self), "feedforward_inputs": list(self.feedforward_inputs), "regressor": list(self.regressor)}


def sensitivity_biquad(crossover_rad_s: float, integral_rad_s: float,
                       sample_time_s: float) -> tuple[float, float, float, float, float]:
    """Tustin biquad of ``Ŝ(s) = s²/(s² + ω_c s + ω_c ω_i)`` (``s/(s + ω_c)`` when ``ω_i = 0``): a loop
    ``K_p (1 + ω_i/s)`` on ``K_v/s``; ``(b_0, b_1, b_2, a_1, a_2)`` over ``a_0``."""
    from scipy.signal import bilinear

    wc, wi = crossover_rad_s, integral_rad_s
    num, den = ([1.0, 0.0, 0.0], [1.0, wc, wc * wi]) if wi > 0.0 else ([1.0, 0.0], [1.0, wc])
    b, a = bilinear(num, den, fs=1.0 / sample_time_s)
    b, a = np.pad(b, (0, 3 - b.size)), np.pad(a, (0, 3 - a.size))
    return (float(b[0] / a[0]), float(b[1] / a[0]), float(b[2] / a[0]), float(a[1] / a[0]), float(a[2] / a[0]))
