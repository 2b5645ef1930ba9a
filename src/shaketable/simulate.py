"""Sampled-data closed loop: discrete controller, zero-order hold, nonlinear plant.

The loop advances on the grid of the reference, ``t_k = k dt``. Every
``M = T_s / dt`` samples (``M = 1`` by default) the controller

1. measures the table displacement (plus optional seeded white noise);
2. computes ``u = C x + D [r, y]``, ``x ← A x + B [r, y]`` (every design of
   :mod:`shaketable.controllers` has this form), held in between (ZOH);

and at every sample of the grid the valve amplifier

3. adds the operating-point current and the dither, and limits the valve
   current to ±``current_limit`` (the time spent in the limit is reported,
   never hidden);
4. holds that current while the continuous plant is integrated to ``t_{k+1}``.

A slow controller (GPC at a few hundred Hz) is thus judged on the same fine
grid, against the same reference, as a fast one.

Integration between samples (:func:`simulate`, compiled with numba): ``m``
classical Runge-Kutta 4 substeps of the *smooth* right-hand side, each
wrapped by Strang splitting in half-steps of the valve friction (eq. 2)
applied exactly (:func:`~shaketable.hydraulics.friction_velocity_step`).
The friction is set-valued at zero spool velocity (stiction); the split
step treats it as such, so no regularisation and no step-size dependent
chattering enter. ``m`` is chosen so that ``h |λ|max ≤`` :data:`STEP_STIFFNESS`
for the fastest eigenvalue of the linearised plant, which for the laminar box
is its highest plate mode.

:func:`simulate_ode` runs the same loop with :func:`scipy.integrate.solve_ivp`
between samples (any method; friction regularised by tanh): the reference
against which the compiled loop is checked, and the benchmark's baseline.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from ._jit import jit

from .errors import SimulationError
from .hydraulics import friction_level, friction_velocity_step
from .plant import C_STRIB, C_VS, FRICTION_REGULARIZATION, PlantModel, friction_magnitude_scale, integrate_constant_input, laminar_rhs, linear_rhs, rigid_rhs

_KINDS = {"rigid": 0, "laminar": 1, "linear": 2}

#: Largest ``h |λ|max`` of an RK4 substep. RK4 is stable up to 2.83 on the imaginary
#: axis; 2 keeps a margin for any damping of the fastest mode. The fastest modes (the
#: laminar box's top plate modes, 4 kHz) are far above any reference and barely excited:
#: against Radau (rtol 1e-8) the table displacement differs by 1e-6 of its peak at 2
#: and 5e-8 at 1, for twice the cost (benchmarks/bench_simulate.py, tests/test_simulate.py).
STEP_STIFFNESS = 2.0


@dataclass(frozen=True)
class SimulationResult:
    """Time histories of a closed-loop run, sampled at the control instants t_k.

    All SI: displacement m, velocity m/s, acceleration m/s², pressure Pa,
    spool opening normalised (1 = rated), current A. ``current_a`` is the
    valve current (command + operating-point current + dither, limited);
    ``command_a`` the controller's output alone.
    """

    t_s: np.ndarray
    reference_m: np.ndarray
    displacement_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    load_pressure_pa: np.ndarray
    spool: np.ndarray
    current_a: np.ndarray
    command_a: np.ndarray
    saturated_fraction: float
    stroke_exceeded: bool
    pressure_exceeded_fraction: float
    wall_time_s: float
    info: dict = field(default_factory=dict)

    @property
    def simulated_time_s(self) -> float:
        """Length of the simulated record, s."""
        return float(self.t_s[-1] - self.t_s[0]) if self.t_s.size > 1 else 0.0

    def metrics(self, band_hz: tuple[float, float] | None = None, desired_m: np.ndarray | None = None) -> dict:
        """Tracking metrics of the run (:func:`shaketable.metrics.run_metrics`).

        Scored against ``desired_m`` (m, default the reference the loop was
        given; pass the desired motion when the drive was compensated), over
        ``band_hz`` (default the reference's band).
        """
        from .metrics import run_metrics

        desired = self.reference_m if desired_m is None else desired_m
        return run_metrics(self.t_s, desired, self.displacement_m, band_hz=band_hz)

    def columns(self) -> dict[str, np.ndarray]:
        """The histories as named columns (units in the names), for CSV output."""
        return {
            "t_s": self.t_s, "reference_m": self.reference_m, "displacement_m": self.displacement_m,
            "velocity_m_s": self.velocity_m_s, "acceleration_m_s2": self.acceleration_m_s2,
            "load_pressure_pa": self.load_pressure_pa, "spool": self.spool, "current_a": self.current_a,
            "command_a": self.command_a,
        }


def substeps_for(plant: PlantModel, sample_time_s: float, rest: tuple[np.ndarray, float] | None = None) -> int:
    """RK4 substeps per control sample so that ``h |λ|max ≤`` :data:`STEP_STIFFNESS`.

    ``rest`` is the (state, current) the eigenvalues are taken at; default
    :meth:`PlantModel.equilibrium` at mid-stroke.
    """
    x0, i0 = plant.equilibrium() if rest is None else rest
    jac, _ = plant.jacobian(x0, plant.inputs(i0), v_reg=None)
    lam = float(np.max(np.abs(np.linalg.eigvals(jac))))
    return max(1, math.ceil(sample_time_s * lam / STEP_STIFFNESS))


@jit
def _rhs(kind, x, u, c, out):
    if kind == 0:
        rigid_rhs(x, u, c, out)
    elif kind == 1:
        laminar_rhs(x, u, c, out)
    else:
        linear_rhs(x, u, c, out)


@jit
def _rk4_friction_step(kind, x, u, c, h, f0, k1, k2, k3, k4, xt):
    """One substep: friction (h/2) - RK4 of the smooth rhs (h) - friction (h/2).

    A spool at rest whose applied force (the smooth rhs's spool acceleration
    at zero velocity) is within the static friction level stays stuck for the
    whole substep: its rows are frozen rather than left to drift by h²/2
    times the applied acceleration and be stopped again by friction.
    """
    n = x.size
    x[4] = friction_velocity_step(x[4], f0, c[C_STRIB], c[C_VS], 0.5 * h)
    _rhs(kind, x, u, c, k1)
    stuck = x[4] == 0.0 and abs(k1[4]) <= friction_level(0.0, f0, c[C_STRIB], c[C_VS])
    _freeze_spool(stuck, k1)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k1[i]
    _rhs(kind, xt, u, c, k2)
    _freeze_spool(stuck, k2)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k2[i]
    _rhs(kind, xt, u, c, k3)
    _freeze_spool(stuck, k3)
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    _rhs(kind, xt, u, c, k4)
    _freeze_spool(stuck, k4)
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    x[4] = friction_velocity_step(x[4], f0, c[C_STRIB], c[C_VS], 0.5 * h)


@jit
def _freeze_spool(stuck, k):
    if stuck:
        k[3] = 0.0
        k[4] = 0.0


@jit
def _closed_loop(kind, c, x0, u2, ac, bc, cc, dc, r, noise, extra_current, i_limit, dt, ratio, nsub, f0, hist):
    """Compiled loop; ``hist`` (N x 8) receives y, ẏ, ÿ, p_L, x_v, i, a saturation flag and the
    controller's command per output sample.

    The controller runs every ``ratio`` output samples of ``dt``; its command
    is held in between, and the extra current (operating point + dither) is
    added at every output sample, ahead of the current limit.
    """
    n = x0.size
    x = x0.copy()
    xc = np.zeros(ac.shape[0])
    xc_new = np.zeros(ac.shape[0])
    u = np.zeros(2)
    u[1] = u2
    k1, k2, k3, k4, xt = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    h = dt / nsub
    cmd = 0.0
    for k in range(r.size):
        if k % ratio == 0:
            y_meas = x[0] + noise[k]
            cmd = dc[0, 0] * r[k] + dc[0, 1] * y_meas
            for j in range(xc.size):
                cmd += cc[0, j] * xc[j]
            for i in range(xc.size):
                acc = bc[i, 0] * r[k] + bc[i, 1] * y_meas
                for j in range(xc.size):
                    acc += ac[i, j] * xc[j]
                xc_new[i] = acc
            xc[:] = xc_new
        current = cmd + extra_current[k]
        sat = 0.0
        if current > i_limit:
            current, sat = i_limit, 1.0
        elif current < -i_limit:
            current, sat = -i_limit, 1.0
        u[0] = current
        _rhs(kind, x, u, c, k1)
        hist[k, 0] = x[0]
        hist[k, 1] = x[1]
        hist[k, 2] = k1[1]
        hist[k, 3] = x[2]
        hist[k, 4] = x[3]
        hist[k, 5] = current
        hist[k, 6] = sat
        hist[k, 7] = cmd
        for _ in range(nsub):
            _rk4_friction_step(kind, x, u, c, h, f0, k1, k2, k3, k4, xt)


@dataclass(frozen=True)
class _LoopSetup:
    r: np.ndarray
    x0: np.ndarray
    i0: float
    t: np.ndarray
    dt: float
    ratio: int
    noise: np.ndarray
    extra: np.ndarray


def _loop_inputs(plant, controller, reference_m, sample_time_s, noise_std_m, noise_seed, dither) -> _LoopSetup:
    """Checks, operating point, noise and extra current shared by both loop implementations."""
    r = np.ascontiguousarray(reference_m, dtype=float)
    if r.ndim != 1 or r.size < 2:
        raise SimulationError("reference must be a 1-D array of at least 2 samples")
    if not np.all(np.isfinite(r)):
        raise SimulationError("reference contains non-finite samples")
    half = plant.params.actuator.stroke / 2.0
    if np.max(np.abs(r)) > half:
        raise SimulationError(
            f"reference peak {np.max(np.abs(r)) * 1e3:.1f} mm exceeds the half stroke {half * 1e3:.1f} mm "
            "(actuator.stroke): scale the motion down or use a longer stroke"
        )
    dt = float(controller.Ts_s if sample_time_s is None else sample_time_s)
    ratio = int(round(controller.Ts_s / dt))
    if ratio < 1 or abs(ratio * dt - controller.Ts_s) > 1e-9 * controller.Ts_s:
        raise SimulationError(
            f"the controller's sample time {controller.Ts_s:g} s must be a whole multiple of the reference's {dt:g} s"
        )
    if not (math.isfinite(noise_std_m) and noise_std_m >= 0.0):
        raise SimulationError(f"measurement noise must be a standard deviation >= 0 m, got {noise_std_m}")
    if dither is not None:
        dither.check_sampling(dt)  # evaluated at every sample of the grid: must not alias
    x0, i0 = plant.equilibrium(float(r[0]))
    t = np.arange(r.size) * dt
    noise = np.random.default_rng(noise_seed).normal(0.0, noise_std_m, r.size) if noise_std_m > 0 else np.zeros(r.size)
    extra = np.full(r.size, i0)
    if dither is not None:
        extra = extra + dither.current(t)
    return _LoopSetup(r, x0, i0, t, dt, ratio, noise, extra)


def simulate(
    plant: PlantModel,
    controller,
    reference_m: np.ndarray,
    *,
    sample_time_s: float | None = None,
    noise_std_m: float = 0.0,
    noise_seed: int = 0,
    dither=None,
    substeps: int | None = None,
) -> SimulationResult:
    """Run the closed loop on the nonlinear plant (compiled; see module docstring).

    Parameters
    ----------
    plant : PlantModel
        Nonlinear plant (rigid or laminar, friction on or off, at its g-level).
    controller : DiscreteController
        Discrete controller with inputs ``[r, y]`` (m) and output the valve
        current (A), sample time ``Ts_s`` and ``current_limit_a``.
    reference_m : ndarray
        Reference table displacement, m (mid-stroke = 0), sampled at ``sample_time_s``.
    sample_time_s : float, optional
        Sample time of the reference and of the returned histories, s; the
        controller's ``Ts_s`` must be a whole multiple of it (a slow
        controller is then judged on the same fine grid as a fast one).
        Default: the controller's sample time.
    noise_std_m : float
        Standard deviation of white measurement noise on the displacement, m.
    noise_seed : int
        Seed of the noise generator.
    dither : Dither, optional
        Additive valve-current dither, produced by the valve amplifier: it is
        evaluated at every output sample, not only at the controller's.
    substeps : int, optional
        RK4 substeps per output sample; default :func:`substeps_for`.
    """
    setup = _loop_inputs(plant, controller, reference_m, sample_time_s, noise_std_m, noise_seed, dither)
    nsub = substeps or substeps_for(plant, setup.dt, (setup.x0, setup.i0))
    hist = np.empty((setup.r.size, 8))
    f0 = float(friction_magnitude_scale(plant.inputs(0.0), plant.coeffs)) if plant.friction else 0.0
    start = time.perf_counter()
    _closed_loop(_KINDS[plant.kind], plant.coeffs, setup.x0, plant.u2, *_controller_arrays(controller), setup.r,
                 setup.noise, setup.extra, float(controller.current_limit_a), setup.dt, setup.ratio, nsub, f0, hist)
    wall = time.perf_counter() - start
    return _result(plant, setup, hist, wall, {"substeps": nsub, "integrator": "RK4 + exact friction (Strang)"})


def _controller_arrays(controller):
    return tuple(np.ascontiguousarray(np.atleast_2d(m), dtype=float) for m in (controller.A, controller.B, controller.C, controller.D))


def _result(plant, setup: _LoopSetup, hist, wall, info) -> SimulationResult:
    dp = plant.params.supply.supply_pressure - plant.params.supply.tank_pressure
    y = hist[:, 0]
    if not np.all(np.isfinite(hist)):
        raise SimulationError("the closed loop diverged (non-finite state): the design is unstable on this plant")
    return SimulationResult(
        t_s=setup.t, reference_m=setup.r, displacement_m=y, velocity_m_s=hist[:, 1], acceleration_m_s2=hist[:, 2],
        load_pressure_pa=hist[:, 3], spool=hist[:, 4], current_a=hist[:, 5], command_a=hist[:, 7],
        saturated_fraction=float(np.mean(hist[:, 6])),
        stroke_exceeded=bool(np.max(np.abs(y)) > plant.params.actuator.stroke / 2.0),
        pressure_exceeded_fraction=float(np.mean(np.abs(hist[:, 3]) > dp)),
        wall_time_s=wall, info={**info, "controller_ratio": setup.ratio},
    )


def simulate_ode(
    plant: PlantModel,
    controller,
    reference_m: np.ndarray,
    *,
    sample_time_s: float | None = None,
    method: str = "Radau",
    rtol: float = 1e-8,
    v_reg: float = FRICTION_REGULARIZATION,
    noise_std_m: float = 0.0,
    noise_seed: int = 0,
    dither=None,
) -> SimulationResult:
    """The same closed loop, integrated between samples by ``solve_ivp`` (reference/baseline).

    Written independently of the compiled loop (plain Python), with the
    friction regularised by ``tanh(ẋ_v / v_reg)``; use a stiff method
    (Radau, LSODA) with friction on. ``method="RK45"`` is the analogue of the
    paper's Simulink ODE45. Arguments as :func:`simulate`.
    """
    s = _loop_inputs(plant, controller, reference_m, sample_time_s, noise_std_m, noise_seed, dither)
    ac, bc, cc, dc = _controller_arrays(controller)
    xc = np.zeros(ac.shape[0])
    x = s.x0
    hist = np.empty((s.r.size, 8))
    cmd = 0.0
    start = time.perf_counter()
    for k in range(s.r.size):
        if k % s.ratio == 0:
            e = np.array([s.r[k], x[0] + s.noise[k]])
            cmd = float((cc @ xc + dc @ e)[0])
            xc = ac @ xc + bc @ e
        wanted = cmd + s.extra[k]
        current = float(np.clip(wanted, -controller.current_limit_a, controller.current_limit_a))
        hist[k] = (x[0], x[1], plant.rhs(0.0, x, plant.inputs(current), v_reg)[1], x[2], x[3], current,
                   float(current != wanted), cmd)
        sol = integrate_constant_input(plant, x, current, (s.t[k], s.t[k] + s.dt), method=method,
                                       rtol=rtol, v_reg=v_reg)
        x = sol.y[:, -1]
    wall = time.perf_counter() - start
    return _result(plant, s, hist, wall, {"integrator": f"solve_ivp {method}, rtol {rtol:g}"})
