"""Centrifuge scaling (Table 1), the paper's other cases, and band-limited resampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from records_helper import real_record_path
from signals_helper import wavelet

from shaketable.errors import ParameterError
from shaketable.metrics import acceleration_from_displacement
from shaketable.motion import ProcessingSettings, Record, load_record, prepare_reference, process, synthetic_record
from shaketable.motion.resampling import polyphase_ratio, resample
from shaketable.motion.scaling import AMPLITUDE_RANGE, SCALE_RANGE, scale_factors, scored_band
from shaketable.similitude import scale_factor


@pytest.fixture(scope="module")
def mammoth():
    return process(load_record(real_record_path("RSN245_MAMMOTH.K_K-LUL000.AT2")))


@pytest.mark.parametrize("n", [10, 40])
def test_table1_laws_on_a_real_record(mammoth, n):
    # at the model's own time step nothing is resampled: the laws hold to round-off
    ref = prepare_reference(mammoth, g_level=n, sample_time_s=mammoth.dt_s / n)
    assert ref.peak_acceleration_m_s2 == pytest.approx(n * mammoth.peak_acceleration_m_s2, rel=1e-12)  # acceleration × N
    assert ref.duration_s == pytest.approx(mammoth.duration_s / n, rel=1e-12)  # time ÷ N
    assert ref.peak_displacement_m == pytest.approx(mammoth.peak_displacement_m / n, rel=1e-12)  # displacement ÷ N
    assert ref.peak_velocity_m_s == pytest.approx(mammoth.peak_velocity_m_s, rel=1e-12)  # velocity unchanged
    assert (ref.time_scale, ref.length_scale, ref.g_level) == (n, n, n)
    assert ref.band_hz == pytest.approx((0.1 * n, 25.0 * n))


def test_table1_laws_hold_through_resampling(mammoth):
    for ts in (1e-4, 1.0e-3 / 3.0, 2.2e-4):  # up 5/4, a non-polyphase ratio, another one
        ref = prepare_reference(mammoth, g_level=10, sample_time_s=ts)
        assert ref.time_s[1] - ref.time_s[0] == pytest.approx(ts)
        assert ref.duration_s == pytest.approx(mammoth.duration_s / 10, abs=ts)
        assert ref.peak_displacement_m == pytest.approx(mammoth.peak_displacement_m / 10, rel=2e-3)
        assert ref.peak_velocity_m_s == pytest.approx(mammoth.peak_velocity_m_s, rel=5e-3)
        assert ref.peak_acceleration_m_s2 == pytest.approx(10 * mammoth.peak_acceleration_m_s2, rel=2e-2)
        # the reference starts and ends at rest
        for x, peak in ((ref.displacement_m, ref.peak_displacement_m), (ref.velocity_m_s, ref.peak_velocity_m_s)):
            assert abs(x[0]) <= 1e-9 * peak and abs(x[-1]) <= 1e-9 * peak


def test_scale_factors_are_table1():
    for n in (1, 5, 40):
        f = scale_factors(n, n)
        assert f["time"] == scale_factor("time", n) == 1 / n
        assert f["displacement"] == scale_factor("displacement", n) == 1 / n
        assert f["velocity"] == pytest.approx(scale_factor("velocity", n))
        assert f["acceleration"] == pytest.approx(scale_factor("acceleration", n))
    assert scale_factors(10, 20, 2.0) == pytest.approx(
        {"time": 0.1, "displacement": 0.1, "velocity": 1.0, "acceleration": 10.0})


def _analytic_motion():
    dt = 0.005
    t = dt * np.arange(4001)
    return Record(dt_s=dt, acceleration_m_s2=wavelet(t)[2], source="analytic"), t


def test_paper_cases_table3_and_table4():
    rec, _ = _analytic_motion()
    proc = process(rec)
    # Table 3, "w(t) ap=5g": played at 5 g without time compression, so as recorded
    w5 = prepare_reference(proc, g_level=5, time_scale=1, sample_time_s=proc.dt_s)
    np.testing.assert_allclose(w5.displacement_m, proc.displacement_m, rtol=0, atol=1e-12 * proc.peak_displacement_m)
    assert w5.g_level == 5 and w5.length_scale == 1
    # Table 4, "w(t/10) ap=0g": compressed 10 times with no centrifuge
    w10 = prepare_reference(proc, g_level=0, time_scale=10, sample_time_s=proc.dt_s / 10)
    assert w10.duration_s == pytest.approx(proc.duration_s / 10)
    assert w10.peak_displacement_m == pytest.approx(proc.peak_displacement_m / 10, rel=1e-12)
    assert w10.peak_acceleration_m_s2 == pytest.approx(proc.peak_acceleration_m_s2 * 10, rel=1e-12)
    assert w10.peak_velocity_m_s == pytest.approx(proc.peak_velocity_m_s, rel=1e-12)
    # no centrifuge, no compression: the prototype
    w0 = prepare_reference(rec, g_level=0, sample_time_s=rec.dt_s)
    assert (w0.time_scale, w0.length_scale) == (1.0, 1.0)
    np.testing.assert_allclose(w0.displacement_m, proc.displacement_m, rtol=0, atol=1e-12 * proc.peak_displacement_m)
    # independent length scale: velocity × N_t / N_L, acceleration × N_t² / N_L, and an amplitude factor
    wl = prepare_reference(proc, g_level=10, length_scale=20, amplitude_scale=2.0, sample_time_s=proc.dt_s / 10)
    assert wl.peak_velocity_m_s == pytest.approx(proc.peak_velocity_m_s, rel=1e-12)
    assert wl.peak_acceleration_m_s2 == pytest.approx(10 * proc.peak_acceleration_m_s2, rel=1e-12)
    assert wl.peak_displacement_m == pytest.approx(proc.peak_displacement_m / 10, rel=1e-12)


@pytest.mark.parametrize("kwargs", [{"g_level": 0.5}, {"g_level": -1}, {"g_level": 10, "time_scale": 0},
                                    {"g_level": 10, "sample_time_s": 0.0}])
def test_bad_scaling(kwargs):
    rec, _ = _analytic_motion()
    kwargs = {"sample_time_s": 1e-3, **kwargs}
    with pytest.raises(ParameterError):
        prepare_reference(rec, **kwargs)


@pytest.mark.parametrize("dt_out", [0.001, 0.004, 0.01, 0.0007, 0.005 / math.pi])
def test_resampling_is_band_limited_accurate(dt_out):
    dt_in = 0.005
    t = dt_in * np.arange(4001)
    disp, vel, acc = wavelet(t)
    (a_out,), method = resample([acc], dt_in, dt_out)
    t_out = dt_out * np.arange(a_out.size)
    assert t_out[-1] <= t[-1] + 1e-12 and t_out[-1] > t[-1] - dt_out
    exact = wavelet(t_out)[2]
    assert np.max(np.abs(a_out - exact)) < 2e-3 * np.max(np.abs(acc)), method
    assert ("polyphase (" in method) == (polyphase_ratio(dt_in, dt_out) is not None)


def test_reference_displacement_is_smooth_and_consistent():
    # the displacement the table follows has no resampling images: its second
    # difference is the reference acceleration
    rec, _ = _analytic_motion()
    ref = prepare_reference(rec, g_level=20, sample_time_s=1e-4)
    a2 = acceleration_from_displacement(ref.displacement_m, ref.dt_s)
    assert np.max(np.abs(a2 - ref.acceleration_m_s2)) < 1e-3 * ref.peak_acceleration_m_s2
    exact = wavelet(ref.time_s * 20 + ref.processed.t0_s)
    np.testing.assert_allclose(ref.displacement_m, exact[0] / 20, atol=1e-3 * ref.peak_displacement_m)
    assert [s.name for s in ref.report][-3:] == ["scale", "resample", "end_correction"]


def test_trimmed_reference_is_shorter_and_at_rest():
    rec, _ = _analytic_motion()
    full = prepare_reference(rec, g_level=10, sample_time_s=2e-4)
    short = prepare_reference(rec, g_level=10, sample_time_s=2e-4, trim=1e-3)
    assert short.duration_s < full.duration_s - 3.0
    assert short.peak_displacement_m == pytest.approx(full.peak_displacement_m, rel=5e-3)
    assert short.displacement_m[0] == 0.0 and abs(short.displacement_m[-1]) < 1e-9 * short.peak_displacement_m
    assert "trim" in [s.name for s in short.report]


def test_references_too_short_or_too_long_are_refused():
    from shaketable.motion.records import MAX_SAMPLES
    from shaketable.motion.scaling import MIN_REFERENCE_SAMPLES

    t = np.arange(0.0, 20.0, 0.01)
    record = Record(dt_s=0.01, acceleration_m_s2=wavelet(t)[2], source="analytic")
    settings = ProcessingSettings.none()
    span_s = (t.size - 1) * 0.01
    # model-scale span of fewer than MIN_REFERENCE_SAMPLES sample times
    with pytest.raises(ParameterError, match="fewer than"):
        prepare_reference(record, g_level=1.0, time_scale=1.01 * span_s / (MIN_REFERENCE_SAMPLES * 1e-2),
                          sample_time_s=1e-2, processing=settings)
    with pytest.raises(ParameterError, match=f"more than {MAX_SAMPLES}"):
        prepare_reference(record, g_level=1.0, time_scale=1.1 * span_s / (MAX_SAMPLES * 1e-3),
                          sample_time_s=1e-3, processing=settings)


@pytest.mark.parametrize("scales, name", [
    (dict(time_scale=1e200), "time_scale"), (dict(length_scale=1e-320), "length_scale"),
    (dict(time_scale=1e-200), "time_scale"), (dict(length_scale=math.inf), "length_scale"),
    (dict(time_scale=math.nan), "time_scale"), (dict(amplitude_scale=1e-320), "amplitude_scale"),
    (dict(amplitude_scale=-1.0), "amplitude_scale"), (dict(time_scale=1.01 * SCALE_RANGE[1]), "time_scale"),
])
def test_nonphysical_scales_are_refused_by_name(scales, name):
    """Not a ZeroDivisionError or an OverflowError deep in the arithmetic: the scale and its range."""
    rec, _ = _analytic_motion()
    with pytest.raises(ParameterError, match=f"{name} must be a number from .* \\(a physical scale\\)"):
        prepare_reference(rec, g_level=10, sample_time_s=2e-4, **scales)
    with pytest.raises(ParameterError, match=name):
        scale_factors(**{"time_scale": 10, "length_scale": 10, **scales})


def test_the_ends_of_the_physical_ranges_are_accepted():
    for n in SCALE_RANGE:
        assert scale_factors(n, n)["time"] == pytest.approx(1.0 / n)
    assert scale_factors(10, 10, AMPLITUDE_RANGE[0])["displacement"] == pytest.approx(AMPLITUDE_RANGE[0] / 10)


@pytest.mark.parametrize("g, time_scale, dt, settings, band, words", [
    (20, None, 2e-4, ProcessingSettings(), (2.0, 200.0), "0.1-10 Hz of engineering interest"),
    (20, 10.0, 2e-4, ProcessingSettings(), (1.0, 100.0), "x time scale 10"),  # N_t, not the g-level
    (10, None, 2e-4, ProcessingSettings(highpass_hz=0.5, lowpass_hz=5.0), (5.0, 50.0), "processed band 0.5-5 Hz"),
    (10, None, 2e-4, ProcessingSettings(highpass_hz=12.0, lowpass_hz=20.0), (120.0, 200.0), "none of it within"),
    (40, None, 2e-3, ProcessingSettings(), (4.0, 250.0), "capped at Nyquist 250 Hz"),
])
def test_the_scored_band_is_the_prototype_band_times_the_time_scale(g, time_scale, dt, settings, band, words):
    rec = synthetic_record(duration_s=10.0)  # broadband: something is left in any of these bands
    ref = prepare_reference(rec, g_level=g, time_scale=time_scale, sample_time_s=dt, processing=settings)
    assert ref.scored_band_hz == pytest.approx(band)
    chosen, how = scored_band(ref)
    assert chosen == ref.scored_band_hz and words in how
