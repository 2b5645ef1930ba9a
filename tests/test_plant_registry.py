"""A new plant model is one module and one registry entry: shown here from inside the test file."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from designs_helper import fast_lqg_ltr
from shaketable.errors import ParameterError
from shaketable.params import default_parameters
from shaketable.plants import OUTPUTS, PLANT_MODELS, build_plant, register_plant, rigid
from shaketable.plants.base import (C_AREA, C_CV, C_M1, N_SHARED, TABLE_STATES, PlantDefinition, pack_shared,
                                    table_outputs, valve_and_oil)
from shaketable.plants.kernel import closed_loop_template
from shaketable.simulate import simulate

C_SPRING = N_SHARED  # a centring spring to ground, N/m: the new model's own coefficient


@njit
def spring_rhs(x, u, c, out):
    valve_and_oil(x, u, c, out)
    out[0] = x[1]
    out[1] = (c[C_AREA] * x[2] - c[C_CV] * x[1] - c[C_SPRING] * x[0]) / c[C_M1]


@njit
def spring_jacobian(x, u, c, jac, jac_u):
    rigid.jacobian(x, u, c, jac, jac_u)
    jac[1, 0] = -c[C_SPRING] / c[C_M1]
    jac_u[1, 1] = 0.0


@njit
def spring_loop(args):
    closed_loop_template(spring_rhs, table_outputs, args)


def spring_pack(params, friction):
    c = pack_shared(params, N_SHARED + 1, friction)
    c[C_SPRING] = 1e5
    return c, TABLE_STATES


def spring_force(plant, displacement_m, velocity_m_s, acceleration_m_s2, dt_s):
    """The model's inverse dynamics: the piston holds the spring too."""
    c = plant.coeffs
    return c[C_M1] * acceleration_m_s2 + c[C_CV] * velocity_m_s + c[C_SPRING] * displacement_m


SPRING = PlantDefinition("spring", "rigid table on a centring spring, no centrifuge (a test model)", spring_pack,
                         spring_rhs, spring_jacobian, table_outputs, spring_loop, actuator_force=spring_force)


@pytest.fixture(scope="module")
def registered():
    register_plant(SPRING)
    yield SPRING
    del PLANT_MODELS["spring"]


def test_a_registered_model_builds_rests_and_runs_in_the_loop(registered):
    params = default_parameters().at_g(0)
    plant = build_plant(params, "spring", friction=False)
    assert plant.model == "spring" and plant.n_states == 5
    x0, i0 = plant.equilibrium(1e-3)
    # Resting 1 mm off centre: the piston holds the spring force, A p_L = k y.
    assert x0[2] * params.actuator.piston_area == pytest.approx(1e5 * 1e-3, rel=1e-9)
    ctrl = fast_lqg_ltr(params)
    t = np.arange(4000) * ctrl.Ts_s
    r = 1e-3 * np.minimum(t / 0.1, 1.0) ** 2  # a smooth move to 1 mm, then held
    spring = simulate(plant, ctrl, r)
    free = simulate(build_plant(params, "rigid", friction=False), ctrl, r)
    # The loop's integral action holds both at 1 mm; only the spring model needs the load pressure.
    for res in (spring, free):
        assert res.displacement_m[-1] == pytest.approx(1e-3, rel=1e-3)
    assert spring.load_pressure_pa[-1] * params.actuator.piston_area == pytest.approx(1e5 * 1e-3, rel=1e-3)
    assert abs(free.load_pressure_pa[-1]) * params.actuator.piston_area < 1e-3
    assert set(plant.outputs(x0, plant.inputs(i0))) == set(OUTPUTS)


def test_names_are_unique(registered):
    with pytest.raises(ParameterError, match="already registered"):
        register_plant(SPRING)


@pytest.mark.parametrize("model", ["rigid", "laminar", "spring"])
def test_the_inverse_dynamics_of_every_model_give_the_force_of_its_simulated_run(registered, model):
    """Contract of every registered model: the piston force its ``actuator_force`` says the table's motion takes is
    the force ``A p_L`` the simulated plant developed to move so (to 1 % of the force's swing; the laminar box's
    plates respond through the layers, a rigid payload of the same mass would be off by more)."""
    g = 0.0 if model == "spring" else 10.0
    params = default_parameters().at_g(g)
    plant = build_plant(params, model, friction=False)
    ctrl = fast_lqg_ltr(params)
    t = np.arange(2500) * ctrl.Ts_s
    r = 2e-3 * np.sin(2 * np.pi * 8.0 * t) * np.minimum(t / 0.1, 1.0)
    res = simulate(plant, ctrl, r)
    force = params.actuator.piston_area * res.load_pressure_pa
    swing = np.ptp(force)
    inverse = plant.actuator_force(res.displacement_m, res.velocity_m_s, res.acceleration_m_s2, ctrl.Ts_s)
    assert np.max(np.abs(inverse - force)) < 0.01 * swing
    if model != "rigid":  # the model's own dynamics matter: eq. 7 of a rigid payload does not give them
        rigid_body = build_plant(params, "rigid").actuator_force(res.displacement_m, res.velocity_m_s,
                                                                  res.acceleration_m_s2, ctrl.Ts_s)
        assert np.max(np.abs(rigid_body - force)) > 3 * np.max(np.abs(inverse - force))


def test_the_capacity_check_sees_a_registered_model(registered):
    """A model registered from a test file is checked by its own inverse dynamics: the spring's force at 40 mm."""
    from shaketable.capacity import check_capacity
    from shaketable.motion import prepare_reference, process, synthetic_record

    params = default_parameters().at_g(0)
    motion = process(synthetic_record())
    ref = prepare_reference(motion, g_level=0.0, time_scale=1.0, length_scale=1.0,
                            amplitude_scale=0.04 / motion.peak_displacement_m, sample_time_s=2e-4)
    spring, rigid_body = (check_capacity(params, ref, controllers={}, search_g_level=False, search_amplitude=False,
                                         model=m) for m in ("spring", "rigid"))
    # the spring's 1e5 N/m at 40 mm is 4 kN more than the moving mass needs where the table is at its peak
    assert spring.demand.force_n > rigid_body.demand.force_n + 0.5 * 1e5 * 0.04
    assert spring.capacity.plant_model == "spring"
