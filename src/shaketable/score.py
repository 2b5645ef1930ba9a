"""A shake a lab ran, scored like a simulation: the measured response aligned on its target, then the metrics.

A lab's recording starts at any offset from the target it played. The
response (a :class:`~shaketable.labdata.LabRun`) is aligned on the target
by cross-correlation:

1. the pair correlated is, by default, the *reference* the controller was
   given (``reference_m``, when the recording has it) against the target
   displacement: that finds the recording's offset alone, and the table's
   own lag behind its reference is kept and scored (``delay_s``, ``nrmse``);
   without it, the table acceleration against the target's (or the
   displacement against the target's): the offset found then includes the
   table's lag, which the alignment takes away (a warning says so);
2. the correlation (both signals less their means, zero-padded FFTs) peaks
   at a whole lag; on the stretch of the response that lag puts under the
   target, the delay ``simulate`` scores
   (:func:`~shaketable.metrics.time_delay`: the parabola through the peak of
   their correlation and its two neighbours) gives the rest, to a fraction of
   a sample;
3. every channel is shifted by that fraction on the bins of its zero-padded
   FFT (a phase ``exp(2πi f δ)``, :func:`shaketable.fftfilter.fft_filter`, the
   line through its end values taken out first and shifted exactly, so that
   the ends ring not), then cut to the target's samples by the whole lag.

The aligned response is then scored by the code ``simulate`` scores its run
with: the target's side :func:`~shaketable.metrics.reference_target` (a
record's reference, its acceleration scores over the scored band of
:func:`~shaketable.metrics.metrics_band`) or
:func:`~shaketable.metrics.prepare_target` (a model-scale target file), and
:meth:`~shaketable.metrics.TrackingTarget.metrics` of the measured
displacement and acceleration, :func:`~shaketable.metrics.control_effort` of
the command when it was recorded. Every metric name of the catalogue
(:data:`~shaketable.metrics.METRICS`) is given; those a recording cannot tell
(the simulation's limits, a missing channel's) are None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.fft import irfft, rfft

from .errors import LabDataError, ParameterError
from .fftfilter import fast_length, fft_filter
from .labdata import LabRun
from .metrics import (METRICS, acceleration_from_displacement, control_effort, metrics_band, prepare_target,
                      psa_outside_band, reference_target, score_warnings, time_delay)

from .shipped import ALIGNMENTS

#: Channels of the response that are aligned and kept (those scored, and the valve's for the figures).
SCORED_CHANNELS = ("displacement_m", "acceleration_m_s2", "reference_m", "command_a", "current_a")
#: Refinements of the alignment (:func:`correlation_lag`) before it is refused as not settling.
MAX_REFINEMENTS = 4
#: Relative difference of the target's and the response's sample periods accepted.
DT_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class ShakeTarget:
    """The model-scale target of a shake: displacement (m) and/or acceleration (m/s²) at ``dt_s``.

    Made by :func:`shake_target` from a :class:`~shaketable.motion.Reference` or
    a :class:`~shaketable.labdata.LabRun`; ``reference`` is the former, if any.
    """

    dt_s: float
    displacement_m: np.ndarray | None
    acceleration_m_s2: np.ndarray  # the displacement's second difference when the target has none
    psa_band_hz: tuple[float, float]
    band_how: str
    band_hz: tuple[float, float] | None  # the record's band (displacement-side ratios), None for a target file
    source: str
    notes: tuple[str, ...] = ()
    reference: Any = None  # the Reference it came from, if any

    @property
    def npts(self) -> int:
        return int(self.acceleration_m_s2.size)

    @property
    def t_s(self) -> np.ndarray:
        return self.dt_s * np.arange(self.npts)


def shake_target(target, psa_band_hz: tuple[float, float] | None = None,
                 time_scale: float | None = None) -> ShakeTarget:
    """The target of :func:`score_shake`: a :class:`~shaketable.motion.Reference` or a model-scale target
    :class:`~shaketable.labdata.LabRun` (``displacement_m`` and/or ``acceleration_m_s2``).

    The scored band is ``psa_band_hz`` if given, else a reference's
    (:func:`~shaketable.metrics.metrics_band`), else for a target file the
    prototype's 0.1-10 Hz × ``time_scale`` (N_t, needed then), capped at Nyquist.
    """
    from .metrics import check_band
    from .motion import Reference
    from .motion.scaling import SCORED_PROTOTYPE_BAND_HZ

    if isinstance(target, Reference):
        band, how = metrics_band(target, psa_band_hz, "psa_band_hz")
        return ShakeTarget(target.dt_s, target.displacement_m, target.acceleration_m_s2, band, how,
                           target.band_hz, "the reference", reference=target)
    if not isinstance(target, LabRun):
        raise ParameterError(f"score: the target must be a Reference or a LabRun, got {type(target).__name__}")
    disp = target.channels.get("displacement_m")
    acc = target.channels.get("acceleration_m_s2")
    if disp is None and acc is None:
        target.channel("displacement_m")  # the error naming the file and its columns
    notes: tuple[str, ...] = ()
    if acc is None:
        assert disp is not None  # one of the two, checked above
        acc = acceleration_from_displacement(disp, target.dt_s)
        notes = (f"{target.source} has no acceleration_m_s2: the target acceleration is its displacement's second "
                 "difference",)
    if psa_band_hz is not None:
        band, how = check_band(psa_band_hz, "psa_band_hz"), "given (psa_band_hz)"
    elif time_scale is None:
        raise ParameterError(f"{target.source}: a target file has no record to take the scored band from: give the "
                             "time scale (--g or --time-scale) or the band (--psa-band-hz LO HI)")
    else:
        lo, hi = SCORED_PROTOTYPE_BAND_HZ
        nyquist = 0.5 / target.dt_s
        band = (lo * time_scale, min(hi * time_scale, nyquist))
        if not band[0] < band[1]:
            raise ParameterError(f"the prototype band {lo:g}-{hi:g} Hz at time scale {time_scale:g} lies above the "
                                 f"Nyquist frequency {nyquist:g} Hz of {target.source}")
        how = f"prototype {lo:g}-{hi:g} Hz x time scale {time_scale:g} (Table 1)"
    return ShakeTarget(target.dt_s, disp, acc, band, how, None, target.source, notes)


@dataclass(frozen=True, eq=False)
class ShakeScore:
    """A measured shake scored against its target (:func:`score_shake`).

    Attributes
    ----------
    alignment_shift_s : float
        Time of the response's recording at which the target's first sample
        is found, s (the response's ``t0_s`` included).
    aligned_on : str
        The pair correlated (a key of :data:`ALIGNMENTS`).
    metrics : dict
        Every name of :data:`~shaketable.metrics.METRICS`, as ``simulate --json``
        gives them; None where the recording cannot tell.
    metrics_band_hz : (float, float)
        Band of the acceleration scores, Hz (as clipped to the run).
    band_how : str
        How that band was chosen.
    psa_outside_band : dict or None
        :func:`~shaketable.metrics.psa_outside_band` over the rest of a record's band.
    warnings : list of str
    target : ShakeTarget
    response : dict of str to numpy.ndarray
        The response's channels aligned on the target's samples (SI).
    """

    alignment_shift_s: float
    aligned_on: str
    metrics: dict[str, Any]
    metrics_band_hz: tuple[float, float]
    band_how: str
    psa_outside_band: dict[str, Any] | None
    warnings: list[str]
    target: ShakeTarget = field(repr=False)
    response: dict[str, np.ndarray] = field(repr=False)

    @property
    def t_s(self) -> np.ndarray:
        """The target's sample times, s (those of the aligned response)."""
        return self.target.t_s

    @property
    def acceleration_m_s2(self) -> np.ndarray:
        """The aligned table acceleration, m/s² (what :func:`shaketable.figures.run.draw_acceleration` draws)."""
        return self.response["acceleration_m_s2"]

    def as_dict(self) -> dict[str, Any]:
        """The JSON of ``shaketable score --json``."""
        return {"alignment_shift_s": self.alignment_shift_s, "aligned_on": self.aligned_on, "metrics": self.metrics,
                "metrics_band_hz": list(self.metrics_band_hz), "metrics_band_how": self.band_how,
                "psa_outside_band": self.psa_outside_band, "warnings": list(self.warnings)}


def correlation_lag(w: np.ndarray, y: np.ndarray, dt_s: float) -> float:
    """The lag (samples, fractional) at which ``y`` best matches ``w``: ``y[i + lag] ≈ w[i]`` (module docstring).

    First the whole lag of the peak of the cross-correlation over every lag
    from ``-(w.size - 1)`` to ``y.size - 1`` (both histories less their means,
    zero-padded FFTs); then, on the stretch of ``y`` that lag puts under
    ``w``, the delay ``simulate`` scores (:func:`~shaketable.metrics.time_delay`:
    the same correlation on equal lengths, its peak refined by a parabola),
    taken again until the stretch moves by less than half a sample.
    """
    w = np.asarray(w, dtype=float)
    y = np.asarray(y, dtype=float)
    n = fast_length(w.size + y.size - 1)
    c = irfft(np.conj(rfft(w - w.mean(), n)) * rfft(y - y.mean(), n), n)
    lags = np.concatenate([np.arange(y.size), np.arange(-(w.size - 1), 0)])
    c = np.concatenate([c[: y.size], c[n - (w.size - 1):]])
    k = int(np.argmax(c))
    if not c[k] > 0.0:
        raise ParameterError("score: the response does not correlate with the target (a constant or silent channel)")
    whole = int(lags[k])
    for _ in range(MAX_REFINEMENTS):
        rest = time_delay(w, shifted(y, dt_s, whole, w.size), dt_s) / dt_s
        if abs(rest) < 0.5:
            return whole + rest
        whole += int(round(rest))
    raise ParameterError(f"score: the alignment does not settle (still {rest:.3g} samples off after "
                         f"{MAX_REFINEMENTS} refinements): the response does not look like the target")


#: Samples either side of the stretch a fractional shift works on (its FFT's edges).
_MARGIN = 16


def shifted(x: np.ndarray, dt_s: float, lag: float, n: int) -> np.ndarray:
    """``x`` read at samples ``lag, lag + 1, ..., lag + n - 1`` (a fractional ``lag``; module docstring, step 3);
    samples before its start or after its end take its first or last value."""
    x = np.asarray(x, dtype=float)
    whole = math.floor(lag)
    delta = lag - whole
    if delta == 0.0:
        return x[np.clip(np.arange(whole, whole + n), 0, x.size - 1)]
    x = x[np.clip(np.arange(whole - _MARGIN, whole + n + _MARGIN), 0, x.size - 1)]
    k = np.arange(x.size)
    line = x[0] + (x[-1] - x[0]) * k / (x.size - 1)  # taken out so the ends join: no ringing
    rest = fft_filter(x - line, dt_s, lambda f: np.exp(2j * np.pi * f * delta * dt_s))
    return (rest + x[0] + (x[-1] - x[0]) * (k + delta) / (x.size - 1))[_MARGIN: _MARGIN + n]


def score_shake(target, response: LabRun, *, psa_band_hz: tuple[float, float] | None = None,
                time_scale: float | None = None, align_on: str | None = None) -> ShakeScore:
    """Score a measured shake against its target (module docstring).

    Parameters
    ----------
    target : Reference or LabRun or ShakeTarget
        The model-scale target: a record's reference
        (:func:`~shaketable.motion.prepare_reference`, at the response's
        sample period) or a target file's run (``displacement_m`` and/or
        ``acceleration_m_s2``).
    response : LabRun
        The recording (``acceleration_m_s2`` and/or ``displacement_m``; with
        ``reference_m`` the alignment finds the recording's offset alone).
    psa_band_hz : (float, float), optional
        Band of the acceleration scores, Hz (default: :func:`shake_target`'s).
    time_scale : float, optional
        N_t of a target file (its default scored band).
    align_on : str, optional
        A key of :data:`ALIGNMENTS` (default: the first the two hold).

    Returns
    -------
    ShakeScore

    Raises
    ------
    LabDataError
        A response without the channels needed, or at another sample period.
    ParameterError
        An alignment that is not one of :data:`ALIGNMENTS`, or nothing to correlate.
    """
    goal = target if isinstance(target, ShakeTarget) else shake_target(target, psa_band_hz, time_scale)
    if not math.isclose(goal.dt_s, response.dt_s, rel_tol=DT_TOLERANCE):
        raise LabDataError(f"{response.source}: sampled every {response.dt_s:.6g} s, the target every "
                           f"{goal.dt_s:.6g} s: record (or resample) the response at the target's rate")
    if "acceleration_m_s2" not in response and "displacement_m" not in response:
        response.channel("acceleration_m_s2")  # the error naming the file and its columns
    histories = {"displacement": goal.displacement_m, "acceleration": goal.acceleration_m_s2}
    usable = [name for name, (channel, history) in ALIGNMENTS.items()
              if channel in response and histories[history] is not None]
    if align_on is None:
        if not usable:
            raise ParameterError(f"score: {response.source} has no channel the target can be aligned on")
        align_on = usable[0]
    elif align_on not in ALIGNMENTS:
        raise ParameterError(f"align_on: must be one of {', '.join(ALIGNMENTS)}, got {align_on!r}")
    elif align_on not in usable:
        channel, history = ALIGNMENTS[align_on]
        if channel not in response:
            response.channel(channel)
        raise ParameterError(f"align_on {align_on}: the target has no {history}")
    channel, history = ALIGNMENTS[align_on]
    goal_history = histories[history]
    assert goal_history is not None  # usable, checked above
    lag = correlation_lag(goal_history, response.channel(channel), response.dt_s)
    n, dt = goal.npts, goal.dt_s
    aligned = {name: shifted(x, dt, lag, n) for name, x in response.channels.items() if name in SCORED_CHANNELS}
    warnings = list(goal.notes)
    if align_on != "reference":
        warnings.append(f"aligned on the table's {history} ({response.source} has no reference_m): the table's own "
                        "lag behind the target is taken away with the offset (delay_s, nrmse and acc_nrmse are "
                        "those of the response moved onto the target)")
    before, after = max(0.0, -lag), max(0.0, lag + n - response.npts)
    if before > 0.5 or after > 0.5:
        warnings.append(f"the recording misses {before * dt:.3g} s before and {after * dt:.3g} s after the "
                        f"target's {(n - 1) * dt:.3g} s: those samples are taken as its first and last values")
    disp, acc = aligned.get("displacement_m"), aligned.get("acceleration_m_s2")
    if acc is None:
        assert disp is not None  # the response holds one of the two, checked above
        acc = acceleration_from_displacement(disp, dt)
        warnings.append(f"{response.source} has no acceleration_m_s2: the table acceleration scored is its "
                        "displacement's second difference")
    out: dict[str, Any] = {}
    outside = None
    if goal.displacement_m is not None and disp is not None:
        tracking = (reference_target(goal.reference, goal.psa_band_hz) if goal.reference is not None else
                    prepare_target(goal.t_s, goal.displacement_m, target_acceleration_m_s2=goal.acceleration_m_s2,
                                   psa_band_hz=goal.psa_band_hz))
        out.update(tracking.metrics(disp, acc))
    else:
        from .metrics import prepare_acceleration_target

        out.update(prepare_acceleration_target(goal.acceleration_m_s2, dt, goal.psa_band_hz).scores(acc))
        warnings.append("no displacement in " + (response.source if disp is None else goal.source)
                        + ": only the acceleration scores are given")
    if out.get("fourier_ratio") is not None:
        warnings.append("fourier_ratio and rs_ratio* take the table acceleration from the measured displacement's "
                        "second difference, which multiplies its sensor's noise by (2 pi f)^2: read psa_ratio_* "
                        "(from the measured acceleration) first")
    if "command_a" in aligned:
        out.update(control_effort(aligned["command_a"], dt))
    if goal.band_hz is not None:
        outside = psa_outside_band(goal.acceleration_m_s2, acc, dt, goal.psa_band_hz, goal.band_hz)
    metrics = {name: out.get(name) for name in METRICS}
    warnings += score_warnings(out, outside)
    band = (out["psa_band_lo_hz"], out["psa_band_hi_hz"])
    return ShakeScore(lag * dt + response.t0_s, align_on, metrics, band, goal.band_how, outside, warnings, goal,
                      {**({} if disp is None else {"displacement_m": disp}), "acceleration_m_s2": acc,
                       **{k: v for k, v in aligned.items() if k not in ("displacement_m", "acceleration_m_s2")}})
