"""Nonlinear plant models of the shaking table (paper eqs. 2-8, 6).

Two payloads share the same valve and actuator:

``rigid``
    The 5-state design model of eq. 8: the table and the filled laminar box
    move as one mass M in the centrifugal field (eq. 7).
    States ``[y, ẏ, p_L, x_v, ẋ_v]``.
``laminar``
    The laminar box of eq. 6: n bodies, body 1 the table carrying the bottom
    plate, bodies 2..n the upper plates with their sand; adjacent bodies are
    coupled by the shear spring ``k`` of one sand layer (and a dashpot for the
    sand's damping). 2n + 3 states ``[y_1, ẏ_1, p_L, x_v, ẋ_v, y_2, ẏ_2, ...,
    y_n, ẏ_n]``: the first five have the meaning they have in the rigid model.

Inputs (paper's u): ``u = [i, u_2]``, the valve current (A) and the
centrifugal acceleration ``u_2 = ω² R`` (m/s²).

The equations as implemented, and how each slip of the paper was resolved,
are in ``docs/model.md``. In short, per unit mass of each body::

    ÿ_j = (forces)/m_j + a_ax u_2 + (u_2 / R) y_j       (eq. 7: static load and -ω² stiffness)
    ṗ_L = (2E / V) (Q_L(x_v, p_L) - A ẏ_1 - C_l p_L)    (eqs. 4-5, V = one chamber)
    ẍ_v = -w_n² x_v - 2ξ w_n ẋ_v + w_n² i / i_max - f_f(ẋ_v)   (eq. 2)

with ``a_ax = 1`` for a radial shaking axis (the paper's eq. 7) and 0 for a
circumferential one.

The right-hand sides are compiled (numba) functions of ``(x, u, c, out)``
where ``c`` is the packed coefficient vector of :class:`PlantModel`; the
*smooth* right-hand side leaves out the friction, which the simulator applies
exactly (:func:`~shaketable.hydraulics.friction_velocity_step`), while
:meth:`PlantModel.rhs` adds the regularised friction for ODE solvers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ._jit import jit

from .hydraulics import (
    friction_regularized,
    friction_regularized_slope,
    load_flow,
    load_flow_gains,
    signed_sqrt,
)
from .errors import SimulationError
from .params import ShakerParameters
from .similitude import centrifugal_acceleration

# Packed coefficient vector: index of each constant.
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
C_M1 = 10  # mass of body 1 (rigid: M), kg
C_CV = 11  # viscous friction, N s/m
C_INV_R = 12  # 1 / radius, 1/m
C_AXIS = 13  # 1 radial, 0 circumferential
C_FRIC = 14  # friction per centrifugal acceleration (β / u_2), s²/m
C_STRIB = 15  # Stribeck excess c_s
C_VS = 16  # Stribeck velocity, 1/s
C_NB = 17  # number of bodies n (laminar)
C_MP = 18  # mass of bodies 2..n, kg
C_K = 19  # shear spring between bodies, N/m
C_CS = 20  # dashpot between bodies, N s/m
N_COEFFS = 21

RIGID_STATES = ("y", "y_dot", "p_L", "x_v", "x_v_dot")
STATE_UNITS = {"y": "m", "y_dot": "m/s", "p_L": "Pa", "x_v": "1", "x_v_dot": "1/s"}
INPUTS = ("i", "u2")
INPUT_UNITS = {"i": "A", "u2": "m/s^2"}

#: Default regularisation velocity of sign() in eq. 2 for ODE solvers, normalised spool/s.
FRICTION_REGULARIZATION = 1e-3


@jit
def _valve_and_oil(x, u, c, out):
    """Rows of p_L, x_v and ẋ_v (friction left out); shared by both payloads."""
    q = load_flow(x[3], x[2], c[C_KV], c[C_XLIM], c[C_DP], c[C_DT])
    out[2] = c[C_EH] * (q - c[C_AREA] * x[1] - c[C_LEAK] * x[2])
    out[3] = x[4]
    out[4] = -c[C_WN2] * x[3] - c[C_2ZWN] * x[4] + c[C_WN2] * c[C_INV_IMAX] * u[0]


@jit
def rigid_rhs(x, u, c, out):
    """Smooth right-hand side of the rigid model, eq. 8 (friction left out); writes ``out``."""
    _valve_and_oil(x, u, c, out)
    out[0] = x[1]
    out[1] = (c[C_AREA] * x[2] - c[C_CV] * x[1]) / c[C_M1] + u[1] * (c[C_AXIS] + c[C_INV_R] * x[0])


@jit
def _body(j):
    """State indices (position, velocity) of body j (0-based) of the laminar model."""
    if j == 0:
        return 0, 1
    return 5 + 2 * (j - 1), 6 + 2 * (j - 1)


@jit
def laminar_rhs(x, u, c, out):
    """Smooth right-hand side of the laminar-box model, eq. 6 (friction left out)."""
    _valve_and_oil(x, u, c, out)
    n = int(c[C_NB])
    k, cs = c[C_K], c[C_CS]
    field = c[C_AXIS] * u[1]
    w2 = c[C_INV_R] * u[1]
    for j in range(n):
        iy, iv = _body(j)
        f = 0.0
        if j > 0:
            jy, jv = _body(j - 1)
            f += k * (x[jy] - x[iy]) + cs * (x[jv] - x[iv])
        if j < n - 1:
            jy, jv = _body(j + 1)
            f += k * (x[jy] - x[iy]) + cs * (x[jv] - x[iv])
        if j == 0:
            f += c[C_AREA] * x[2] - c[C_CV] * x[1]
            m = c[C_M1]
        else:
            m = c[C_MP]
        out[iy] = x[iv]
        out[iv] = f / m + field + w2 * x[iy]


@jit
def _valve_and_oil_jacobian(x, u, c, jac):
    k_q, k_c = load_flow_gains(x[3], x[2], c[C_KV], c[C_XLIM], c[C_DP], c[C_DT])
    jac[2, 1] = -c[C_EH] * c[C_AREA]
    jac[2, 2] = -c[C_EH] * (k_c + c[C_LEAK])
    jac[2, 3] = c[C_EH] * k_q
    jac[3, 4] = 1.0
    jac[4, 3] = -c[C_WN2]
    jac[4, 4] = -c[C_2ZWN]


@jit
def rigid_jacobian(x, u, c, jac, jac_u):
    """Analytic ∂f/∂x and ∂f/∂u of :func:`rigid_rhs` (eq. 9); writes ``jac`` and ``jac_u``."""
    jac[:, :] = 0.0
    jac_u[:, :] = 0.0
    _valve_and_oil_jacobian(x, u, c, jac)
    jac[0, 1] = 1.0
    jac[1, 0] = c[C_INV_R] * u[1]
    jac[1, 1] = -c[C_CV] / c[C_M1]
    jac[1, 2] = c[C_AREA] / c[C_M1]
    jac_u[1, 1] = c[C_AXIS] + c[C_INV_R] * x[0]
    jac_u[4, 0] = c[C_WN2] * c[C_INV_IMAX]


@jit
def laminar_jacobian(x, u, c, jac, jac_u):
    """Analytic ∂f/∂x and ∂f/∂u of :func:`laminar_rhs`."""
    jac[:, :] = 0.0
    jac_u[:, :] = 0.0
    _valve_and_oil_jacobian(x, u, c, jac)
    jac_u[4, 0] = c[C_WN2] * c[C_INV_IMAX]
    n = int(c[C_NB])
    k, cs = c[C_K], c[C_CS]
    for j in range(n):
        iy, iv = _body(j)
        m = c[C_M1] if j == 0 else c[C_MP]
        jac[iy, iv] = 1.0
        jac[iv, iy] = c[C_INV_R] * u[1]
        jac_u[iv, 1] = c[C_AXIS] + c[C_INV_R] * x[iy]
        for nb in (j - 1, j + 1):
            if 0 <= nb < n:
                jy, jv = _body(nb)
                jac[iv, iy] -= k / m
                jac[iv, iv] -= cs / m
                jac[iv, jy] += k / m
                jac[iv, jv] += cs / m
        if j == 0:
            jac[iv, 2] = c[C_AREA] / m
            jac[iv, iv] -= c[C_CV] / m


@jit
def linear_rhs(x, u, c, out):
    """Right-hand side of a linear model ``ẋ = A (x - x0) + B (u - u0)`` packed by :func:`build_linear_plant`."""
    n = int(c[0])
    a0, b0, x00 = 1, 1 + n * n, 1 + n * n + 2 * n
    u00 = x00 + n
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += c[a0 + i * n + j] * (x[j] - c[x00 + j])
        for j in range(2):
            acc += c[b0 + i * 2 + j] * (u[j] - c[u00 + j])
        out[i] = acc


@jit
def linear_jacobian(x, u, c, jac, jac_u):
    """∂f/∂x = A and ∂f/∂u = B of :func:`linear_rhs`."""
    n = int(c[0])
    for i in range(n):
        for j in range(n):
            jac[i, j] = c[1 + i * n + j]
        for j in range(2):
            jac_u[i, j] = c[1 + n * n + i * 2 + j]


@jit
def friction_magnitude_scale(u, c):
    """f0 = β w_n² of eq. 2 at centrifugal acceleration u_2 = u[1] (normalised spool/s²)."""
    return c[C_FRIC] * u[1] * c[C_WN2]


@dataclass(frozen=True)
class PlantModel:
    """A nonlinear plant model ready to integrate.

    Build it with :func:`build_plant`. ``coeffs`` is the packed coefficient
    vector the compiled functions read; ``g_level`` and the derived
    centrifugal acceleration ``u2`` (m/s²) are the operating condition.
    """

    kind: str
    params: ShakerParameters
    coeffs: np.ndarray
    n_states: int
    state_names: tuple[str, ...]
    friction: bool

    @property
    def u2(self) -> float:
        """Centrifugal acceleration u_2 = N g at the table, m/s² (eq. 1)."""
        return centrifugal_acceleration(self.params.centrifuge.g_level)

    @property
    def smooth_rhs(self):
        """The compiled smooth right-hand side ``f(x, u, c, out)`` (no friction)."""
        return {"rigid": rigid_rhs, "laminar": laminar_rhs, "linear": linear_rhs}[self.kind]

    @property
    def compiled_jacobian(self):
        """The compiled analytic Jacobian ``J(x, u, c, jac, jac_u)`` of :attr:`smooth_rhs`."""
        return {"rigid": rigid_jacobian, "laminar": laminar_jacobian, "linear": linear_jacobian}[self.kind]

    def inputs(self, current_a: float) -> np.ndarray:
        """The input vector ``[i, u_2]`` for a valve current in A."""
        return np.array([current_a, self.u2])

    def rhs(self, t: float, x: np.ndarray, u: np.ndarray, v_reg: float = FRICTION_REGULARIZATION) -> np.ndarray:
        """dx/dt of the full model, with the friction of eq. 2 regularised by ``tanh(ẋ_v / v_reg)``.

        Parameters
        ----------
        t : float
            Time, s (the model is autonomous; kept for ODE-solver signatures).
        x : ndarray
            State vector (see the module docstring for the layout).
        u : ndarray
            ``[i, u_2]``: valve current (A) and centrifugal acceleration (m/s²).
        v_reg : float
            Spool velocity (normalised/s) over which sign() is smoothed.
        """
        out = np.empty(self.n_states)
        self.smooth_rhs(x, u, self.coeffs, out)
        if self.friction:
            c = self.coeffs
            f0 = friction_magnitude_scale(u, c)
            out[4] -= friction_regularized(x[4], f0, c[C_STRIB], c[C_VS], v_reg)
        return out

    def jacobian(
        self, x: np.ndarray, u: np.ndarray, v_reg: float | None = FRICTION_REGULARIZATION
    ) -> tuple[np.ndarray, np.ndarray]:
        """Analytic Jacobians (∂f/∂x, ∂f/∂u) of :meth:`rhs` at (x, u).

        With ``v_reg=None`` the friction is left out, as in the paper's eq. 9
        (sign() has no derivative at zero spool velocity).
        """
        jac = np.zeros((self.n_states, self.n_states))
        jac_u = np.zeros((self.n_states, 2))
        self.compiled_jacobian(x, u, self.coeffs, jac, jac_u)
        if self.friction and v_reg is not None:
            c = self.coeffs
            f0 = friction_magnitude_scale(u, c)
            jac[4, 4] -= friction_regularized_slope(x[4], f0, c[C_STRIB], c[C_VS], v_reg)
            jac_u[4, 1] -= c[C_FRIC] * c[C_WN2] * friction_regularized(x[4], 1.0, c[C_STRIB], c[C_VS], v_reg)
        return jac, jac_u

    def equilibrium(self, y0: float = 0.0) -> tuple[np.ndarray, float]:
        """Rest state at table position ``y0`` (m), and the valve current (A) that holds it.

        All velocities are zero; the load pressure balances the centrifugal
        load of the moving mass (``A p_L = -M (a_ax + y0/R) u_2`` for the rigid
        model), the plates of the laminar model sit at their static shear
        deflection, and with leakage the spool stays open just enough to
        replace the leaking flow. Solved by Newton's method on the analytic
        Jacobian (friction left out: a spool at rest can stick anywhere in its
        friction band).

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
        for _ in range(20):
            self.smooth_rhs(x, u, self.coeffs, out)
            jac, jac_u = self.jacobian(x, u, v_reg=None)
            # Unknowns: p_L, x_v, the plate positions and the valve current.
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
        s = self.params.supply
        dp = s.supply_pressure - s.tank_pressure
        if abs(x[2]) >= dp:
            raise SimulationError(
                f"no rest state at {self.params.centrifuge.g_level:g} g: holding the centrifugal load takes "
                f"|p_L| = {abs(x[2]) / 1e6:.4g} MPa, beyond the available drop p_s - p_t = {dp / 1e6:.4g} MPa "
                f"(the load {abs(x[2]) * self.params.actuator.piston_area / 1e3:.4g} kN exceeds the stall force "
                f"piston_area x (p_s - p_t) = {dp * self.params.actuator.piston_area / 1e3:.4g} kN): "
                "lower the g-level or the moving mass, or use a larger piston"
            )
        return x, float(u[0])


def build_plant(params: ShakerParameters, kind: str = "rigid", friction: bool = True) -> PlantModel:
    """Pack a parameter set into a :class:`PlantModel`.

    Parameters
    ----------
    params : ShakerParameters
        The shaker; its ``centrifuge.g_level`` sets u_2 (and thereby β of eq. 2).
    kind : {"rigid", "laminar"}
        Payload model: rigid body (eq. 7/8) or laminar box of n plates (eq. 6).
    friction : bool
        Include the valve friction of eq. 2 (it is zero at 0 g anyway).
    """
    if kind not in ("rigid", "laminar"):
        raise ValueError(f"model kind must be 'rigid' or 'laminar', got {kind!r}")
    v, s, a, box = params.valve, params.supply, params.actuator, params.laminar_box
    c = np.zeros(N_COEFFS)
    wn = 2.0 * math.pi * v.natural_frequency
    c[C_WN2] = wn * wn
    c[C_2ZWN] = 2.0 * v.damping_ratio * wn
    c[C_INV_IMAX] = 1.0 / v.rated_current
    c[C_KV] = v.rated_flow / signed_sqrt(v.rated_pressure_drop, v.laminar_transition_pressure)
    c[C_XLIM] = v.spool_limit
    c[C_DP] = s.supply_pressure - s.tank_pressure
    c[C_DT] = v.laminar_transition_pressure
    c[C_EH] = 2.0 * a.bulk_modulus / a.chamber_volume
    c[C_LEAK] = a.leakage_coefficient
    c[C_AREA] = a.piston_area
    c[C_CV] = a.viscous_friction
    c[C_INV_R] = 1.0 / params.centrifuge.radius
    c[C_AXIS] = 1.0 if params.centrifuge.axis == "radial" else 0.0
    c[C_FRIC] = v.friction_per_acceleration if friction else 0.0
    c[C_STRIB] = v.stribeck_ratio
    c[C_VS] = v.stribeck_velocity
    if kind == "rigid":
        c[C_M1] = params.moving_mass
        names = RIGID_STATES
    else:
        n = box.n_plates
        c[C_NB] = n
        c[C_M1] = params.table.table_mass + box.layer_mass
        c[C_MP] = box.layer_mass
        c[C_K] = box.shear_stiffness
        # Stiffness-proportional dashpots: damping ratio ξ_s at the column's first mode.
        w1 = 2.0 * math.pi * box.first_mode_frequency
        c[C_CS] = 2.0 * box.damping_ratio * box.shear_stiffness / w1
        names = RIGID_STATES + tuple(f"{q}_{j}" for j in range(2, n + 1) for q in ("y", "y_dot"))
    return PlantModel(kind, params, c, len(names), names, friction)


def build_linear_plant(params: ShakerParameters, a: np.ndarray, b: np.ndarray, x0: np.ndarray,
                       u0: np.ndarray) -> PlantModel:
    """A linear plant ``ẋ = A (x - x0) + B (u - u0)`` the simulator can run like the nonlinear ones.

    Takes the matrices of :func:`shaketable.linearize.linearize` (rigid
    layout of states, B columns ``[i, u_2]``); used to check the simulator
    against an exact discrete-time computation. No friction.
    """
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n, 2) or len(x0) != n or len(u0) != 2:
        raise ValueError("linear plant needs A (n x n), B (n x 2), x0 (n) and u0 (2)")
    c = np.concatenate([[n], np.ravel(a), np.ravel(b), x0, u0]).astype(float)
    return PlantModel("linear", params, c, n, RIGID_STATES[:n], False)


def integrate_constant_input(
    model: PlantModel,
    x0: np.ndarray,
    current_a: float,
    t_span: tuple[float, float],
    t_eval: np.ndarray | None = None,
    method: str = "Radau",
    rtol: float = 1e-8,
    atol: np.ndarray | None = None,
    v_reg: float = FRICTION_REGULARIZATION,
):
    """Integrate the model under a constant valve current with :func:`scipy.integrate.solve_ivp`.

    The reference integrator of the package: the regularised friction
    (:meth:`PlantModel.rhs`) and the analytic Jacobian make it usable with the
    stiff methods (Radau, BDF, LSODA) at tight tolerances. ``atol`` defaults
    to a per-state scale (1e-12 m, 1e-10 m/s, 1e-2 Pa, 1e-12 spool, 1e-9 spool/s).

    Returns
    -------
    scipy.integrate.OdeResult
        As returned by ``solve_ivp``; raises ``RuntimeError`` if it failed.
    """
    from scipy.integrate import solve_ivp

    u = model.inputs(current_a)
    if atol is None:
        atol = default_atol(model)
    options = {}
    if method in ("Radau", "BDF", "LSODA"):
        options["jac"] = lambda t, x: model.jacobian(x, u, v_reg)[0]
    sol = solve_ivp(lambda t, x: model.rhs(t, x, u, v_reg), t_span, x0, method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol, **options)
    if not sol.success:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    return sol


def default_atol(model: PlantModel) -> np.ndarray:
    """Absolute tolerances per state for ODE solvers, in each state's unit."""
    scale = {"y": 1e-12, "y_dot": 1e-10, "p_L": 1e-2, "x_v": 1e-12, "x_v_dot": 1e-9}
    return np.array([scale[name.rsplit("_", 1)[0] if name[-1].isdigit() else name] for name in model.state_names])
