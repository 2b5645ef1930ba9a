"""A new plant model is one module and one registry entry: shown here from inside the test file."""

from __future__ import annotations

import dataclasses
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from click.testing import CliRunner
from numba import njit

from designs_helper import fast_lqg_ltr
from shaketable.campaign import parse_campaign_spec, run_campaign
from shaketable.cli import main
from shaketable.errors import ParameterError
from shaketable.machine import BENCHES, Bench, register_bench
from shaketable.params import default_parameters
from shaketable.plants import OUTPUTS, PLANT_MODELS, build_plant, register_plant, rigid
from shaketable.plants.base import (C_AREA, C_CV, C_M1, N_SHARED, TABLE_STATES, PlantDefinition, pack_shared,
                                    table_outputs, valve_and_oil)
from shaketable.plants.kernel import closed_loop_template
from shaketable.simulate import simulate
from shaketable.study import StudySettings, load_motions, run_paper_study

C_SPRING = N_SHARED  # a centring spring to ground, N/m: the new model's own coefficient
K_SPRING = 1e6  # its stiffness, N/m: 5 kN at the study's 5 mm, a quarter of the stall force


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
    c[C_SPRING] = K_SPRING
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
    register_bench(Bench("spring-bench", model="spring"))  # a lab's machine of that model, offered by its name
    yield SPRING
    del BENCHES["spring-bench"]
    del PLANT_MODELS["spring"]


def test_a_registered_model_builds_rests_and_runs_in_the_loop(registered):
    params = default_parameters().at_g(0)
    plant = build_plant(params, "spring", friction=False)
    assert plant.model == "spring" and plant.n_states == 5
    x0, i0 = plant.equilibrium(1e-3)
    # Resting 1 mm off centre: the piston holds the spring force, A p_L = k y.
    assert x0[2] * params.actuator.piston_area == pytest.approx(K_SPRING * 1e-3, rel=1e-9)
    ctrl = fast_lqg_ltr(params)
    t = np.arange(4000) * ctrl.Ts_s
    r = 1e-3 * np.minimum(t / 0.1, 1.0) ** 2  # a smooth move to 1 mm, then held
    spring = simulate(plant, ctrl, r)
    free = simulate(build_plant(params, "rigid", friction=False), ctrl, r)
    # The loop's integral action holds both at 1 mm; only the spring model needs the load pressure.
    for res in (spring, free):
        assert res.displacement_m[-1] == pytest.approx(1e-3, rel=1e-3)
    assert spring.load_pressure_pa[-1] * params.actuator.piston_area == pytest.approx(K_SPRING * 1e-3, rel=1e-3)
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
    # the spring's K_SPRING at 40 mm is 40 kN more than the moving mass needs where the table is at its peak
    assert spring.demand.force_n > rigid_body.demand.force_n + 0.5 * K_SPRING * 0.04
    assert spring.capacity.plant_model == "spring"


def _capacity_json(args):
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_simulate_runs_a_registered_model_and_checks_it_by_its_own_dynamics(registered, tmp_path):
    """``simulate --model spring`` runs the spring and its capacity block is the spring's: key for key what
    ``capacity --model spring`` says, and not what the rigid model says."""
    case = ["synthetic", "--g", "10", "--controller", "lqg-ltr"]
    out = _capacity_json(["simulate", *case, "--model", "spring", "--no-friction", "--json", "--out", str(tmp_path)])
    assert out["model"] == "spring" and out["capacity"]["capacity"]["plant_model"] == "spring"
    alone = {m: _capacity_json(["capacity", *case, "--model", m, "--json"]) for m in ("spring", "rigid")}
    ours = out["capacity"]
    for key in ("demand", "utilisation", "binding", "feasible"):
        assert ours[key] == alone["spring"]["reports"][0][key], key
    # The spring's k y adds to the force the motion takes (K_SPRING over the stroke of the motion).
    assert ours["demand"]["force_n"] != alone["rigid"]["reports"][0]["demand"]["force_n"]


def test_the_study_runner_runs_a_bench_of_the_model_and_checks_it_there(registered):
    """A further bench of the registered model gets its tables, its runs on that model and its own capacity
    verdict (the spring's force, not the design model's: before, every further bench was given the verdict of
    the paper's bench)."""
    settings = StudySettings(synthetic_duration_s=4.0, controllers=("three-variable",), beyond_paper=False,
                             benches=(BENCHES["ideal"], BENCHES["spring-bench"]))
    motions, notes = load_motions(None, None, settings)
    motions = {"mexico": motions["mexico"]}
    with ThreadPoolExecutor(2) as pool:
        summary = run_paper_study(default_parameters(), motions, notes, settings=settings, executor=pool).summary
    ideal = {(r["table"], r["column"]): r for t in ("table2", "table3", "table4") for r in summary[t]
             if r.get("nrmse") is not None}
    spring = [r for t in ("table2", "table3", "table4") for r in summary["benches"]["spring-bench"][t]
              if r.get("nrmse") is not None]
    assert len(spring) == len(ideal) > 0
    assert summary["settings"]["benches"][1]["model"] == "spring"
    for r in spring:
        assert r["bench"] == "spring-bench" and r["nrmse"] != ideal[(r["table"], r["column"])]["nrmse"]
    # Where the motion is slow (played at the prototype's pace), the spring's 5 kN at 5 mm is what binds on its
    # bench, and the same cell on the ideal bench (no spring) binds elsewhere, at a lower utilisation.
    forced = [r for r in spring if r["capacity_binding"] == "force"]
    assert forced
    for r in forced:
        paper = ideal[(r["table"], r["column"])]
        assert paper["capacity_binding"] != "force" and r["capacity_utilisation"] > paper["capacity_utilisation"]


CAMPAIGN = """
[campaign]
name = "spring"
samples = 1
g_levels = [10]
benches = ["ideal", "spring-bench"]
friction = false
metrics = ["nrmse"]

[[criteria]]
metric = "nrmse"
op = "<="
threshold = 1.0

[records]
synthetic_duration_s = 3.0

[controllers.lqg-ltr]
"""


def test_a_campaign_runs_a_bench_of_the_model(registered, tmp_path):
    spec = parse_campaign_spec(CAMPAIGN, "spring.toml")
    with ThreadPoolExecutor(1) as pool:
        rows = run_campaign(spec, tmp_path, executor=pool, workers=1).results
    assert sorted(rows["bench"]) == ["ideal", "spring-bench"] and set(rows["status"]) == {"ok"}
    nrmse = dict(zip(rows["bench"], rows["nrmse"]))
    assert nrmse["spring-bench"] != nrmse["ideal"]  # the spring loads the loop the ideal bench does not have


def test_the_studys_warm_ups_call_no_registered_models_inverse_dynamics(registered, monkeypatch):
    """The study's warm-ups (:func:`shaketable.capacity.warm_kernels`) load the laminar box's compiled inverse dynamics
    and call no other model's: a user's model, whose inverse dynamics may ask more of a motion than a warm-up's
    sample, is first called on the study's own references."""
    from shaketable.capacity import warm_kernels
    from shaketable.plants import laminar

    called = []
    monkeypatch.setattr(laminar, "warm_inverse_dynamics", lambda: called.append("laminar"))
    register_plant(dataclasses.replace(registered, name="spring-watched",
                                       actuator_force=lambda *args: called.append("spring")))
    try:
        warm_kernels(["rigid", "spring-watched"])
        assert called == []
        warm_kernels(["spring-watched", "laminar"])
        assert called == ["laminar"]
    finally:
        del PLANT_MODELS["spring-watched"]
