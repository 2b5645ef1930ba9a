"""Tracking quality of a shaking-table run: reference w(t) against output y(t).

The paper scores a run by the spectral index of eq. 17 (:func:`index_eq17`).
Geotechnical users also judge a shake by how well its time history, Fourier
amplitudes and 5 %-damped response spectrum match the target;
:func:`run_metrics` returns all of these from the two displacement histories.

The displacement-side spectral ratios (``fourier_ratio``, ``rs_ratio*``)
take accelerations from the displacement histories, the same way for w and y
(:func:`~shaketable.motion.motion.acceleration_from_displacement`), so that they compare like for like.

A soil model feels the table's acceleration, so a run is also scored on it
(:func:`acceleration_scores`): the *table acceleration the plant computes*
against the *target acceleration of the reference*, both exact at the
samples. A double difference of the displacements would not do: the
reference displacement is the exact double integral of an acceleration
linear between samples (:func:`~shaketable.motion.processing.integrate`), so
its second difference is the filtered ``(a[k-1] + 4 a[k] + a[k+1]) / 6`` of
the target, ``(2 + cos 2πf dt) / 3`` of it at f (−6 % at 500 Hz on a 5 kHz
grid, −67 % at Nyquist), and the table's second difference filters its
acceleration in yet another way; at model-scale frequencies (hundreds of Hz)
both would bias the scores.

Band. The acceleration scores cover a band (``psa_band_hz``); for a
:class:`~shaketable.motion.Reference` it is by default its
:attr:`~shaketable.motion.Reference.scored_band_hz`, the prototype band that
matters to the soil (0.1-10 Hz within the record's processed band) times the
time scale (:func:`shaketable.motion.scaling.scored_band`, :func:`metrics_band`).
A score over a band says nothing of the rest: :func:`psa_outside_band` gives
the PSA ratio over the other periods of the record's band, and
:func:`score_warnings` says when it, or the peak acceleration, is off by more
than :data:`PSA_TOLERANCE`.

Catalogue. Every metric a run reports is one :class:`MetricSpec` in
:data:`METRICS` (its name, label, unit, format, which way is better, which
tables show it, how it is computed); :func:`score_run` computes them all,
and every table, CSV, JSON, campaign criterion and report reads them from
there. A new metric is one function and one :func:`register_metric` line.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.fft import irfft, rfft

from .errors import ParameterError
from .fftfilter import fast_length, fft_filter
from .motion.motion import acceleration_from_displacement
from .motion.spectra import fourier_amplitude, response_spectrum, spectral_band
from .registry import Registry

#: Tolerance of ``psa_within_10pct``: a period counts when PSA_y / PSA_w is within 1 ± this.
PSA_TOLERANCE = 0.10

#: Where a metric is computed: the displacement side of :meth:`TrackingTarget.metrics`, the acceleration
#: scores (:meth:`AccelerationTarget.scores`, with a target acceleration), :func:`control_effort`, what the
#: simulation says of its limits, or the spec's own ``compute`` (a registered metric).
SOURCES = ("displacement", "acceleration", "effort", "limits", "custom")

#: The tables that show a metric (:attr:`MetricSpec.views`): the study's tables (Markdown, HTML), the iterated
#: table (a score of every run of a drive iteration, :func:`shaketable.drive.iteration.iteration_scores`: the
#: displacement NRMSE and the acceleration scores only) and the lines ``shaketable simulate`` prints.
VIEWS = ("study", "iterated", "simulate")

#: Which way a metric is better: lower, higher, closest to one; None for a number that describes the run or its
#: band rather than its quality.
BETTER = ("lower", "higher", "one", None)


@dataclass(frozen=True)
class MetricSpec:
    """One metric of a run: its name, how it is shown, which way is better, how it is computed.

    Attributes
    ----------
    name : str
        Key of the metric in every dict, CSV and Parquet column, JSON field
        and campaign criterion (with its SI unit in it where it has one).
    label : str
        Heading of its column in the tables, without the unit.
    unit : str
        SI unit of the value ("" when dimensionless).
    format : str
        Format of a shown value (``str.format``), applied to the value times
        ``shown_scale``.
    better : {"lower", "higher", "one", None}
        Which way is better (:data:`BETTER`); a campaign criterion on it
        without an ``op`` takes ``<=`` for lower, ``>=`` for higher.
    shown_unit : str
        Unit of the shown value in the tables' heading ("" none).
    shown_scale : float
        Factor from ``unit`` to ``shown_unit`` (1e3 for m shown in mm).
    views : frozenset of str
        The tables that show it (:data:`VIEWS`).
    source : str
        Where it is computed (:data:`SOURCES`); ``"custom"`` for every
        registered metric, the others are this module's.
    compute : callable or None
        ``compute(target, result) -> float`` of a custom metric: ``target``
        the :class:`TrackingTarget` of the run's reference, ``result`` its
        :class:`~shaketable.simulate.SimulationResult`.
    """

    name: str
    label: str
    unit: str = ""
    format: str = "{:.3g}"
    better: str | None = "lower"
    shown_unit: str = ""
    shown_scale: float = 1.0
    views: frozenset[str] = field(default_factory=frozenset)
    source: str = "custom"
    compute: Callable[[Any, Any], float] | None = None

    @property
    def heading(self) -> str:
        """The column heading of the metric: its label and its shown unit."""
        return self.label + (f" ({self.shown_unit})" if self.shown_unit else "")

    def scaled(self, value):
        """``value`` (in :attr:`unit`) in :attr:`shown_unit`; None stays None."""
        return None if value is None else value * self.shown_scale

    def show(self, value) -> str:
        """``value`` (in :attr:`unit`) as a table shows it; "n/a" for None."""
        return "n/a" if value is None else self.format.format(self.scaled(value))


def _spec(name, label, unit="", fmt="{:.3g}", better="lower", views=(), source="displacement", shown=("", 1.0)):
    return MetricSpec(name, label, unit, fmt, better, shown[0], shown[1], frozenset(views), source)


_STUDY_SIMULATE, _ALL = ("study", "simulate"), ("study", "iterated", "simulate")

#: The catalogue: every metric a run reports, by name, in the order every output gives them.
METRICS: Registry[MetricSpec] = Registry("metric", ParameterError, (
    _spec("index_eq17", "eq. 17", "m^2 s", "{:.4g}", views=("simulate",), shown=("m² s", 1.0)),
    _spec("nrmse", "NRMSE", views=_ALL),
    _spec("rms_error_m", "RMS error", "m", shown=("mm", 1e3)),
    _spec("peak_error_m", "peak err", "m", views=_STUDY_SIMULATE, shown=("mm", 1e3)),
    _spec("peak_error_rel", "relative peak error"),
    _spec("peak_reference_m", "peak reference", "m", better=None, shown=("mm", 1e3)),
    _spec("peak_output_m", "peak table displacement", "m", better=None, shown=("mm", 1e3)),
    _spec("delay_s", "delay", "s", views=_STUDY_SIMULATE, shown=("ms", 1e3)),
    _spec("fourier_ratio", "Fourier ratio", fmt="{:.3f}", better="one", views=("simulate",)),
    _spec("rs_ratio", "PSA ratio", fmt="{:.3f}", better="one", views=_STUDY_SIMULATE),
    _spec("rs_ratio_min", "PSA ratio min (displacement)", fmt="{:.3f}", better="one"),
    _spec("rs_ratio_max", "PSA ratio max (displacement)", fmt="{:.3f}", better="one"),
    _spec("band_lo_hz", "band from", "Hz", better=None, shown=("Hz", 1.0)),
    _spec("band_hi_hz", "band to", "Hz", better=None, shown=("Hz", 1.0)),
    _spec("eq17_horizon_hz", "eq. 17 horizon", "Hz", better=None, shown=("Hz", 1.0)),
    _spec("acc_nrmse", "acc NRMSE", views=_ALL, source="acceleration"),
    _spec("pga_ratio", "PGA ratio", fmt="{:.3f}", better="one", views=_STUDY_SIMULATE, source="acceleration"),
    _spec("psa_ratio_min", "PSA min", fmt="{:.3f}", better="one", views=_ALL, source="acceleration"),
    _spec("psa_ratio_max", "PSA max", fmt="{:.3f}", better="one", views=_ALL, source="acceleration"),
    _spec("psa_within_10pct", "PSA within ±10 %", fmt="{:.0%}", better="higher", views=_ALL,
          source="acceleration"),
    _spec("psa_band_lo_hz", "scored band from", "Hz", better=None, source="acceleration", shown=("Hz", 1.0)),
    _spec("psa_band_hi_hz", "scored band to", "Hz", better=None, source="acceleration", shown=("Hz", 1.0)),
    _spec("command_rms_a", "u RMS", "A", views=_STUDY_SIMULATE, source="effort", shown=("mA", 1e3)),
    _spec("command_tv_a", "u total variation", "A", views=_STUDY_SIMULATE, source="effort", shown=("A", 1.0)),
    _spec("command_slew_a_s", "u slew rate", "A/s", source="effort", shown=("A/s", 1.0)),
    _spec("saturated_fraction", "saturated", fmt="{:.1%}", views=("study",), source="limits"),
    _spec("stroke_exceeded", "stroke exceeded", fmt="{}", source="limits"),
    _spec("pressure_exceeded_fraction", "pressure exceeded", fmt="{:.1%}", source="limits"),
))

#: The metrics of :func:`run_metrics`, in the order it gives them (the acceleration scores with the
#: accelerations only).
METRIC_NAMES = tuple(n for n, s in METRICS.items() if s.source in ("displacement", "acceleration"))


def register_metric(spec: MetricSpec) -> None:
    """Add a metric to :data:`METRICS`: computed by :func:`score_run` for every run, shown in its views.

    The name must be new; ``spec.compute(target, result)`` computes it
    (:attr:`MetricSpec.compute`). The iterated table shows built-in scores
    only (the drive iteration scores its runs without a tracking target).
    """
    if not isinstance(spec, MetricSpec):
        raise ParameterError(f"register_metric: give a MetricSpec, got {type(spec).__name__}")
    if spec.source != "custom" or not callable(spec.compute):
        raise ParameterError(f"metric {spec.name!r}: a registered metric is computed by its own compute(target, "
                             "result) (source 'custom')")
    if spec.better not in BETTER:
        raise ParameterError(f"metric {spec.name!r}: better must be one of {BETTER}, got {spec.better!r}")
    unknown = sorted(set(spec.views) - set(VIEWS))
    if unknown:
        raise ParameterError(f"metric {spec.name!r}: unknown view {unknown[0]!r} (known: {', '.join(VIEWS)})")
    if "iterated" in spec.views:
        raise ParameterError(f"metric {spec.name!r}: the iterated table shows the built-in scores only")
    try:
        spec.show(1.0)
    except (ValueError, TypeError, IndexError, KeyError) as exc:
        raise ParameterError(f"metric {spec.name!r}: format {spec.format!r} cannot show a number ({exc})") from None
    METRICS.add(spec)


def metric_spec(name: str) -> MetricSpec:
    """The catalogue entry of metric ``name``, or a :class:`ParameterError` listing the known ones."""
    return METRICS.entry(name)


def metric_names(view: str | None = None) -> tuple[str, ...]:
    """The names of the catalogue, in its order: every metric, or those the table ``view`` shows (:data:`VIEWS`)."""
    if view is not None and view not in VIEWS:
        raise ParameterError(f"unknown metric view {view!r} (known: {', '.join(VIEWS)})")
    return tuple(n for n, s in METRICS.items() if view is None or view in s.views)


def shown_metrics(view: str) -> tuple[MetricSpec, ...]:
    """The entries the table ``view`` shows, in the catalogue's order (:func:`metric_names`)."""
    return tuple(METRICS[n] for n in metric_names(view))


#: The scores of :meth:`AccelerationTarget.scores` that need the table's response spectrum.
PSA_SCORES = frozenset({"psa_ratio_min", "psa_ratio_max", "psa_within_10pct"})

#: The metrics of :meth:`TrackingTarget.metrics` that need the output's response spectrum.
RS_METRICS = frozenset({"rs_ratio", "rs_ratio_min", "rs_ratio_max"})


def _history(x: np.ndarray, role: str) -> np.ndarray:
    x = np.asarray(x, dtype=float).ravel()
    if x.size < 2:
        raise ParameterError(f"{role} needs at least 2 samples")
    if not np.all(np.isfinite(x)):
        raise ParameterError(f"{role} must be finite")
    return x


def _output(w: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The output history ``y`` checked against its (checked) reference ``w``."""
    y = np.asarray(y, dtype=float).ravel()
    if w.size != y.size:
        raise ParameterError(f"reference and output must have the same length, got {w.size} and {y.size}")
    return _history(y, "the output")


def _pair(w: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = _history(w, "the reference")
    return w, _output(w, y)


def _names(keys) -> tuple[str, ...]:
    if isinstance(keys, str):
        raise ParameterError(f"metric keys: give a collection of names, not the string {keys!r}")
    return tuple(keys)


def _metric_keys(keys) -> frozenset[str] | None:
    """Metric names asked for (any iterable of names, None for all), each one of :data:`METRIC_NAMES`."""
    if keys is None:
        return None
    keys = frozenset(_names(keys))
    unknown = sorted(keys - set(METRIC_NAMES))
    if unknown:
        raise ParameterError(f"unknown metric {unknown[0]!r} (known: {', '.join(METRIC_NAMES)})")
    return keys


def _check_dt(dt_s: float) -> float:
    dt_s = float(dt_s)
    if not math.isfinite(dt_s) or dt_s <= 0.0:
        raise ParameterError(f"sample time must be positive, got {dt_s}")
    return dt_s


def reference_band(w_m: np.ndarray, dt_s: float, fraction: float = 0.99) -> tuple[float, float]:
    """Band of the reference: the central ``fraction`` of the energy of its acceleration, Hz.

    See :func:`shaketable.motion.spectra.spectral_band`; the acceleration is
    :func:`~shaketable.motion.motion.acceleration_from_displacement` of ``w_m``.
    """
    return spectral_band(acceleration_from_displacement(w_m, dt_s), dt_s, fraction)


@dataclass(frozen=True, eq=False)
class _Eq17Reference:
    """The reference's side of eq. 17: its amplitudes ``|w(f_n)|`` up to the horizon."""

    dt_s: float
    n_fft: int
    n_max: int
    amplitude: np.ndarray

    @classmethod
    def of(cls, w: np.ndarray, dt_s: float, f_max_hz: float | None, nfft: int | None) -> _Eq17Reference:
        n_samples = w.size
        n_fft = 1 << (n_samples - 1).bit_length() if nfft is None else int(nfft)
        if n_fft < n_samples:
            raise ParameterError(f"nfft ({n_fft}) must be at least the number of samples ({n_samples})")
        if f_max_hz is None:
            f_max_hz = reference_band(w, dt_s)[1]
        if not f_max_hz >= 0.0:
            raise ParameterError(f"f_max_hz must be non-negative, got {f_max_hz}")
        n_max = min(n_fft // 2, int(math.floor(f_max_hz * n_fft * dt_s * (1.0 + 1e-12))))
        return cls(dt_s, n_fft, n_max, np.abs(np.fft.rfft(w, n_fft)[: n_max + 1]) / n_samples)

    def index(self, y: np.ndarray) -> float:
        y_amp = np.abs(np.fft.rfft(y, self.n_fft)[: self.n_max + 1]) / y.size
        return float(2.0 * np.sum((self.amplitude - y_amp) ** 2) * self.dt_s)


def index_eq17(w: np.ndarray, y: np.ndarray, dt_s: float, *, f_max_hz: float | None = None,
               nfft: int | None = None) -> float:
    """The paper's performance index, eq. 17, as written.

    ``I = 2 Σ_{n=0}^{N} (|w(f)| − |y(f)|)² T_c``,  ``f = n / (2 T_c)``,
    with ``w(f) = F{w(n T_c)}`` and ``y(f) = F{y(n T_c)}``.

    Reading of the symbols (the paper does not define them further):

    * ``T_c`` is the sample time of the discrete reference and output (the
      controller's), ``dt_s`` here;
    * ``F`` and ``|w(f)|``: the paper's Matlab convention, ``fft(w, NFFT) / L``
      with L the number of samples and ``NFFT = 2^nextpow2(L)`` (zero
      padding), i.e. ``|w(f_n)| = |Σ_k w_k e^{-2πi k n / NFFT}| / L``, in the
      unit of w (m for displacements);
    * ``f = n / (2 T_c)`` is read as Matlab's one-sided frequency axis
      ``f = Fs/2 · linspace(0, 1, NFFT/2 + 1)``, i.e. bin n is at
      ``f_n = n / (NFFT T_c)``, n = 0 … NFFT/2 (the paper left out the
      ``1 / (NFFT/2)``);
    * the sum runs over the one-sided bins n = 0 … N, where the horizon N is
      the last bin at or below ``f_max_hz``; the leading 2 and the factor
      ``T_c`` are applied as written.

    Parameters
    ----------
    w, y : array_like
        Reference and output displacement histories, m, sampled at ``dt_s``.
    dt_s : float
        Sample time T_c, s.
    f_max_hz : float, optional
        Frequency horizon, Hz. Default: the band of the reference, the upper
        frequency of the central 99 % of the energy of its acceleration
        (:func:`reference_band`), "the bandwidth of the earthquake".
    nfft : int, optional
        FFT length (≥ L); default the next power of two.

    Returns
    -------
    float
        I, in m² s.
    """
    w, y = _pair(w, y)
    return _Eq17Reference.of(w, _check_dt(dt_s), f_max_hz, nfft).index(y)


@dataclass(frozen=True, eq=False)
class _DelayReference:
    """The reference's side of the cross-correlation: the spectrum of its centred history, reversed.

    Only lags within ``max_lag`` are searched, so the transforms need ``n + max_lag`` samples rather than the
    ``2n - 1`` of the whole correlation: entry ``j`` of the circular correlation of length ``N`` (``N >= n``, or
    the transform would crop the history) sums the linear one's entries ``j`` and ``j ± N``, and for the lags
    searched (``n - 1 - max_lag <= j < n + max_lag``) those fall outside ``0 .. 2n - 2`` once
    ``N >= n + max_lag`` (``N >= 2n - 1`` when ``max_lag >= n - 1``: every lag). The same correlation there, from
    transforms about half as long at the default tenth of the record (issue 27).
    """

    dt_s: float
    n_fft: int
    spectrum: np.ndarray
    max_lag: int

    @classmethod
    def of(cls, w: np.ndarray, dt_s: float, max_delay_s: float | None) -> _DelayReference:
        n = w.size
        if max_delay_s is not None and not (math.isfinite(max_delay_s) and max_delay_s >= 0.0):
            raise ParameterError(f"max_delay_s: the largest delay searched must be a finite time >= 0 s, got {max_delay_s!r}")
        max_lag = int(round((0.1 * n * dt_s if max_delay_s is None else max_delay_s) / dt_s))
        n_fft = fast_length(min(2 * n - 1, n + max_lag))
        return cls(dt_s, n_fft, rfft((w - w.mean())[::-1], n_fft), max_lag)

    def delay(self, y: np.ndarray) -> float:
        n = y.size
        lo, hi = max(n - 1 - self.max_lag, 0), min(n + self.max_lag, 2 * n - 1)  # lags lo - (n-1) .. hi - n
        corr = irfft(rfft(y - y.mean(), self.n_fft) * self.spectrum, self.n_fft)[lo:hi]
        k = int(np.argmax(corr))
        shift = 0.0
        if 0 < k < corr.size - 1:
            c0, c1, c2 = corr[k - 1], corr[k], corr[k + 1]
            denom = c0 - 2.0 * c1 + c2
            if denom < 0.0:
                shift = 0.5 * (c0 - c2) / denom
        return float((lo + k - (n - 1) + shift) * self.dt_s)


def time_delay(w: np.ndarray, y: np.ndarray, dt_s: float, max_delay_s: float | None = None) -> float:
    """Delay of y behind w from the peak of their cross-correlation, s (positive: y lags).

    The peak is refined by a parabola through the three samples around it.
    ``max_delay_s`` bounds the lags searched (default a tenth of the record).
    """
    w, y = _pair(w, y)
    return _DelayReference.of(w, _check_dt(dt_s), max_delay_s).delay(y)


def band_limited(x: np.ndarray, dt_s: float, band_hz: tuple[float, float]) -> np.ndarray:
    """``x`` with every Fourier component outside ``band_hz`` (Hz, both ends kept) removed: an ideal zero-phase
    band-pass on the bins of the zero-padded history (:func:`~shaketable.fftfilter.fft_filter`)."""
    lo, hi = float(band_hz[0]), float(band_hz[1])
    return fft_filter(x, dt_s, lambda f: ((f >= lo) & (f <= hi)).astype(float))


def check_band(band_hz, name: str = "band_hz") -> tuple[float, float]:
    """``band_hz`` as two frequencies ``0 <= lo < hi < inf`` (Hz), or a :class:`ParameterError` naming ``name``.

    A bound of 0 is 0 (the scores then reach the longest period the
    record's duration allows); nothing is replaced by another bound.
    """
    try:
        lo, hi = (float(f) for f in band_hz)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: give two frequencies LO HI in Hz, got {band_hz!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ParameterError(f"{name}: the band must be two finite frequencies 0 <= LO < HI Hz, got {lo:g} and "
                             f"{hi:g}")
    return lo, hi


def metrics_band(reference, psa_band_hz=None, name: str = "psa_band_hz") -> tuple[tuple[float, float], str]:
    """The band (Hz) the acceleration scores of a run on ``reference`` cover, and how it was chosen.

    ``psa_band_hz`` as given (:func:`check_band`, under ``name`` in its
    error), else the reference's
    :attr:`~shaketable.motion.Reference.scored_band_hz`
    (:func:`shaketable.motion.scaling.scored_band`).
    """
    from .motion.scaling import scored_band

    if psa_band_hz is None:
        return scored_band(reference)
    return check_band(psa_band_hz, name), f"given ({name})"


def _band(band_hz: tuple[float, float], dt_s: float, n_samples: int) -> tuple[float, float]:
    lo, hi = check_band(band_hz)
    f_lo = max(lo, 1.0 / (n_samples * dt_s))
    f_hi = min(hi, 0.5 / dt_s)
    if not f_lo < f_hi:
        raise ParameterError(f"empty band ({f_lo:g} to {f_hi:g} Hz)")
    return f_lo, f_hi


def _periods(band_hz: tuple[float, float], n_periods: int) -> np.ndarray:
    return np.logspace(math.log10(1.0 / band_hz[1]), math.log10(1.0 / band_hz[0]), int(n_periods))


def psa_pair(target_m_s2: np.ndarray, output_m_s2: np.ndarray, dt_s: float, band_hz: tuple[float, float], *,
             damping: float = 0.05, n_periods: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Periods over a band (s, log-spaced; band clipped to 1 / duration and Nyquist) and both PSA there (m/s²).

    The response spectra are exact between samples
    (:func:`~shaketable.motion.spectra.response_spectrum`).
    """
    w, y = _pair(target_m_s2, output_m_s2)
    dt = _check_dt(dt_s)
    periods = _periods(_band(band_hz, dt, w.size), n_periods)
    return (periods, response_spectrum(w, dt, periods, damping).psa_m_s2,
            response_spectrum(y, dt, periods, damping).psa_m_s2)


#: Fraction of the target's PSA from which the measurement noise's own PSA makes a period one the scores cannot
#: judge (:func:`noise_limited_hz`): the noise alone then moves PSA_y / PSA_w by up to this, the tolerance of
#: ``psa_within_10pct``.
NOISE_PSA_FRACTION = PSA_TOLERANCE


def noise_limited_hz(target_m_s2: np.ndarray, noise_m_s2: np.ndarray, dt_s: float, band_hz: tuple[float, float], *,
                     fraction: float = NOISE_PSA_FRACTION, damping: float = 0.05, n_periods: int = 30) -> list[float]:
    """The frequencies (Hz, ascending) of the periods :func:`psa_pair` scores over ``band_hz`` at which the PSA of
    the accelerometer's noise alone (``noise_m_s2``, a history of it) is at least ``fraction`` of the target's:
    the periods ``psa_within_10pct`` cannot judge (a separate report: the score itself keeps them; issue 25,
    Bagnoli Irpino at 10 g, whose 1 and 1.1 Hz periods the 0.05 m/s² noise holds at 0.27 and 0.23 of the target)."""
    periods, psa_w, psa_n = psa_pair(target_m_s2, noise_m_s2, dt_s, band_hz, damping=damping, n_periods=n_periods)
    return sorted(float(1.0 / t) for t, w, n in zip(periods, psa_w, psa_n) if n >= fraction * w)


@dataclass(frozen=True, eq=False)
class AccelerationTarget:
    """The target's side of :func:`acceleration_scores`, computed once, scored against any number of runs.

    Made by :func:`prepare_acceleration_target`; :meth:`scores` gives the
    scores of one table acceleration.

    Attributes
    ----------
    acceleration_m_s2 : numpy.ndarray
        Target acceleration, m/s².
    dt_s : float
        Sample time, s.
    band_hz : (float, float)
        Frequencies scored, Hz, clipped to 1 / duration and Nyquist.
    damping : float
        Damping of the response spectra.
    periods_s, psa_m_s2 : numpy.ndarray
        Periods over the band (s) and the target's PSA there (m/s²).
    band_rms_m_s2, peak_m_s2 : float
        RMS of the band-limited target, peak of the whole target, m/s².
    """

    acceleration_m_s2: np.ndarray
    dt_s: float
    band_hz: tuple[float, float]
    damping: float
    periods_s: np.ndarray
    psa_m_s2: np.ndarray
    band_rms_m_s2: float
    peak_m_s2: float

    def scores(self, output_m_s2: np.ndarray, keys: frozenset[str] | None = None) -> dict[str, Any]:
        """The scores of :func:`acceleration_scores` of the table acceleration ``output_m_s2`` (m/s²).

        With ``keys``, only the scores among them are computed (the response
        spectrum only for a ``psa_*`` ratio, the band-limited error only for
        ``acc_nrmse``); the band's ends are always given.
        """
        w = self.acceleration_m_s2
        y = _output(w, output_m_s2)
        keys = _metric_keys(keys)
        out: dict[str, Any] = {"psa_band_lo_hz": self.band_hz[0], "psa_band_hi_hz": self.band_hz[1]}
        rms_w, peak_w = self.band_rms_m_s2, self.peak_m_s2
        if keys is None or "acc_nrmse" in keys:
            err_band = band_limited(y - w, self.dt_s, self.band_hz)
            out["acc_nrmse"] = float(np.sqrt(np.mean(err_band**2))) / rms_w if rms_w > 0 else float("nan")
        if keys is None or "pga_ratio" in keys:
            out["pga_ratio"] = float(np.max(np.abs(y))) / peak_w if peak_w > 0 else float("nan")
        if keys is None or not keys.isdisjoint(PSA_SCORES):
            psa_y = response_spectrum(y, self.dt_s, self.periods_s, self.damping).psa_m_s2
            ratio = psa_y / np.where(self.psa_m_s2 > 0.0, self.psa_m_s2, np.nan)
            out.update(psa_ratio_min=float(np.nanmin(ratio)), psa_ratio_max=float(np.nanmax(ratio)),
                       psa_within_10pct=float(np.mean(np.abs(ratio - 1.0) <= PSA_TOLERANCE)))
        return {k: out[k] for k in METRIC_NAMES if k in out}


def prepare_acceleration_target(target_m_s2: np.ndarray, dt_s: float, band_hz: tuple[float, float], *,
                                damping: float = 0.05, n_periods: int = 30) -> AccelerationTarget:
    """The target's side of :func:`acceleration_scores` (same parameters), to score many runs against it."""
    w = _history(target_m_s2, "the reference")
    dt = _check_dt(dt_s)
    band = _band(band_hz, dt, w.size)
    periods = _periods(band, n_periods)
    return AccelerationTarget(w, dt, band, float(damping), periods, response_spectrum(w, dt, periods, damping).psa_m_s2,
                              float(np.sqrt(np.mean(band_limited(w, dt, band) ** 2))), float(np.max(np.abs(w))))


def acceleration_scores(target_m_s2: np.ndarray, output_m_s2: np.ndarray, dt_s: float, band_hz: tuple[float, float],
                        *, damping: float = 0.05, n_periods: int = 30) -> dict[str, Any]:
    """Acceleration-true scores of a run: the table's acceleration against the target's (module docstring).

    Parameters
    ----------
    target_m_s2 : array_like
        Target acceleration, m/s² (:attr:`shaketable.motion.Reference.acceleration_m_s2`).
    output_m_s2 : array_like
        Table acceleration the plant computed, m/s²
        (:attr:`shaketable.simulate.SimulationResult.acceleration_m_s2`).
    dt_s : float
        Sample time, s.
    band_hz : (float, float)
        Frequencies scored, Hz (the record's model-scale band by default in
        :func:`run_metrics`); clipped to 1 / duration and Nyquist.
    damping : float
        Damping of the response spectra (default 0.05).
    n_periods : int
        Number of log-spaced periods over the band.

    Returns
    -------
    dict
        ``acc_nrmse``: RMS of the error over RMS of the target, both
        band-limited to ``band_hz`` (:func:`band_limited`); ``pga_ratio``:
        peak table over peak target acceleration (whole signals: the soil
        feels every frequency); ``psa_ratio_min``, ``psa_ratio_max``: extremes
        of PSA_y / PSA_w (5 %-damped, exact between samples:
        :func:`~shaketable.motion.spectra.response_spectrum`) over the
        periods of the band; ``psa_within_10pct``: the fraction of those
        periods within ±:data:`PSA_TOLERANCE` (:func:`psa_pair`);
        ``psa_band_lo_hz``, ``psa_band_hi_hz``.
        Scoring many runs against one target: :func:`prepare_acceleration_target`.
    """
    w, y = _pair(target_m_s2, output_m_s2)
    return prepare_acceleration_target(w, dt_s, band_hz, damping=damping, n_periods=n_periods).scores(y)


@dataclass(frozen=True, eq=False)
class TrackingTarget:
    """The reference's side of :func:`run_metrics`, computed once, scored against any number of runs.

    Made by :func:`prepare_target` (its FFTs, band, response spectrum and
    eq. 17 amplitudes); :meth:`metrics` gives the metrics of one output.

    Attributes
    ----------
    displacement_m : numpy.ndarray
        Reference displacement w, m.
    dt_s : float
        Sample time, s.
    band_hz : (float, float)
        Band of the Fourier and response-spectrum ratios, Hz.
    horizon_hz : float
        Horizon of eq. 17, Hz.
    damping : float
        Damping of the response spectra.
    acceleration_target : AccelerationTarget or None
        The target acceleration's side of the acceleration-true scores.
    """

    displacement_m: np.ndarray
    dt_s: float
    band_hz: tuple[float, float]
    horizon_hz: float
    damping: float
    acceleration_target: AccelerationTarget | None
    _rms_m: float
    _peak_m: float
    _n_fft: int
    _in_band: np.ndarray
    _energy: float
    _periods_s: np.ndarray
    _psa_m_s2: np.ndarray
    _eq17: _Eq17Reference
    _delay: _DelayReference

    def metrics(self, y_m: np.ndarray, output_acceleration_m_s2: np.ndarray | None = None,
                keys: frozenset[str] | None = None) -> dict[str, Any]:
        """The metrics of :func:`run_metrics` of the output displacement ``y_m`` (m).

        With a target acceleration (:attr:`acceleration_target`), the table
        acceleration ``output_acceleration_m_s2`` (m/s²) is scored against it too.
        With ``keys`` (metric names), only the costly metrics among them are
        computed (eq. 17, the delay, the Fourier and the response-spectrum
        ratios, and the acceleration scores, :meth:`AccelerationTarget.scores`);
        the others are given anyway.
        """
        w, dt = self.displacement_m, self.dt_s
        y = _output(w, y_m)
        keys = _metric_keys(keys)
        if (self.acceleration_target is None) != (output_acceleration_m_s2 is None):
            raise ParameterError("the acceleration scores need both the target and the output acceleration")
        err = y - w
        rms_e = float(np.sqrt(np.mean(err**2)))
        peak_e = float(np.max(np.abs(err)))
        rms_w, peak_w = self._rms_m, self._peak_m
        out: dict[str, Any] = {
            "nrmse": rms_e / rms_w if rms_w > 0 else float("nan"),
            "rms_error_m": rms_e,
            "peak_error_m": peak_e,
            "peak_error_rel": peak_e / peak_w if peak_w > 0 else float("nan"),
            "peak_reference_m": peak_w,
            "peak_output_m": float(np.max(np.abs(y))),
            "band_lo_hz": self.band_hz[0],
            "band_hi_hz": self.band_hz[1],
            "eq17_horizon_hz": self.horizon_hz,
        }
        if keys is None or "index_eq17" in keys:
            out["index_eq17"] = self._eq17.index(y)
        if keys is None or "delay_s" in keys:
            out["delay_s"] = self._delay.delay(y)
        want_fourier, want_rs = keys is None or "fourier_ratio" in keys, keys is None or not keys.isdisjoint(RS_METRICS)
        if want_fourier or want_rs:
            acc_y = acceleration_from_displacement(y, dt)
        if want_fourier:
            _, amp_y = fourier_amplitude(acc_y, dt, self._n_fft)
            energy_w = self._energy
            out["fourier_ratio"] = (math.sqrt(float(np.sum(amp_y[self._in_band] ** 2)) / energy_w) if energy_w > 0
                                    else float("nan"))
        if want_rs:
            psa_w = self._psa_m_s2
            psa_y = response_spectrum(acc_y, dt, self._periods_s, self.damping).psa_m_s2
            ratio = np.where(psa_w > 0.0, psa_y / np.where(psa_w > 0.0, psa_w, 1.0), np.nan)
            out.update(rs_ratio=float(np.nanmean(ratio)), rs_ratio_min=float(np.nanmin(ratio)),
                       rs_ratio_max=float(np.nanmax(ratio)))
        if self.acceleration_target is not None and output_acceleration_m_s2 is not None:  # both or neither
            out.update(self.acceleration_target.scores(output_acceleration_m_s2, keys))
        return {k: out[k] for k in METRIC_NAMES if k in out}


def prepare_target(t_s: np.ndarray, w_m: np.ndarray, *, band_hz: tuple[float, float] | None = None,
                   f_max_hz: float | None = None, max_delay_s: float | None = None, damping: float = 0.05,
                   n_periods: int = 30, target_acceleration_m_s2: np.ndarray | None = None,
                   psa_band_hz: tuple[float, float] | None = None) -> TrackingTarget:
    """The reference's side of :func:`run_metrics` (same parameters), to score many runs against it.

    Returns
    -------
    TrackingTarget
        ``prepare_target(t, w, ...).metrics(y, a_y)`` is ``run_metrics(t, w, y, ...,
        output_acceleration_m_s2=a_y)``.
    """
    w = _history(w_m, "the reference")
    t = np.asarray(t_s, dtype=float).ravel()
    if t.size != w.size:
        raise ParameterError(f"t_s has {t.size} samples, the histories {w.size}")
    dt = _check_dt(t[1] - t[0])
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=0.0):
        raise ParameterError("t_s must be uniformly spaced")
    acc_w = acceleration_from_displacement(w, dt)
    band = _band(spectral_band(acc_w, dt) if band_hz is None else band_hz, dt, w.size)
    horizon = band[1] if f_max_hz is None else float(f_max_hz)
    n_fast = fast_length(w.size)  # zero padding to a fast length
    f, amp_w = fourier_amplitude(acc_w, dt, n_fast)
    in_band = (f >= band[0]) & (f <= band[1])
    periods = _periods(band, n_periods)
    accel = None
    if target_acceleration_m_s2 is not None:
        accel = prepare_acceleration_target(target_acceleration_m_s2, dt, band if psa_band_hz is None else psa_band_hz,
                                            damping=damping, n_periods=n_periods)
    return TrackingTarget(
        w, dt, band, horizon, float(damping), accel, float(np.sqrt(np.mean(w**2))), float(np.max(np.abs(w))), n_fast,
        in_band, float(np.sum(amp_w[in_band] ** 2)), periods, response_spectrum(acc_w, dt, periods, damping).psa_m_s2,
        _Eq17Reference.of(w, dt, horizon, None), _DelayReference.of(w, dt, max_delay_s))


def reference_target(reference, psa_band_hz: tuple[float, float] | None = None) -> TrackingTarget:
    """The scoring target of a :class:`~shaketable.motion.Reference`: over its band, its target acceleration included.

    ``psa_band_hz`` (Hz) is the band of the acceleration scores, default the
    reference's scored band (:func:`metrics_band`: the prototype's 0.1-10 Hz
    × the time scale); the displacement-side ratios and eq. 17 keep the
    reference's whole band (:func:`prepare_target`).
    """
    return prepare_target(reference.time_s, reference.displacement_m, band_hz=reference.band_hz,
                          target_acceleration_m_s2=reference.acceleration_m_s2,
                          psa_band_hz=metrics_band(reference, psa_band_hz)[0])


def psa_outside_band(target_m_s2: np.ndarray, output_m_s2: np.ndarray, dt_s: float, scored_hz: tuple[float, float],
                     band_hz: tuple[float, float], *, damping: float = 0.05, n_periods: int = 30) -> dict[str, Any]:
    """The PSA ratio over the periods of ``band_hz`` that the scored band ``scored_hz`` leaves out.

    Periods are log-spaced on each side of the scored band at the density of
    ``n_periods`` over it (at least 2 a side), both bands clipped to
    1 / duration and Nyquist; the spectra as :func:`psa_pair`'s.

    Returns
    -------
    dict
        ``band_lo_hz``, ``band_hi_hz``: ``band_hz`` as clipped;
        ``psa_ratio_min``, ``psa_ratio_max`` of PSA_y / PSA_w over the left-out
        periods and the oscillator frequencies where they are
        (``psa_ratio_min_hz``, ``psa_ratio_max_hz``); the ratios None when
        the scored band covers ``band_hz``.
    """
    w, y = _pair(target_m_s2, output_m_s2)
    dt = _check_dt(dt_s)
    scored, whole = _band(scored_hz, dt, w.size), _band(band_hz, dt, w.size)
    per_decade = (n_periods - 1) / math.log10(scored[1] / scored[0])
    sides = []
    for edge, end, sign in ((scored[0], whole[0], -1.0), (scored[1], whole[1], 1.0)):
        decades = sign * math.log10(end / edge)  # how far the record's band reaches beyond this edge
        if decades * per_decade >= 0.5:  # half a step or more
            count = max(2, math.ceil(decades * per_decade))
            sides.append(edge * 10.0 ** (sign * decades * np.arange(1, count + 1) / count))
    out: dict[str, Any] = {"band_lo_hz": whole[0], "band_hi_hz": whole[1], "psa_ratio_min": None,
                           "psa_ratio_max": None, "psa_ratio_min_hz": None, "psa_ratio_max_hz": None}
    if not sides:
        return out
    f = np.concatenate(sides)
    psa_w = response_spectrum(w, dt, 1.0 / f, damping).psa_m_s2
    ratio = response_spectrum(y, dt, 1.0 / f, damping).psa_m_s2 / np.where(psa_w > 0.0, psa_w, np.nan)
    if np.all(np.isnan(ratio)):  # no target response there: nothing to compare
        return out
    lo, hi = int(np.nanargmin(ratio)), int(np.nanargmax(ratio))
    out.update(psa_ratio_min=float(ratio[lo]), psa_ratio_max=float(ratio[hi]), psa_ratio_min_hz=float(f[lo]),
               psa_ratio_max_hz=float(f[hi]))
    return out


def score_warnings(metrics: dict[str, Any], outside: dict[str, Any] | None = None) -> list[str]:
    """What the acceleration scores of ``metrics`` (:func:`acceleration_scores`'s keys) do not show.

    A PGA ratio off by more than :data:`PSA_TOLERANCE`, and, with
    ``outside`` (:func:`psa_outside_band`), a PSA ratio off by more than it
    over the periods the scored band leaves out.
    """
    out = []
    band = f"{metrics['psa_band_lo_hz']:.3g}-{metrics['psa_band_hi_hz']:.3g} Hz"
    peak_ratio = metrics.get("pga_ratio")
    if peak_ratio is not None and abs(peak_ratio - 1.0) > PSA_TOLERANCE:
        out.append(f"PGA ratio {peak_ratio:.2f}: the table's peak acceleration is {100 * abs(peak_ratio - 1.0):.0f} % "
                   f"{'below' if peak_ratio < 1.0 else 'above'} the target's, whatever the scores over {band} say")
    if outside is not None and outside["psa_ratio_min"] is not None:
        lo, hi = outside["psa_ratio_min"], outside["psa_ratio_max"]
        if lo < 1.0 - PSA_TOLERANCE or hi > 1.0 + PSA_TOLERANCE:
            worst = "psa_ratio_min" if 1.0 - lo >= hi - 1.0 else "psa_ratio_max"
            out.append(f"outside the scored band {band} the PSA ratio is {lo:.2f} to {hi:.2f} ({outside[worst]:.2f} "
                       f"at {outside[worst + '_hz']:.3g} Hz), beyond ±{100 * PSA_TOLERANCE:.0f} %, over the rest of "
                       f"the record's {outside['band_lo_hz']:.3g}-{outside['band_hi_hz']:.3g} Hz")
    return out


def run_metrics(t_s: np.ndarray, w_m: np.ndarray, y_m: np.ndarray, *, band_hz: tuple[float, float] | None = None,
                f_max_hz: float | None = None, max_delay_s: float | None = None, damping: float = 0.05,
                n_periods: int = 30, target_acceleration_m_s2: np.ndarray | None = None,
                output_acceleration_m_s2: np.ndarray | None = None,
                psa_band_hz: tuple[float, float] | None = None) -> dict[str, Any]:
    """Tracking metrics of one run.

    Parameters
    ----------
    t_s : array_like
        Uniform sample times, s.
    w_m, y_m : array_like
        Reference and output displacement, m.
    band_hz : (float, float), optional
        Band over which the Fourier and response-spectrum ratios are taken,
        Hz; default the band of the reference (:func:`reference_band`).
    f_max_hz : float, optional
        Horizon of eq. 17, Hz; default the upper end of ``band_hz``.
    max_delay_s : float, optional
        Largest delay searched (:func:`time_delay`).
    damping : float
        Damping of the response spectra (default 0.05).
    n_periods : int
        Number of log-spaced periods of the response spectra over the band.
    target_acceleration_m_s2, output_acceleration_m_s2 : array_like, optional
        Target and table accelerations, m/s²; with both, the acceleration-true
        scores of :func:`acceleration_scores` are added.
    psa_band_hz : (float, float), optional
        Band of the acceleration scores, Hz; default ``band_hz``.

    Returns
    -------
    dict
        ``index_eq17`` (m² s, :func:`index_eq17`); ``nrmse``: RMS of y − w
        over RMS of w; ``rms_error_m``; ``peak_error_m``: max |y − w|;
        ``peak_error_rel``: that over max |w|; ``peak_reference_m``,
        ``peak_output_m``; ``delay_s`` (:func:`time_delay`); ``fourier_ratio``:
        ``sqrt(Σ|A_y|² / Σ|A_w|²)`` of the acceleration Fourier spectra over
        the band; ``rs_ratio``, ``rs_ratio_min``, ``rs_ratio_max``: mean,
        min and max of PSA_y / PSA_w over the periods of the band;
        ``band_lo_hz``, ``band_hi_hz``, ``eq17_horizon_hz``; with the
        accelerations, the keys of :func:`acceleration_scores`.
        Scoring many runs against one reference: :func:`prepare_target`.
    """
    w, y = _pair(w_m, y_m)
    both = target_acceleration_m_s2 is not None and output_acceleration_m_s2 is not None
    target = prepare_target(t_s, w, band_hz=band_hz, f_max_hz=f_max_hz, max_delay_s=max_delay_s, damping=damping,
                            n_periods=n_periods, target_acceleration_m_s2=target_acceleration_m_s2 if both else None,
                            psa_band_hz=psa_band_hz)
    return target.metrics(y, output_acceleration_m_s2 if both else None)


def control_effort(command_a: np.ndarray, dt_s: float) -> dict[str, float]:
    """RMS (A), total variation (A) and mean slew rate (A/s) of a control signal.

    Applied to the controller's command (without dither and operating-point
    current). The total variation ``Σ|i_{k+1} − i_k|`` measures how busy the
    signal is (the paper's argument from Fig. 5 about the valve's life).
    """
    tv = float(np.sum(np.abs(np.diff(command_a))))
    return {"command_rms_a": float(np.sqrt(np.mean(command_a**2))), "command_tv_a": tv,
            "command_slew_a_s": tv / (dt_s * max(command_a.size - 1, 1))}


def score_run(target: TrackingTarget, result, keys: Iterable[str] | None = None) -> dict[str, Any]:
    """Every metric of the catalogue (:data:`METRICS`) of one run, in its order.

    Parameters
    ----------
    target : TrackingTarget
        The reference's side (:func:`reference_target`, :func:`prepare_target`);
        with its target acceleration, the acceleration scores are given too.
    result : shaketable.simulate.SimulationResult
        The run, scored against ``target`` whatever drive it was given.
    keys : iterable of str, optional
        Metric names: only the costly ones and the registered ones among them
        are computed (:meth:`TrackingTarget.metrics`); default every one.

    Returns
    -------
    dict
        The metrics of :meth:`TrackingTarget.metrics` of the table's
        displacement (and acceleration), :func:`control_effort` of the
        command, the simulation's ``saturated_fraction``,
        ``stroke_exceeded`` and ``pressure_exceeded_fraction``, and each
        registered metric's ``compute(target, result)``.
    """
    wanted = None if keys is None else frozenset(metric_spec(k).name for k in _names(keys))
    accel = None if target.acceleration_target is None else result.acceleration_m_s2
    out = target.metrics(result.displacement_m, accel, None if wanted is None else wanted.intersection(METRIC_NAMES))
    out.update(control_effort(result.command_a, target.dt_s))
    out.update(saturated_fraction=result.saturated_fraction, stroke_exceeded=result.stroke_exceeded,
               pressure_exceeded_fraction=result.pressure_exceeded_fraction)
    for name, spec in METRICS.items():
        if spec.compute is not None and (wanted is None or name in wanted):  # a custom metric (register_metric)
            out[name] = float(spec.compute(target, result))
    return {k: out[k] for k in METRICS if k in out}

