"""Filtering a sampled history by a frequency response given on its Fourier bins.

Every filter the package applies in the frequency domain (the closed loop's
tracking of a reference, the inverse drive, the iteration's correction and
prediction, the band limits of the scores and of the capacity's demand) is
applied by :func:`fft_filter`, with one zero-padding rule: a history of ``n``
samples is padded with zeros to :func:`fft_length` ``(n) = fast_length(2n)``
samples (the fastest real-FFT length of at least ``2n``), its real FFT
multiplied bin by bin by the response, transformed back and cut to its first
``n`` samples.

Padding to at least ``2n`` makes the product on the bins a linear
convolution without wrap-around: an impulse response ``h[k]`` that has
decayed within ``n`` samples on either side (``|k| ≤ n``: causal, or
two-sided as the zero-phase filters of a drive prepared before the test)
meets only the padding's zeros where the circular convolution wraps, so the
first ``n`` samples are those of ``scipy.signal.lfilter`` (or ``np.convolve``)
of the history with ``h``.

The transforms are numpy's (``numpy.fft``, since numpy 2.0 the same C++ pocketfft as ``scipy.fft``: equal to the
bit, tested) and the fast lengths :func:`fast_length`'s: importing ``scipy.fft`` loads ``scipy.special`` and scipy's
array-API layer, 0.1-0.2 s of every command that scores a run, for what numpy computes alike (issue 27).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.fft import irfft, rfft, rfftfreq

from .errors import ParameterError

#: ``f_hz -> H(f)``: a frequency response evaluated at the bins (Hz) of a real FFT, broadcastable to ``(..., bins)``.
Response = Callable[[np.ndarray], np.ndarray]


def fast_length(n: int) -> int:
    """The smallest length of at least ``n`` (>= 0) whose only prime factors are 2, 3 and 5: pocketfft's fastest
    real-FFT length, ``scipy.fft.next_fast_len(n, real=True)`` (equal, tested), without importing scipy.fft."""
    n = int(n)
    if n < 0:
        raise ParameterError(f"fast_length: the length must be >= 0, got {n}")
    if n <= 6:
        return n
    best = 1 << (n - 1).bit_length()  # the power of 2 at least n
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def fft_length(n: int) -> int:
    """The zero-padded FFT length for filtering ``n`` samples without wrap-around: ``fast_length(2n)``."""
    return fast_length(2 * int(n))


def fft_filter(x: np.ndarray, dt_s: float, response: Response) -> np.ndarray:
    """``x`` filtered by ``response`` on the bins of its zero-padded real FFT (module docstring).

    Parameters
    ----------
    x : array_like
        A 1-D history in unit U, sampled at ``dt_s``.
    dt_s : float
        Its sample time, s.
    response : callable
        ``f_hz -> H``: the response at the bins' frequencies (Hz, 0 to the
        Nyquist frequency ``0.5/dt_s``), in unit V/U; an array of shape
        ``(..., bins)`` filters ``x`` by each of its rows at the cost of one
        forward transform.

    Returns
    -------
    numpy.ndarray
        The filtered history in unit V, shape ``(..., x.size)``: real, the
        inverse transform of a one-sided spectrum (the imaginary part of a
        response at 0 Hz and at an even length's Nyquist bin is dropped).

    Raises
    ------
    ParameterError
        For a history that is not 1-D and non-empty or a sample time that is not > 0.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ParameterError(f"fft_filter: the history must be 1-D and non-empty, got shape {x.shape}")
    if not dt_s > 0.0:
        raise ParameterError(f"fft_filter: dt_s must be > 0 s, got {dt_s!r}")
    n = fft_length(x.size)
    h = np.asarray(response(rfftfreq(n, dt_s)))
    return irfft(rfft(x, n) * h, n)[..., : x.size]
