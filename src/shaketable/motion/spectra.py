"""Fourier amplitude and 5 %-damped response spectra of acceleration histories.

The response spectrum uses the exact recursion of Nigam & Jennings (1969) for
a linear SDOF oscillator under a ground acceleration that is linear between
samples,

    ü + 2 ζ ω u̇ + ω² u = -a_g(t),

    [u, u̇]_{k+1} = A [u, u̇]_k + B [a_g,k, a_g,k+1],

run by one compiled loop (numba, :func:`_peak_responses`) that updates the
oscillators of all periods at every sample. Where a period is shorter than
10 time steps, the acceleration is first linearly interpolated to a finer
step (which is the same piecewise-linear input, so the recursion stays
exact). The peak is then refined between samples: at 10 steps a period the
samples can miss a harmonic peak by up to ``1 - cos(π/10)`` ≈ 5 %, so around
every sampled local maximum that could hide the true peak, the response is
evaluated exactly (the same recursion over a fraction of the step) at
:data:`PEAK_SUBSTEPS` points per step. This keeps the spectrum right at
model-scale frequencies (hundreds of Hz at a 5 kHz grid): the error against
the exact response is below 1e-4 at every period. :func:`sdof_response`
gives a whole response history (the recursion as a second-order IIR filter,
``scipy.signal.lfilter``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..fftfilter import fast_length

#: Default periods of a response spectrum, s: 0.01 to 10 s, 100 log-spaced values.
DEFAULT_PERIODS_S = np.logspace(-2, 1, 100)

#: Fewest time steps per period before the input is refined (see module docstring).
STEPS_PER_PERIOD = 10

#: Points per step at which the response is evaluated exactly around a candidate peak.
PEAK_SUBSTEPS = 40

#: Samples per block of :func:`_peak_responses`: the second pass replays only the blocks that can hold a candidate.
BLOCK = 64


def fourier_amplitude(x: np.ndarray, dt_s: float, nfft: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Fourier amplitude spectrum ``|X(f)| = dt |Σ x_k e^{-2πi f k dt}|``.

    Parameters
    ----------
    x : array_like
        A history in unit U (e.g. m/s²).
    dt_s : float
        Time step, s.
    nfft : int, optional
        FFT length (zero padding); default the length of ``x``.

    Returns
    -------
    f_hz : numpy.ndarray
        Frequencies, Hz, 0 to Nyquist.
    amplitude : numpy.ndarray
        ``|X(f)|`` in U·s (m/s for an acceleration), the continuous Fourier
        transform approximated by the sum.
    """
    x = np.asarray(x, dtype=float)
    n = x.size if nfft is None else int(nfft)
    return np.fft.rfftfreq(n, dt_s), dt_s * np.abs(np.fft.rfft(x, n))


def log_spaced_bins(f_hz: np.ndarray, lo_hz: float, hi_hz: float, count: int) -> np.ndarray:
    """Indices of the bins ``f_hz`` (Hz, increasing) at or just above ``count`` log-spaced frequencies from ``lo_hz``
    to ``hi_hz``, each once (fewer where the bins are sparser than the points); ``f_hz.size`` for a point above the
    last bin."""
    return np.unique(np.searchsorted(f_hz, np.geomspace(lo_hz, hi_hz, count)))


def smoothed(f_hz: np.ndarray, amplitude: np.ndarray, octave_fraction: float = 1.0 / 3.0) -> np.ndarray:
    """Running mean of a spectrum over a constant relative band (``1/3`` octave wide by default).

    Each value is the mean over ``f · 2^(±octave_fraction/2)``; the value at
    f = 0 is kept.
    """
    f = np.asarray(f_hz, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    half = 2.0 ** (0.5 * octave_fraction)
    csum = np.concatenate([[0.0], np.cumsum(a)])
    lo = np.searchsorted(f, f / half, side="left")
    hi = np.searchsorted(f, f * half, side="right")
    out = (csum[hi] - csum[lo]) / np.maximum(hi - lo, 1)
    out[f == 0.0] = a[f == 0.0]
    return out


def spectral_band(x: np.ndarray, dt_s: float, fraction: float = 0.99) -> tuple[float, float]:
    """Band holding the central ``fraction`` of the energy ``Σ |X(f)|²`` of a history.

    Returns the frequencies, Hz, below which lie ``(1 - fraction) / 2`` and
    ``(1 + fraction) / 2`` of the one-sided spectral energy. Applied to an
    acceleration this is the "bandwidth of the earthquake".
    """
    f, amp = fourier_amplitude(x, dt_s, fast_length(np.size(x)))
    energy = np.cumsum(amp**2)
    if energy[-1] <= 0.0:
        return 0.0, float(f[-1])
    energy /= energy[-1]
    tail = 0.5 * (1.0 - fraction)
    lo = int(np.searchsorted(energy, tail))
    hi = int(np.searchsorted(energy, 1.0 - tail))
    return float(f[min(lo, f.size - 1)]), float(f[min(hi, f.size - 1)])


def _recursion(omega_rad_s, damping: float, dt_s) -> tuple[np.ndarray, ...]:
    """Entries ``a11, a12, a21, a22, b11, b12, b21, b22`` of :func:`nigam_jennings`, broadcast over arrays of ω and dt."""
    w, z, h = np.asarray(omega_rad_s, dtype=float), float(damping), np.asarray(dt_s, dtype=float)
    sq = math.sqrt(1.0 - z * z)
    wd = w * sq
    e = np.exp(-z * w * h)
    s, c = np.sin(wd * h), np.cos(wd * h)
    a11 = e * (z / sq * s + c)
    a12 = e * s / wd
    a21 = -w / sq * e * s
    a22 = e * (c - z / sq * s)
    k1 = (2.0 * z * z - 1.0) / (w * w * h)
    k2 = 2.0 * z / (w**3 * h)
    b11 = e * ((k1 + z / w) * s / wd + (k2 + 1.0 / w**2) * c) - k2
    b12 = -e * (k1 * s / wd + k2 * c) - 1.0 / w**2 + k2
    b21 = e * ((k1 + z / w) * (c - z / sq * s) - (k2 + 1.0 / w**2) * (wd * s + z * w * c)) + 1.0 / (w * w * h)
    b22 = -e * (k1 * (c - z / sq * s) - k2 * (wd * s + z * w * c)) - 1.0 / (w * w * h)
    return a11, a12, a21, a22, b11, b12, b21, b22


def _check_damping(damping: float) -> float:
    z = float(damping)
    if not 0.0 <= z < 1.0:
        raise ParameterError(f"damping ratio must be in [0, 1), got {z}")
    return z


def nigam_jennings(omega_rad_s: float, damping: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Matrices of the Nigam-Jennings (1969) recursion.

    ``[u, u̇]_{k+1} = A [u, u̇]_k + B [a_g,k, a_g,k+1]`` exactly, for the
    oscillator ``ü + 2ζωu̇ + ω²u = -a_g`` with ``a_g`` linear over each step.

    Parameters
    ----------
    omega_rad_s : float
        Natural circular frequency ω, rad/s.
    damping : float
        Damping ratio ζ, 0 ≤ ζ < 1.
    dt_s : float
        Time step, s.

    Returns
    -------
    A, B : numpy.ndarray
        2 × 2 each.
    """
    entries = _recursion(float(omega_rad_s), _check_damping(damping), float(dt_s))
    return np.array(entries[:4]).reshape(2, 2), np.array(entries[4:]).reshape(2, 2)


def _filter_coefficients(a: np.ndarray, b: np.ndarray, row: int) -> tuple[np.ndarray, np.ndarray]:
    """IIR coefficients from a_g[k] to state component ``row`` of the recursion.

    With ``x_{k+1} = A x_k + B0 a_k + B1 a_{k+1}``, ``X(z) = (zI - A)⁻¹ (B0 + z B1) A_g(z)``;
    the row of the adjugate of ``zI - A`` gives the numerator.
    """
    b0, b1 = b[:, 0], b[:, 1]
    if row == 0:
        adj_z, adj_c = np.array([1.0, 0.0]), np.array([-a[1, 1], a[0, 1]])
    else:
        adj_z, adj_c = np.array([0.0, 1.0]), np.array([a[1, 0], -a[0, 0]])
    num = np.array([adj_z @ b1, adj_z @ b0 + adj_c @ b1, adj_c @ b0])
    den = np.array([1.0, -(a[0, 0] + a[1, 1]), a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]])
    return num, den


def sdof_response(acceleration_m_s2: np.ndarray, dt_s: float, period_s: float, damping: float = 0.05,
                  velocity: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Relative displacement (and velocity) of an SDOF oscillator, at rest at the first sample.

    Parameters
    ----------
    acceleration_m_s2 : array_like
        Ground acceleration a_g, m/s², linear between samples, the oscillator
        at rest before the first sample (a nonzero ``a_g[0]`` is read as a
        ramp from 0 over the step before it).
    dt_s : float
        Time step, s.
    period_s : float
        Natural period T = 2π/ω, s.
    damping : float
        Damping ratio ζ (default 0.05).
    velocity : bool
        Also return the relative velocity.

    Returns
    -------
    u_m : numpy.ndarray
        Relative displacement, m; with ``velocity``, ``(u_m, v_m_s)``.
    """
    from scipy import signal
    acc = np.asarray(acceleration_m_s2, dtype=float)
    a, b = nigam_jennings(2.0 * math.pi / period_s, damping, dt_s)
    u = signal.lfilter(*_filter_coefficients(a, b, 0), acc)
    if not velocity:
        return u
    return u, signal.lfilter(*_filter_coefficients(a, b, 1), acc)


def _peak_responses(acc, coefficients, sub_a, sub_b, frac, cos_step, out):
    """Peak ``|u|`` over continuous time of the oscillator of every period, the input linear between samples.

    The recursion ``x_{k+1} = A x_k + B [a_k, a_{k+1}]`` of each period
    (``coefficients``: the rows ``a11, a12, a21, a22, b11, b12, b21, b22`` of
    :func:`_recursion`, shape (8, P)), from rest before the first sample, is
    run over the samples, every period updated at each, for the sampled peak
    ``top``; the peak is then refined around each sampled local maximum of
    ``|u|`` at or above ``cos_step · top`` (shape (P,)): over the steps
    before and after it, ``u`` at the fractions ``frac`` (shape (S,)) of the
    step from the state at the step's start, by the first rows ``sub_a``,
    ``sub_b`` (shape (P, S, 2)) of the recursion over those fractions. The
    peak of period p goes to ``out[p]``.

    The first pass (one branch-free inner loop over the periods: it
    vectorises) keeps, for every block of :data:`BLOCK` samples, each
    period's largest ``|u|`` and the state before the block; the second
    replays, from those states and by the same arithmetic, each period only
    over its blocks that reach ``cos_step · top``, the only ones that can hold
    one of its candidates.
    """
    n, n_p = acc.size, coefficients.shape[1]
    a11, a12, a21, a22 = coefficients[0].copy(), coefficients[1].copy(), coefficients[2].copy(), coefficients[3].copy()
    b11, b12, b21, b22 = coefficients[4].copy(), coefficients[5].copy(), coefficients[6].copy(), coefficients[7].copy()
    n_blocks = (n + BLOCK - 1) // BLOCK
    block_top = np.zeros((n_blocks, n_p))
    before = np.zeros((n_blocks, 2, n_p))  # the state at the sample before each block (block 0: rest)
    u1, v1 = b12 * acc[0], b22 * acc[0]
    top = np.abs(u1)  # this block's so far
    for b in range(n_blocks):  # pass 1: the sampled peak of each block
        if b > 0:
            for p in range(n_p):  # element by element: a slice copy compiles its shape check's message (2 s)
                before[b, 0, p] = u1[p]
                before[b, 1, p] = v1[p]
                top[p] = 0.0
        for k in range(max(b * BLOCK - 1, 0), min((b + 1) * BLOCK, n) - 1):  # samples k + 1 of the block
            x0, x1 = acc[k], acc[k + 1]
            for p in range(n_p):
                u = a11[p] * u1[p] + a12[p] * v1[p] + b11[p] * x0 + b12[p] * x1
                v1[p] = a21[p] * u1[p] + a22[p] * v1[p] + b21[p] * x0 + b22[p] * x1
                u1[p] = u
                top[p] = max(top[p], abs(u))
        for p in range(n_p):
            block_top[b, p] = top[p]
    for p in range(n_p):
        out[p] = 0.0
        for b in range(n_blocks):
            out[p] = max(out[p], block_top[b, p])
    for p in range(n_p):  # pass 2: each period's states at k - 1, k and k + 1 over its flagged blocks
        if out[p] <= 0.0:
            continue
        threshold = cos_step[p] * out[p]
        for b in range(n_blocks):
            if block_top[b, p] < threshold:
                continue
            first = b * BLOCK
            if first == 0:
                um, vm = 0.0, 0.0
                u0, v0 = b12[p] * acc[0], b22[p] * acc[0]
            else:
                um, vm = before[b, 0, p], before[b, 1, p]
                x0, x1 = acc[first - 1], acc[first]
                u0 = a11[p] * um + a12[p] * vm + b11[p] * x0 + b12[p] * x1
                v0 = a21[p] * um + a22[p] * vm + b21[p] * x0 + b22[p] * x1
            for k in range(first, min(first + BLOCK, n)):
                last = k + 1 == n
                x0, x1 = acc[k], acc[min(k + 1, n - 1)]
                u1p = a11[p] * u0 + a12[p] * v0 + b11[p] * x0 + b12[p] * x1
                v1p = a21[p] * u0 + a22[p] * v0 + b21[p] * x0 + b22[p] * x1
                mag = abs(u0)
                if mag >= abs(um) and (last or mag >= abs(u1p)) and mag >= threshold:
                    for j in range(max(k - 1, 0), min(k + 1, n - 1)):  # the steps [j, j + 1] either side of k
                        uj, vj = (um, vm) if j < k else (u0, v0)
                        for s in range(frac.size):
                            inside = (uj * sub_a[p, s, 0] + vj * sub_a[p, s, 1] + acc[j] * sub_b[p, s, 0]
                                      + (acc[j] + (acc[j + 1] - acc[j]) * frac[s]) * sub_b[p, s, 1])
                            out[p] = max(out[p], abs(inside))
                um, vm, u0, v0 = u0, v0, u1p, v1p


@functools.cache
def _compiled_peak_responses():
    """:func:`_peak_responses` compiled (numba, loaded on first use: importing the module does not load numba)."""
    from .._jit import jit

    return jit(_peak_responses)


def _peaks(acc: np.ndarray, dt_s: float, periods_s: np.ndarray, damping: float) -> np.ndarray:
    """Peak relative displacements (m) of the oscillators of ``periods_s`` on the grid ``dt_s`` (:func:`_peak_responses`)."""
    from .._jit import ready

    # A read-only input (a cached reference's) is copied: numba types it apart and would load (or compile) a second
    # version of the loop for it, 40 ms of a repeated simulate (issue 27).
    args = (np.require(acc, dtype=float, requirements=("C", "W")),
            *_pass_coefficients(tuple(periods_s.tolist()), float(damping), float(dt_s)), np.empty(periods_s.size))
    kernel = _compiled_peak_responses()
    ready(kernel, args, "the response spectrum")
    kernel(*args)
    return args[-1]


@functools.lru_cache(maxsize=64)
def _pass_coefficients(periods_s: tuple[float, ...], damping: float, dt_s: float) -> tuple[np.ndarray, ...]:
    """The arrays :func:`_peak_responses` takes after the input, for these periods, damping and step (kept: every
    run scored against one target asks for the same)."""
    omega = 2.0 * math.pi / np.array(periods_s)
    frac = np.arange(1, PEAK_SUBSTEPS) / PEAK_SUBSTEPS
    sub = _recursion(omega[:, None], damping, frac[None, :] * dt_s)  # each (P, S)
    arrays = (np.array(_recursion(omega, damping, dt_s)), np.stack(sub[:2], axis=-1), np.stack(sub[4:6], axis=-1),
              frac, np.cos(np.minimum(omega * dt_s, math.pi)))
    for a in arrays:
        a.flags.writeable = False  # kept: nobody may change them
    return arrays


def peak_response(acceleration_m_s2: np.ndarray, dt_s: float, period_s: float, damping: float = 0.05) -> float:
    """Peak relative displacement ``max |u(t)|`` over continuous time, m (input linear between samples).

    The sampled response (the recursion of :func:`sdof_response`) is
    refined around each sampled local maximum of ``|u|`` above ``cos(ω dt)``
    of the largest (a peak between samples lies next to one of them when a
    period spans at least a few steps): over the step before and after it,
    ``u`` is evaluated exactly at :data:`PEAK_SUBSTEPS` points by the
    Nigam-Jennings recursion over the sub-step (:func:`nigam_jennings`),
    from the sampled state and the linearly interpolated input.
    """
    return float(_peaks(np.asarray(acceleration_m_s2, dtype=float), float(dt_s), np.array([float(period_s)]),
                        _check_damping(damping))[0])


@dataclass(frozen=True, eq=False)
class ResponseSpectrum:
    """Linear elastic response spectrum.

    Attributes
    ----------
    periods_s : numpy.ndarray
        Natural periods, s.
    damping : float
        Damping ratio.
    sd_m : numpy.ndarray
        Spectral displacement ``max |u|``, m.
    psv_m_s, psa_m_s2 : numpy.ndarray
        Pseudo-spectral velocity ``ω SD`` (m/s) and acceleration ``ω² SD`` (m/s²).
    """

    periods_s: np.ndarray
    damping: float
    sd_m: np.ndarray
    psv_m_s: np.ndarray
    psa_m_s2: np.ndarray


def response_spectrum(acceleration_m_s2: np.ndarray, dt_s: float, periods_s: np.ndarray | None = None,
                      damping: float = 0.05) -> ResponseSpectrum:
    """Response spectrum of an acceleration history (Nigam-Jennings, module docstring).

    Parameters
    ----------
    acceleration_m_s2 : array_like
        Ground acceleration, m/s².
    dt_s : float
        Time step, s.
    periods_s : array_like, optional
        Periods, s (default :data:`DEFAULT_PERIODS_S`).
    damping : float
        Damping ratio (default 0.05).

    Returns
    -------
    ResponseSpectrum
    """
    acc = np.asarray(acceleration_m_s2, dtype=float)
    periods = np.atleast_1d(np.asarray(DEFAULT_PERIODS_S if periods_s is None else periods_s, dtype=float))
    if np.any(periods <= 0.0):
        raise ParameterError("response-spectrum periods must be positive")
    damping = _check_damping(damping)
    sd = np.empty(periods.size)
    refine = np.array([max(1, math.ceil(STEPS_PER_PERIOD * dt_s / period)) for period in periods])
    for m in np.unique(refine):  # the periods of one refinement share a compiled pass
        fine = acc if m == 1 else np.interp(np.arange((acc.size - 1) * m + 1) / m, np.arange(acc.size), acc)
        sd[refine == m] = _peaks(fine, dt_s / m, periods[refine == m], damping)
    omega = 2.0 * math.pi / periods
    return ResponseSpectrum(periods, float(damping), sd, omega * sd, omega**2 * sd)
