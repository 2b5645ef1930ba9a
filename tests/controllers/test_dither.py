"""Dither on the valve current (Table 4)."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.controllers import Dither, breakaway_current_a, friction_dither
from shaketable.controllers.dither import BREAKAWAY_MARGIN
from shaketable.errors import DesignError, SettingsError
from shaketable.plants import build_plant
from shaketable.plants.base import C_STRIB, C_WN2, friction_magnitude_scale


@pytest.mark.parametrize("waveform", ["sine", "square", "triangle"])
def test_waveform_amplitude_frequency_and_mean(waveform):
    d = Dither(waveform, 3e-3, 200.0)
    fs = 20000.0
    t = np.arange(2000) / fs  # 20 periods
    x = d.current(t)
    assert np.max(x) == pytest.approx(3e-3) and np.min(x) == pytest.approx(-3e-3)
    assert abs(np.mean(x)) < 1e-9
    spectrum = np.abs(np.fft.rfft(x))
    freqs = np.fft.rfftfreq(t.size, 1 / fs)
    assert freqs[np.argmax(spectrum)] == pytest.approx(200.0)
    assert x[0] == pytest.approx(3e-3)  # cosine phase


def test_on_grid_is_the_current_at_the_grid_and_read_only():
    d = Dither("triangle", 2e-3, 190.0)
    for n, dt in ((1000, 1e-4), (999, 2e-4), (1000, 1e-4)):  # the last one from the kept grids
        grid = d.on_grid(n, dt)
        np.testing.assert_array_equal(grid, d.current(np.arange(n) * dt))
        assert not grid.flags.writeable
    assert Dither("sine", 2e-3, 190.0).on_grid(1000, 1e-4)[1] != d.on_grid(1000, 1e-4)[1]  # keyed by the dither


def test_square_wave_at_nyquist_alternates():
    ts = 1 / 250.0
    d = Dither("square", 1e-3, 125.0)
    d.check_sampling(ts)
    np.testing.assert_array_equal(d.current(np.arange(8) * ts), 1e-3 * np.array([1, -1] * 4))


def test_sampling_check_rejects_aliasing():
    with pytest.raises(DesignError, match="frequency_hz"):
        Dither("sine", 1e-3, 150.0).check_sampling(1 / 250.0)
    Dither("sine", 1e-3, 120.0).check_sampling(1 / 250.0)


def test_breakaway_current_is_the_static_friction_of_eq2(default):
    """i_max beta (1 + c_s): static friction of the plant's eq. 2 over the current's drive w_n^2 / i_max."""
    for g in (0.0, 10.0, 40.0):
        params = default.at_g(g)
        plant = build_plant(params)
        c = plant.coeffs
        static = friction_magnitude_scale(plant.inputs(0.0), c) * (1 + c[C_STRIB])  # normalised spool/s^2
        drive_per_amp = c[C_WN2] / params.valve.rated_current
        assert breakaway_current_a(params) == pytest.approx(static / drive_per_amp, rel=1e-12, abs=1e-15)
    assert breakaway_current_a(default.at_g(10.0)) / default.valve.rated_current == pytest.approx(0.0515, rel=0.01)


def test_friction_dither_fits_the_sample_rate(default):
    fast = friction_dither(default, 1 / 5000.0)
    assert fast.waveform == "sine" and fast.frequency_hz == pytest.approx(2.5 * default.valve.natural_frequency)
    assert fast.amplitude_a == pytest.approx(BREAKAWAY_MARGIN * breakaway_current_a(default))
    slow = friction_dither(default, 1 / 250.0)
    assert slow.waveform == "square" and slow.frequency_hz == pytest.approx(125.0)
    with pytest.raises(DesignError):
        friction_dither(default, 1 / 250.0, frequency_hz=200.0)


def test_bad_dither_settings():
    for args in (("saw", 1e-3, 100.0), ("sine", -1e-3, 100.0), ("sine", 1e-3, 0.0)):
        with pytest.raises(SettingsError, match="Dither"):
            Dither(*args)
