"""The controller's computation delay, from a run's reference and measurements and the controller that ran.

The recorded valve current is what the valve received: a plant identified
from current to outputs (:mod:`.fit`) cannot see the delay between the
instant the controller read its measurements and the instant its command
reached the valve. A lab knows its controller, though (the saved design that
ran, ``shaketable design NAME --json``), and a run through it records the
reference and the channels the controller read:

Replay
    :func:`controller_commands` runs the controller (its
    :class:`~shaketable.controllers.base.DiscreteController` state space, the
    feedforward adaptation and the flow linearisation included, in the order
    of the compiled loop, :mod:`shaketable.plants.kernel`) on the recorded
    ``reference_m`` (its reference channels derived as the loop derives them,
    :func:`shaketable.simulate.reference_sources`) and on the recorded
    measured channels, each but the displacement tared at its mean over the
    first :data:`TARE_S` (the transducers are tared at rest before a test,
    as the simulated loop reads them; a run starts at rest). Its command is
    held between the controller's samples.
Match
    The amplifier adds the operating-point current and the dither to the
    delayed command: ``i[k] = u[k − d] + i₀ + dither[k]`` wherever the valve
    is not at its current limit. For each whole number of controller samples
    ``d`` from 0 to :data:`MAX_DELAY_SAMPLES`, ``i[k] − u[k − d]`` is fitted by
    least squares on a constant (and the dither's waveform in phase and in
    quadrature, when the runs' dither is given: its amplitude and phase are
    fitted, so that one run with it and another without are both matched) over the same samples for every ``d``; its residual RMS
    over the current's RMS (mean removed) is the candidate's ``residual``
    (over several runs, the RMS of their residuals). The delay is the best
    candidate. It is refused (:class:`~shaketable.errors.SimulationError`, with
    the residuals) when the best residual exceeds :data:`MATCH_MAX`: the
    current is not this controller's output (another design, other gains,
    another g-level), or when the next best is less than :data:`SEPARATION`
    times the best: the data cannot tell the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers.adaptation import POWER_FLOOR_M2
from ..controllers.base import DiscreteController
from ..errors import SimulationError
from ..simulate import reference_sources

#: Length of a run's start over which each measured channel but the displacement is tared (its mean), s.
TARE_S = 0.01
#: Largest delay tried, controller samples.
MAX_DELAY_SAMPLES = 20
#: Largest residual (RMS over the current's RMS) of the best delay for the current to be the controller's output.
MATCH_MAX = 0.05
#: Least ratio of the next best delay's residual to the best's for the best to be told apart.
SEPARATION = 2.0
#: ``derived.delay_samples`` of an identification without the controller that ran (no number: the data cannot tell).
NOT_IDENTIFIED = {"value": None, "std": None, "unit": "controller samples",
                  "status": "not identified: the recorded valve current is what the valve received, the computation "
                            "delay is before it; give the design that ran (identify --controller-file) to identify it "
                            "from the runs' reference_m and measurements"}


def _ratio(controller: DiscreteController, run) -> int:
    ratio = int(round(controller.Ts_s / run.dt_s))
    if ratio < 1 or abs(ratio * run.dt_s - controller.Ts_s) > 1e-9 * controller.Ts_s:
        raise SimulationError(f"{run.source}: sampled every {run.dt_s:g} s; the controller {controller.name} runs every "
                              f"{controller.Ts_s:g} s, which is not a whole multiple of it")
    return ratio


def controller_commands(controller: DiscreteController, run) -> np.ndarray:
    """The command (A) ``controller`` computes from ``run``'s reference and measured channels at every sample of the
    run, held between the controller's samples, before any delay (module docstring: Replay).

    Raises
    ------
    SimulationError
        A run without ``reference_m`` or a channel the controller reads, or not sampled at a whole fraction of the
        controller's sample time.
    """
    ratio = _ratio(controller, run)
    for name in ("reference_m", *controller.measurements):
        if name not in run:
            raise SimulationError(f"{run.source}: the controller {controller.name} reads {name}, which the file does "
                                  "not have: its computation cannot be replayed")
    reference = np.asarray(run.channel("reference_m"), dtype=float)
    n = reference.size
    k = np.arange(0, n, ratio)
    tare = max(1, int(round(TARE_S / run.dt_s)))
    measured = []
    for name in controller.measurements:
        x = np.asarray(run.channel(name), dtype=float)
        measured.append(x if name == "displacement_m" else x - x[:tare].mean())
    v = np.hstack([reference_sources(reference, controller.references, run.dt_s, ratio).channels()[k],
                   np.column_stack(measured)[k]])
    drive = v @ controller.B.T
    states = np.empty((k.size, controller.n_states))
    x = np.zeros(controller.n_states)
    for j in range(k.size):
        states[j] = x
        x = controller.A @ x + drive[j]
    cmd = states @ controller.C[0] + v @ controller.D[0]
    ad = controller.feedforward_adaptation
    if ad is not None:
        from scipy.signal import lfilter  # here: only an adaptive feedforward's replay needs scipy.signal

        lo, hi = ad.feedforward_inputs
        ref = v[:, ad.reference_input]
        phi = lfilter(ad.regressor[:3], (1.0, *ad.regressor[3:]), ref)
        error = ref - v[:, ad.measured_input]
        rate = controller.Ts_s / ad.time_constant_s
        power, theta = float(np.mean(reference**2)), 1.0
        thetas = np.empty(k.size)
        for j in range(k.size):
            thetas[j] = theta
            power += rate * (phi[j] ** 2 - power)
            theta = min(max(theta + rate * error[j] * phi[j] / (power + POWER_FLOOR_M2), ad.theta_min), ad.theta_max)
        cmd = cmd + (thetas - 1.0) * (v[:, lo:hi] @ controller.D[0, lo:hi])
    fl = controller.flow_linearisation
    if fl is not None:
        cmd = cmd * fl.gain(cmd, v[:, len(controller.references) + fl.channel])
    return np.repeat(cmd, ratio)[:n]


@dataclass(frozen=True)
class DelayEstimate:
    """The computation delay found (module docstring: Match).

    Attributes
    ----------
    samples : int
        The delay, controller samples.
    residual : float
        Its residual: RMS of the recorded current less the delayed command (and the fitted constant and dither) over
        the current's RMS.
    next_samples : int
        The next best delay, controller samples.
    next_residual : float
        Its residual.
    controller : str
        The controller replayed.
    tests : dict
        Run → the residual of every candidate delay 0 to :data:`MAX_DELAY_SAMPLES`.
    """

    samples: int
    residual: float
    next_samples: int
    next_residual: float
    controller: str
    tests: dict

    def as_dict(self) -> dict:
        """The JSON entry (``derived.delay_samples``): ``value``, ``unit``, how sure (``residual``, ``next_best``)."""
        return {"value": self.samples, "std": None, "unit": "controller samples", "status": "identified",
                "residual": self.residual, "next_best": {"value": self.next_samples, "residual": self.next_residual},
                "how": f"the recorded current against the command of {self.controller} replayed on the recorded "
                       "reference and measurements (least squares over whole-sample shifts)",
                "tests": sorted(self.tests)}


def identify_delay(runs, controller: DiscreteController, current_limit_a: float, *, dither=None,
                   max_samples: int = MAX_DELAY_SAMPLES) -> DelayEstimate:
    """The computation delay between ``controller``'s command and the recorded valve current of ``runs`` (module
    docstring).

    Parameters
    ----------
    runs : list
        Runs through ``controller`` (:class:`shaketable.labdata.LabRun` or alike), each with ``reference_m``,
        ``current_a`` and the channels the controller reads.
    controller : DiscreteController
        The design that ran (e.g. a saved design, :func:`shaketable.controllers.saved.load_for_run`).
    current_limit_a : float
        The valve's current limit, A: samples at it are left out (the amplifier clipped them).
    dither : Dither, optional
        The dither the runs may have had (:class:`~shaketable.controllers.dither.Dither`: its waveform and frequency;
        its amplitude and phase are fitted, 0 for a run without).
    max_samples : int
        Largest delay tried, controller samples.

    Raises
    ------
    SimulationError
        A run that cannot be replayed (:func:`controller_commands`), or a match that is poor or ambiguous (module
        docstring), with the residuals it saw.
    """
    if not runs:
        raise SimulationError("the delay: give at least one run through the controller")
    tests = {}
    for run in runs:
        ratio = _ratio(controller, run)
        command = controller_commands(controller, run)
        current = np.asarray(run.channel("current_a"), dtype=float)
        first = max_samples * ratio
        if current.size <= first + 2:
            raise SimulationError(f"{run.source}: {current.size} samples are too few to try delays up to "
                                  f"{max_samples} controller samples")
        free = np.abs(current[first:]) < current_limit_a * (1.0 - 1e-9)
        if np.count_nonzero(free) < 2:
            raise SimulationError(f"{run.source}: the valve current is at its limit throughout")
        regressors = [np.ones(current.size - first)]
        if dither is not None:  # in phase and in quadrature: a lab's dither starts at any phase
            t = np.arange(first, current.size) * run.dt_s
            regressors += [dither.current(t), dither.current(t + 0.25 / dither.frequency_hz)]
        basis = np.column_stack(regressors)[free]
        target = current[first:][free]
        scale = float(np.sqrt(np.mean((target - target.mean()) ** 2)))
        if not scale > 0.0:
            raise SimulationError(f"{run.source}: the valve current is constant: it tells no delay")
        residuals = []
        for d in range(max_samples + 1):
            e = target - command[first - d * ratio:current.size - d * ratio][free]
            fitted = np.linalg.lstsq(basis, e, rcond=None)[0]
            residuals.append(float(np.sqrt(np.mean((e - basis @ fitted) ** 2))) / scale)
        tests[run.source] = residuals
    combined = np.sqrt(np.mean(np.square(list(tests.values())), axis=0))
    order = np.argsort(combined)
    best, second = int(order[0]), int(order[1])
    estimate = DelayEstimate(best, float(combined[best]), second, float(combined[second]), controller.name, tests)
    seen = (f"the best delay, {best} samples, leaves {combined[best]:.3g} of the current's RMS, the next best, "
            f"{second} samples, {combined[second]:.3g}")
    if not combined[best] <= MATCH_MAX:
        raise SimulationError(f"the delay: the recorded valve current is not the output of the controller "
                              f"{controller.name} ({seen}; a match leaves at most {MATCH_MAX:g}): is it the design "
                              "that ran, with its settings and g-level?"
                              + ("" if dither is not None else " Or a dither the runs had and was not given?"))
    if not combined[second] >= SEPARATION * combined[best]:
        raise SimulationError(f"the delay: the runs do not tell it ({seen}: less than {SEPARATION:g} times apart)")
    return estimate


__all__ = ["NOT_IDENTIFIED", "DelayEstimate", "controller_commands", "identify_delay"]
