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
    Per test and channel, (model − measured) / (RMS of the measured) /
    √N: the squared residual is the sum of each channel's NRMSE².
Uncertainty
    The covariance of θ from the Jacobian J at the solution, by the sandwich
    ``(JᵀJ)⁻¹ (Σ_b J_bᵀ r_b r_bᵀ J_b) (JᵀJ)⁻¹`` over blocks b of
    :data:`BLOCK_S` of every test: it scales with the residual as the usual
    ``σ² (JᵀJ)⁻¹`` does, and stays honest when the residual is not white
    (model error is correlated in time). Correlations of every pair follow.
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
#: Relative step of the finite-difference Jacobian (of θ, itself of order 1).
DIFF_STEP = 2e-3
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
    """

    theta: np.ndarray
    cov: np.ndarray
    at_bound: np.ndarray
    nrmse: list
    evaluations: int


def refine(runs: list, space: ParameterSpace, theta0: np.ndarray, *, friction: bool = True,
           max_evaluations: int = 60) -> TimeDomainFit:
    """Fit θ of ``space`` to the runs from ``theta0`` (module docstring)."""
    scales = [{name: _rms(run, name) for name in _channels(run)} for run in runs]
    for run, scale in zip(runs, scales):
        dead = [name for name, s in scale.items() if not s > 0.0]
        if dead:
            raise SimulationError(f"{run.source}: channel {dead[0]} is constant: nothing to fit")
    sizes = [sum(run.channel("current_a").size for _ in scale) for run, scale in zip(runs, scales)]
    count = [0]

    def residual(theta):
        count[0] += 1
        try:
            params = space.params(theta)
            out = []
            for run, scale in zip(runs, scales):
                res = replay(params, space.model, run, friction)
                n = run.channel("current_a").size
                out += [_error(res, run, name) / (s * math.sqrt(n)) for name, s in scale.items()]
            r = np.concatenate(out)
        except (ParameterError, SimulationError):
            return np.full(sum(sizes), 1.0 / math.sqrt(sum(sizes)))  # as bad as standing still on every channel
        return np.where(np.isfinite(r), r, 1.0)

    lo, hi = space.bounds
    start = np.clip(theta0, lo + 1e-9, hi - 1e-9)
    with NumericalFailure(SimulationError, "the time-domain fit"):
        sol = least_squares(residual, start, bounds=(lo, hi), method="trf", diff_step=DIFF_STEP,
                            max_nfev=max_evaluations, x_scale=X_SCALE)
    cov = _sandwich(sol.jac, sol.fun, runs, scales)
    params = space.params(sol.x)
    return TimeDomainFit(sol.x, cov, sol.active_mask != 0,
                         [nrmse_of(replay(params, space.model, run, friction), run) for run in runs], count[0])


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
