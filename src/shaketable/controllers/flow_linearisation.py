"""Flow linearisation: the controller's command corrected for the load pressure (eq. 3 inverted).

The servo-valve's load flow (eq. 3) is ``Q_L = k_v x_v S(p_s − p_t ∓ p_L)``:
at a given opening it falls with the load pressure on the side it opens
against. The linear design model (eqs. 9-10) replaces it by its mean
small-signal gain at rest, ``k_v (S(Δp − p_L0) + S(Δp + p_L0))/2``
(:func:`~shaketable.hydraulics.load_flow_gains`). On the centrifuge the rest
pressure ``p_L0`` holds the payload against the centrifugal field and grows
with the g-level (−4.4 MPa at 10 g, −8.8 MPa at 20 g on the default shaker,
21 MPa supply), so the real valve delivers ±11 % (10 g) to ±22 % (20 g) of
the model's flow depending on the direction, and the pressure swings of the
motion itself (a few MPa) add to it: a tracking error no linear feedback of a
few hertz removes.

:class:`FlowLinearisation` removes it at the source, as hydraulic motion
controllers do (Merritt 1967, §5.2 and §8; the flow part of the feedback
linearisation the paper tried, section 4): the linear controller's output is
read as a demanded flow, and the current sent to the valve is that output
times :func:`~shaketable.hydraulics.flow_linearising_gain` of the measured
load pressure, which makes the valve the linear flow source of the model.
The load-pressure transducer is tared at rest (:mod:`shaketable.simulate`),
so the controller adds the design model's rest pressure back; a machine
whose rest pressure differs (a heavier payload) is compensated at the
model's, not its own, which the realistic bench exercises.

The correction is the identity about rest for small signals in the sense of
the linear analysis: the compensated valve has the model's mean gain in both
directions, so margins and frequency responses computed on the linear model
(:mod:`~shaketable.controllers.analysis`) describe the compensated loop.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from ..errors import DesignError
from ..params import ShakerParameters

#: Largest factor on the command (a drop left of 1/16 of the mean: the valve cannot deliver more).
MAX_GAIN = 4.0


@dataclass(frozen=True)
class FlowLinearisation:
    """The command correction of the module docstring, as the compiled loop applies it.

    Attributes
    ----------
    channel : int
        Index of ``load_pressure_pa`` among the controller's measurements.
    rest_pressure_pa : float
        Load pressure of the design model at rest, Pa (added to the tared measurement).
    drop_pa : float
        Available drop ``p_s − p_t``, Pa.
    laminar_pa : float
        Laminar transition drop of the orifice (:func:`~shaketable.hydraulics.signed_sqrt`), Pa.
    mean_root_pa05 : float
        ``(S(Δp − p_L0) + S(Δp + p_L0)) / 2``, Pa^½: the design model's flow per unit opening over ``k_v``.
    max_gain : float
        Largest factor on the command (:data:`MAX_GAIN`).
    """

    channel: int
    rest_pressure_pa: float
    drop_pa: float
    laminar_pa: float
    mean_root_pa05: float
    max_gain: float = MAX_GAIN

    def __post_init__(self) -> None:
        for name in ("drop_pa", "mean_root_pa05", "max_gain"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise DesignError(f"flow linearisation: {name} must be a positive number, got {v!r}")
        if self.max_gain < 1.0:
            raise DesignError(f"flow linearisation: max_gain must be >= 1, got {self.max_gain!r}")

    def gain(self, command_a: npt.ArrayLike, measured_pa: npt.ArrayLike) -> np.ndarray:
        """Factor on each command given the tared load-pressure measurement (Pa), elementwise."""
        from ..hydraulics import flow_linearising_gain

        c, p = np.broadcast_arrays(np.asarray(command_a, dtype=float), np.asarray(measured_pa, dtype=float))
        return np.array([flow_linearising_gain(i, q + self.rest_pressure_pa, self.drop_pa, self.laminar_pa,
                                               self.mean_root_pa05, self.max_gain) for i, q in zip(c.ravel(), p.ravel())],
                        dtype=float).reshape(c.shape)

    def as_array(self) -> np.ndarray:
        """``[channel, p_L0, Δp, d_t, s_ref, max_gain]`` for the compiled loop."""
        return np.array([self.channel, self.rest_pressure_pa, self.drop_pa, self.laminar_pa, self.mean_root_pa05,
                         self.max_gain], dtype=float)

    def as_dict(self) -> dict:
        """Plain dict for the JSON export."""
        return asdict(self)


def flow_linearisation(params: ShakerParameters, measurements: tuple[str, ...]) -> FlowLinearisation:
    """The flow linearisation of the design model ``params`` at its g-level, for a controller measuring ``measurements``.

    Raises
    ------
    DesignError
        If the controller does not measure ``load_pressure_pa``.
    """
    from .._jit import python
    from ..hydraulics import signed_sqrt
    from ..linearize import linearize

    if "load_pressure_pa" not in measurements:
        raise DesignError("flow linearisation needs the load pressure among the controller's measurements")
    p0 = float(linearize(params, "rigid").x0[2])
    s = params.supply
    dp = s.supply_pressure - s.tank_pressure
    d_t = params.valve.laminar_transition_pressure
    root = python(signed_sqrt)  # two calls: plain Python, nothing compiled
    mean = 0.5 * (root(dp - p0, d_t) + root(dp + p0, d_t))
    return FlowLinearisation(measurements.index("load_pressure_pa"), p0, dp, d_t, float(mean))
