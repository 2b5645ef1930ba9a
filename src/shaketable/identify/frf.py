"""First estimate of a machine's parameters from its measured frequency responses.

A lab's identification test records the valve current and the table's
response. Their frequency responses, valve current → acceleration and valve
current → load pressure (Welch averages, H1 and coherence by
:func:`shaketable.drive.identification.estimate_frf`; H1 because the
recorded current is the valve's input without sensor noise), are compared
with those of the plant model linearised at rest (:func:`shaketable.linearize.linearize`,
eq. 9: valve 2nd order of eq. 2, orifice gains of eq. 3, oil column of eq. 5,
the mass of eq. 7) and the free parameters are fitted to them in the log
(``log H_model − log H_measured``, real and imaginary parts: relative gain
and phase), each bin weighted by its coherence ``γ² / (1 − γ²)`` (capped),
where the coherence is at least :data:`COHERENCE_MIN`.

The friction of eq. 2 has no linear response: this stage leaves it as it
starts, and the valve's gain it sees is the one at the test's level (a spool
in stick-slip looks like a smaller valve). It gives the starting point of
the time-domain refinement (:mod:`shaketable.identify.fit`), which fits the
nonlinear model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..drive.identification import estimate_frf
from ..errors import NumericalFailure, ParameterError, SimulationError
from ..linearize import linearize
from ..motion.spectra import log_spaced_bins
from .space import ParameterSpace

#: Channels whose response to the valve current is fitted: (name, index of the row of the linear model).
FRF_CHANNELS = ("acceleration_m_s2", "load_pressure_pa")
#: Least coherence of a bin the linear fit uses.
COHERENCE_MIN = 0.5
#: Cap of the weight ``γ² / (1 − γ²)`` of a bin (γ² = 0.99).
WEIGHT_MAX = 99.0
#: Frequency resolution of the Welch segments, Hz.
RESOLUTION_HZ = 0.5
#: Bins fitted, log-spaced over the band with coherence.
N_BINS = 150


@dataclass(frozen=True, eq=False)
class MeasuredFrf:
    """The frequency responses of one test, valve current → each of :data:`FRF_CHANNELS`.

    Attributes
    ----------
    source : str
        The test it was measured on.
    f_hz : numpy.ndarray
        Frequencies, Hz.
    response : dict
        Channel → complex response ((m/s²)/A, Pa/A).
    coherence : dict
        Channel → ordinary coherence γ², in [0, 1].
    """

    source: str
    f_hz: np.ndarray
    response: dict
    coherence: dict

    def band_hz(self, channel: str) -> tuple[float, float] | None:
        """Lowest and highest frequency with coherence ≥ :data:`COHERENCE_MIN` (None: none)."""
        good = np.flatnonzero((self.coherence[channel] >= COHERENCE_MIN) & (self.f_hz > 0.0))
        return None if good.size == 0 else (float(self.f_hz[good[0]]), float(self.f_hz[good[-1]]))


def measure_frf(run) -> MeasuredFrf:
    """The measured responses of a test run (``current_a`` and the channels of :data:`FRF_CHANNELS` it has)."""
    current = run.channel("current_a")
    nperseg = int(round(1.0 / (RESOLUTION_HZ * run.dt_s)))
    if 2 * nperseg > current.size:
        raise SimulationError(f"{run.source}: {current.size * run.dt_s:.3g} s is too short for a frequency response "
                              f"at {RESOLUTION_HZ:g} Hz resolution (at least {2 / RESOLUTION_HZ:g} s)")
    response, coherence = {}, {}
    for name in FRF_CHANNELS:
        if name in run:
            f, h, coh = estimate_frf(current - current.mean(), run.channel(name) - run.channel(name).mean(),
                                     run.dt_s, nperseg, "H1")
            response[name], coherence[name] = h, coh
    if not response:
        raise SimulationError(f"{run.source}: needs acceleration_m_s2 or load_pressure_pa besides current_a")
    return MeasuredFrf(run.source, f, response, coherence)


def model_frf(params, model: str, f_hz: np.ndarray) -> dict[str, np.ndarray]:
    """The plant model's responses valve current → acceleration and → load pressure, linearised at rest (eq. 9)."""
    lin = linearize(params, model)
    a, b = lin.A, lin.B[:, lin.inputs.index("i")]
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    x = np.linalg.solve(s[:, None, None] * np.eye(a.shape[0]) - a, np.broadcast_to(b, (s.size, b.size))[..., None])
    x = x[..., 0]
    return {"acceleration_m_s2": x @ a[1] + b[1], "load_pressure_pa": x[:, 2]}


def _bins(frf: MeasuredFrf, channel: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Log-spaced bins of the band with coherence: frequencies, measured response, weight."""
    band = frf.band_hz(channel)
    if band is None:
        return None
    f, h, coh = frf.f_hz, frf.response[channel], frf.coherence[channel]
    wanted = log_spaced_bins(f, *band, N_BINS)
    wanted = wanted[(wanted < f.size) & (coh[np.minimum(wanted, f.size - 1)] >= COHERENCE_MIN)]
    weight = np.minimum(coh[wanted] / (1.0 - coh[wanted]), WEIGHT_MAX)
    return f[wanted], h[wanted], weight


def fit_frf(frfs: list[MeasuredFrf], space: ParameterSpace) -> tuple[np.ndarray, float]:
    """The linear-stage estimate of ``space``'s free parameters (its normalised vector) and the weighted RMS of the
    log-response misfit (relative gain and phase, 1 = 100 %)."""
    data = [(name, bins) for frf in frfs for name in frf.response if (bins := _bins(frf, name)) is not None]
    if not data:
        raise SimulationError("no frequency response with coherence >= "
                              f"{COHERENCE_MIN:g}: the tests do not excite the machine above its noise")
    linear = [j for j, key in enumerate(space.keys) if key not in space.left_by_frf]

    def residual(z):
        theta = space.start.copy()
        theta[linear] = z
        try:
            params = space.params(theta)
            out = []
            for name, (f, h, w) in data:
                ratio = model_frf(params, space.model, f)[name] / h
                out.append(np.tile(np.sqrt(w), 2) * np.concatenate([np.log(np.abs(ratio)), np.angle(ratio)]))
            r = np.concatenate(out)
        except (ParameterError, SimulationError, np.linalg.LinAlgError):
            return np.full(sum(2 * d[1][0].size for d in data), 1e3)
        return np.where(np.isfinite(r), r, 1e3)

    lo, hi = space.bounds
    with NumericalFailure(SimulationError, "the frequency-response fit"):
        sol = least_squares(residual, space.start[linear], bounds=(lo[linear], hi[linear]), x_scale=1.0,
                            method="trf")
    theta = space.start.copy()
    theta[linear] = sol.x
    total_weight = sum(2 * d[1][2].sum() for d in data)
    return theta, float(np.sqrt(2.0 * sol.cost / total_weight))
