"""Feedback linearisation (issue 11 item 5): the designed poles on the linear model, the designed error dynamics
on the nonlinear plant, the compiled loop against the solve_ivp loop, and clear errors for bad settings."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.controllers import CONTROLLERS, analyze
from shaketable.controllers.feedback_linearisation import (MEASUREMENTS, FeedbackLinearisationSettings,
                                                           design_feedback_linearisation, designed_poles)
from shaketable.controllers.design_plant import design_plant
from shaketable.errors import DesignError, SettingsError
from shaketable.params import default_parameters
from shaketable.plants import build_plant
from shaketable.simulate import reference_channels, simulate, simulate_ode


def _fast_valve(g_level: float, hz: float = 2000.0):
    """The default shaker at ``g_level`` with a spool of ``hz`` (the design neglects the valve's dynamics)."""
    p = default_parameters().at_g(g_level)
    return dataclasses.replace(p, valve=dataclasses.replace(p.valve, natural_frequency=hz))


def _closed_loop(ctrl, params) -> control.StateSpace:
    """python-control's loop: ZOH plant to the measured channels, fed back through the controller; input the references."""
    g = control.c2d(design_plant(params).scaled_ss(MEASUREMENTS), ctrl.Ts_s, "zoh")
    k = ctrl.to_control()
    p = len(ctrl.references)
    return control.feedback(g, k[:, p:], sign=+1) * k[:, :p]


def _loop_poles(ctrl, params) -> np.ndarray:
    """The closed loop's poles by python-control, as continuous rates ``log(z) / T_s`` (1/s)."""
    g = control.c2d(design_plant(params).scaled_ss(MEASUREMENTS), ctrl.Ts_s, "zoh")
    k = ctrl.to_control()
    z = control.feedback(g, k[:, len(ctrl.references):], sign=+1).poles().astype(complex)
    return np.log(z[np.abs(z) > 1e-9]) / ctrl.Ts_s  # without integral action the unused state sits at z = 0


def _match(poles: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Relative distance from each wanted pole to the nearest of ``poles``."""
    return np.array([np.min(np.abs(poles - w)) / abs(w) for w in wanted])


def test_the_linearised_loop_has_the_designed_poles():
    """With the valve fast against the loop (2 kHz), the sampled loop's poles are the four designed ones."""
    p = _fast_valve(10.0)
    ctrl = design_feedback_linearisation(p, FeedbackLinearisationSettings(bandwidth_hz=3.0))
    wanted = designed_poles(ctrl)
    assert wanted.size == 4 and np.all(wanted.real < 0)
    assert np.sort(np.abs(wanted.imag))[-1] == pytest.approx(ctrl.design["oil_column_rad_s"] * math.sqrt(
        1 - ctrl.design["oil_column_damping"] ** 2), rel=1e-9)
    s = _loop_poles(ctrl, p)
    assert np.max(_match(s, wanted)) < 0.01
    # the other two are the valve's, far beyond the loop
    rest = [x for x in s if np.min(np.abs(x - wanted)) > 0.01 * abs(x)]
    assert len(rest) == 2 and min(abs(x) for x in rest) > 2 * math.pi * 1000
    # the same from the package's own closed loop (the flow linearisation is the identity at rest)
    mine = np.log(np.linalg.eigvals(_package_loop(ctrl, p)).astype(complex)) / ctrl.Ts_s
    assert np.max(_match(mine, wanted)) < 0.01


def _package_loop(ctrl, p):
    from shaketable.controllers.analysis import closed_loop

    return closed_loop(ctrl, p, 0).A


def test_the_real_valve_moves_the_poles_a_little_and_keeps_the_margins():
    """With the default 80 Hz valve neglected, the poles stay within 10 % of the design; margins over the box."""
    p = default_parameters().at_g(10.0)
    ctrl = design_feedback_linearisation(p)
    s = _loop_poles(ctrl, p)
    assert np.max(_match(s, designed_poles(ctrl))) < 0.1
    a = analyze(ctrl, p, 1)
    assert a.stable and a.gain_margin_db >= 8.0 and a.phase_margin_deg >= 50.0


@pytest.mark.parametrize("integral_fraction", [0.1, 0.0])
def test_integral_action_is_the_designed_real_pole(integral_fraction):
    p = _fast_valve(10.0)
    ctrl = design_feedback_linearisation(p, FeedbackLinearisationSettings(bandwidth_hz=2.0, integral_fraction=integral_fraction))
    wanted = designed_poles(ctrl)
    assert wanted.size == (4 if integral_fraction else 3)
    assert ctrl.n_states == 1
    s = _loop_poles(ctrl, p)
    assert np.max(_match(s, wanted)) < 0.01


def _sine(ts: float, duration_s: float, amplitude_m: float, hz: float) -> tuple[np.ndarray, dict]:
    t = np.arange(int(duration_s / ts)) * ts
    w = 2 * math.pi * hz
    return t, {"displacement_m": amplitude_m * np.sin(w * t), "velocity_m_s": amplitude_m * w * np.cos(w * t),
               "acceleration_m_s2": -amplitude_m * w * w * np.sin(w * t)}


def test_nonlinear_plant_tracks_a_sine_with_the_designed_error_dynamics():
    """20 g, no friction: the table's error on the nonlinear plant is the linear loop's within 5 % of its peak.

    The sine starts with its full velocity from a table at rest, so the error is the designed dynamics' transient;
    without the orifice inversion the valve's ±22 % one-sided gains at 20 g make it three times larger.
    """
    p = _fast_valve(20.0)
    errors = {}
    for on in (True, False):
        ctrl = design_feedback_linearisation(p, FeedbackLinearisationSettings(flow_linearisation=on))
        t, ref = _sine(ctrl.Ts_s, 1.0, 10e-3, 5.0)
        res = simulate(build_plant(p, friction=False), ctrl, ref)
        channels, r = reference_channels(ref, ctrl.references, ctrl.Ts_s)
        y_linear = control.forced_response(_closed_loop(ctrl, p), T=t, U=channels.T).outputs[0]
        errors[on] = (r - res.displacement_m, r - y_linear)
    e, e_linear = errors[True]
    assert np.max(np.abs(e_linear)) > 1e-4  # a transient worth comparing
    assert np.max(np.abs(e - e_linear)) < 0.05 * np.max(np.abs(e_linear))
    # the error decays: the last 0.4 s within a tenth of the transient's peak
    assert np.max(np.abs(e[t > 0.6])) < 0.1 * np.max(np.abs(e))
    off, off_linear = errors[False]
    assert np.max(np.abs(off - off_linear)) > 2 * np.max(np.abs(e_linear))


def test_compiled_and_reference_loops_agree():
    """The compiled kernel and the solve_ivp loop run the same law and orifice inversion (10 g, no friction)."""
    p = default_parameters().at_g(10.0)
    ctrl = design_feedback_linearisation(p)
    plant = build_plant(p, friction=False)
    _, ref = _sine(ctrl.Ts_s, 0.15, 2e-3, 10.0)
    fast = simulate(plant, ctrl, ref)
    slow = simulate_ode(plant, ctrl, ref, rtol=1e-9)
    assert np.max(np.abs(fast.displacement_m - slow.displacement_m)) < 1e-4 * np.max(np.abs(slow.displacement_m))
    assert np.max(np.abs(fast.command_a - slow.command_a)) < 1e-3 * np.max(np.abs(slow.command_a))


def test_it_is_registered_beyond_the_paper():
    entry = CONTROLLERS["feedback-linearisation"]
    assert not entry.in_paper
    ctrl = entry.design(default_parameters(), entry.settings())
    assert ctrl.measurements == MEASUREMENTS and ctrl.flow_linearisation is not None
    assert any("oil-column pair" in line for line in entry.describe(ctrl))


@pytest.mark.parametrize("kwargs, message", [
    ({"bandwidth_hz": -1.0}, "bandwidth_hz"),
    ({"bandwidth_hz": 900.0}, "bandwidth_hz"),
    ({"integral_fraction": 1.5}, "integral_fraction"),
    ({"oil_column_damping": 1.2}, "oil_column_damping"),
    ({"preview_s": -0.1}, "preview_s"),
    ({"gain_margin_db": 0.0}, "gain_margin_db"),
    ({"sample_rate_hz": float("nan")}, "sample_rate_hz"),
    ({"integral_fraction": "a"}, "integral_fraction: must be a number"),
    ({"bandwidth_hz": "3"}, "bandwidth_hz: must be a number"),
])
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(SettingsError, match=f"FeedbackLinearisationSettings.{message}"):
        FeedbackLinearisationSettings(**kwargs)


def test_a_preview_under_one_sample_and_unreachable_margins_are_refused():
    p = default_parameters()
    with pytest.raises(DesignError, match="preview_s.*one sample"):
        design_feedback_linearisation(p, FeedbackLinearisationSettings(preview_s=1e-5))
    with pytest.raises(DesignError, match="misses the margins"):
        design_feedback_linearisation(p, FeedbackLinearisationSettings(gain_margin_db=60.0))


def test_design_command_takes_its_settings_and_errors_in_one_line():
    runner = CliRunner()
    res = runner.invoke(main, ["design", "feedback-linearisation", "--g", "10", "--bandwidth-hz", "2"])
    assert res.exit_code == 0, res.output
    assert "pressure pole k_p = displacement pole 2 Hz" in res.output
    res = runner.invoke(main, ["design", "feedback-linearisation", "--integral-fraction", "2"])
    assert res.exit_code == 1
    assert res.output.strip().splitlines()[-1].startswith("shaketable: error: ")
    assert "integral_fraction" in res.output


def test_reading_the_inverse_the_valves_group_delay_ahead_is_what_tracks_on_the_real_valve():
    """10 g, the default 80 Hz valve, no friction: a 1 mm, 20 Hz sine (faded in over 0.2 s) is tracked within 2 %
    RMS with the default preview (the valve's group delay 2ζ/ω_n plus a sample), 15 times worse reading the
    model inverse one sample ahead, and in between at half the delay."""
    p = default_parameters().at_g(10.0)
    errors = {}
    for preview_s in (None, 2e-4, 1.6e-3):
        ctrl = design_feedback_linearisation(p, FeedbackLinearisationSettings(preview_s=preview_s))
        t = np.arange(int(1.0 / ctrl.Ts_s)) * ctrl.Ts_s
        d = 1e-3 * np.clip(t / 0.2, 0.0, 1.0) * np.sin(2 * math.pi * 20.0 * t)
        y = simulate(build_plant(p, friction=False), ctrl, d).displacement_m
        late = t > 0.5
        errors[preview_s] = math.sqrt(np.mean((y[late] - d[late]) ** 2) / np.mean(d[late] ** 2))
        if preview_s is None:
            group_delay = 2 * p.valve.damping_ratio / (2 * math.pi * p.valve.natural_frequency)
            assert ctrl.design["preview_samples"] == round((group_delay + ctrl.Ts_s) / ctrl.Ts_s)
    assert errors[None] < 0.02 and errors[2e-4] > 15 * errors[None]
    assert errors[None] < errors[1.6e-3] < errors[2e-4]
