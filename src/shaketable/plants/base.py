"""What every plant model shares: the valve and oil column, the named outputs, the rest state.

A *plant model* is a payload on the same servo-valve (eq. 2), orifice
(eq. 3) and actuator (eqs. 4-5). Each lives in its own module of
:mod:`shaketable.plants` and provides a :class:`PlantDefinition`: how to pack
a parameter set into its coefficient vector, its state names, and its
compiled functions (right-hand side, Jacobian, output map and closed-loop
kernel). The first five states of every model are the table's ``[y, ẏ,
p_L, x_v, ẋ_v]``; further states are the payload's own.

Compiled functions take ``(x, u, c, out)``: state, inputs ``u = [i, u_2]``
(valve current in A, centrifugal acceleration in m/s²), the packed
coefficient vector and the array written. The *smooth* right-hand side
leaves out the valve friction, which the simulator applies exactly
(:func:`~shaketable.hydraulics.friction_velocity_step`), while
:meth:`PlantModel.rhs` adds the regularised friction for ODE solvers.

Named outputs (:data:`OUTPUTS`), what a sensor on the machine measures and
what the simulator records: table displacement (m), velocity (m/s) and
acceleration (m/s²), load pressure (Pa) and spool opening (normalised).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._jit import jit_inline, plain
from ..errors import SimulationError
from ..hydraulics import friction_regularized, friction_regularized_slope, load_flow, load_flow_gains
from ..params import ShakerParameters
from ..similitude import centrifugal_acceleration

# Packed coefficients shared by every model (valve, oil, centrifuge): index of each constant.
C_WN2 = 0  # w_n², 1/s²
C_2ZWN = 1  # 2 ξ w_n, 1/s
C_INV_IMAX = 2  # 1 / i_max, 1/A
C_KV = 3  # flow constant k_v, m³/(s Pa^½)
C_XLIM = 4  # port saturation, normalised
C_DP = 5  # p_s - p_t, Pa
C_DT = 6  # laminar transition drop, Pa
C_EH = 7  # 2E/V, Pa/m³
C_LEAK = 8  # leakage, m³/(s Pa)
C_AREA = 9  # piston area, m²
C_M1 = 10  # mass of the table body (rigid model: the whole moving mass M), kg
C_CV = 11  # viscous friction, N s/m
C_INV_R = 12  # 1 / radius, 1/m
C_AXIS = 13  # 1 radial, 0 circumferential
C_FRIC = 14  # friction per centrifugal acceleration (β / u_2), s²/m
C_STRIB = 15  # Stribeck excess c_s
C_VS = 16  # Stribeck velocity, 1/s
#: Number of shared coefficients; a model's own coefficients follow.
N_SHARED = 17

TABLE_STATES = ("y", "y_dot", "p_L", "x_v", "x_v_dot")
STATE_UNITS = {"y": "m", "y_dot": "m/s", "p_L": "Pa", "x_v": "1", "x_v_dot": "1/s"}
INPUTS = ("i", "u2")
INPUT_UNITS = {"i": "A", "u2": "m/s^2"}
#: Named outputs of every plant, in the order of the compiled output map.
OUTPUTS = ("displacement_m", "velocity_m_s", "acceleration_m_s2", "load_pressure_pa", "spool")

def state_kind(name: str) -> str:
    """The table state a state name is of: ``y_3`` -> ``y``, ``y_dot_3`` -> ``y_dot``, ``p_L`` -> ``p_L``."""
    return name.rsplit("_", 1)[0] if name[-1].isdigit() else name


#: Default regularisation velocity of sign() in eq. 2 for ODE solvers, normalised spool/s.
FRICTION_REGULARIZATION = 1e-3


@jit_inline
def valve_flow(x, c):
    """Load flow ``Q_L(x_v, p_L)`` of eq. 3 at the state, m³/s."""
    return load_flow(x[3], x[2], c[C_KV], c[C_XLIM], c[C_DP], c[C_DT])


@jit_inline
def spool_rows(x, u, c, out):
    """Rows of x_v and ẋ_v (eq. 2; friction left out)."""
    out[3] = x[4]
    out[4] = -c[C_WN2] * x[3] - c[C_2ZWN] * x[4] + c[C_WN2] * c[C_INV_IMAX] * u[0]


@jit_inline
def valve_and_oil(x, u, c, out):
    """Rows of p_L, x_v and ẋ_v (eqs. 2, 5; friction left out)."""
    out[2] = c[C_EH] * (valve_flow(x, c) - c[C_AREA] * x[1] - c[C_LEAK] * x[2])
    spool_rows(x, u, c, out)


@jit_inline
def valve_and_oil_jacobian(x, u, c, jac, jac_u):
    """Rows of p_L, x_v and ẋ_v of ∂f/∂x and ∂f/∂u."""
    k_q, k_c = load_flow_gains(x[3], x[2], c[C_KV], c[C_XLIM], c[C_DP], c[C_DT])
    jac[2, 1] = -c[C_EH] * c[C_AREA]
    jac[2, 2] = -c[C_EH] * (k_c + c[C_LEAK])
    jac[2, 3] = c[C_EH] * k_q
    jac[3, 4] = 1.0
    jac[4, 3] = -c[C_WN2]
    jac[4, 4] = -c[C_2ZWN]
    jac_u[4, 0] = c[C_WN2] * c[C_INV_IMAX]


@jit_inline
def table_outputs(x, dx, c, y):
    """The named outputs (:data:`OUTPUTS`) of a model whose first five states are the table's."""
    y[0] = x[0]
    y[1] = x[1]
    y[2] = dx[1]
    y[3] = x[2]
    y[4] = x[3]


def friction_magnitude_scale(u, c):
    """f0 = β w_n² of eq. 2 at centrifugal acceleration u_2 = u[1] (normalised spool/s²); plain Python (no kernel
    calls it)."""
    return c[C_FRIC] * u[1] * c[C_WN2]


def pack_shared(params: ShakerParameters, n_coeffs: int, friction: bool) -> np.ndarray:
    """A coefficient vector of length ``n_coeffs`` with the shared entries filled (see the ``C_*`` indices)."""
    v, s, a = params.valve, params.supply, params.actuator
    c = np.zeros(n_coeffs)
    wn = 2.0 * math.pi * v.natural_frequency
    c[C_WN2] = wn * wn
    c[C_2ZWN] = 2.0 * v.damping_ratio * wn
    c[C_INV_IMAX] = 1.0 / v.rated_current
    c[C_KV] = v.flow_coefficient
    c[C_XLIM] = v.spool_limit
    c[C_DP] = s.supply_pressure - s.tank_pressure
    c[C_DT] = v.laminar_transition_pressure
    c[C_EH] = 2.0 * a.bulk_modulus / a.chamber_volume
    c[C_LEAK] = a.leakage_coefficient
    c[C_AREA] = a.piston_area
    c[C_M1] = params.moving_mass
    c[C_CV] = a.viscous_friction
    c[C_INV_R] = 1.0 / params.centrifuge.radius
    c[C_AXIS] = 1.0 if params.centrifuge.axis == "radial" else 0.0
    c[C_FRIC] = v.friction_per_acceleration if friction else 0.0
    c[C_STRIB] = v.stribeck_ratio
    c[C_VS] = v.stribeck_velocity
    return c


def rigid_body_force(plant: PlantModel, displacement_m, velocity_m_s, acceleration_m_s2, dt_s: float) -> np.ndarray:
    """Piston force (N) that moves a rigid payload so: eq. 7 solved for ``A p_L``,
    ``M ÿ + C_v ẏ − M u_2 (a_ax + y/R)`` with ``M`` the whole moving mass (``dt_s`` unused)."""
    c, m = plant.coeffs, plant.params.moving_mass
    y = np.asarray(displacement_m, dtype=float)
    return (m * np.asarray(acceleration_m_s2, dtype=float) + c[C_CV] * np.asarray(velocity_m_s, dtype=float)
            - m * plant.u2 * (c[C_AXIS] + c[C_INV_R] * y))


@dataclass(frozen=True)
class PlantDefinition:
    """One plant model, as registered in :data:`shaketable.plants.PLANT_MODELS`.

    Attributes
    ----------
    name : str
        Registry key (``--model`` on the command line).
    summary : str
        One line for help texts.
    pack : callable
        ``pack(params, friction) -> (coeffs, state_names)``.
    rhs, jacobian, outputs, closed_loop : compiled functions
        Smooth right-hand side ``rhs(x, u, c, out)``; analytic Jacobian
        ``jacobian(x, u, c, jac, jac_u)``; output map ``outputs(x, dx, c, y)``
        writing :data:`OUTPUTS`; the closed-loop kernel of
        :mod:`shaketable.plants.kernel` compiled for this model. The
        :class:`PlantModel` runs the first three as plain Python for its
        rest state, Jacobian and outputs (:func:`shaketable._jit.plain`), compiled
        for an ODE solver's right-hand side.
    exact_part : callable, optional
        For a kernel that integrates a linear part of the model exactly
        (:mod:`shaketable.plants.exponential`): ``exact_part(plant)``, that
        part's n × n matrix in the model's states, left out when the substeps
        are chosen (:func:`shaketable.simulate.substeps_for`).
    kernel_setup : callable, optional
        ``kernel_setup(plant, x0, h) -> (coeffs, state)``: the coefficient
        vector and the initial state the kernel takes for a run from ``x0``
        in substeps of ``h`` s, when they are not ``plant.coeffs`` and ``x0``.
    actuator_force : callable
        The model's inverse dynamics, ``actuator_force(plant, displacement_m,
        velocity_m_s, acceleration_m_s2, dt_s) -> force_n``: the piston force
        ``A p_L`` (N) at every sample that makes the table move so (the
        capacity check, :mod:`shaketable.capacity`). None:
        :func:`rigid_body_force`, right for any rigid payload.
    spool_substeps : int, optional
        Spool sub-steps per substep when the valve friction acts, when the
        model's accelerations need the stick-slip events finer than
        :data:`shaketable.simulate.SPOOL_SUBSTEPS` (even).
    """

    name: str
    summary: str
    pack: Callable[[ShakerParameters, bool], tuple[np.ndarray, tuple[str, ...]]]
    rhs: Callable
    jacobian: Callable
    outputs: Callable
    closed_loop: Callable
    exact_part: Callable[[PlantModel], np.ndarray] | None = None
    kernel_setup: Callable[[PlantModel, np.ndarray, float], tuple[np.ndarray, np.ndarray]] | None = None
    actuator_force: Callable[..., np.ndarray] | None = None
    spool_substeps: int | None = None



@dataclass(frozen=True)
class PlantLimits:
    """The machine's hard limits: half stroke (m), valve current limit (A), available drop ``p_s − p_t`` (Pa)."""

    half_stroke_m: float
    current_limit_a: float
    pressure_drop_pa: float


@dataclass(frozen=True)
class PlantModel:
    """A nonlinear plant model ready to integrate; build it with :func:`shaketable.plants.build_plant`.

    ``coeffs`` is the packed coefficient vector the compiled functions read;
    the parameter set's g-level and the derived centrifugal acceleration
    ``u2`` (m/s²) are the operating condition.
    """

    definition: PlantDefinition
    params: ShakerParameters
    coeffs: np.ndarray
    state_names: tuple[str, ...]
    friction: bool

    @property
    def model(self) -> str:
        """Name of the plant model (registry key)."""
        return self.definition.name

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def u2(self) -> float:
        """Centrifugal acceleration u_2 = N g at the table, m/s² (eq. 1)."""
        return centrifugal_acceleration(self.params.centrifuge.g_level)

    @property
    def limits(self) -> PlantLimits:
        """Half stroke, current limit and available pressure drop of the machine."""
        p = self.params
        return PlantLimits(p.actuator.stroke / 2.0, p.valve.current_limit,
                           p.supply.supply_pressure - p.supply.tank_pressure)

    def actuator_force(self, displacement_m, velocity_m_s, acceleration_m_s2, dt_s: float) -> np.ndarray:
        """Piston force ``A p_L`` (N) that moves the table so, sample by sample (the model's inverse dynamics,
        :attr:`PlantDefinition.actuator_force`)."""
        inverse = self.definition.actuator_force or rigid_body_force
        return inverse(self, displacement_m, velocity_m_s, acceleration_m_s2, dt_s)

    def inputs(self, current_a: float) -> np.ndarray:
        """The input vector ``[i, u_2]`` for a valve current in A."""
        return np.array([current_a, self.u2])

    def rhs(self, t: float, x: np.ndarray, u: np.ndarray, v_reg: float = FRICTION_REGULARIZATION) -> np.ndarray:
        """dx/dt of the full model, with the friction of eq. 2 regularised by ``tanh(ẋ_v / v_reg)``.

        Compiled (an ODE solver calls it at every step; the few calls of :meth:`outputs`, :meth:`jacobian` and
        :meth:`equilibrium` run the same functions as plain Python, :func:`shaketable._jit.plain`).

        Parameters
        ----------
        t : float
            Time, s (the model is autonomous; kept for ODE-solver signatures).
        x : ndarray
            State vector (:attr:`state_names`).
        u : ndarray
            ``[i, u_2]``: valve current (A) and centrifugal acceleration (m/s²).
        v_reg : float
            Spool velocity (normalised/s) over which sign() is smoothed.
        """
        return self._rhs(self.definition.rhs, friction_regularized, x, u, v_reg)

    def _rhs(self, smooth: Callable, friction: Callable, x: np.ndarray, u: np.ndarray, v_reg: float) -> np.ndarray:
        """:meth:`rhs` by the smooth right-hand side ``smooth`` and the regularised friction law ``friction`` given
        (compiled or plain)."""
        out = np.empty(self.n_states)
        smooth(x, u, self.coeffs, out)
        if self.friction:
            c = self.coeffs
            out[4] -= friction(x[4], friction_magnitude_scale(u, c), c[C_STRIB], c[C_VS], v_reg)
        return out

    def outputs(self, x: np.ndarray, u: np.ndarray) -> dict[str, float]:
        """The named outputs (:data:`OUTPUTS`) at state ``x`` and input ``u`` (plain Python: a run's tare)."""
        y = np.empty(len(OUTPUTS))
        dx = self._rhs(plain(self.definition.rhs), plain(friction_regularized), x, u, FRICTION_REGULARIZATION)
        plain(self.definition.outputs)(x, dx, self.coeffs, y)
        return dict(zip(OUTPUTS, y.tolist()))

    def jacobian(self, x: np.ndarray, u: np.ndarray,
                 v_reg: float | None = FRICTION_REGULARIZATION) -> tuple[np.ndarray, np.ndarray]:
        """Analytic Jacobians (∂f/∂x, ∂f/∂u) of :meth:`rhs` at (x, u).

        With ``v_reg=None`` the friction is left out, as in the paper's eq. 9
        (sign() has no derivative at zero spool velocity). Plain Python (a design's few linearisations).
        """
        jac = np.zeros((self.n_states, self.n_states))
        jac_u = np.zeros((self.n_states, 2))
        plain(self.definition.jacobian)(x, u, self.coeffs, jac, jac_u)
        if self.friction and v_reg is not None:
            c = self.coeffs
            f0 = friction_magnitude_scale(u, c)
            jac[4, 4] -= plain(friction_regularized_slope)(x[4], f0, c[C_STRIB], c[C_VS], v_reg)
            jac_u[4, 1] -= c[C_FRIC] * c[C_WN2] * plain(friction_regularized)(x[4], 1.0, c[C_STRIB], c[C_VS], v_reg)
        return jac, jac_u

    def equilibrium(self, y0: float = 0.0) -> tuple[np.ndarray, float]:
        """Rest state at table position ``y0`` (m), and the valve current (A) that holds it.

        All velocities are zero; the load pressure balances the centrifugal
        load of the moving mass (``A p_L = -M (a_ax + y0/R) u_2`` for the rigid
        model), payload bodies (states ``y_<j>``) sit at their static
        deflection, and with leakage the spool stays open just enough to
        replace the leaking flow. Solved by Newton's method on the analytic
        Jacobian (friction left out: a spool at rest can stick anywhere in its
        friction band). The rows set to zero are those of every velocity state
        (``y_dot*``), of p_L and of ẋ_v; the unknowns are p_L, x_v, the payload
        positions and the current. Plain Python (a few Newton steps).

        Raises
        ------
        SimulationError
            If the load needs a load pressure at or beyond the available drop
            ``p_s - p_t`` (it exceeds the actuator's stall force), or Newton's
            method does not converge.
        """
        names = self.state_names
        rows = sorted([i for i, s in enumerate(names) if s.startswith("y_dot")] + [2, 4])
        unknown = [2, 3] + [i for i, s in enumerate(names) if s.startswith("y_") and not s.startswith("y_dot")]
        x = np.zeros(self.n_states)
        x[0] = y0
        u = self.inputs(0.0)
        out = np.empty(self.n_states)
        smooth = plain(self.definition.rhs)
        for _ in range(20):
            smooth(x, u, self.coeffs, out)
            jac, jac_u = self.jacobian(x, u, v_reg=None)
            a = np.column_stack([jac[np.ix_(rows, unknown)], jac_u[rows, 0]])
            step = np.linalg.solve(a, -out[rows])
            x[unknown] += step[:-1]
            u[0] += step[-1]
            if np.all(np.abs(step[:-1]) <= 1e-13 * (1.0 + np.abs(x[unknown]))):
                break
        else:
            raise SimulationError(f"no rest state found at y0 = {y0} m: Newton's method did not converge "
                                  "(is the load beyond the actuator's force, piston_area x supply pressure?)")
        # With the spool closed the flow does not depend on p_L, so Newton converges to any
        # pressure the load asks for; one beyond the available drop cannot hold the table.
        dp = self.limits.pressure_drop_pa
        if abs(x[2]) >= dp:
            raise SimulationError(
                f"no rest state at {self.params.centrifuge.g_level:g} g: holding the centrifugal load takes "
                f"|p_L| = {abs(x[2]) / 1e6:.4g} MPa, beyond the available drop p_s - p_t = {dp / 1e6:.4g} MPa "
                f"(the load {abs(x[2]) * self.params.actuator.piston_area / 1e3:.4g} kN exceeds the stall force "
                f"piston_area x (p_s - p_t) = {dp * self.params.actuator.piston_area / 1e3:.4g} kN): "
                "lower the g-level or the moving mass, or use a larger piston"
            )
        return x, float(u[0])
