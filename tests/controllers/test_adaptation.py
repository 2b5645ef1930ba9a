"""Adaptive feedforward gain: θ learns the valve's real flow gain."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shaketable.machine import Bench
from shaketable.controllers import design_controller
from shaketable.controllers.adaptation import ReferenceGainAdaptation
from shaketable.controllers.three_variable import ThreeVariableSettings, design_three_variable
from shaketable.errors import DesignError
from shaketable.simulate import simulate


def _multisine(ts, duration_s, amp=3e-3):
    t = np.arange(int(duration_s / ts)) * ts
    fs = (3.0, 5.0, 8.0)
    d = sum(amp / len(fs) * np.sin(2 * math.pi * f * t + f) for f in fs)
    v = sum(amp / len(fs) * 2 * math.pi * f * np.cos(2 * math.pi * f * t + f) for f in fs)
    return t, {"displacement_m": d, "velocity_m_s": v}


@pytest.mark.parametrize("flow_factor", [0.8, 1.15])
def test_theta_converges_to_the_inverse_of_the_valve_gain(default, flow_factor):
    """A valve delivering ``g`` times its rating: θ → 1/g, and the error falls with it."""
    p = default.at_g(10.0)
    ctrl = design_three_variable(p, ThreeVariableSettings(adaptation_s=0.3))
    plant = Bench("weak valve", rated_flow_factor=flow_factor).plant(p, friction=False)
    t, ref = _multisine(ctrl.Ts_s, 6.0)
    res = simulate(plant, ctrl, ref)
    assert res.feedforward_gain[0] == 1.0
    assert np.mean(res.feedforward_gain[t > 4.0]) == pytest.approx(1.0 / flow_factor, rel=0.02)
    fixed = simulate(plant, design_three_variable(p, ThreeVariableSettings(adaptation_s=0.0)), ref)
    assert fixed.feedforward_gain is None
    tail = t > 4.0
    err = np.sqrt(np.mean((res.displacement_m - ref["displacement_m"])[tail] ** 2))
    err_fixed = np.sqrt(np.mean((fixed.displacement_m - ref["displacement_m"])[tail] ** 2))
    assert err < 0.3 * err_fixed


def test_theta_stays_at_one_on_the_design_model(default):
    p = default.at_g(10.0)
    ctrl = design_three_variable(p, ThreeVariableSettings(adaptation_s=0.3))
    t, ref = _multisine(ctrl.Ts_s, 3.0)
    res = simulate(Bench().plant(p, friction=False), ctrl, ref)
    assert np.max(np.abs(res.feedforward_gain - 1.0)) < 0.01


def test_adaptation_is_validated_against_its_controller(default):
    ctrl = design_controller("three-variable", default)
    p = len(ctrl.references)
    for bad in (dict(feedforward_inputs=(3, 2)), dict(time_constant_s=0.0), dict(theta_min=1.5)):
        with pytest.raises(DesignError):
            ReferenceGainAdaptation(**{**dict(feedforward_inputs=(1, p), reference_input=0, measured_input=p,
                                            time_constant_s=1.0), **bad})
    with pytest.raises(DesignError, match="displacement"):
        dataclasses.replace(ctrl, feedforward_adaptation=ReferenceGainAdaptation((1, p), 0, p + 1, 1.0))
    b = ctrl.B.copy()
    b[:, 1] = 1.0  # a feedforward input that would also drive the controller's state: θ could not scale it alone
    with pytest.raises(DesignError, match="states"):
        dataclasses.replace(ctrl, B=b)
