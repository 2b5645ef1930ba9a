"""Flow linearisation: eq. 3 inverted on the command, in the compiled loop and the reference loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shaketable.controllers import design_controller
from shaketable.controllers.analysis import loop_systems
from shaketable.controllers.base import DiscreteController
from shaketable.controllers.flow_linearisation import MAX_GAIN, FlowLinearisation, flow_linearisation
from shaketable.controllers.three_variable import ThreeVariableSettings, design_three_variable
from shaketable.errors import DesignError
from shaketable.hydraulics import flow_linearising_gain, load_flow, signed_sqrt
from shaketable.linearize import linearize
from shaketable.plants import build_plant
from shaketable.simulate import simulate, simulate_ode

DP, DT_LAM = 20.7e6, 1e4


@pytest.mark.parametrize("p_l", [-17e6, -4.4e6, 0.0, 3e6, 12e6])
@pytest.mark.parametrize("x", [-0.3, -1e-3, 2e-3, 0.5])
def test_compensated_flow_is_the_linear_source_whatever_the_load(p_l, x):
    """k_v (x · gain) S(dp ∓ p_L) = k_v x s_ref: the load pressure no longer changes the flow."""
    s_ref = 0.5 * (signed_sqrt(DP - 4.4e6, DT_LAM) + signed_sqrt(DP + 4.4e6, DT_LAM))
    k = flow_linearising_gain(x, p_l, DP, DT_LAM, s_ref, MAX_GAIN)
    assert k <= MAX_GAIN
    assert load_flow(x * k, p_l, 1.0, 10.0, DP, DT_LAM) == pytest.approx(x * s_ref, rel=1e-12)


def test_the_gain_stops_where_the_valve_cannot_deliver():
    s_ref = signed_sqrt(DP, DT_LAM)
    assert flow_linearising_gain(1e-3, 0.999 * DP, DP, DT_LAM, s_ref, MAX_GAIN) == MAX_GAIN
    assert flow_linearising_gain(-1e-3, -0.999 * DP, DP, DT_LAM, s_ref, MAX_GAIN) == MAX_GAIN
    assert flow_linearising_gain(0.0, 0.5 * DP, DP, DT_LAM, s_ref, MAX_GAIN) == 1.0


def test_the_design_rest_pressure_and_mean_root(default):
    p = default.at_g(20.0)
    fl = flow_linearisation(p, ("displacement_m", "load_pressure_pa"))
    lin = linearize(p, "rigid")
    assert fl.channel == 1 and fl.rest_pressure_pa == lin.x0[2]
    # the model's small-signal flow gain is k_v times the mean root (eq. 9-10's K_q at null); the orifice's
    # laminar region (d_t = 10 kPa against drops of MPa) moves the square roots by less than 1e-4
    dp = p.supply.supply_pressure - p.supply.tank_pressure
    assert fl.mean_root_pa05 == pytest.approx(0.5 * (math.sqrt(dp - lin.x0[2]) + math.sqrt(dp + lin.x0[2])), rel=1e-4)
    with pytest.raises(DesignError, match="load pressure"):
        flow_linearisation(p, ("displacement_m",))


def test_controller_rejects_a_flow_linearisation_on_another_channel(default):
    ctrl = design_controller("three-variable", default)
    with pytest.raises(DesignError, match="load_pressure_pa"):
        dataclasses.replace(ctrl, flow_linearisation=dataclasses.replace(ctrl.flow_linearisation, channel=0))
    with pytest.raises(DesignError, match="max_gain"):
        FlowLinearisation(2, 0.0, DP, DT_LAM, 4000.0, max_gain=0.5)


def test_json_round_trip_keeps_the_nonlinear_steps(default):
    ctrl = design_controller("three-variable", default)
    back = DiscreteController.from_json(ctrl.to_json())
    assert back.flow_linearisation == ctrl.flow_linearisation
    assert back.feedforward_adaptation == ctrl.feedforward_adaptation


def _first_harmonic(res, t, w, amp, after_s):
    tail = t > after_s
    basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
    (s, c), *_ = np.linalg.lstsq(basis, res.displacement_m[tail] - res.displacement_m[tail].mean(), rcond=None)
    return (s + 1j * c) / amp


def test_a_large_sine_at_20_g_follows_the_linear_analysis_only_with_the_linearisation(default):
    """10 mm at 8 Hz at 20 g swings the load pressure by MPa: the flow's asymmetry (±22 % about rest) shows
    as a gain error without the linearisation and vanishes with it (T_ry of the linear analysis, an independent
    python-control computation on the design model)."""
    p = default.at_g(20.0)
    plant = build_plant(p, friction=False)
    f, amp = 8.0, 10e-3
    w = 2 * math.pi * f
    errors = {}
    for on in (True, False):
        ctrl = design_three_variable(p, ThreeVariableSettings(adaptation_s=0.0, flow_linearisation=on))
        t = np.arange(int(3.0 / ctrl.Ts_s)) * ctrl.Ts_s
        ramp = np.minimum(t / 0.5, 1.0)
        ref = {"displacement_m": amp * ramp * np.sin(w * t), "velocity_m_s": amp * ramp * w * np.cos(w * t)}
        res = simulate(plant, ctrl, ref)
        swing = np.ptp(res.load_pressure_pa[t > 2.0])
        predicted = loop_systems(ctrl, p).T_ry(np.array([w]))[0]
        errors[on] = abs(_first_harmonic(res, t, w, amp, 2.0) - predicted) / abs(predicted)
    assert swing > 3e6
    assert errors[True] < 0.01 < 3 * errors[True] < errors[False]


def test_compiled_and_reference_loops_agree_with_the_nonlinear_steps(default):
    """The compiled kernel and the plain-Python solve_ivp loop apply the same linearisation and adaptation."""
    p = default.at_g(10.0)
    ctrl = design_controller("three-variable", p)
    assert ctrl.flow_linearisation is not None and ctrl.feedforward_adaptation is not None
    plant = build_plant(p, friction=False)
    t = np.arange(int(0.2 / ctrl.Ts_s)) * ctrl.Ts_s
    w = 2 * math.pi * 10.0
    ref = {"displacement_m": 2e-3 * np.sin(w * t), "velocity_m_s": 2e-3 * w * np.cos(w * t)}
    fast = simulate(plant, ctrl, ref)
    slow = simulate_ode(plant, ctrl, ref, rtol=1e-9)
    assert np.max(np.abs(fast.displacement_m - slow.displacement_m)) < 1e-4 * np.max(np.abs(slow.displacement_m))
    assert np.max(np.abs(fast.feedforward_gain - slow.feedforward_gain)) < 1e-4
    assert np.max(np.abs(fast.feedforward_gain - 1.0)) > 1e-4  # it did adapt
