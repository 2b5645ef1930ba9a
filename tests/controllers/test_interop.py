"""python-control controllers in the loop, and ours out to python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest

from shaketable.controllers import GpcSettings, analyze, design_controller
from shaketable.errors import DesignError
from shaketable.controllers.interop import as_controller, from_control
from shaketable.params import default_parameters
from shaketable.plants import build_plant
from shaketable.simulate import simulate

TS = 2e-4


def pi_tf(kp=1.5, wi=2.0):
    """A discrete PI (A/m) from python-control: kp (1 + wi Ts z / (z - 1))."""
    return control.tf([kp * (1 + wi * TS), -kp], [1.0, -1.0], TS)


def test_a_python_control_pi_runs_through_simulate_and_analyze():
    params = default_parameters().at_g(0)
    ctrl = from_control(pi_tf(), params.valve.current_limit, name="pi")
    a = analyze(ctrl, params)
    assert a.stable and a.phase_margin_deg > 45
    direct = analyze(pi_tf(), params)  # analyze takes the python-control system itself
    assert (direct.gain_margin_db, direct.phase_margin_deg) == (a.gain_margin_db, a.phase_margin_deg)
    t = np.arange(0.0, 0.8, TS)
    r = 1e-3 * np.minimum(t / 0.2, 1.0) ** 2
    res = simulate(build_plant(params, friction=False), ctrl, r)
    assert res.displacement_m[-1] == pytest.approx(1e-3, rel=2e-2)


def test_the_error_structure_is_u_equals_k_of_r_minus_y():
    k = pi_tf()
    ctrl = from_control(k, 0.04)
    rng = np.random.default_rng(0)
    r, y = rng.normal(size=(2, 50))
    u_ours = control.forced_response(ctrl.to_control(), U=np.vstack([r, y])).outputs
    u_direct = control.forced_response(control.ss(k), U=r - y).outputs
    np.testing.assert_allclose(np.ravel(u_ours), np.ravel(u_direct), rtol=1e-10, atol=1e-12)


def test_round_trip_of_a_designed_controller_keeps_names_and_matrices():
    params = default_parameters().at_g(10)
    ctrl = design_controller("gpc-rst", params, GpcSettings(preview=False))  # inputs [r, y]: a two-dof controller
    sys = ctrl.to_control()
    assert sys.input_labels == ["reference_displacement_m", "measured_displacement_m"]
    assert sys.output_labels == ["valve_current_a"]
    back = from_control(sys, ctrl.current_limit_a, structure="two-dof", name="gpc-rst")
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(back, m), getattr(ctrl, m))
    assert as_controller(ctrl, 1.0) is ctrl


def test_a_static_gain_gets_an_inert_state():
    ctrl = from_control(control.ss([], [], [], [[3.0]], TS), 0.04)
    assert ctrl.n_states == 1 and ctrl.D.tolist() == [[3.0, -3.0]]


@pytest.mark.parametrize("sys, structure, match", [
    (control.tf([1.0], [1.0, 1.0]), "error", "discrete"),
    (control.ss(np.eye(1) * 0.5, [[1.0, 0.0]], [[1.0]], [[0.0, 0.0]], TS), "error", "1 input"),
    (control.tf([1.0], [1.0, -0.5], TS), "cascade", "structure"),
    ("not a system", "error", "python-control"),
])
def test_bad_systems_are_refused_with_the_reason(sys, structure, match):
    with pytest.raises(DesignError, match=match):
        from_control(sys, 0.04, structure=structure)


def test_simulate_takes_a_python_control_system_directly():
    params = default_parameters().at_g(0)
    t = np.arange(0.0, 0.4, TS)
    r = 1e-3 * np.minimum(t / 0.2, 1.0) ** 2
    plant = build_plant(params, friction=False)
    direct = simulate(plant, pi_tf(), r)
    wrapped = simulate(plant, from_control(pi_tf(), params.valve.current_limit), r)
    np.testing.assert_array_equal(direct.displacement_m, wrapped.displacement_m)
