"""Processing: integration against closed forms, zero-phase filtering, no drift, the report."""

from __future__ import annotations

import math

import numpy as np
import pytest
from records_helper import real_record_path
from signals_helper import wavelet

from shaketable.errors import ParameterError, SettingsError
from shaketable.motion import ProcessingSettings, Record, load_record, process
from shaketable.motion.motion import integrate
from shaketable.motion.processing import effective_band, trim_quiet


def test_integration_is_exact_for_piecewise_linear_acceleration():
    dt = 0.01
    t = dt * np.arange(501)
    a0, a1 = 0.3, -0.07  # a = a0 + a1 t: v = a0 t + a1 t²/2, d = a0 t²/2 + a1 t³/6
    vel, disp = integrate(a0 + a1 * t, dt)
    np.testing.assert_allclose(vel, a0 * t + a1 * t**2 / 2, rtol=0, atol=1e-13)
    np.testing.assert_allclose(disp, a0 * t**2 / 2 + a1 * t**3 / 6, rtol=0, atol=1e-12)


def test_integration_of_smooth_motion_converges_at_second_order():
    errors = []
    for dt in (0.01, 0.005):
        t = dt * np.arange(int(round(20.0 / dt)) + 1)
        disp, vel, acc = wavelet(t)
        v, d = integrate(acc, dt)
        errors.append(np.max(np.abs(d - disp)))
        np.testing.assert_allclose(v, vel, atol=1e-3 * np.max(np.abs(vel)))
    assert errors[0] < 1e-3 * 0.1
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)


def _record(acc, dt):
    return Record(dt_s=dt, acceleration_m_s2=acc, source="analytic")


def test_round_trip_of_analytic_motion_with_default_processing():
    dt = 0.005
    t = dt * np.arange(4001)
    disp, vel, acc = wavelet(t)
    p = process(_record(acc, dt))
    inside = slice(int(round(-p.t0_s / dt)), int(round(-p.t0_s / dt)) + t.size)
    np.testing.assert_allclose(p.time_s[inside], t, atol=1e-9)
    np.testing.assert_allclose(p.displacement_m[inside], disp, atol=2e-4 * 0.1)
    np.testing.assert_allclose(p.velocity_m_s[inside], vel, atol=2e-4 * np.max(np.abs(vel)))
    np.testing.assert_allclose(p.acceleration_m_s2[inside], acc, atol=2e-4 * np.max(np.abs(acc)))
    assert p.peak_displacement_m == pytest.approx(np.max(np.abs(disp)), rel=1e-3)


def test_baseline_offset_does_not_drift():
    dt = 0.005
    t = dt * np.arange(4001)
    disp, _, acc = wavelet(t)
    biased = acc + 0.01 + 0.002 * t  # 1 cm/s² offset and a trend: raw double integral drifts by metres
    raw = process(_record(biased, dt), ProcessingSettings.none())
    assert abs(raw.displacement_m[-1]) > 2.0
    p = process(_record(biased, dt))
    inside = slice(int(round(-p.t0_s / dt)), int(round(-p.t0_s / dt)) + t.size)
    np.testing.assert_allclose(p.displacement_m[inside], disp, atol=1e-3 * 0.1)
    assert p.displacement_m[0] == 0.0 and p.velocity_m_s[0] == 0.0
    assert abs(p.displacement_m[-1]) < 1e-12 and abs(p.velocity_m_s[-1]) < 1e-12


def test_baseline_step_is_bounded_and_ends_at_rest():
    # a digitising error: the baseline jumps by 0.5 cm/s² half way through
    dt = 0.005
    t = dt * np.arange(4001)
    disp, _, acc = wavelet(t)
    p = process(_record(acc + 0.005 * (t > 12.0), dt))
    raw = process(_record(acc + 0.005 * (t > 12.0), dt), ProcessingSettings.none())
    assert np.max(np.abs(raw.displacement_m)) > 0.1  # it would drift by 16 cm
    inside = slice(int(round(-p.t0_s / dt)), int(round(-p.t0_s / dt)) + t.size)
    assert np.max(np.abs(p.displacement_m[inside] - disp)) < 0.02
    assert abs(p.displacement_m[-1]) < 1e-12 and abs(p.velocity_m_s[-1]) < 1e-12


def _sine_gain(f_hz, dt, duration, settings=ProcessingSettings()):
    t = dt * np.arange(int(round(duration / dt)) + 1)
    acc = np.sin(2 * math.pi * f_hz * t)
    p = process(_record(acc, dt), settings)
    k0 = int(round(-p.t0_s / dt))
    mid = slice(k0 + t.size * 2 // 5, k0 + t.size * 3 // 5)
    out = p.acceleration_m_s2[mid]
    ref = acc[t.size * 2 // 5: t.size * 3 // 5]
    return np.max(np.abs(out)) / np.max(np.abs(ref)), out, ref


def test_filter_is_zero_phase_with_half_amplitude_at_the_corners():
    # a Butterworth run forward and backward has |H|² = 1/2 at each corner
    gain, out, ref = _sine_gain(2.0, 0.005, 60.0)
    assert gain == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_allclose(out, ref, atol=2e-3)  # no phase shift
    gain_hp, _, _ = _sine_gain(0.1, 0.02, 600.0, ProcessingSettings(end_correction=False))
    assert gain_hp == pytest.approx(0.5, abs=0.01)
    gain_lp, _, _ = _sine_gain(25.0, 0.002, 20.0)
    assert gain_lp == pytest.approx(0.5, abs=0.01)


def test_every_step_is_optional_and_reported():
    rec = _record(np.sin(np.linspace(0, 20, 1001)) + 0.1, 0.01)
    bare = process(rec, ProcessingSettings.none())
    assert [s.name for s in bare.report] == ["integrate"]
    np.testing.assert_array_equal(bare.acceleration_m_s2, rec.acceleration_m_s2)
    assert bare.t0_s == 0.0 and bare.band_hz == (0.0, 50.0)
    full = process(rec)
    assert [s.name for s in full.report] == ["baseline", "taper", "pad", "filter", "integrate", "end_correction"]
    pad = full.report[2].params["each_end_s"]
    assert pad == pytest.approx(0.75 * 4 / 0.1, abs=0.01)  # Boore (2005): 1.5 n / f_c in all
    assert full.npts == rec.npts + 2 * round(pad / 0.01) and full.t0_s == pytest.approx(-pad)
    only_mean = process(rec, ProcessingSettings(baseline="mean", taper_fraction=0, highpass_hz=None,
                                                lowpass_hz=None, pad=False, end_correction=False))
    assert only_mean.acceleration_m_s2.mean() == pytest.approx(0.0, abs=1e-12)
    assert "fraction=0.05" in str(full.report[1])


def test_lowpass_lowered_below_nyquist_and_reported():
    hp, lp, note = effective_band(ProcessingSettings(), 0.02)  # SCT: Nyquist 25 Hz
    assert (hp, lp) == (0.1, pytest.approx(20.0)) and "lowered" in note
    assert effective_band(ProcessingSettings(), 0.005)[:2] == (0.1, 25.0)
    with pytest.raises(ParameterError, match="high-pass corner"):
        effective_band(ProcessingSettings(highpass_hz=30.0, lowpass_hz=None), 0.02)


@pytest.mark.parametrize("kwargs, field", [({"baseline": "cubic"}, "baseline"), ({"taper_fraction": 1.5}, "taper_fraction"),
                                           ({"highpass_hz": -1.0}, "highpass_hz"), ({"filter_order": 0}, "filter_order"),
                                           ({"highpass_hz": 30.0, "lowpass_hz": 20.0}, "highpass_hz"),
                                           ({"filter_order": 2.5}, "filter_order"), ({"pad": "yes"}, "pad")])
def test_bad_settings_are_refused_naming_the_field(kwargs, field):
    """Declared by field metadata and checked by the one settings check (the error names the class and field)."""
    with pytest.raises(SettingsError, match=rf"^ProcessingSettings\.{field}: "):
        ProcessingSettings(**kwargs)


def test_real_record_ends_at_rest_and_matches_published_peaks():
    rec = load_record(real_record_path("sct190985.txt"), component="EW")
    p = process(rec)
    assert p.displacement_m[0] == 0.0 and abs(p.displacement_m[-1]) < 1e-12 and abs(p.velocity_m_s[-1]) < 1e-12
    # SCT E-W (1985): PGV about 60 cm/s, PGD about 20 cm in the strong-motion literature
    assert p.peak_velocity_m_s == pytest.approx(0.60, abs=0.05)
    assert p.peak_displacement_m == pytest.approx(0.21, abs=0.03)
    # the processed acceleration keeps the record's PGA to within 1 %
    assert p.peak_acceleration_m_s2 == pytest.approx(rec.peak_acceleration_m_s2, rel=0.01)


def test_trim_quiet_keeps_the_motion_and_the_rest_state():
    dt = 0.005
    t = dt * np.arange(4001)
    disp, _, acc = wavelet(t)
    p = process(_record(acc, dt))
    for fraction in (1e-4, 1e-3):
        q = trim_quiet(p, fraction)
        assert q.duration_s < p.duration_s - 30.0  # most of the 2 x 30 s of pads is quiet
        k = int(round((q.t0_s - p.t0_s) / dt))
        np.testing.assert_allclose(q.displacement_m, p.displacement_m[k:k + q.npts], atol=5 * fraction * p.peak_displacement_m)
        assert q.displacement_m[0] == 0.0 and q.velocity_m_s[0] == 0.0
        assert abs(q.displacement_m[-1]) < 1e-12 * p.peak_displacement_m and abs(q.velocity_m_s[-1]) < 1e-12 * p.peak_velocity_m_s
        v, d = integrate(q.acceleration_m_s2, dt)
        np.testing.assert_allclose(d, q.displacement_m, atol=1e-12 * p.peak_displacement_m)
        assert q.report[-1].name == "trim"
    with pytest.raises(ParameterError):
        trim_quiet(p, 0.0)


def test_padding_beyond_the_sample_budget_is_refused():
    from shaketable.motion.records import MAX_SAMPLES

    t = np.arange(0.0, 20.0, 0.01)
    record = _record(wavelet(t)[2], 0.01)
    # 0.75 n / f_c each end: the corner at which the two pads fill the budget
    edge_hz = 2 * 0.75 * 4 / ((MAX_SAMPLES - t.size) * 0.01)
    with pytest.raises(ParameterError, match="padding at each end, more than"):
        process(record, ProcessingSettings(highpass_hz=0.9 * edge_hz))
    unpadded = process(record, ProcessingSettings(highpass_hz=0.9 * edge_hz, pad=False))
    assert unpadded.npts == t.size


def test_a_record_with_nothing_left_after_processing_is_refused():
    from shaketable.errors import RecordError

    t = np.arange(0.0, 10.0, 0.01)
    ramp = _record(0.3 + 0.02 * t, 0.01)  # a linear baseline and nothing else
    with pytest.raises(RecordError, match="no motion is left after processing"):
        process(ramp, ProcessingSettings(taper_fraction=0.0, highpass_hz=None, lowpass_hz=None, pad=False))
    assert process(ramp, ProcessingSettings.none()).peak_displacement_m > 0.0
