"""Identify a machine from its test data: ``shaketable identify`` and its Python API.

:func:`identify_machine` takes a lab's identification tests (each a run with
``current_a``, ``displacement_m`` and ``acceleration_m_s2`` and/or
``load_pressure_pa``, e.g. a :class:`shaketable.labdata.LabRun`) and returns
the :class:`~.result.Identification` of the machine:

1. the frequency responses valve current → acceleration and → load
   pressure of each test and a linear fit of the plant model to each
   (:mod:`.frf`): the starting values are those of the test the linear
   model fits best (the one the spool's stick-slip distorts least: the
   highest level, in practice; a low-level test's fit is off by tens of %);
2. the time-domain fit of the nonlinear model with friction, driven by the
   recorded valve current, over the first :data:`FIT_WINDOW_S` of each test
   (:mod:`.fit`: noise-weighted, run to convergence), with the covariance of
   the parameters (inflated by the refit's excess over the noise and by the
   cost's roughness);
3. each parameter identified or not (pinned at a bound, too uncertain, not
   told apart from 0: :func:`.result.parameter_entries`); the model refused
   when its refit error is far above the sensors' noise
   (:data:`REFUSE_FACTOR`, :func:`noise_floor`).

:func:`predict_run` replays a held-out run through the controller on a
parameter set (``--validate``): the identified machine's prediction of it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ..errors import SimulationError
from ..metrics import PSA_TOLERANCE, band_limited, psa_pair
from ..params import ShakerParameters, default_parameters
from ..plants import build_plant
from ..sensors import Sensors
from ..simulate import simulate
from .fit import FIT_CHANNELS, MAX_EVALUATIONS, noise_floor, refine, white_noise_rms
from .frf import measure_frf, fit_frf
from .result import Identification, correlations, derived_quantities, parameter_entries
from .space import ParameterSpace

#: Length of each test the time-domain fit runs on (from its start, where the table rests), s.
FIT_WINDOW_S = 6.0
#: The model is refused when a test's refit NRMSE of acceleration or pressure exceeds the noise floor's by this
#: factor and by :data:`REFUSE_MARGIN` (absolute).
REFUSE_FACTOR = 3.0
REFUSE_MARGIN = 0.02
#: Least length of a test, s.
MIN_TEST_S = 4.0


class _Window:
    """The first ``n`` samples of a run (the same interface)."""

    def __init__(self, run, n: int):
        self.source, self.dt_s = run.source, run.dt_s
        self.channels = {name: np.asarray(run.channel(name))[:n] for name in run.channels}

    def channel(self, name: str) -> np.ndarray:
        return self.channels[name]

    def __contains__(self, name: str) -> bool:
        return name in self.channels


def identify_machine(runs, base: ShakerParameters | None = None, *, g_level: float | None = None,
                     model: str = "rigid", friction: bool = True, window_s: float = FIT_WINDOW_S,
                     max_evaluations: int = MAX_EVALUATIONS, base_origin: str = "the default parameter set",
                     progress: Callable[[str], None] | None = None) -> Identification:
    """Identify the machine that recorded ``runs`` (module docstring).

    Parameters
    ----------
    runs : list
        The identification tests (:class:`shaketable.labdata.LabRun` or alike: ``source``, ``dt_s``,
        ``channel(name)``, ``name in run``), recorded at the same g-level.
    base : ShakerParameters, optional
        The parameter set the fit starts from and whose unfitted entries the machine keeps (default: the shipped
        set), at ``g_level`` if given.
    model : str
        Plant model fitted (:data:`shaketable.plants.PLANT_MODELS`).
    friction : bool
        Fit the valve friction of eq. 2 (at g > 0).
    window_s : float
        Length of each test the time-domain fit runs on, s.
    max_evaluations : int
        Most evaluations of the time-domain fit's residual.
    progress : callable, optional
        ``progress(line)`` when each stage of the fit (steps 1 and 2 of the module docstring) ends, ``line`` saying
        what it found and its wall time (the command line's progress).
    """
    start = time.perf_counter()
    base = default_parameters() if base is None else base
    if g_level is not None:
        base = base.at_g(g_level)
    if not runs:
        raise SimulationError("identify: give at least one test")
    for run in runs:
        run.channel("current_a"), run.channel("displacement_m")
        n = run.channel("current_a").size
        if n * run.dt_s < MIN_TEST_S:
            raise SimulationError(f"{run.source}: {n * run.dt_s:.3g} s is too short a test (at least {MIN_TEST_S:g} s)")
    space = ParameterSpace.around(base, model, friction)
    frfs = [measure_frf(run) for run in runs]
    theta0, misfit = min((fit_frf([frf], space) for frf in frfs), key=lambda fit: fit[1])
    if progress is not None:
        progress(f"frequency responses and linear fits of {len(runs)} test(s): best misfit {misfit:.3g} in "
                 f"relative gain and phase ({time.perf_counter() - start:.1f} s)")
    windows = [_Window(run, min(run.channel("current_a").size, int(round(window_s / run.dt_s)))) for run in runs]
    fit = refine(windows, space, theta0, friction=friction, max_evaluations=max_evaluations)
    if progress is not None:
        progress(f"time-domain fit: {fit.evaluations} evaluations, {'converged' if fit.converged else 'not converged'}"
                 f" ({time.perf_counter() - start:.1f} s in all)")
    entries = parameter_entries(space, fit.theta, fit.cov, fit.at_bound)
    kept = fit.theta.copy()
    for j, key in enumerate(space.keys):  # what the data cannot tell keeps its base value
        if entries[key].value is None:
            kept[j] = space.start[j]
    scores, refused = {}, []
    for run, window, nrmse in zip(runs, windows, fit.nrmse):
        floor = {name: noise_floor(window, name) for name in nrmse if FIT_CHANNELS[name]}
        scores[run.source] = {"nrmse": nrmse, "noise_floor": floor}
        for name in floor:
            if nrmse[name] > max(REFUSE_FACTOR * floor[name], floor[name] + REFUSE_MARGIN):
                refused.append(f"{run.source}: {name} refits with NRMSE {nrmse[name]:.3g}, its noise alone leaves "
                               f"{floor[name]:.3g}")
    verdict = None
    if refused:
        verdict = (f"the {model} model does not fit these tests ({'; '.join(refused)}): its parameters would be a "
                   "wrong fit (another plant model, an unmodelled delay or a nonlinearity?)")
    return Identification(space.params(kept), model, [run.source for run in runs], entries,
                          correlations(space, fit.theta, fit.cov), derived_quantities(space, fit.theta, fit.cov), scores,
                          verdict, frfs, misfit, base_origin, fit.evaluations, time.perf_counter() - start,
                          fit.converged, fit.excess, fit.roughness)


#: The channels a prediction is scored on, with the mean removed (True) or not; the centred ones are also scored in
#: the band of the shake (:func:`predict_run`).
PREDICTED = {"current_a": True, "load_pressure_pa": True, "displacement_m": False}
#: Highest frequency of the periods whose PSA ratio a prediction is scored on, and of the band its current and
#: pressure are scored in, Hz (issue 24: the PSA up to 50 Hz).
PREDICTED_PSA_MAX_HZ = 50.0


def predict_run(params: ShakerParameters, run, controller, *, model: str = "rigid", delay_samples: int = 1,
                dither=None) -> dict:
    """``params``'s prediction of a held-out ``run`` through ``controller``, scored (``--validate``).

    The plant ``params`` tracks the run's ``reference_m`` through the controller with ``delay_samples`` of
    computation delay and the ``dither``. Returns

    ``nrmse``
        The predicted valve current and load pressure (each with its mean removed) and displacement against the
        recorded ones (RMS of the error over RMS of the recorded);
    ``noise_floor``
        The NRMSE the recorded channel's own white noise leaves (:func:`noise_floor`: a perfect prediction scores
        that, not 0);
    ``in_band``
        ``band_hz``, ``how``, and the ``nrmse`` and ``noise_floor`` of the current and the pressure with both the
        predicted and the recorded band-limited (:func:`shaketable.metrics.band_limited`, an ideal band-pass by
        :func:`shaketable.fftfilter.fft_filter`) to the band the PSA is scored over, 1 / duration to
        :data:`PREDICTED_PSA_MAX_HZ`: a transducer's white noise spreads to Nyquist, the shake does not (its noise
        floor there is the white noise's share of the band, ``σ √(2 B dt)``, over the in-band RMS);
    ``psa_ratio_min``, ``psa_ratio_max``, ``psa_within_10pct``
        When the run has ``acceleration_m_s2``: the 5 %-damped PSA of the predicted over the recorded table
        acceleration at the periods of that band (:func:`shaketable.metrics.psa_pair`), the fraction of them within
        ±10 %.
    """
    reference = run.channel("reference_m")
    res = simulate(build_plant(params, model), controller, reference, sample_time_s=run.dt_s,
                   sensors=Sensors(delay_samples=delay_samples), dither=dither)
    band = (1.0 / (reference.size * run.dt_s), PREDICTED_PSA_MAX_HZ)
    nrmse, floors, band_nrmse, band_floors = {}, {}, {}, {}
    for name, centred in PREDICTED.items():
        if name not in run:
            continue
        measured, predicted = np.asarray(run.channel(name)), getattr(res, name)
        if centred:
            measured, predicted = measured - measured.mean(), predicted - predicted.mean()
            in_band = band_limited(measured, run.dt_s, band)
            band_nrmse[name] = _nrmse(band_limited(predicted, run.dt_s, band), in_band)
            band_floors[name] = (white_noise_rms(measured) * math.sqrt(2.0 * (band[1] - band[0]) * run.dt_s)
                                 / _rms(in_band))
        nrmse[name] = _nrmse(predicted, measured)
        floors[name] = noise_floor(run, name)
    out: dict = {"nrmse": nrmse, "noise_floor": floors,
                 "in_band": {"band_hz": list(band), "how": "the band the PSA is scored over (1 / duration to "
                             f"{PREDICTED_PSA_MAX_HZ:g} Hz), predicted and recorded alike",
                             "nrmse": band_nrmse, "noise_floor": band_floors}}
    if "acceleration_m_s2" in run:
        measured = np.asarray(run.channel("acceleration_m_s2"))
        _, psa_measured, psa_predicted = psa_pair(measured, res.acceleration_m_s2, run.dt_s, band)
        ratio = psa_predicted / psa_measured
        out.update(psa_ratio_min=float(ratio.min()), psa_ratio_max=float(ratio.max()),
                   psa_within_10pct=float(np.mean(np.abs(ratio - 1.0) <= PSA_TOLERANCE)))
    return out


def _rms(x: np.ndarray) -> float:
    return math.sqrt(float(np.mean(np.square(x))))


def _nrmse(predicted: np.ndarray, measured: np.ndarray) -> float:
    """RMS of ``predicted − measured`` over RMS of ``measured`` (NaN for a null measured)."""
    rms = _rms(measured)
    return _rms(predicted - measured) / rms if rms > 0 else float("nan")


__all__ = ["FIT_WINDOW_S", "Identification", "identify_machine", "noise_floor", "predict_run"]
