"""Contracts every registered entry keeps, parametrised over the registries themselves: a controller, drive shaper or
metric added to its registry is tested here without a new test (the plant models' contract is in
tests/plants/test_plant_registry.py)."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.controllers import CONTROLLERS, DiscreteController, design_controller
from shaketable.drive import DRIVES, play
from shaketable.metrics import METRICS, reference_target, score_run
from shaketable.motion import prepare_reference, process, synthetic_record
from shaketable.params import default_parameters
from shaketable.plants import build_plant
from shaketable.simulate import simulate

G_LEVEL = 10.0


@pytest.fixture(scope="module")
def case():
    """The default machine at 10 g, friction off, and 2 s of the synthetic motion at a 2 mm peak."""
    params = default_parameters().at_g(G_LEVEL)
    motion = process(synthetic_record(duration_s=2.0))
    ref = prepare_reference(motion, g_level=G_LEVEL, length_scale=1.0, amplitude_scale=2e-3 / motion.peak_displacement_m,
                            sample_time_s=2e-4)
    return params, build_plant(params, friction=False), ref


@pytest.fixture(scope="module")
def designs(case):
    params = case[0]
    return {name: design_controller(name, params) for name in CONTROLLERS}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_is_designed_analysed_saved_and_tracks(case, designs, name):
    params, plant, ref = case
    ctrl = designs[name]
    # the registry attaches the design's g-level and its closed-loop analysis to every design
    assert ctrl.design["g_level"] == G_LEVEL
    analysis = ctrl.design["analysis"]
    assert analysis["stable"] and analysis["closed_loop_bandwidth_hz"] > 0.0
    # its JSON export is the design: the same matrices and limits back
    back = DiscreteController.from_json(ctrl.to_json(), f"{name}.json")
    assert back.name == ctrl.name and back.Ts_s == ctrl.Ts_s and back.current_limit_a == ctrl.current_limit_a
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(back, m), getattr(ctrl, m))
    # on the model it was designed on, it tracks the motion to a tenth of it (every shipped design does far better)
    res = simulate(plant, ctrl, ref.channels(), sample_time_s=ref.dt_s)
    scale = np.max(np.abs(ref.displacement_m))
    assert np.sqrt(np.mean((res.displacement_m - ref.displacement_m) ** 2)) < 0.1 * scale
    assert not res.stroke_exceeded


@pytest.mark.parametrize("drive", list(DRIVES))
def test_every_drive_plays_the_reference_and_keeps_its_channels_when_unshaped(case, designs, drive):
    params, plant, ref = case
    entry = DRIVES[drive]
    run = play(plant, designs["three-variable"], ref, drive, iterations=1 if entry.corrects else 0)
    assert len(run.results) == (2 if entry.corrects else 1) and len(run.scores) == len(run.results)
    res = run.results[-1]
    assert np.all(np.isfinite(res.displacement_m)) and res.displacement_m.size == ref.displacement_m.size
    if not entry.shapes:  # the reference itself, with its exact velocity and acceleration
        exact = simulate(plant, designs["three-variable"], ref.channels(), sample_time_s=ref.dt_s)
        np.testing.assert_array_equal(res.displacement_m, exact.displacement_m)


@pytest.mark.parametrize("metric", list(METRICS))
def test_every_metric_is_computed_for_a_run_and_shown_as_it_says(case, designs, metric):
    params, plant, ref = case
    res = simulate(plant, designs["three-variable"], ref.channels(), sample_time_s=ref.dt_s)
    spec = METRICS[metric]
    value = score_run(reference_target(ref, ref.scored_band_hz), res)[metric]
    assert isinstance(value, (int, float, bool, np.floating, np.bool_))
    assert isinstance(spec.show(value), str) and spec.show(value)
