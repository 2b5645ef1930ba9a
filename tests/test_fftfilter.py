"""Filtering on the zero-padded FFT bins (shaketable.fftfilter) and the closed loop's tracking response on bins."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
import scipy.fft
from scipy import signal

from designs_helper import fast_lqg_ltr
from shaketable.capacity import tracked_motion
from shaketable.controllers import closed_loop
from shaketable.controllers.analysis import tracking_response
from shaketable.errors import ParameterError
from shaketable.fftfilter import fast_length, fft_filter, fft_length
from shaketable.motion import ProcessingSettings, Record, prepare_reference
from shaketable.params import default_parameters

DT = 1e-3


def noise(n: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal(n)


def on_bins(h: np.ndarray, first_lag: int):
    """The response ``Σ_k h[k] e^{−j2πf(k + first_lag)Δt}`` of the taps ``h`` starting at lag ``first_lag``."""
    lags = first_lag + np.arange(h.size)
    return lambda f: np.exp(-2j * np.pi * np.outer(f * DT, lags)) @ h


@pytest.mark.parametrize("n", [257, 1000])  # an odd length and one whose padded length is exactly 2n
def test_a_causal_fir_as_long_as_the_record_is_scipys_lfilter(n):
    """A causal FIR of n taps: every sample of the output is the linear convolution, nothing wraps around (a
    circular product on n or 2n − 2 bins would bring the tail of the output back to its start)."""
    x, h = noise(n), noise(n, seed=4) * np.exp(-np.arange(n) / (0.3 * n))
    y = fft_filter(x, DT, on_bins(h, 0))
    np.testing.assert_allclose(y, signal.lfilter(h, [1.0], x), rtol=0.0, atol=1e-9 * np.max(np.abs(y)))


def test_a_two_sided_zero_phase_kernel_is_the_centred_linear_convolution():
    """A symmetric (zero-phase, non-causal) kernel reaching ±n/2 samples: ``np.convolve`` centred, both ends kept."""
    n, half = 600, 300
    k = np.arange(-half, half + 1)
    h = np.exp(-((k / 60.0) ** 2)) * np.cos(0.2 * k)
    x = noise(n)
    y = fft_filter(x, DT, on_bins(h, -half))
    np.testing.assert_allclose(y, np.convolve(x, h)[half: half + n], rtol=0.0, atol=1e-9 * np.max(np.abs(y)))


def test_stacked_responses_filter_by_each_row():
    """A response of shape (k, bins) gives k histories, each that of its row alone (the closed loop and its
    derivatives from one transform)."""
    x = noise(300)
    rows = [lambda f: 1.0 / (1.0 + 1j * f / 20.0), lambda f: 2j * np.pi * f, lambda f: np.where(f < 50.0, 1.0, 0.0)]
    stacked = fft_filter(x, DT, lambda f: np.stack([r(f) for r in rows]))
    assert stacked.shape == (3, x.size)
    for row, r in zip(stacked, rows):
        np.testing.assert_allclose(row, fft_filter(x, DT, r), rtol=0.0, atol=1e-9 * np.max(np.abs(row)))


def test_the_padded_length_is_fast_and_at_least_twice_the_record():
    for n in (1, 7, 1000, 45001, 2**17 + 1):
        m = fft_length(n)
        assert m >= 2 * n and m < 2.5 * n + 2


def test_the_fast_length_is_scipys_next_fast_len():
    lengths = [*range(0, 3000), 45001, 90001, 2**17 + 1, 10**6 + 1, 3**13 + 1, 2 * 3 * 5 * 7 * 11 * 13 + 1, 10**12 + 7]
    assert [fast_length(n) for n in lengths] == [scipy.fft.next_fast_len(n, real=True) for n in lengths]
    with pytest.raises(ParameterError, match=">= 0"):
        fast_length(-1)


@pytest.mark.parametrize("n", [1, 2, 7, 1000, 4096, 45001, 90002])
def test_numpys_transforms_are_scipys_to_the_bit(n):
    """The package's FFTs are numpy's (:mod:`shaketable.fftfilter`): the same numbers as scipy.fft's."""
    x = np.random.default_rng(n).standard_normal((2, n))
    m = fft_length(n)
    assert np.array_equal(np.fft.rfft(x, m), scipy.fft.rfft(x, m))
    spectrum = scipy.fft.rfft(x, m)
    assert np.array_equal(np.fft.irfft(spectrum, m), scipy.fft.irfft(spectrum, m))
    assert np.array_equal(np.fft.rfftfreq(m, DT), scipy.fft.rfftfreq(m, DT))


@pytest.mark.parametrize("x, dt, word", [(np.zeros((2, 3)), DT, "1-D"), (np.zeros(0), DT, "non-empty"),
                                         (np.zeros(4), 0.0, "dt_s")])
def test_bad_input_is_refused(x, dt, word):
    with pytest.raises(ParameterError, match=word):
        fft_filter(x, dt, lambda f: np.ones_like(f))


@pytest.fixture(scope="module")
def loop():
    params = default_parameters().at_g(10)
    return params, fast_lqg_ltr(params)


def test_the_tracking_response_of_a_defective_loop_is_python_controls(loop):
    """A reference prefilter with a double pole (z = 0.5, a Jordan block: a defective closed-loop matrix, where a
    modal sum is off by a factor ~10): the response is still the loop's own (python-control's, point by point)."""
    params, ctrl = loop
    n, nv = ctrl.n_states, ctrl.n_inputs
    a = np.block([[ctrl.A, np.zeros((n, 2))], [np.zeros((2, n)), np.array([[0.5, 1.0], [0.0, 0.5]])]])
    b = np.vstack([ctrl.B, np.zeros((2, nv))])
    b[n + 1, 0] = 1.0  # the reference into the block's second state, the output from its first: 1/(z − 0.5)²
    prefiltered = dataclasses.replace(ctrl, A=a, B=b, C=np.hstack([ctrl.C, [[0.01 * ctrl.D[0, 0], 0.0]]]))
    f = np.array([0.5, 3.0, 17.0, 0.3 / ctrl.Ts_s])
    for c in (ctrl, prefiltered):
        expected = np.ravel(control.frequency_response(closed_loop(c, params)[0, 0], 2 * np.pi * f).complex)
        np.testing.assert_allclose(tracking_response(c, params, f), expected, rtol=1e-9)


def test_the_tracking_response_is_nothing_above_the_loops_nyquist_frequency(loop):
    params, ctrl = loop
    nyquist = 0.5 / ctrl.Ts_s
    t = tracking_response(ctrl, params, np.array([[0.99 * nyquist, nyquist], [1.01 * nyquist, 3.0 * nyquist]]))
    assert t.shape == (2, 2)
    assert np.all(t[0] != 0.0) and np.all(t[1] == 0.0)


def test_the_capacitys_tracked_motion_is_the_loop_simulated(loop):
    """The capacity check's tracked displacement is the linear closed loop's (python-control's simulation of
    the reference sampled at the controller's rate), to a part in 10⁸ of its peak: the loop evaluated exactly on
    the bins, not interpolated from a frequency grid (which was off by ~10⁻⁷; what remains is the loop's slowest
    tail beyond the record)."""
    params, ctrl = loop
    dt = ctrl.Ts_s
    t = dt * np.arange(int(0.4 / dt))
    acc = np.sin(2 * np.pi * 15.0 * t) * np.sin(np.pi * t / t[-1]) ** 4 + 0.5 * np.sin(2 * np.pi * 70.0 * t) * \
        np.sin(np.pi * t / t[-1]) ** 6
    ref = prepare_reference(Record(dt, acc, source="test motion"), g_level=10.0, time_scale=1.0, length_scale=1.0,
                            sample_time_s=dt, processing=ProcessingSettings.none())
    disp = tracked_motion(params, ctrl, ref).displacement_m
    sys = closed_loop(ctrl, params)[0, 0]
    assert ctrl.references == ("displacement_m",)
    simulated = control.forced_response(sys, T=t, U=ref.displacement_m).outputs
    np.testing.assert_allclose(disp, simulated, rtol=0.0, atol=1e-8 * np.max(np.abs(simulated)))
    assert np.max(np.abs(disp)) > 0.5 * np.max(np.abs(ref.displacement_m))
