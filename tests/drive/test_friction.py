"""Friction feedforward: the break-away current in the direction the spool must move."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.controllers import breakaway_current_a, design_lqg_ltr
from shaketable.errors import SimulationError
from shaketable.drive.friction import friction_compensation
from shaketable.params import default_parameters
from shaketable.plants import build_plant
from shaketable.simulate import simulate


@pytest.fixture(scope="module")
def params():
    return default_parameters().at_g(20)


def test_current_follows_the_sign_of_the_drive_acceleration(params):
    dt = 2e-4
    t = np.arange(5000) * dt
    drive = 1e-3 * np.sin(2 * np.pi * 2.0 * t)  # acceleration −ω² drive: opposite sign to the drive
    ff = friction_compensation(params, drive, dt, margin=1.5, width=0.01)
    i_b = breakaway_current_a(params)
    strong = np.abs(drive) > 0.5e-3
    np.testing.assert_allclose(ff.current(t)[strong], -1.5 * i_b * np.sign(drive[strong]), rtol=1e-6)
    assert np.max(np.abs(ff.current(t))) <= 1.5 * i_b


def test_played_by_the_simulator_like_a_dither(params):
    ctrl = design_lqg_ltr(params)
    dt = ctrl.Ts_s
    t = np.arange(4000) * dt
    drive = 1e-4 * np.sin(2 * np.pi * 5.0 * t) * np.sin(np.pi * t / t[-1]) ** 2
    ff = friction_compensation(params, drive, dt)
    plant = build_plant(params)
    res = simulate(plant, ctrl, drive, dither=ff)
    plain = simulate(plant, ctrl, drive)
    _, i0 = plant.equilibrium(0.0)
    # The valve current is the command plus the operating point plus the feedforward (nothing saturates).
    assert res.saturated_fraction == 0.0
    np.testing.assert_allclose(res.current_a, res.command_a + i0 + ff.current(t), atol=1e-12)
    np.testing.assert_array_equal(ff.on_grid(t.size + 5, dt), np.concatenate([ff.current(t), np.zeros(5)]))
    assert not np.allclose(res.displacement_m, plain.displacement_m)
    fine = np.interp(np.arange(2 * t.size - 1) * dt / 2, t, drive)
    with pytest.raises(SimulationError, match="grid"):
        simulate(plant, ctrl, fine, sample_time_s=dt / 2, dither=ff)


@pytest.mark.parametrize("kw, word", [({"margin": -1.0}, "margin"), ({"width": 0.0}, "width")])
def test_bad_settings_are_refused(params, kw, word):
    with pytest.raises(SimulationError, match=word):
        friction_compensation(params, np.zeros(10), 1e-3, **kw)
