"""Response and Fourier spectra against closed forms and an independent discretisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm
from signals_helper import wavelet

from shaketable.motion import spectra
from shaketable.motion.spectra import (
    fourier_amplitude,
    nigam_jennings,
    response_spectrum,
    sdof_response,
    spectral_band,
)


def harmonic_response(t, period, damping, omega_g, velocity=False):
    """Closed form of ü + 2ζωu̇ + ω²u = -sin(Ω t), at rest at t = 0 (u, or u̇ with ``velocity``)."""
    w = 2 * math.pi / period
    den = (w * w - omega_g**2) ** 2 + (2 * damping * w * omega_g) ** 2
    cs, cc = -(w * w - omega_g**2) / den, 2 * damping * w * omega_g / den  # u_p = cs sin + cc cos
    wd = w * math.sqrt(1 - damping**2)
    p = -cc
    q = (damping * w * p - cs * omega_g) / wd
    if velocity:
        return cs * omega_g * np.cos(omega_g * t) - cc * omega_g * np.sin(omega_g * t) + np.exp(
            -damping * w * t) * ((wd * q - damping * w * p) * np.cos(wd * t)
                                 - (wd * p + damping * w * q) * np.sin(wd * t))
    return cs * np.sin(omega_g * t) + cc * np.cos(omega_g * t) + np.exp(-damping * w * t) * (
        p * np.cos(wd * t) + q * np.sin(wd * t))


@pytest.mark.parametrize("omega, damping, dt", [(10.0, 0.05, 0.01), (300.0, 0.2, 0.003), (3.0, 0.0, 0.02),
                                                (60.0, 0.9, 0.001)])
def test_nigam_jennings_matches_the_matrix_exponential(omega, damping, dt):
    # independent: exact discretisation of [u, u̇, a_g, ȧ_g] by the matrix exponential (van Loan)
    m = np.zeros((4, 4))
    m[:2, :2] = [[0.0, 1.0], [-omega**2, -2 * damping * omega]]
    m[:2, 2] = [0.0, -1.0]
    m[2, 3] = 1.0
    e = expm(m * dt)
    a, b = nigam_jennings(omega, damping, dt)
    np.testing.assert_allclose(a, e[:2, :2], atol=1e-12 * np.abs(e[:2, :2]).max())
    np.testing.assert_allclose(b[:, 1], e[:2, 3] / dt, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(b[:, 0], e[:2, 2] - e[:2, 3] / dt, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("period, omega_g", [(0.5, 2 * math.pi * 1.3), (1.0, 2 * math.pi * 1.0), (0.2, 9.0)])
def test_sdof_response_to_harmonic_input_matches_closed_form(period, omega_g):
    dt = 0.001
    t = dt * np.arange(20001)
    u, v = sdof_response(np.sin(omega_g * t), dt, period, 0.05, velocity=True)
    exact = harmonic_response(t, period, 0.05, omega_g)
    # linear interpolation of the sine between samples: error ~ (Ω dt)² / 8
    assert np.max(np.abs(u - exact)) < 1e-4 * np.max(np.abs(exact))
    exact_v = harmonic_response(t, period, 0.05, omega_g, velocity=True)
    assert np.max(np.abs(v - exact_v)) < 1e-4 * np.max(np.abs(exact_v))
    assert abs(exact[0]) < 1e-15 and abs(exact_v[0]) < 1e-15  # the closed form starts at rest


def test_response_spectrum_of_harmonic_input():
    dt = 0.002
    t = dt * np.arange(15001)
    omega_g = 2 * math.pi * 2.0
    periods = np.array([0.1, 0.3, 0.5, 1.0, 3.0])
    rs = response_spectrum(np.sin(omega_g * t), dt, periods, 0.05)
    t_fine = np.linspace(0.0, t[-1], 300001)
    for period, sd in zip(periods, rs.sd_m):
        assert sd == pytest.approx(np.max(np.abs(harmonic_response(t_fine, period, 0.05, omega_g))), rel=2e-3)
    np.testing.assert_allclose(rs.psa_m_s2, (2 * math.pi / periods) ** 2 * rs.sd_m)
    np.testing.assert_allclose(rs.psv_m_s, (2 * math.pi / periods) * rs.sd_m)
    # resonance, long after the start: steady amplitude 1 / (2 ζ ω²)
    res = response_spectrum(np.sin(omega_g * t), dt, [0.5], 0.05)
    assert res.sd_m[0] == pytest.approx(1 / (2 * 0.05 * omega_g**2), rel=1e-3)


def test_response_spectrum_limits():
    dt = 0.005
    t = dt * np.arange(8001)
    disp, _, acc = wavelet(t, tc=15.0)
    rs = response_spectrum(acc, dt, [0.005, 0.01, 200.0])
    # a stiff oscillator follows the ground: PSA → PGA; a soft one stays put: SD → PGD
    assert rs.psa_m_s2[0] == pytest.approx(np.max(np.abs(acc)), rel=1e-3)
    assert rs.psa_m_s2[1] == pytest.approx(np.max(np.abs(acc)), rel=5e-3)
    assert rs.sd_m[2] == pytest.approx(np.max(np.abs(disp)), rel=2e-2)


def _exact_foh_psa(acc, dt, periods, refine=40):
    """PSA by brute force: the same piecewise-linear input on a ``refine`` times finer grid, peak of the samples."""
    n = acc.size
    fine = np.interp(np.arange((n - 1) * refine + 1) / refine, np.arange(n), acc)
    return np.array([(2 * math.pi / p) ** 2 * np.max(np.abs(sdof_response(fine, dt / refine, p, 0.05)))
                     for p in periods])


def test_short_periods_are_refined_exactly():
    # a period of 2 steps is computed on the piecewise-linear input refined 5 times, then its peak refined
    rng = np.random.default_rng(2)
    acc = rng.standard_normal(400)
    dt = 0.01
    fine = np.interp(np.arange(399 * 5 + 1) / 5, np.arange(400), acc)
    rs = response_spectrum(acc, dt, [0.02])
    sampled = np.max(np.abs(sdof_response(fine, dt / 5, 0.02, 0.05)))
    assert rs.sd_m[0] >= sampled > np.max(np.abs(sdof_response(acc, dt, 0.02, 0.05)))
    assert rs.psa_m_s2[0] == pytest.approx(_exact_foh_psa(acc, dt, [0.02])[0], rel=1e-3)


def test_psa_at_model_scale_frequencies_against_exact_foh():
    # a model-scale motion: 5 kHz grid, content up to 1 kHz; periods from 2.5 steps (2 kHz) to 0.5 s
    dt = 2e-4
    rng = np.random.default_rng(7)
    f = np.fft.rfftfreq(6000, dt)
    spec = np.fft.rfft(rng.standard_normal(6000)) * ((f > 2.0) & (f < 1000.0))
    acc = np.fft.irfft(spec, 6000) * np.hanning(6000)
    periods = np.logspace(math.log10(2.5 * dt), math.log10(0.5), 60)
    psa = response_spectrum(acc, dt, periods).psa_m_s2
    exact = _exact_foh_psa(acc, dt, periods)
    assert np.max(np.abs(psa / exact - 1.0)) < 1e-3


def test_fourier_amplitude_of_a_sine_and_parseval():
    dt, n = 0.01, 1000
    t = dt * np.arange(n)
    x = 3.0 * np.sin(2 * math.pi * 5.0 * t)
    f, amp = fourier_amplitude(x, dt)
    k = int(np.argmax(amp))
    assert f[k] == pytest.approx(5.0)
    assert amp[k] == pytest.approx(3.0 * n * dt / 2)
    # Parseval: Σ x² dt = (2 Σ' |X|² - |X_0|² - |X_N/2|²) / (n dt)
    energy = (2 * np.sum(amp**2) - amp[0] ** 2 - amp[-1] ** 2) / (n * dt)
    assert energy == pytest.approx(np.sum(x**2) * dt, rel=1e-12)
    lo, hi = spectral_band(x, dt)
    assert lo == pytest.approx(5.0) and hi == pytest.approx(5.0)


def _lfilter_peak(acc, dt, period, damping=0.05):
    """Peak |u| the way of one ``scipy.signal.lfilter`` per period: the input refined to 10 steps a period,
    the sampled response refined at 40 points a step around each candidate local maximum."""
    m = max(1, math.ceil(10 * dt / period))
    acc = np.interp(np.arange((acc.size - 1) * m + 1) / m, np.arange(acc.size), acc)
    dt /= m
    omega = 2 * math.pi / period
    a, b = nigam_jennings(omega, damping, dt)
    # x_{k+1} = A x_k + B0 a_k + B1 a_{k+1}: the transfer function from a_g to each state, by the adjugate of zI - A
    den = [1.0, -np.trace(a), np.linalg.det(a)]
    adj = {0: (np.array([1.0, 0.0]), np.array([-a[1, 1], a[0, 1]])), 1: (np.array([0.0, 1.0]), np.array([a[1, 0], -a[0, 0]]))}
    u, v = (signal.lfilter([z @ b[:, 1], z @ b[:, 0] + c @ b[:, 1], c @ b[:, 0]], den, acc) for z, c in adj.values())
    mag = np.abs(u)
    top = mag.max()
    peak = top
    for k in range(acc.size):
        local = (k == 0 or mag[k] >= mag[k - 1]) and (k == acc.size - 1 or mag[k] >= mag[k + 1])
        if not (local and mag[k] >= top * math.cos(min(omega * dt, math.pi))):
            continue
        for j in (k - 1, k):
            if 0 <= j < acc.size - 1:
                for f in np.arange(1, 40) / 40:
                    sa, sb = nigam_jennings(omega, damping, f * dt)
                    x = sa[0] @ [u[j], v[j]] + sb[0] @ [acc[j], acc[j] + f * (acc[j + 1] - acc[j])]
                    peak = max(peak, abs(x))
    return peak


def test_one_compiled_pass_matches_one_lfilter_per_period():
    rng = np.random.default_rng(11)
    dt = 0.01
    acc = np.convolve(rng.standard_normal(1500), np.hanning(9), mode="same")
    periods = np.logspace(math.log10(0.015), 1.0, 25)  # refined 7 times at the shortest, 1000 steps at the longest
    sd = response_spectrum(acc, dt, periods, 0.05).sd_m
    expected = np.array([_lfilter_peak(acc, dt, p) for p in periods])
    np.testing.assert_allclose(sd, expected, rtol=1e-10)


@pytest.mark.parametrize("at", [spectra.BLOCK - 1, spectra.BLOCK, spectra.BLOCK + 1, 3 * spectra.BLOCK])
def test_a_peak_at_a_block_edge_is_refined_as_anywhere(at):
    # a short pulse placed so that the sampled peak of the response is sample `at`, at or next to the edge
    # between two of the second pass's blocks; the refined peak is the exact one of the dense input
    dt, period = 0.01, 0.2  # 20 steps a period
    for lead in range(1, 20):
        acc = np.zeros(8 * spectra.BLOCK)
        acc[at - lead:at - lead + 3] = [0.5, 1.0, 0.5]
        if int(np.argmax(np.abs(sdof_response(acc, dt, period, 0.05)))) == at:
            break
    else:
        raise AssertionError("no pulse puts the sampled peak there")
    sd = response_spectrum(acc, dt, [period]).sd_m[0]
    refine = 400
    fine = np.interp(np.arange((acc.size - 1) * refine + 1) / refine, np.arange(acc.size), acc)
    dense = np.max(np.abs(sdof_response(fine, dt / refine, period, 0.05)))
    sampled = np.max(np.abs(sdof_response(acc, dt, period, 0.05)))
    assert dense > (1 + 1e-4) * sampled  # the peak lies between samples: only the refinement finds it
    assert sd == pytest.approx(dense, rel=1e-5)


@pytest.mark.parametrize("n", [3, spectra.BLOCK - 1, spectra.BLOCK + 5, 3 * spectra.BLOCK + 17])
@pytest.mark.parametrize("at", ["start", "end"])
def test_a_pulse_in_the_first_or_the_last_partial_block(n, at):
    # the first block starts from rest, the last one is cut short: both are replayed like any other
    dt = 0.01
    acc = np.zeros(n)
    acc[slice(0, 2) if at == "start" else slice(n - 2, n)] = [1.0, 0.6] if at == "start" else [0.6, 1.0]
    periods = np.array([0.03, 0.07, 0.2])
    sd = response_spectrum(acc, dt, periods, 0.05).sd_m
    np.testing.assert_allclose(sd, [_lfilter_peak(acc, dt, p) for p in periods], rtol=1e-10)
