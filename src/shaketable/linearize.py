"""Linearisation of the plant (paper eqs. 9-10) and the quantities derived from it.

``linearize`` evaluates the analytic Jacobian of the nonlinear model at any
operating point, giving ``ẋ = A x + B u``, ``y = C x`` (eq. 9-10) in
deviation variables. B's columns are the valve current (A) and the
centrifugal acceleration u_2 (m/s²); C picks the table displacement (m).

At rest (spool centred, ``x_v = 0``) the flow-pressure coefficient K_c is
zero and A reduces to the paper's eq. 9 with its sign slips resolved
(``docs/model.md``)::

        [ 0        1        0         0        0     ]
        [ ω²     -C_v/M    A/M        0        0     ]
    A = [ 0     -2AE/V   -2E K_c/V  2E K_q/V   0     ]
        [ 0        0        0         0        1     ]
        [ 0        0        0       -w_n²  -2ξ w_n   ]

The friction of eq. 2 is left out (sign() has no derivative at zero spool
velocity; the paper's eq. 9 leaves it out too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._jit import plain, python
from .errors import NumericalFailure, ParameterError
from .hydraulics import load_flow_gains, signed_sqrt
from .params import ShakerParameters
from .plants import INPUTS, build_plant
from .plants.base import C_DP, C_DT, C_KV, C_XLIM
from .similitude import angular_velocity, centrifugal_acceleration, rpm


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time linear model ``ẋ = A x + B u, y = C x + D u`` about an operating point.

    Attributes
    ----------
    A, B, C, D : ndarray
        State-space matrices (SI units; B columns ``[i, u2]``).
    states, inputs, outputs : tuple of str
        Names of the state, input and output variables.
    x0 : ndarray
        Operating-point state; ``u0`` the operating-point inputs ``[i, u2]``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray
    meta: dict = field(default_factory=dict)

    def to_control(self, inputs: tuple[str, ...] | None = None):
        """python-control ``StateSpace`` with the state, input and output names (units in ``states``' docs).

        ``inputs`` picks inputs by name (``("i",)`` for the valve current
        alone); default both, the valve current (A) and the centrifugal
        acceleration u_2 (m/s²).
        """
        import control

        names = self.inputs if inputs is None else tuple(inputs)
        unknown = [n for n in names if n not in self.inputs]
        if unknown:
            raise ParameterError(f"no input {unknown[0]!r}; the inputs are {', '.join(self.inputs)}")
        cols = [self.inputs.index(n) for n in names]
        return control.ss(self.A, self.B[:, cols], self.C, self.D[:, cols], states=list(self.states),
                          inputs=list(names), outputs=list(self.outputs), name="shaketable plant")


def rest_state(params: ShakerParameters, model: str = "rigid") -> tuple[np.ndarray, float]:
    """The plant's rest state at mid-stroke and its valve current (:meth:`PlantModel.equilibrium`).

    Raises
    ------
    ParameterError
        When it cannot be computed (possible only for values outside the
        parameters' ranges); SimulationError when the load is beyond the stall force.
    """
    with NumericalFailure(ParameterError, "the plant's rest state"):
        return build_plant(params, model).equilibrium()


def linearize(
    params: ShakerParameters,
    model: str = "rigid",
    state: np.ndarray | None = None,
    current_a: float | None = None,
    output: str = "y",
) -> LinearModel:
    """Linearise the nonlinear plant about an operating point (eqs. 9-10).

    Parameters
    ----------
    params : ShakerParameters
        The shaker; its g-level fixes u_2.
    model : str
        Plant model (a name of :data:`~shaketable.plants.PLANT_MODELS`).
    state : ndarray, optional
        Operating-point state. Default: the rest state at mid-stroke
        (:meth:`PlantModel.equilibrium`), spool centred, p_L holding the
        centrifugal load.
    current_a : float, optional
        Operating-point valve current, A. Default: the current of that rest state.
    output : {"y", "y_dot"}
        Output of C: table displacement (eq. 10) or velocity.

    Raises
    ------
    ParameterError
        For a non-finite operating point, or a given ``state`` the shaker
        cannot be in (:func:`check_operating_point`).
    """
    with NumericalFailure(ParameterError, "the plant model"):
        plant = build_plant(params, model)
    if state is None or current_a is None:
        x0, i0 = rest_state(params, model)
    if state is not None:
        x0 = np.asarray(state, dtype=float)
        if x0.shape != (plant.n_states,):
            raise ParameterError(f"state must have {plant.n_states} entries, got shape {x0.shape}")
    if current_a is not None:
        i0 = float(current_a)
    if not (np.all(np.isfinite(x0)) and math.isfinite(i0)):
        raise ParameterError(f"the operating point must be finite, got state {x0.tolist()} and current {i0} A")
    if state is not None:
        check_operating_point(params, x0)
    u0 = plant.inputs(i0)
    with NumericalFailure(ParameterError, "the linear model"):
        a, b = plant.jacobian(x0, u0, v_reg=None)
    c = np.zeros((1, plant.n_states))
    c[0, plant.state_names.index(output)] = 1.0
    d = np.zeros((1, 2))
    return LinearModel(a, b, c, d, plant.state_names, INPUTS, (output,), x0, u0,
                       {"model": model, "g_level": params.centrifuge.g_level})


def check_operating_point(params: ShakerParameters, state: np.ndarray) -> None:
    """Refuse an operating point the shaker cannot be in.

    The table within the half stroke, the spool within its port limit, the
    load pressure below the available drop ``p_s - p_t`` (the chambers hold
    pressures between tank and supply) and the table velocity within the
    no-load velocity of the fully open valve (:func:`no_load_flow` / A).

    Raises
    ------
    ParameterError
        Naming the state, its value and the limit.
    """
    a, v, s = params.actuator, params.valve, params.supply
    limits = (
        ("y", 0, a.stroke / 2.0, "m, the half stroke"),
        ("y_dot", 1, no_load_flow(params) / a.piston_area, "m/s, the no-load velocity of the open valve"),
        ("p_L", 2, s.supply_pressure - s.tank_pressure, "Pa, the available drop p_s - p_t"),
        ("x_v", 3, v.spool_limit, "(normalised), the spool's port limit"),
    )
    for name, index, limit, what in limits:
        if abs(state[index]) > limit:
            raise ParameterError(f"operating point: |{name}| = {abs(state[index]):.4g} is beyond {limit:.4g} {what}")


def hydraulic_natural_frequency_hz(params: ShakerParameters) -> float:
    """Oil-column resonance of the rigid payload, Hz: ``√(2 A² E / (V M)) / 2π``.

    V is the volume of one chamber (``V_t = 2V`` in Merritt's ``√(4 E A² / (V_t M))``).
    """
    a = params.actuator
    return math.sqrt(2.0 * a.piston_area**2 * a.bulk_modulus / (a.chamber_volume * params.moving_mass)) / (2 * math.pi)


def velocity_gain(params: ShakerParameters) -> float:
    """Ideal low-frequency velocity per valve current, (m/s)/A: ``K_q / (A i_max)`` at zero load."""
    c = build_plant(params).coeffs
    k_q = c[C_KV] * python(signed_sqrt)(c[C_DP], c[C_DT])  # one call: plain Python, nothing compiled
    return k_q / (params.actuator.piston_area * params.valve.rated_current)


def open_loop_bandwidth_hz(params: ShakerParameters, model: str = "rigid") -> float:
    """Small-signal open-loop bandwidth, valve current → table velocity, Hz.

    The −3 dB frequency: the lowest frequency at which ``|G(jω)|`` falls below
    ``1/√2`` of the level the response has at low frequency, where the valve
    is a pure flow source: ``K_q / (A i_max)`` with the flow gain K_q at the
    operating point (at a g-level the load pressure holding the centrifugal
    load lowers K_q below its zero-load value of :func:`velocity_gain`).
    Evaluated on the linearisation at rest, from 1 Hz to
    ~3 kHz, widened to two decades beyond the slowest and the fastest mode
    of the model. Below a slow unstable or leakage mode the response may
    start under that level: the bandwidth is then where it falls below it
    after having reached it. ``inf`` if it never falls that low, ``nan`` if
    it never reaches it.
    """
    lin = linearize(params, model, output="y_dot")
    mode_hz = np.abs(np.linalg.eigvals(lin.A)) / (2 * np.pi)
    mode_hz = mode_hz[mode_hz > 0.0]
    lo = min(0.0, math.log10(0.01 * mode_hz.min())) if mode_hz.size else 0.0
    hi = max(3.5, math.log10(100.0 * mode_hz.max())) if mode_hz.size else 3.5
    f = np.logspace(lo, hi, int(math.ceil(860 * (hi - lo))))
    # |C (jωI - A)⁻¹ b| for the current's column b (D = 0), as python-control evaluates it without slycot; numpy alone
    # keeps `shaketable params` from loading python-control and matplotlib
    eye, b = np.eye(lin.A.shape[0]), lin.B[:, lin.inputs.index("i")]
    mag = np.abs([lin.C[0] @ np.linalg.solve(s * eye - lin.A, b) for s in 2j * np.pi * f])
    c = build_plant(params, model).coeffs
    k_q, _ = plain(load_flow_gains)(lin.x0[3], lin.x0[2], c[C_KV], c[C_XLIM], c[C_DP], c[C_DT])
    level = k_q / (params.actuator.piston_area * params.valve.rated_current) / math.sqrt(2.0)
    above = np.flatnonzero(mag >= level)
    if above.size == 0:
        return float("nan")
    below = np.flatnonzero(mag[above[0]:] < level)
    if below.size == 0:
        return float("inf")
    j = above[0] + below[0]
    # Interpolate the crossing in log-frequency.
    t = (mag[j - 1] - level) / (mag[j - 1] - mag[j])
    return float(10 ** (math.log10(f[j - 1]) + t * (math.log10(f[j]) - math.log10(f[j - 1]))))


def no_load_flow(params: ShakerParameters) -> float:
    """Flow at full port opening and zero load, m³/s: rated flow scaled by √(drop available / rated drop)."""
    v, s = params.valve, params.supply
    return v.rated_flow * math.sqrt((s.supply_pressure - s.tank_pressure) / v.rated_pressure_drop) * v.spool_limit


def derived_quantities(params: ShakerParameters) -> dict[str, float]:
    """Quantities a lab engineer sizes a shaker with, all SI (names carry the unit).

    Raises
    ------
    ParameterError
        When one of them cannot be computed or is not finite (possible only
        for values outside the parameters' ranges).
    """
    with NumericalFailure(ParameterError, "derived quantities"):
        quantities = _derived(params)
    odd = [name for name, value in quantities.items() if not math.isfinite(value)]
    if odd:
        raise ParameterError(f"derived quantities: {odd[0]} is {quantities[odd[0]]} for these parameters "
                             "(a value far outside its range?)")
    return quantities


def _derived(params: ShakerParameters) -> dict[str, float]:
    a, s, box, cf = params.actuator, params.supply, params.laminar_box, params.centrifuge
    dp = s.supply_pressure - s.tank_pressure
    q_max = no_load_flow(params)
    omega = angular_velocity(cf.g_level, cf.radius)
    static = params.moving_mass * centrifugal_acceleration(cf.g_level) * (1.0 if cf.axis == "radial" else 0.0)
    return {
        "open_loop_bandwidth_hz": open_loop_bandwidth_hz(params),
        "hydraulic_natural_frequency_hz": hydraulic_natural_frequency_hz(params),
        "valve_natural_frequency_hz": params.valve.natural_frequency,
        "max_velocity_m_s": q_max / a.piston_area,
        "max_force_n": a.piston_area * dp,
        "no_load_flow_m3_s": q_max,
        "velocity_gain_m_s_per_a": velocity_gain(params),
        "moving_mass_kg": params.moving_mass,
        "centrifugal_acceleration_m_s2": centrifugal_acceleration(cf.g_level),
        "angular_velocity_rad_s": omega,
        "speed_rpm": rpm(omega),
        "static_load_n": static,
        "negative_stiffness_n_m": params.moving_mass * omega**2,
        "plate_stiffness_n_m": box.shear_stiffness,
        "layer_mass_kg": box.layer_mass,
        "soil_column_frequency_hz": box.first_mode_frequency,
        "half_stroke_m": a.stroke / 2.0,
    }
