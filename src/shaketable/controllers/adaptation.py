"""Adaptive feedforward gain: the controller learns the valve's real flow gain during the test.

A feedforward that inverts the design model (:func:`~shaketable.controllers.three_variable.inverse_feedforward`)
is only as good as the model's gain: a valve delivering 10 % less than rated
(wear, a supply drop; the realistic bench of :mod:`shaketable.bench`) leaves
10 % of the motion to the feedback, which on a centrifuge shaker is a loop of
a few hertz (its gain is bounded by the oil column of the softest, heaviest
machine it must stay stable on) and corrects little of it at the record's
frequencies. A lab calibrates that gain by hand; :class:`FeedforwardAdaptation`
does it on line, as the adaptive schemes of shaking-table control do
(Stoten & Gómez 2001's minimal control synthesis, MTS's adaptive inverse
control), with the simplest law that works: a normalised LMS on one scalar,
the gain ``θ`` on the feedforward's share of the command::

    u = u_fb + θ u_ff,    θ ← θ + (T_s / τ) e r / (P_r + ε),    P_r ← P_r + (T_s / τ) (r² − P_r)

with ``e = r − y`` the displacement error, ``r`` the displacement reference
(the motion the feedforward is made to produce) and ``P_r`` its running
power, started at the record's mean square (the record is known before the
test; started at 0, the first steps would divide by almost nothing). The error a gain ``g`` of the real valve leaves is ``e ≈ S (1 − g θ) r``,
with ``S`` the feedback's sensitivity, whose real part is positive at the
record's frequencies for a loop of positive phase margin: the average of
``e r`` drives ``θ`` to ``1/g`` with the time constant ``τ / (g Re S)``.
Noise, friction and the rest of the error are uncorrelated with ``r`` and
average out. ``θ`` starts at 1 (the design model) and stays within
``[theta_min, theta_max]`` (a valve off by more than that is a fault to
report, not to adapt to); the history column ``feedforward_gain`` of every
run shows it.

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
class FeedforwardAdaptation:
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
    """

    feedforward_inputs: tuple[int, int]
    reference_input: int
    measured_input: int
    time_constant_s: float
    theta_min: float = 0.5
    theta_max: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "feedforward_inputs", tuple(int(i) for i in self.feedforward_inputs))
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
        if hi > p or self.reference_input >= p or not p <= self.measured_input < n:
            raise DesignError(f"{controller.name}: the feedforward adaptation's inputs do not fit the controller's "
                              f"{p} reference and {n - p} measured channels")
        if controller.references[self.reference_input] != "displacement_m" or \
                controller.measurements[self.measured_input - p] != "displacement_m":
            raise DesignError(f"{controller.name}: the feedforward adaptation needs the displacement reference and "
                              "the measured displacement")
        if np.any(np.asarray(controller.B)[:, lo:hi] != 0.0):
            raise DesignError(f"{controller.name}: the adapted feedforward inputs must not feed the controller's states")

    def as_array(self, sample_time_s: float, initial_power_m2: float) -> np.ndarray:
        """``[start, stop, ref, meas, T_s/τ, ε, θ_min, θ_max, P_r(0)]`` for the compiled loop."""
        lo, hi = self.feedforward_inputs
        return np.array([lo, hi, self.reference_input, self.measured_input, sample_time_s / self.time_constant_s,
                         POWER_FLOOR_M2, self.theta_min, self.theta_max, initial_power_m2], dtype=float)

    def as_dict(self) -> dict:
        """Plain dict for the JSON export."""
        return {**asdict(self), "feedforward_inputs": list(self.feedforward_inputs)}
