"""A new drive shaper is one class and one registry line: one registered from this test file alone runs through
``simulate``, the study runner and a campaign; play() owns the rule that an unshaped drive is the reference."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.campaign import SpecError, parse_campaign_spec, run_campaign
from shaketable.cli import main
from shaketable.controllers import Dither, design_controller
from shaketable.controllers.dither import ValveCurrent
from shaketable.drive import DRIVES, DriveType, NoShaping, compensate_reference, iterate, play, register_drive
from shaketable.drive.friction import friction_compensation
from shaketable.errors import SettingsError, SimulationError
from shaketable.motion import prepare_reference, synthetic_record
from shaketable.params import default_parameters
from shaketable.plants import build_plant
from shaketable.simulate import simulate
from shaketable.study import StudySettings, load_motions, run_paper_study


class HalfDrive:
    """The test's shaper: the drive is half the desired motion (so the table moves about half as far)."""

    def next_drive(self, desired_m, previous_drive_m, previous_result):
        return 0.5 * np.asarray(desired_m, dtype=float)


HALF = DriveType("half-test", "half the desired motion (a test shaper)", lambda setup: HalfDrive())


@pytest.fixture(scope="module")
def registered():
    register_drive(HALF)
    yield HALF
    del DRIVES["half-test"]


@pytest.fixture(scope="module")
def loop():
    """Three-variable control (it reads the reference's velocity and acceleration) on the rigid plant at 10 g."""
    params = default_parameters().at_g(10)
    ref = prepare_reference(synthetic_record(duration_s=3.0), g_level=10, sample_time_s=2e-4)
    return params, design_controller("three-variable", params), build_plant(params, friction=False), ref


def test_simulate_plays_the_registered_shaper(registered, tmp_path):
    out = {}
    for name in ("none", "half-test"):
        res = CliRunner().invoke(main, ["simulate", "synthetic", "--g", "10", "--controller", "three-variable",
                                        "--no-friction", "--drive", name, "--out", str(tmp_path / name), "--json"])
        assert res.exit_code == 0, res.output
        out[name] = json.loads(res.stdout)["metrics"] | {"drive": json.loads(res.stdout)["drive"]}
    assert out["half-test"]["drive"] == "half-test"
    # Tracked to 0.5 % of the motion, the table follows half the motion: its error is half the motion, its peak
    # acceleration half the one it reaches with the reference itself.
    assert out["none"]["nrmse"] < 0.02
    assert out["half-test"]["nrmse"] == pytest.approx(0.5, abs=0.02)
    assert out["half-test"]["pga_ratio"] / out["none"]["pga_ratio"] == pytest.approx(0.5, abs=0.02)
    assert (tmp_path / "half-test" / "drive.csv").exists() and not (tmp_path / "none" / "drive.csv").exists()
    help_text = CliRunner().invoke(main, ["simulate", "--help"]).output
    assert "half-test" in help_text


def test_the_study_runner_plays_it_in_the_beyond_paper_cells(registered):
    settings = StudySettings(synthetic_duration_s=4.0, controllers=("gpc-rst",), drive="half-test", iterations=0)
    motions, notes = load_motions(None, None, settings)
    with ThreadPoolExecutor(2) as pool:
        result = run_paper_study(default_parameters(), motions, notes, settings=settings, executor=pool)
    paper = {(r["table"], r["column"]): r for t in ("table2", "table3", "table4") for r in result.summary[t]}
    shaped = {(r["table"], r["column"]): r for r in result.summary["beyond_paper"]}
    assert shaped.keys() == paper.keys() and len(paper) == 9
    assert all(r["compensated"] and not paper[key]["compensated"] for key, r in shaped.items())
    # Without friction the loop is linear enough that half the drive is half the peak acceleration.
    linear = [key for key, r in paper.items() if not r["friction"]]
    assert len(linear) >= 3
    for key in linear:
        assert shaped[key]["pga_ratio"] / paper[key]["pga_ratio"] == pytest.approx(0.5, abs=0.05), key
    with pytest.raises(SettingsError, match="StudySettings.drive: must be one of none, inverse"):
        StudySettings(drive="nothing")


CAMPAIGN = """
[campaign]
name = "half"
samples = 1
g_levels = [10]
drive = "{drive}"
friction = false
metrics = ["nrmse", "pga_ratio"]

[records]
synthetic_duration_s = 3.0

[controllers.three-variable]

[[criteria]]
metric = "nrmse"
op = "<="
threshold = 0.1
"""


def test_a_campaign_plays_it(registered, tmp_path):
    row = {}
    for name in ("none", "half-test"):
        spec = parse_campaign_spec(CAMPAIGN.format(drive=name), "half.toml")
        with ThreadPoolExecutor(1) as pool:
            result = run_campaign(spec, tmp_path / name, executor=pool, workers=1)
        rows = result.results
        assert list(rows["drive"]) == [name] and list(rows["status"]) == ["ok"]
        row[name] = rows.iloc[0]
    assert row["none"]["nrmse"] < 0.02 and row["half-test"]["nrmse"] == pytest.approx(0.5, abs=0.02)
    assert row["half-test"]["pga_ratio"] / row["none"]["pga_ratio"] == pytest.approx(0.5, abs=0.02)


def test_a_campaign_refuses_an_unregistered_drive():
    with pytest.raises(SpecError, match="campaign.drive: .nothing. is not one of none, inverse, feedforward, iteration"):
        parse_campaign_spec(CAMPAIGN.format(drive="nothing"), "half.toml")


def test_an_unshaped_drive_is_the_reference_itself(loop):
    """none plays the reference's exact velocity and acceleration (a controller reading them sees them), as an
    unshaped run always has; iterate() follows the same rule whatever calls it."""
    params, ctrl, plant, ref = loop
    exact = simulate(plant, ctrl, ref.channels(), sample_time_s=ref.dt_s)
    as_displacement = simulate(plant, ctrl, ref.displacement_m, sample_time_s=ref.dt_s)
    differs = np.max(np.abs(exact.displacement_m - as_displacement.displacement_m))
    assert differs > 1e-6 * np.max(np.abs(ref.displacement_m))  # two different runs (round-off is 1e-16 of it)
    for run in (play(plant, ctrl, ref), iterate(plant, ctrl, ref, NoShaping(), 0)):
        np.testing.assert_array_equal(run.results[0].displacement_m, exact.displacement_m)


def test_a_shaped_drive_is_played_as_a_displacement(loop):
    params, ctrl, plant, ref = loop
    run = play(plant, ctrl, ref, "inverse", design=params)
    drive = compensate_reference(ref.displacement_m, ref.dt_s, ctrl, params)
    np.testing.assert_array_equal(run.drives_m[0], drive)
    np.testing.assert_array_equal(run.results[0].displacement_m,
                                  simulate(plant, ctrl, drive, sample_time_s=ref.dt_s).displacement_m)
    assert run.limit_report() is None


def test_play_refuses_corrections_for_a_drive_that_does_not_correct_and_unknown_names(loop):
    params, ctrl, plant, ref = loop
    with pytest.raises(SimulationError, match="'inverse' does not correct itself"):
        play(plant, ctrl, ref, "inverse", iterations=2)
    with pytest.raises(SimulationError, match="unknown drive"):
        play(plant, ctrl, ref, "nothing")
    # another shaper's settings: the drive's error, not an AttributeError from inside the inverse
    with pytest.raises(SimulationError, match="'inverse': settings must be InverseSettings, got Dither"):
        play(plant, ctrl, ref, "inverse", settings=Dither(amplitude_a=1e-3))


def test_simulate_spells_drive_as_compensate_and_iterate(tmp_path):
    out = {}
    for key, flags in {"drive": ["--drive", "inverse"], "compensate": ["--compensate"]}.items():
        res = CliRunner().invoke(main, ["simulate", "synthetic", "--g", "20", *flags, "--out", str(tmp_path / key),
                                        "--json"])
        assert res.exit_code == 0, res.output
        out[key] = json.loads(res.stdout)
    assert out["drive"]["metrics"] == out["compensate"]["metrics"] and out["drive"]["drive"] == "inverse"
    for flags, message in ((["--drive", "none", "--compensate"], "--compensate is --drive inverse"),
                           (["--drive", "inverse", "--iterate", "2"], "--drive inverse does not"),
                           (["--drive", "feedforward", "--iterate-gain", "0.5"], "--iterate-gain is the gain")):
        res = CliRunner().invoke(main, ["simulate", "synthetic", *flags, "--out", str(tmp_path / "bad")])
        assert res.exit_code == 1 and message in res.output, res.output


def test_the_valve_current_add_ons_share_one_interface():
    params = default_parameters().at_g(10)
    t = np.arange(0.0, 1.0, 1e-3)
    for add_on in (Dither("sine", 1e-3, 50.0), friction_compensation(params, 1e-3 * np.sin(2 * np.pi * t), 1e-3)):
        assert isinstance(add_on, ValveCurrent)
        assert add_on.on_grid(t.size, 1e-3).shape == t.shape
