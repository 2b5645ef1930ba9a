"""Run metrics: eq. 17 on hand-computed cases, and the tracking metrics on known distortions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal
from signals_helper import wavelet

from shaketable.errors import ParameterError
from shaketable.metrics import (METRIC_NAMES, PSA_TOLERANCE, acceleration_from_displacement, acceleration_scores,
                                band_limited, index_eq17, prepare_target, psa_outside_band, reference_target,
                                run_metrics, score_warnings, time_delay)
from shaketable.motion import prepare_reference, synthetic_record
from shaketable.motion.motion import integrate
from shaketable.motion.spectra import response_spectrum

# ---------------------------------------------------------------------- eq. 17


def test_eq17_impulse_by_hand():
    # w = [1, 0, 0, 0], L = NFFT = 4: fft(w)/L = 1/4 at every bin; one-sided bins n = 0, 1, 2
    # I = 2 Tc Σ (1/4 - 0)² = 2 · 0.5 · 3/16
    w, y = np.array([1.0, 0, 0, 0]), np.zeros(4)
    assert index_eq17(w, y, 0.5, f_max_hz=10.0) == pytest.approx(0.1875, rel=1e-15)
    # bins at f_n = n / (NFFT Tc) = n / 2 Hz: a 0.5 Hz horizon keeps n = 0, 1
    assert index_eq17(w, y, 0.5, f_max_hz=0.5) == pytest.approx(2 * 0.5 * 2 / 16, rel=1e-15)
    assert index_eq17(w, y, 0.5, f_max_hz=0.0) == pytest.approx(2 * 0.5 / 16, rel=1e-15)


def test_eq17_zero_padding_by_hand():
    # L = 3 → NFFT = 4: fft([1, 1, 1, 0]) = [3, -i, 1, i]; ÷ L = [1, 1/3, 1/3]; Tc = 1
    w, y = np.ones(3), np.zeros(3)
    assert index_eq17(w, y, 1.0, f_max_hz=1.0) == pytest.approx(2 * (1 + 1 / 9 + 1 / 9), rel=1e-14)
    # explicit NFFT = 3: fft = [3, 0, 0] ÷ 3 → one-sided bins n = 0, 1
    assert index_eq17(w, y, 1.0, f_max_hz=1.0, nfft=3) == pytest.approx(2.0, rel=1e-14)


def test_eq17_cosine_by_hand():
    # a cosine on bin 4 of 64: |fft|/L = 1/2 there, 0 elsewhere; y = w/2 leaves (1/2 - 1/4)² on one bin
    n, tc = 64, 0.01
    w = np.cos(2 * math.pi * 4 * np.arange(n) / n)
    assert index_eq17(w, 0.5 * w, tc, f_max_hz=1e3) == pytest.approx(2 * tc * 0.25**2, rel=1e-12)
    # bin 4 is at 4 / (64 · 0.01) = 6.25 Hz: a horizon below it sees nothing
    assert index_eq17(w, 0.5 * w, tc, f_max_hz=6.2) == pytest.approx(0.0, abs=1e-30)


def test_eq17_properties():
    t = 0.01 * np.arange(2000)
    w = wavelet(t)[0]
    assert index_eq17(w, w, 0.01) == 0.0
    base = index_eq17(w, np.zeros_like(w), 0.01, f_max_hz=50.0)
    assert index_eq17(w, 0.8 * w, 0.01, f_max_hz=50.0) == pytest.approx(0.04 * base, rel=1e-12)
    # it compares magnitudes only: a pure delay (within the record) costs nothing
    delayed = np.concatenate([np.zeros(7), w[:-7]])
    assert index_eq17(w, delayed, 0.01, f_max_hz=50.0) < 1e-12 * base
    with pytest.raises(ParameterError, match="same length"):
        index_eq17(w, w[:-1], 0.01)
    with pytest.raises(ParameterError, match="nfft"):
        index_eq17(w, w, 0.01, nfft=100)


# ------------------------------------------------------------------ run metrics


@pytest.fixture(scope="module")
def motion():
    dt = 0.001
    t = dt * np.arange(20001)
    return t, wavelet(t)[0]


def test_run_metrics_perfect_tracking(motion):
    t, w = motion
    m = run_metrics(t, w, w.copy())
    for key in ("index_eq17", "nrmse", "peak_error_m"):
        assert m[key] == 0.0
    assert m["delay_s"] == pytest.approx(0.0, abs=1e-12)
    for key in ("fourier_ratio", "rs_ratio", "rs_ratio_min", "rs_ratio_max"):
        assert m[key] == pytest.approx(1.0, rel=1e-12)
    assert "acc_nrmse" not in m  # acceleration scores need the accelerations
    # the wavelet's band is centred on its 1 Hz
    assert 0.3 < m["band_lo_hz"] < 1.0 < m["band_hi_hz"] < 2.0


def test_run_metrics_gain_error(motion):
    t, w = motion
    m = run_metrics(t, w, 0.9 * w)
    assert m["nrmse"] == pytest.approx(0.1, rel=1e-12)
    assert m["peak_error_m"] == pytest.approx(0.1 * np.max(np.abs(w)), rel=1e-12)
    assert m["peak_error_rel"] == pytest.approx(0.1, rel=1e-12)
    for key in ("fourier_ratio", "rs_ratio", "rs_ratio_min", "rs_ratio_max"):
        assert m[key] == pytest.approx(0.9, rel=1e-9)
    assert m["delay_s"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("shift_samples", [12.0, 2.5])
def test_run_metrics_delay(motion, shift_samples):
    t, w = motion
    dt = t[1]
    f = np.fft.rfftfreq(4 * w.size, dt)  # band-limited fractional delay
    y = np.fft.irfft(np.fft.rfft(w, 4 * w.size) * np.exp(-2j * math.pi * f * shift_samples * dt))[: w.size]
    m = run_metrics(t, w, y)
    assert m["delay_s"] == pytest.approx(shift_samples * dt, abs=0.05 * dt)
    assert m["rs_ratio"] == pytest.approx(1.0, abs=1e-3)  # a delay does not change the spectra
    assert m["fourier_ratio"] == pytest.approx(1.0, abs=1e-6)
    # the tracking error of a delay τ on a 1 Hz motion: about 2π f τ of its RMS
    assert m["nrmse"] == pytest.approx(2 * math.pi * 1.0 * shift_samples * dt, rel=0.1)


def test_run_metrics_band_and_horizon(motion):
    t, w = motion
    y = 0.9 * w
    m = run_metrics(t, w, y, band_hz=(0.5, 2.0), f_max_hz=1.5)
    assert (m["band_lo_hz"], m["band_hi_hz"], m["eq17_horizon_hz"]) == (0.5, 2.0, 1.5)
    assert m["index_eq17"] == pytest.approx(index_eq17(w, y, t[1], f_max_hz=1.5))
    assert run_metrics(t, w, y)["index_eq17"] == pytest.approx(index_eq17(w, y, t[1]))
    with pytest.raises(ParameterError, match="uniformly"):
        run_metrics(np.r_[t[:-1], t[-1] + 0.5], w, y)
    with pytest.raises(ParameterError, match="0 <= LO < HI"):
        run_metrics(t, w, y, band_hz=(3.0, 2.0))
    with pytest.raises(ParameterError, match="empty band"):  # a band the sampling cannot hold
        run_metrics(t, w, y, band_hz=(600.0, 700.0))


def test_acceleration_from_displacement_and_delay_helper():
    dt = 0.01
    t = dt * np.arange(100)
    np.testing.assert_allclose(acceleration_from_displacement(0.5 * 3.0 * t**2, dt), 3.0, rtol=1e-9)
    w = np.exp(-(((t - 0.4) / 0.05) ** 2))
    assert time_delay(w, np.roll(w, 3), dt) == pytest.approx(0.03, abs=1e-3)
    assert time_delay(w, np.roll(w, -3), dt) == pytest.approx(-0.03, abs=1e-3)


# ------------------------------------------------------------------ acceleration-true scores


@pytest.fixture(scope="module")
def accel(motion):
    t = motion[0]
    return t, wavelet(t)[2]


def test_acceleration_scores_perfect_and_gain(accel):
    t, a = accel
    band = (0.3, 5.0)
    m = acceleration_scores(a, a.copy(), t[1], band)
    assert m["acc_nrmse"] == 0.0
    for key in ("pga_ratio", "psa_ratio_min", "psa_ratio_max", "psa_within_10pct"):
        assert m[key] == pytest.approx(1.0, rel=1e-12)
    for gain, within in ((0.95, 1.0), (0.8, 0.0), (1.15, 0.0)):
        m = acceleration_scores(a, gain * a, t[1], band)
        assert m["acc_nrmse"] == pytest.approx(abs(1 - gain), rel=1e-9)
        for key in ("pga_ratio", "psa_ratio_min", "psa_ratio_max"):
            assert m[key] == pytest.approx(gain, rel=1e-9)
        assert m["psa_within_10pct"] == within
    assert (m["psa_band_lo_hz"], m["psa_band_hi_hz"]) == band


def test_acceleration_scores_band_and_delay(accel):
    t, a = accel
    dt = t[1]
    # content outside the band scored is not an error of acc_nrmse, but it is felt (PGA)
    hum = 0.5 * np.max(np.abs(a)) * np.sin(2 * math.pi * 200.0 * t)
    m = acceleration_scores(a, a + hum, dt, (0.3, 5.0))
    assert m["acc_nrmse"] < 1e-3
    assert m["pga_ratio"] > 1.3
    # a delay leaves the spectra but not the time history
    y = np.interp(t - 0.01, t, a, left=0.0)
    m = acceleration_scores(a, y, dt, (0.3, 5.0))
    assert m["psa_within_10pct"] == 1.0
    assert m["acc_nrmse"] == pytest.approx(2 * math.pi * 1.0 * 0.01, rel=0.25)
    with pytest.raises(ParameterError, match="0 <= LO < HI"):
        acceleration_scores(a, a, dt, (5.0, 1.0))


def test_band_limited_keeps_the_band_only():
    dt = 0.001
    t = dt * np.arange(4000)
    x = np.sin(2 * math.pi * 10.0 * t) * np.hanning(t.size)
    hf = 0.3 * np.sin(2 * math.pi * 300.0 * t) * np.hanning(t.size)
    np.testing.assert_allclose(band_limited(x + hf, dt, (1.0, 100.0)), x, atol=2e-3)


def test_run_metrics_adds_acceleration_scores(accel):
    t, a = accel
    w = integrate(a, t[1])[1]
    m = run_metrics(t, w, 0.9 * w, target_acceleration_m_s2=a, output_acceleration_m_s2=0.85 * a, psa_band_hz=(0.5, 3.0))
    assert m["nrmse"] == pytest.approx(0.1, rel=1e-9)  # displacement metrics from the displacements
    assert m["acc_nrmse"] == pytest.approx(0.15, rel=1e-9)  # acceleration scores from the accelerations
    assert (m["psa_band_lo_hz"], m["psa_band_hi_hz"]) == (0.5, 3.0)
    assert run_metrics(t, w, w, target_acceleration_m_s2=a, output_acceleration_m_s2=a)["psa_band_hi_hz"] == m["band_hi_hz"]


def test_double_difference_of_the_reference_is_a_filtered_acceleration():
    # why the scores use the target acceleration itself (metrics module docstring): the reference displacement
    # is the exact double integral of a piecewise-linear acceleration, whose second difference is (a + 4a + a)/6
    dt = 2e-4
    rng = np.random.default_rng(3)
    a = rng.standard_normal(1000)
    d = integrate(a, dt)[1]
    second = acceleration_from_displacement(d, dt)
    np.testing.assert_allclose(second[1:-1], (a[:-2] + 4 * a[1:-1] + a[2:]) / 6, rtol=1e-6, atol=1e-6)
    # at 500 Hz on a 5 kHz grid that is 6 % low, in the PSA too
    t = dt * np.arange(20000)
    a = np.sin(2 * math.pi * 500.0 * t)
    d = integrate(a, dt)[1]
    psa_true = response_spectrum(a, dt, [1 / 500.0]).psa_m_s2[0]
    psa_dd = response_spectrum(acceleration_from_displacement(d, dt), dt, [1 / 500.0]).psa_m_s2[0]
    assert psa_dd / psa_true == pytest.approx((2 + math.cos(2 * math.pi * 500 * dt)) / 3, rel=2e-3)


def test_time_delay_is_the_peak_of_scipys_cross_correlation():
    # independent: scipy.signal.correlate over every lag, the same parabola through the peak. The correlation is
    # computed on transforms of n + max lag samples: at the peak (73 samples, the largest lag searched, where
    # n + max lag - 1 = 3072 is itself a fast length) one sample fewer would wrap the first lags into the last and
    # miss the peak; peaks beyond the lags searched, and a bound beyond the record (every lag searched)
    rng = np.random.default_rng(5)
    dt = 1e-3
    for n, shift, max_delay in ((3001, 7, None), (4000, -12, 0.02), (500, 3, 0.0), (3000, 73, 0.073),
                                (3000, 900, 0.05), (3000, -1400, 0.3), (600, 5, 10.0)):
        w = np.convolve(rng.standard_normal(n), np.hanning(25), mode="same")
        y = np.roll(w, shift) + 0.05 * rng.standard_normal(n)
        corr = signal.correlate(y - y.mean(), w - w.mean(), mode="full", method="direct")
        lags = signal.correlation_lags(n, n, mode="full")
        keep = np.abs(lags) <= round((0.1 * n * dt if max_delay is None else max_delay) / dt)
        corr, lags = corr[keep], lags[keep]
        k = int(np.argmax(corr))
        shift_s = 0.0
        if 0 < k < corr.size - 1:
            shift_s = 0.5 * (corr[k - 1] - corr[k + 1]) / (corr[k - 1] - 2 * corr[k] + corr[k + 1])
        assert time_delay(w, y, dt, max_delay) == pytest.approx((lags[k] + shift_s) * dt, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf")])
def test_a_delay_bound_that_is_not_a_finite_time_is_refused(bad):
    w = np.sin(np.arange(200) * 0.1)
    with pytest.raises(ParameterError, match="max_delay_s"):
        time_delay(w, w, 1e-3, bad)


def test_a_prepared_target_scores_every_run_as_if_alone(accel):
    # the reference's side computed once: scoring one run leaves nothing behind for the next
    t, a = accel
    dt = t[1]
    w = integrate(a, dt)[1]
    target = prepare_target(t, w, target_acceleration_m_s2=a, psa_band_hz=(0.5, 3.0))
    runs = [(0.9 * w, 0.85 * a), (np.roll(w, 5), np.roll(a, 5)), (w + 1e-3 * np.sin(t), a)]
    scored = [target.metrics(y, acc) for y, acc in runs]
    for (y, acc), m in zip(runs, scored):
        assert m == run_metrics(t, w, y, target_acceleration_m_s2=a, output_acceleration_m_s2=acc, psa_band_hz=(0.5, 3.0))
    assert scored[0]["nrmse"] == pytest.approx(0.1, rel=1e-9) and scored[1]["delay_s"] == pytest.approx(5 * dt, rel=1e-6)
    with pytest.raises(ParameterError, match="same length"):
        target.metrics(w[:-1], a[:-1])
    with pytest.raises(ParameterError, match="acceleration"):
        target.metrics(w)


@pytest.mark.parametrize("keys", [{"nrmse"}, {"psa_within_10pct", "acc_nrmse"}, {"delay_s", "rs_ratio_max"},
                                  {"index_eq17", "fourier_ratio", "pga_ratio"}])
def test_asking_for_some_metrics_gives_those_of_the_whole_set(accel, keys):
    # computing only what a campaign keeps: the values asked for are those of the full scoring, in its order
    t, a = accel
    w = integrate(a, t[1])[1]
    target = prepare_target(t, w, target_acceleration_m_s2=a, psa_band_hz=(0.5, 3.0))
    y, acc = np.roll(w, 3) * 0.9, np.roll(a, 3) * 0.9
    whole, some = target.metrics(y, acc), target.metrics(y, acc, frozenset(keys))
    assert keys <= set(some) and all(some[k] == whole[k] for k in some)
    assert list(some) == [k for k in METRIC_NAMES if k in some] == [k for k in whole if k in some]
    assert not {"rs_ratio", "psa_within_10pct"} <= set(some)  # a costly group not asked for is not computed


def test_metric_names_asked_for_are_checked(accel):
    t, a = accel
    w = integrate(a, t[1])[1]
    target = prepare_target(t, w, target_acceleration_m_s2=a)
    assert target.metrics(w, a, ["nrmse"])["nrmse"] == 0.0  # any collection of names
    with pytest.raises(ParameterError, match="unknown metric 'nrmsee'"):
        target.metrics(w, a, {"nrmsee"})
    with pytest.raises(ParameterError, match="not the string"):
        target.metrics(w, a, "nrmse")


def test_band_limited_keeps_a_component_exactly_on_either_edge():
    dt, n = 0.001, 1000
    nfft = 2000  # the zero-padded length for n = 1000 (next_fast_len(2000) is 2000): bins of 0.5 Hz
    t = dt * np.arange(n)
    for f_edge in (5.0, 40.0):  # on a bin of the padded transform
        x = np.cos(2 * math.pi * f_edge * t)
        spec = np.fft.rfft(x, nfft)
        f = np.fft.rfftfreq(nfft, dt)
        for band in ((f_edge, 40.0 if f_edge < 40.0 else 60.0), (1.0, f_edge)):
            kept = np.where((f >= band[0]) & (f <= band[1]), spec, 0.0)
            np.testing.assert_allclose(band_limited(x, dt, band), np.fft.irfft(kept, nfft)[:n], atol=1e-12)
        outside = np.where((f >= f_edge + 0.5) & (f <= 100.0), spec, 0.0)  # the edge bin just left out
        np.testing.assert_allclose(band_limited(x, dt, (f_edge + 0.25, 100.0)), np.fft.irfft(outside, nfft)[:n],
                                   atol=1e-12)


def test_acceleration_needs_three_samples():
    with pytest.raises(ParameterError, match="3 samples"):
        acceleration_from_displacement(np.array([0.0, 1.0]), 0.01)


# ------------------------------------------------------------------ the band scored (issue 22)


@pytest.mark.parametrize("band", [(-5.0, 10.0), (math.nan, 10.0), (1.0, math.inf), (10.0, 10.0), (10.0, 5.0)])
def test_a_nonphysical_band_is_refused_not_clipped(accel, band):
    t, a = accel
    with pytest.raises(ParameterError, match="0 <= LO < HI"):
        acceleration_scores(a, a, t[1], band)


def test_a_band_from_0_hz_starts_at_0_hz(accel):
    """0 is 0: the scores reach the longest period the record's duration allows, 1 / duration."""
    t, a = accel
    m = acceleration_scores(a, 0.9 * a, t[1], (0.0, 5.0))
    assert m["psa_band_lo_hz"] == pytest.approx(1.0 / (t.size * t[1]), rel=1e-12)


@pytest.fixture(scope="module")
def at_20g():
    """The synthetic record at 20 g (Table 1), and the table acceleration of a machine that passes nothing above
    50 Hz (2.5 Hz of the prototype): the issue's high-frequency record, its deficit hidden by a 50 Hz score."""
    ref = prepare_reference(synthetic_record(), g_level=20, sample_time_s=2e-4)
    return ref, band_limited(ref.acceleration_m_s2, ref.dt_s, (0.0, 50.0))


def test_a_reference_is_scored_in_its_prototype_band_by_default(at_20g):
    ref, lowpassed = at_20g
    assert ref.band_hz == pytest.approx((2.0, 500.0))  # the record's whole processed band, 0.1-25 Hz x 20
    target = reference_target(ref)
    assert target.acceleration_target.band_hz == pytest.approx((2.0, 200.0))  # 0.1-10 Hz x 20
    assert target.band_hz == pytest.approx(ref.band_hz)  # eq. 17 and the displacement-side ratios keep theirs
    m = target.metrics(ref.displacement_m, lowpassed)
    assert m["psa_within_10pct"] < 0.8 and m["acc_nrmse"] > 0.3  # the deficit above 50 Hz is seen


def test_a_score_over_a_narrow_band_says_what_it_leaves_out(at_20g):
    ref, lowpassed = at_20g
    a, dt = ref.acceleration_m_s2, ref.dt_s
    m = acceleration_scores(a, lowpassed, dt, (0.0, 50.0))
    assert m["psa_within_10pct"] > 0.9 and m["acc_nrmse"] < 0.05 and m["pga_ratio"] < 0.7  # looks perfect, is not
    outside = psa_outside_band(a, lowpassed, dt, (0.0, 50.0), ref.band_hz)
    assert (outside["band_lo_hz"], outside["band_hi_hz"]) == pytest.approx(ref.band_hz)
    assert outside["psa_ratio_min"] < 1.0 - PSA_TOLERANCE and 50.0 < outside["psa_ratio_min_hz"] <= 500.0
    warnings = score_warnings(m, outside)
    assert len(warnings) == 2
    assert "PGA ratio 0.62" in warnings[0] and "outside the scored band" in warnings[1]
    # a table that plays the target: nothing to say, and no period left out of a band that covers the record's
    same = acceleration_scores(a, a, dt, ref.scored_band_hz)
    assert score_warnings(same, psa_outside_band(a, a, dt, ref.scored_band_hz, ref.band_hz)) == []
    assert psa_outside_band(a, a, dt, ref.band_hz, ref.band_hz)["psa_ratio_min"] is None


def test_a_read_only_record_is_scored_by_the_one_compiled_spectrum_loop():
    """Issue 27: a cached reference's arrays are read-only; numba types them apart and loaded (or compiled) a second
    version of the response spectrum's loop for them (40 ms of a repeated simulate). The spectrum is the same."""
    from shaketable.motion.spectra import _compiled_peak_responses

    dt = 2e-4
    a = wavelet(np.arange(2000) * dt, d0=1e-3, f0=20.0, tc=0.2, width=0.05)[2]
    frozen = a.copy()
    frozen.flags.writeable = False
    periods = np.logspace(-2, -1, 5)
    np.testing.assert_array_equal(response_spectrum(frozen, dt, periods).psa_m_s2,
                                  response_spectrum(a, dt, periods).psa_m_s2)
    loop = _compiled_peak_responses()
    if hasattr(loop, "signatures"):  # compiled (not SHAKETABLE_INTERPRETED)
        assert all(sig[0].mutable for sig in loop.signatures)
