"""The parameters an identification fits, as one normalised vector.

:data:`FITTED` are the physical parameters a test's valve current and table
response can tell apart (issue 24): the valve's natural frequency and
damping and its rated flow (eq. 2-3), the effective bulk modulus of the oil
(eq. 5; the chamber volume stays as given: only their ratio shows), the
moving mass (eq. 7: every moving mass scaled by one factor, as
:class:`shaketable.machine.Bench` scales it, so the box keeps its own modes),
the viscous friction, the cross-port leakage and the valve friction of eq. 2.

A parameter that must be > 0 is fitted in the log of its ratio to its start
(``θ = ln(v / v₀)``), one that may be 0 linearly on a typical scale of its
own (``θ = v / s``), so that every component of θ is of order 1 and a step
of the fit means the same for each.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..machine import Bench
from ..params import ShakerParameters, parameter_ranges, replace_parameters

#: Pseudo-key of the moving mass (factor on every moving mass, :class:`~shaketable.machine.Bench`), kg.
MOVING_MASS = "moving_mass"
#: The fitted parameters, in the order of θ: TOML key (or :data:`MOVING_MASS`) → (scale kind, typical scale SI).
FITTED = {
    "valve.natural_frequency": ("log", None),
    "valve.damping_ratio": ("log", None),
    "valve.rated_flow": ("log", None),
    "actuator.bulk_modulus": ("log", None),
    MOVING_MASS: ("log", None),
    "actuator.viscous_friction": ("linear", 2000.0),
    "actuator.leakage_coefficient": ("linear", 1e-12),
    "valve.friction_per_acceleration": ("linear", 5e-4),
}
#: Parameters the frequency-response stage (:mod:`.frf`) leaves as they start: the valve friction has no linear
#: response; the viscous friction and the leakage are the damping of the oil column, which the spool's stick-slip
#: (its describing function's lag) mimics at a test's level, so their linear estimates are off by factors and a
#: start there sends the time-domain fit astray.
LEFT_BY_FRF = frozenset({"valve.friction_per_acceleration", "actuator.viscous_friction",
                         "actuator.leakage_coefficient"})
#: Widest ratio to the start a log-scaled parameter may reach in a fit (the physical range may be narrower).
LOG_SPAN = 2.5
#: Units of the fitted quantities (SI) for reports.
UNITS = {"valve.natural_frequency": "Hz", "valve.damping_ratio": "1", "valve.rated_flow": "m^3/s",
         "actuator.bulk_modulus": "Pa", MOVING_MASS: "kg", "actuator.viscous_friction": "N*s/m",
         "actuator.leakage_coefficient": "m^3/(s*Pa)", "valve.friction_per_acceleration": "s^2/m"}


def value_of(params: ShakerParameters, key: str) -> float:
    """The SI value of a fitted parameter in ``params``."""
    if key == MOVING_MASS:
        return params.moving_mass
    section, _, name = key.partition(".")
    return float(getattr(getattr(params, section), name))


@dataclass(frozen=True, eq=False)
class ParameterSpace:
    """The free parameters of a fit around a base parameter set, and the map θ → parameter set.

    Attributes
    ----------
    base : ShakerParameters
        The parameter set the fit starts from; what is not fitted keeps its values.
    model : str
        The plant model fitted (a name of :data:`shaketable.plants.PLANT_MODELS`).
    keys : tuple of str
        The fitted keys (of :data:`FITTED`), θ's order.
    """

    base: ShakerParameters
    model: str
    keys: tuple[str, ...]

    @classmethod
    def around(cls, base: ShakerParameters, model: str, friction: bool = True) -> ParameterSpace:
        """Every parameter of :data:`FITTED`; the valve friction only if it acts (``friction`` and g > 0)."""
        keys = tuple(k for k in FITTED if friction and base.centrifuge.g_level > 0.0
                     or k != "valve.friction_per_acceleration")
        return cls(base, model, keys)

    @property
    def left_by_frf(self) -> frozenset[str]:
        """The keys the frequency-response stage leaves as they start (:data:`LEFT_BY_FRF`)."""
        return LEFT_BY_FRF

    def _scale(self, key: str) -> float:
        kind, typical = FITTED[key]
        if kind == "log":
            return value_of(self.base, key)
        assert typical is not None  # every linear parameter has its typical size
        return max(typical, value_of(self.base, key))

    @property
    def start(self) -> np.ndarray:
        """θ of the base set."""
        return np.array([0.0 if FITTED[k][0] == "log" else value_of(self.base, k) / self._scale(k)
                         for k in self.keys])  # the log-ratios are 0 at the base, θ_ξ included

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of θ: the keys' physical ranges (:func:`shaketable.params.parameter_ranges`),
        a log-scaled one within ``1/LOG_SPAN`` to ``LOG_SPAN`` times its start. The damping ratio's exponent is
        θ_ξ + θ_fn (:meth:`_exponent`): θ_ξ's bounds keep it in its range at every θ_fn within its own, so that no
        θ within the bounds is outside a parameter file's ranges."""
        ranges = parameter_ranges()
        lo, hi = [], []
        for k in self.keys:
            scale = self._scale(k)
            if FITTED[k][0] == "log":
                r_lo, r_hi = ((0.0, math.inf) if k == MOVING_MASS else ranges[k][:2])
                lo.append(max(-math.log(LOG_SPAN), math.log(max(r_lo, 1e-300) / scale)))
                hi.append(min(math.log(LOG_SPAN), math.log(r_hi / scale)))
            else:
                lo.append(0.0)
                hi.append(ranges[k][1] / scale)
        if "valve.damping_ratio" in self.keys and "valve.natural_frequency" in self.keys:
            j, f = self.keys.index("valve.damping_ratio"), self.keys.index("valve.natural_frequency")
            r_lo, r_hi = ranges["valve.damping_ratio"][:2]
            scale = self._scale("valve.damping_ratio")
            lo[j] = max(-math.log(LOG_SPAN), math.log(r_lo / scale) - lo[f])
            hi[j] = min(math.log(LOG_SPAN), math.log(r_hi / scale) - hi[f])
        return np.array(lo), np.array(hi)

    def _exponent(self, theta: np.ndarray, j: int) -> float:
        """The log-ratio of key j: the damping ratio's is θ_ξ + θ_fn (θ_ξ is the ratio ξ/f_n: the valve's phase lag
        at low frequency, ``2ξω/ω_n``, which the data tell much better than ξ and f_n apart)."""
        if self.keys[j] == "valve.damping_ratio" and "valve.natural_frequency" in self.keys:
            return float(theta[j] + theta[self.keys.index("valve.natural_frequency")])
        return float(theta[j])

    def values(self, theta: np.ndarray) -> dict[str, float]:
        """The SI value of each fitted key at θ."""
        out = {}
        for j, k in enumerate(self.keys):
            scale = self._scale(k)
            out[k] = scale * math.exp(self._exponent(theta, j)) if FITTED[k][0] == "log" else scale * float(theta[j])
        return out

    def derivative(self, theta: np.ndarray) -> np.ndarray:
        """d value / d θ (SI per unit of θ; row: key, column: θ's component), to carry θ's covariance to the
        values."""
        values = self.values(theta)
        d = np.zeros((theta.size, theta.size))
        for j, k in enumerate(self.keys):
            if FITTED[k][0] == "linear":
                d[j, j] = self._scale(k)
                continue
            d[j, j] = values[k]
            if k == "valve.damping_ratio" and "valve.natural_frequency" in self.keys:
                d[j, self.keys.index("valve.natural_frequency")] = values[k]
        return d

    def params(self, theta: np.ndarray, origin: str = "identification") -> ShakerParameters:
        """The parameter set at θ (checked as a parameter file is: ParameterError when it is not one)."""
        values = self.values(theta)
        mass = values.pop(MOVING_MASS, None)
        params = replace_parameters(self.base, values, origin)
        if mass is None or mass == self.base.moving_mass:
            return params
        return Bench(params=params, mass_factor=mass / self.base.moving_mass).machine(params)

    def with_base(self, base: ShakerParameters) -> ParameterSpace:
        """The same keys around another base set."""
        return dataclasses.replace(self, base=base)
