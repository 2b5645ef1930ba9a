"""Offline inverse compensation of the reference."""

from __future__ import annotations

import control
import numpy as np
import pytest

from designs_helper import fast_gpc_rst, fast_lqg_ltr
from shaketable.controllers import closed_loop
from shaketable.controllers.analysis import tracking_response
from shaketable.drive.inverse import InverseSettings, compensate_reference, compensation_filter
from shaketable.errors import SettingsError
from shaketable.linearize import linearize
from shaketable.params import default_parameters
from shaketable.plants import build_linear_plant
from shaketable.simulate import simulate

DESIGNS = {"lqg-ltr": fast_lqg_ltr, "gpc-rst": fast_gpc_rst}


@pytest.fixture(scope="module")
def params():
    return default_parameters().at_g(10)


def smooth_motion(dt, duration=1.0, f_max=40.0, amp=1e-3, seed=1):
    """A band-limited random displacement at rest at both ends (m)."""
    rng = np.random.default_rng(seed)
    n = int(duration / dt)
    spec = np.fft.rfft(rng.normal(size=n))
    f = np.fft.rfftfreq(n, dt)
    spec[(f > f_max) | (f < 1.0)] = 0.0
    x = np.fft.irfft(spec, n) * np.sin(np.pi * np.arange(n) / n) ** 2
    return amp * x / np.max(np.abs(x))


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_modal_response_matches_python_control(params, name):
    ctrl = DESIGNS[name](params)
    f = np.array([0.5, 3.0, 17.0, 0.3 / ctrl.Ts_s])
    ours = tracking_response(ctrl, params, f)
    ref = control.frequency_response(closed_loop(ctrl, params)[0, 0], 2 * np.pi * f).complex
    np.testing.assert_allclose(ours, np.ravel(ref), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_compensated_linear_loop_follows_the_reference(params, name):
    """On the linear plant the compensated drive makes the output equal the band-limited reference."""
    ctrl = DESIGNS[name](params)
    dt = 2e-4
    lin = linearize(params)
    plant = build_linear_plant(params, lin.A, lin.B, lin.x0, lin.u0)
    w = smooth_motion(dt, f_max=min(40.0, 0.2 / ctrl.Ts_s))
    plain = simulate(plant, ctrl, w, sample_time_s=dt)
    comp = simulate(plant, ctrl, compensate_reference(w, dt, ctrl, params), sample_time_s=dt)
    err_plain = np.sqrt(np.mean((plain.displacement_m - w) ** 2))
    err_comp = np.sqrt(np.mean((comp.displacement_m - w) ** 2))
    assert err_comp < 0.02 * err_plain
    assert err_comp < 1e-3 * np.sqrt(np.mean(w**2))


def test_gain_is_limited_and_out_of_band_untouched(params):
    ctrl = fast_lqg_ltr(params)
    settings = InverseSettings(cutoff_hz=50.0, max_gain=2.0)
    f = np.linspace(0.0, 200.0, 2001)
    h = compensation_filter(f, ctrl, params, settings)
    t = tracking_response(ctrl, params, f)
    assert np.all(np.abs(h) <= 2.0 * (1 + 1e-12))
    assert np.all(h[f > 50.0] == 1.0)
    inner = (f <= 25.0) & (np.abs(t) >= 0.5)  # full inverse where |T| >= 1/g_max
    np.testing.assert_allclose(h[inner] * t[inner], 1.0, rtol=1e-12)


@pytest.mark.parametrize("kwargs", [{"cutoff_hz": 0.0}, {"cutoff_hz": float("nan")}, {"max_gain": 0.5}])
def test_bad_settings(kwargs):
    with pytest.raises(SettingsError, match="InverseSettings"):
        InverseSettings(**kwargs)
