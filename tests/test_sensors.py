"""Named measurement channels, per-channel sensor noise and computation delay in the closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.controllers import DiscreteController, Dither
from shaketable.errors import DesignError, SettingsError, SimulationError
from shaketable.params import default_parameters
from shaketable.plants import OUTPUTS, build_plant
from shaketable.sensors import Sensors
from shaketable.simulate import simulate, simulate_ode

TS = 2e-4


def static_controller(d_row, measurements=("displacement_m",), references=("displacement_m",)):
    """u = D v with no state: what it reads is exactly what it outputs."""
    return DiscreteController("static", TS, np.zeros((1, 1)), np.zeros((1, len(d_row))), np.zeros((1, 1)),
                              np.atleast_2d(d_row), 0.04, references=references, measurements=measurements)


def smooth_reference(n=600, amp=1e-3):
    t = np.arange(n) * TS
    return amp * np.sin(2 * np.pi * 15 * t) * np.minimum(t / (0.3 * t[-1]), 1.0)


@pytest.fixture(scope="module")
def plant():
    return build_plant(default_parameters().at_g(10), "rigid", friction=False)


@pytest.mark.parametrize("channel", OUTPUTS)
def test_the_controller_reads_the_named_output(plant, channel):
    # The plant is moved open loop by a dither current; a static gain on the channel under test
    # must output that gain times the recorded output, sample by sample.
    gain = 1e-9
    probe = static_controller([0.0, gain], measurements=(channel,))
    res = simulate(plant, probe, np.zeros(600), dither=Dither("sine", 5e-3, 20.0))
    recorded = {"displacement_m": res.displacement_m, "velocity_m_s": res.velocity_m_s,
                "acceleration_m_s2": res.acceleration_m_s2, "load_pressure_pa": res.load_pressure_pa,
                "spool": res.spool}[channel]
    assert np.ptp(recorded) > 0.0
    # Every channel but the displacement is tared: read as its departure from the rest state (sample 0).
    tared = recorded if channel == "displacement_m" else recorded - recorded[0]
    np.testing.assert_allclose(res.command_a, gain * tared, rtol=1e-9, atol=1e-18)


def test_noise_has_its_rms_and_each_channel_its_own_stream(plant):
    sensors = Sensors(displacement_m=2e-6, acceleration_m_s2=0.05, seed=7)
    n = 20000
    noise = sensors.noise(("displacement_m", "acceleration_m_s2"), n)
    assert np.std(noise[:, 0]) == pytest.approx(2e-6, rel=0.03)
    assert np.std(noise[:, 1]) == pytest.approx(0.05, rel=0.03)
    assert abs(np.corrcoef(noise.T)[0, 1]) < 0.05
    # Another channel being read (or noisy) does not change this channel's noise.
    alone = Sensors(displacement_m=2e-6, seed=7).noise(("displacement_m",), n)
    np.testing.assert_array_equal(alone[:, 0], noise[:, 0])


def test_noise_is_its_seeded_stream_and_a_caller_s_own_array():
    # the draws kept between calls (sensors._channel_noise) are those of the channel's own stream, and a caller may
    # change what it was given without changing what the next caller gets
    from shaketable.plants.base import OUTPUTS

    sensors = Sensors(acceleration_m_s2=0.05, load_pressure_pa=2e4, seed=3)
    channels = ("load_pressure_pa", "acceleration_m_s2")
    first = sensors.noise(channels, 5000)
    streams = np.random.SeedSequence(3).spawn(len(OUTPUTS))
    for j, name in enumerate(channels):
        expected = np.random.default_rng(streams[OUTPUTS.index(name)]).normal(0.0, sensors.noise_rms(name), 5000)
        np.testing.assert_array_equal(first[:, j], expected)
    from shaketable.sensors import _channel_noise

    assert not _channel_noise(3, OUTPUTS.index("load_pressure_pa"), 2e4, 5000).flags.writeable
    kept = first.copy()
    first += 1.0
    np.testing.assert_array_equal(sensors.noise(channels, 5000), kept)
    # a longer record continues the same streams; another seed is another draw, another RMS the same draw scaled
    np.testing.assert_array_equal(sensors.noise(channels, 5001)[:5000], kept)
    other = Sensors(acceleration_m_s2=0.05, load_pressure_pa=2e4, seed=4).noise(channels, 5000)
    assert not np.any(other == kept)
    louder = Sensors(acceleration_m_s2=0.1, load_pressure_pa=2e4, seed=3).noise(channels, 5000)
    np.testing.assert_array_equal(louder[:, 1], 2.0 * kept[:, 1])


def test_measurement_noise_reaches_the_command(plant):
    rms = 1e-5
    ctrl = static_controller([0.0, 1.0])
    res = simulate(plant, ctrl, np.zeros(4000), sensors=Sensors(displacement_m=rms, seed=1))
    assert np.std(res.command_a - res.displacement_m) == pytest.approx(rms, rel=0.05)


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_shifts_a_pure_feedforward_command_by_whole_samples(plant, delay):
    ctrl = static_controller([5.0, 0.0])
    r = smooth_reference()
    base = simulate(plant, ctrl, r)
    late = simulate(plant, ctrl, r, sensors=Sensors(delay_samples=delay))
    i0 = base.current_a[0] - base.command_a[0]  # the operating-point current
    np.testing.assert_array_equal(late.current_a[delay:] - i0, base.command_a[:-delay])
    np.testing.assert_array_equal(late.current_a[:delay] - i0, 0.0)


def test_delay_counts_controller_samples_not_output_samples():
    params = default_parameters().at_g(0)
    plant = build_plant(params, "rigid", friction=False)
    slow = DiscreteController("static", 4 * TS, np.zeros((1, 1)), np.zeros((1, 2)), np.zeros((1, 1)),
                              np.array([[5.0, 0.0]]), 0.04)
    r = smooth_reference()
    base = simulate(plant, slow, r, sample_time_s=TS)
    late = simulate(plant, slow, r, sample_time_s=TS, sensors=Sensors(delay_samples=2))
    np.testing.assert_array_equal(late.current_a[8:], base.current_a[:-8])


def test_delayed_noisy_loop_agrees_with_the_solve_ivp_loop(plant):
    from shaketable.controllers import design_lqg_ltr

    ctrl = design_lqg_ltr(plant.params)
    r = smooth_reference(300)
    sensors = Sensors(displacement_m=1e-6, delay_samples=1, seed=2)
    a = simulate(plant, ctrl, r, sensors=sensors, substeps=4)
    b = simulate_ode(plant, ctrl, r, sensors=sensors, rtol=1e-9)
    assert np.max(np.abs(a.displacement_m - b.displacement_m)) < 1e-4 * np.max(np.abs(r))


@pytest.mark.parametrize("kwargs, match", [
    ({"displacement_m": -1e-6}, "displacement_m"),
    ({"load_pressure_pa": float("nan")}, "load_pressure_pa"),
    ({"delay_samples": -1}, "delay_samples"),
    ({"delay_samples": 1.5}, "delay_samples"),
    ({"seed": -3}, "seed"),
])
def test_bad_sensor_settings_are_errors(kwargs, match):
    with pytest.raises(SettingsError, match=f"Sensors.{match}"):
        Sensors(**kwargs)


def test_unknown_channels_are_refused():
    with pytest.raises(DesignError, match="measurements"):
        static_controller([0.0, 1.0], measurements=("force_n",))
    with pytest.raises(SimulationError, match="channel"):
        Sensors().noise_rms("force_n")
