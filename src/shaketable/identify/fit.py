"""Time-domain refinement of an identification on the nonlinear model, and its uncertainty.

The plant model (with the valve friction of eq. 2, integrated by the
compiled loop of :func:`shaketable.simulate.simulate`) is driven by each
test's recorded valve current, and its acceleration, load pressure and
displacement are fitted to the recorded ones (:func:`scipy.optimize.least_squares`,
``trf`` within the keys' bounds, from the frequency-response estimate of
:mod:`.frf`).

Drift
    The plant integrates the valve flow: driven open loop by a recorded
    current, the model's displacement walks away with any error of its
    operating point (the current that holds the table, a spool resting
    anywhere in its friction band). The model is therefore held on the
    measured displacement by a weak proportional loop, ``i = i_recorded +
    K (y_measured − y_model)``, of crossover :data:`DRIFT_CORRECTION_HZ`
    (``K = 2π f_c / K_v``, :func:`shaketable.linearize.velocity_gain`): below
    ``f_c`` the correction takes over (the fit learns nothing there), above it
    the model runs on the recorded current alone. This is chosen over
    re-running the lab's closed loop because it needs neither the lab's
    controller nor its dither or delay, works on any test (open or closed
    loop) and keeps the residual what the model gets wrong, not what the
    controller corrects. Acceleration and pressure are compared with their
    means removed (transducer offsets), the displacement as measured.
Residual
    Per test and channel, (model − measured) / (its noise) / √N: each of
    acceleration and pressure weighted by its white noise (:func:`noise_floor`
    times its RMS: a maximum-likelihood fit, where a channel's weight is what it
    can tell), the displacement by its RMS (its model error at the sensor's
    noise is the drift correction's, not the machine's). At the solution of a
    model that fits, each noisy channel's squared residual is ≈ 1.
Convergence
    ``least_squares`` (``trf``) is run in passes, each from the best θ of the
    last with a fresh trust region, until a pass lowers the cost by less than
    :data:`PASS_GAIN` (``converged``) or :data:`MAX_EVALUATIONS` are spent. The
    spool's stick-slip makes the cost rough in θ (a step moves the instants it
    sticks and slips): at the end, up to :data:`POLISH_STEPS` Gauss-Newton
    steps on a secant Jacobian of :data:`COV_STEP` (:func:`_jacobian`), the
    trend over the roughness, are kept while they lower the cost, and the
    last one's departure from its quadratic prediction is the cost's
    ``roughness`` ε.
Uncertainty
    The covariance of θ from the secant Jacobian J at the solution, by the
    sandwich ``(JᵀJ)⁻¹ (Σ_b J_bᵀ r_b r_bᵀ J_b) (JᵀJ)⁻¹`` over blocks b of
    :data:`BLOCK_S` of every test (honest when the residual is correlated in
    time), scaled by the square of ``excess``, the largest ratio of a noisy
    channel's refit NRMSE to its noise floor (a Birge ratio: a fit left above
    its noise is that much less sure), plus ``ε (JᵀJ)⁻¹``: on a cost rough by
    ε the minimum is located only within the region where the quadratic cost
    rises by ε. Correlations of every pair follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..controllers.base import DiscreteController
from ..errors import NumericalFailure, ParameterError, SimulationError
from ..linearize import velocity_gain
from ..plants import build_plant
from ..simulate import simulate
from .space import ParameterSpace

#: Crossover of the loop that holds the model on the measured displacement, Hz (module docstring).
DRIFT_CORRECTION_HZ = 0.2
#: Length of the blocks of the sandwich covariance, s.
BLOCK_S = 0.5
#: Channels fitted, with the mean removed (True) or not.
FIT_CHANNELS = {"acceleration_m_s2": True, "load_pressure_pa": True, "displacement_m": False}
#: Relative step of the fit's finite-difference Jacobian (of θ, itself of order 1).
DIFF_STEP = 2e-3
#: Step in θ of the central differences of the Jacobian the covariance is computed from (:func:`_jacobian`).
COV_STEP = 1e-2
#: Most evaluations of the residual (a replay of every test each) of the fit.
MAX_EVALUATIONS = 300
#: A pass of least_squares that lowers the cost (≈ the number of noisy channels at the noise floor) by less than
#: this ends the fit: converged.
PASS_GAIN = 1e-4
#: Least noise floor of a channel's weight (a noiseless, synthetic channel keeps a finite weight), NRMSE.
NOISE_FLOOR_MIN = 1e-4
#: A component of θ within this of a bound is at it.
BOUND_TOLERANCE = 1e-6
#: Most Gauss-Newton steps on the secant Jacobian (:func:`_jacobian`) after the fit.
POLISH_STEPS = 3
#: Residual of a θ the model cannot run (per sample, over √N): far worse than any fit.
PENALTY = 1e3
#: Scaling of θ by least_squares ("jac": by the Jacobian's columns).
X_SCALE = "jac"


@dataclass(frozen=True)
class RecordedCurrent:
    """The recorded valve current as the amplifier's add-on (a :class:`~shaketable.controllers.dither.ValveCurrent`):
    with the operating-point current ``i0_a`` the simulator adds, the valve receives exactly the recorded current."""

    samples_a: np.ndarray
    i0_a: float
    dt_s: float

    def current(self, t_s: np.ndarray) -> np.ndarray:
        """The recorded current less ``i0_a`` at the sample nearest each time (A)."""
        k = np.clip(np.round(np.asarray(t_s) / self.dt_s).astype(int), 0, self.samples_a.size - 1)
        return self.samples_a[k] - self.i0_a

    def on_grid(self, n_samples: int, sample_time_s: float) -> np.ndarray:
        """The first ``n_samples`` recorded samples less ``i0_a`` (A)."""
        return self.samples_a[:n_samples] - self.i0_a

    def check_sampling(self, sample_time_s: float) -> None:
        """Nothing to check: the samples are on the grid."""


def replay(params, model: str, run, friction: bool = True):
    """The plant ``params`` driven by ``run``'s recorded valve current, held on its measured displacement below
    :data:`DRIFT_CORRECTION_HZ` (module docstring): the :class:`~shaketable.simulate.SimulationResult`."""
    plant = build_plant(params, model, friction=friction)
    y = run.channel("displacement_m")
    gain = 2.0 * math.pi * DRIFT_CORRECTION_HZ / velocity_gain(params)
    hold = DiscreteController("drift correction", run.dt_s, np.zeros((1, 1)), np.zeros((1, 2)), np.zeros((1, 1)),
                              np.array([[gain, -gain]]), params.valve.current_limit)
    _, i0 = plant.equilibrium(float(y[0]))
    return simulate(plant, hold, y, sample_time_s=run.dt_s, dither=RecordedCurrent(run.channel("current_a"), i0,
                                                                                       run.dt_s))


def white_noise_rms(x: np.ndarray) -> float:
    """The RMS of the white noise on a history (its unit), from its fourth difference (``var(Δ⁴x) = 70σ²`` for
    white noise; the signal's own fourth difference, ``(2πf dt)⁴`` of it, is below 10⁻³ of it up to 150 Hz at 5 kHz,
    where the second difference's ``(2πf dt)²`` would count a broadband acceleration's own content as noise)."""
    return float(np.sqrt(np.mean(np.diff(np.asarray(x, dtype=float), 4) ** 2) / 70.0))


def noise_floor(run, name: str) -> float:
    """The NRMSE a perfect model leaves on channel ``name`` of ``run``: its white noise (:func:`white_noise_rms`)
    over its RMS (means removed)."""
    x = np.asarray(run.channel(name), dtype=float)
    rms = float(np.sqrt(np.mean((x - x.mean()) ** 2)))
    return white_noise_rms(x) / rms if rms > 0 else float("inf")


def _channels(run) -> list[str]:
    return [name for name in FIT_CHANNELS if name in run]


def nrmse_of(result, run) -> dict[str, float]:
    """NRMSE of each fitted channel of a replay against the run (RMS of the error over RMS of the measured, each
    of acceleration and pressure with its mean removed)."""
    return {name: float(np.sqrt(np.mean(_error(result, run, name) ** 2)) / _rms(run, name)) for name in _channels(run)}


def _measured(run, name: str) -> np.ndarray:
    x = run.channel(name)
    return x - x.mean() if FIT_CHANNELS[name] else x


def _rms(run, name: str) -> float:
    return float(np.sqrt(np.mean(_measured(run, name) ** 2)))


def _error(result, run, name: str) -> np.ndarray:
    model = getattr(result, name)
    return (model - model.mean() if FIT_CHANNELS[name] else model) - _measured(run, name)


@dataclass(frozen=True, eq=False)
class TimeDomainFit:
    """The refined parameters and what the fit saw.

    Attributes
    ----------
    theta, cov : numpy.ndarray
        The solution in the normalised parameters of the space and its covariance (sandwich, module docstring).
    at_bound : numpy.ndarray of bool
        Which components ended on a bound.
    nrmse : list of dict
        Per test, each fitted channel's NRMSE at the solution.
    evaluations : int
        Replays run.
    converged : bool
        The last pass of least_squares no longer lowered the cost (else :data:`MAX_EVALUATIONS` ended the fit).
    excess : float
        The largest ratio of a channel's refit NRMSE to its noise floor (at least 1), the sandwich's inflation.
    roughness : float
        The cost's departure from its quadratic model on the last Gauss-Newton step (module docstring).
    """

    theta: np.ndarray
    cov: np.ndarray
    at_bound: np.ndarray
    nrmse: list
    evaluations: int
    converged: bool
    excess: float
    roughness: float


def refine(runs: list, space: ParameterSpace, theta0: np.ndarray, *, friction: bool = True,
           max_evaluations: int = MAX_EVALUATIONS) -> TimeDomainFit:
    """Fit θ of ``space`` to the runs from ``theta0``, and its covariance (module docstring)."""
    scales = [{name: _rms(run, name) for name in _channels(run)} for run in runs]
    for run, scale in zip(runs, scales):
        dead = [name for name, s in scale.items() if not s > 0.0]
        if dead:
            raise SimulationError(f"{run.source}: channel {dead[0]} is constant: nothing to fit")
    weights = [{name: (max(noise_floor(run, name), NOISE_FLOOR_MIN) * s if FIT_CHANNELS[name] else s)
                for name, s in scale.items()} for run, scale in zip(runs, scales)]
    size = sum(run.channel("current_a").size * len(scale) for run, scale in zip(runs, scales))
    count, best_cost, best = [0], [math.inf], [np.asarray(theta0, dtype=float)]

    def residual(theta):
        count[0] += 1
        try:
            params = space.params(theta)
            out = []
            for run, scale in zip(runs, weights):
                res = replay(params, space.model, run, friction)
                n = run.channel("current_a").size
                out += [_error(res, run, name) / (s * math.sqrt(n)) for name, s in scale.items()]
            r = np.concatenate(out)
        except (ParameterError, SimulationError):
            r = np.full(size, PENALTY / math.sqrt(size))
        r = np.where(np.isfinite(r), r, PENALTY / math.sqrt(size))
        cost = float(r @ r)
        if cost < best_cost[0]:
            best_cost[0], best[0] = cost, np.array(theta, dtype=float)
        return r

    lo, hi = space.bounds
    x = np.clip(theta0, lo + 1e-9, hi - 1e-9)
    converged, previous = False, math.inf
    with NumericalFailure(SimulationError, "the time-domain fit"):
        while count[0] < max_evaluations:
            least_squares(residual, x, bounds=(lo, hi), method="trf", diff_step=DIFF_STEP, x_scale=X_SCALE,
                          max_nfev=max(1, (max_evaluations - count[0]) // (x.size + 1)))
            x = best[0]
            if best_cost[0] > previous - PASS_GAIN:
                converged = True
                break
            previous = best_cost[0]
        theta, r = best[0], residual(best[0])
        jac = _jacobian(residual, theta, lo, hi)
        roughness = 0.0
        for _ in range(POLISH_STEPS):
            step = np.linalg.lstsq(jac, -r, rcond=None)[0]
            trial = np.clip(theta + step, lo, hi)
            r_trial = residual(trial)
            predicted = r + jac @ (trial - theta)
            roughness = abs(float(r_trial @ r_trial - predicted @ predicted))
            if not r_trial @ r_trial < r @ r:
                break
            theta, r = trial, r_trial
            jac = _jacobian(residual, theta, lo, hi)
    params = space.params(theta)
    nrmse = [nrmse_of(replay(params, space.model, run, friction), run) for run in runs]
    excess = max([1.0] + [nrmse[k][name] / (weights[k][name] / scales[k][name]) for k in range(len(runs))
                          for name in weights[k] if FIT_CHANNELS[name]])
    cov = excess**2 * _sandwich(jac, r, runs, weights) + roughness * np.linalg.pinv(jac.T @ jac)
    at_bound = (theta <= lo + BOUND_TOLERANCE) | (theta >= hi - BOUND_TOLERANCE)
    return TimeDomainFit(theta, cov, at_bound, nrmse, count[0], converged, excess, roughness)


def _jacobian(residual, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Central differences of the residual in θ by :data:`COV_STEP` (one-sided at a bound): a secant over the
    stick-slip events a parameter's step moves, rather than the slope between two of them."""
    cols = []
    for j in range(theta.size):
        up, down = theta.copy(), theta.copy()
        up[j], down[j] = min(theta[j] + COV_STEP, hi[j]), max(theta[j] - COV_STEP, lo[j])
        cols.append((residual(up) - residual(down)) / (up[j] - down[j]))
    return np.stack(cols, axis=1)


def _sandwich(jac: np.ndarray, r: np.ndarray, runs: list, scales: list) -> np.ndarray:
    """``(JᵀJ)⁻¹ (Σ_b J_bᵀ r_b r_bᵀ J_b) (JᵀJ)⁻¹`` over blocks of :data:`BLOCK_S` of each run (all its channels)."""
    jac = np.asarray(jac)
    block_id, offset, first = np.empty(r.size, dtype=np.int64), 0, 0
    for run, scale in zip(runs, scales):
        n = run.channel("current_a").size
        per = max(1, int(round(BLOCK_S / run.dt_s)))
        ids = first + np.arange(n) // per
        for _ in scale:
            block_id[offset:offset + n] = ids
            offset += n
        first = int(ids[-1]) + 1
    g = np.zeros((first, jac.shape[1]))
    np.add.at(g, block_id, jac * r[:, None])
    bread = np.linalg.pinv(jac.T @ jac)
    return bread @ (g.T @ g) @ bread
