"""shaketable identify: a machine whose parameters are not told, simulated with sensor noise and one sample of
delay, identified from two noise tests (issue 24): each of the issue's quantities within its tolerance, each ±2σ
interval holding the truth.

The default run identifies one machine drawn at random from two 12 s tests (the issue's are 60 s: the time-domain
fit runs on the first 6 s of each test either way, and the frequency responses need no more than 12 s at 0.5 Hz
resolution); SHAKETABLE_IDENTIFY_MACHINES=20 identifies that many machines from 60 s tests.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner
from records_helper import real_record_path

from shaketable.cli import main
from shaketable.controllers.registry import design
from shaketable.drive.identification import broadband_drive
from shaketable.controllers import friction_dither
from shaketable.errors import SimulationError
from shaketable.identify import identify_machine, predict_run
from shaketable.identify.delay import MATCH_MAX, SEPARATION, identify_delay
from shaketable.identify.space import value_of
from shaketable.labdata import LabRun, write_lab_file
from shaketable.linearize import hydraulic_natural_frequency_hz
from shaketable.machine import Bench
from shaketable.motion import load_record
from shaketable.motion.scaling import prepare_reference
from shaketable.params import default_parameters, load_parameters, replace_parameters
from shaketable.plants import build_plant
from shaketable.sensors import Sensors
from shaketable.simulate import simulate

G = 10.0
NOISE = Sensors(displacement_m=2e-6, acceleration_m_s2=0.05, load_pressure_pa=20e3, delay_samples=1)
LEVELS = (0.15, 0.5)  # the two noise tests, as fractions of the machine's stroke and no-load velocity
BAND_HZ = (1.0, 150.0)


@pytest.fixture(scope="module")
def controller():
    return design("three-variable", default_parameters().at_g(G))


def random_machine(rng: np.random.Generator):
    """A machine the default design still controls: each fitted parameter drawn within a factor of the default
    (the parameters' physical ranges are far wider than one design covers)."""
    p = default_parameters().at_g(G)
    values = {"valve.natural_frequency": p.valve.natural_frequency * rng.uniform(0.8, 1.25),
              "valve.damping_ratio": p.valve.damping_ratio * rng.uniform(0.75, 1.25),
              "valve.rated_flow": p.valve.rated_flow * rng.uniform(0.85, 1.15),
              "actuator.bulk_modulus": p.actuator.bulk_modulus * rng.uniform(0.7, 1.2),
              "actuator.viscous_friction": rng.uniform(1000.0, 4000.0),
              "actuator.leakage_coefficient": rng.uniform(0.0, 3e-13),
              "valve.friction_per_acceleration": p.valve.friction_per_acceleration * rng.uniform(0.6, 1.5)}
    machine = replace_parameters(p, values, "test machine")
    return Bench(params=machine, mass_factor=rng.uniform(0.85, 1.25)).machine(machine)


def noise_test(machine, controller, seconds: float, safety: float, seed: int, *, model: str = "rigid",
               extra_delay: int = 0, delay_samples: int = NOISE.delay_samples, dither=None) -> LabRun:
    """A noise test through the controller as a lab records it: the valve current and the transducers' signals,
    on the plant ``model``, ``delay_samples`` of computation delay and the ``dither``; with ``extra_delay`` samples
    the valve receives the recorded current that much later (an amplifier's delay the model does not have)."""
    dt = controller.Ts_s
    n = int(round(seconds / dt))
    drive = broadband_drive(machine, n, dt, BAND_HZ, safety=safety, seed=seed)
    sensors = dataclasses.replace(NOISE, seed=seed, delay_samples=delay_samples)
    res = simulate(build_plant(machine, model), controller, drive, sample_time_s=dt, sensors=sensors, dither=dither)
    names = ("displacement_m", "acceleration_m_s2", "load_pressure_pa")
    noise = sensors.noise(names, n)
    channels = {name: getattr(res, name) + noise[:, j] for j, name in enumerate(names)}
    current = np.concatenate([res.current_a[extra_delay:], np.full(extra_delay, res.current_a[-1])])
    return LabRun(f"test-{seed}.csv", dt, {"current_a": current, "reference_m": drive, **channels})


def check_recovery(machine, ident) -> dict:
    """Ratios identified / true of the issue's quantities."""
    p = ident.parameters
    ratios = {"oil_column_frequency_hz": ident.derived["oil_column_frequency_hz"]["value"]
              / hydraulic_natural_frequency_hz(machine),
              "moving_mass": p["moving_mass"].value / machine.moving_mass,
              "valve.natural_frequency": p["valve.natural_frequency"].value / machine.valve.natural_frequency,
              "valve.rated_flow": p["valve.rated_flow"].value / machine.valve.rated_flow,
              "valve.friction_per_acceleration": p["valve.friction_per_acceleration"].value
              / machine.valve.friction_per_acceleration}
    return ratios


@pytest.fixture(scope="module")
def identified(controller):
    """A machine drawn at random and its identification from two 12 s noise tests."""
    machine = random_machine(np.random.default_rng(24))
    runs = [noise_test(machine, controller, 12.0, level, seed) for seed, level in enumerate(LEVELS, start=1)]
    return machine, identify_machine(runs, g_level=G)


def test_identify_recovers_a_random_machine(identified, tmp_path):
    machine, ident = identified
    assert ident.refused is None
    assert ident.converged
    ratios = check_recovery(machine, ident)
    for name, ratio in ratios.items():
        assert abs(ratio - 1.0) <= (0.25 if "friction" in name else 0.05), (name, ratio)
    for key, z in interval_misses(machine, ident).items():
        assert abs(z) <= 2.0, (key, z)  # each +/-2 sigma interval holds the truth
    # the machine file is a complete parameter file with the identified values and their sources
    path = ident.write_toml(tmp_path / "machine.toml")
    loaded = load_parameters(path)
    assert loaded.valve.natural_frequency == pytest.approx(ident.parameters["valve.natural_frequency"].value)
    assert loaded.moving_mass == pytest.approx(ident.parameters["moving_mass"].value)
    assert "identified from test-1.csv, test-2.csv" in path.read_text()
    assert "+/-" in path.read_text()
    delay = ident.as_dict()["derived"]["delay_samples"]  # the current is after the delay: no number, said why
    assert delay["value"] is None and "not identified" in delay["status"]


def test_identified_machine_predicts_a_held_out_shake(identified, controller):
    """A real record at 10 g through the same controller with dither and one sample of delay: the delay is found by
    replaying the controller; the identified machine predicts the valve current and the load pressure (means
    removed) in the band the PSA is scored over within NRMSE 0.05 and 3 times closer than the default set, the
    displacement within 0.02, the PSA within ±10 % at 90 % of the periods up to 50 Hz (issue 24's criteria)."""
    machine, ident = identified
    base = default_parameters().at_g(G)
    reference = prepare_reference(load_record(real_record_path("GIL067.AT2")), g_level=G,
                                  sample_time_s=controller.Ts_s, trim=1e-3).displacement_m
    dither = friction_dither(base, controller.Ts_s)
    sensors = dataclasses.replace(NOISE, seed=99)
    res = simulate(build_plant(machine), controller, reference, sample_time_s=controller.Ts_s, sensors=sensors,
                   dither=dither)
    names = ("displacement_m", "acceleration_m_s2", "load_pressure_pa")
    noise = sensors.noise(names, reference.size)
    held = LabRun("shake.csv", controller.Ts_s, {"current_a": res.current_a, "reference_m": reference,
                                                 **{name: getattr(res, name) + noise[:, j]
                                                    for j, name in enumerate(names)}})
    delay = identify_delay([held], controller, base.valve.current_limit, dither=dither).samples
    assert delay == NOISE.delay_samples
    scores = {which: predict_run(params, held, controller, delay_samples=delay, dither=dither)
              for which, params in (("identified", ident.params), ("base", base))}
    in_band = {which: score["in_band"]["nrmse"] for which, score in scores.items()}
    assert scores["identified"]["in_band"]["band_hz"][1] == 50.0
    for name in ("current_a", "load_pressure_pa"):
        assert in_band["identified"][name] <= 0.05, (name, scores)
        assert in_band["base"][name] >= 3.0 * in_band["identified"][name], (name, scores)
        # the raw NRMSE is above the in-band one by the transducer's noise beyond the band
        assert scores["identified"]["nrmse"][name] >= in_band["identified"][name]
    assert scores["identified"]["nrmse"]["displacement_m"] <= 0.02, scores
    assert scores["identified"]["psa_within_10pct"] >= 0.9, scores


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_computation_delay_is_found_by_replaying_the_controller(controller, delay):
    """Tests through the controller (three-variable: its flow linearisation and adaptation replayed too) with 0, 1
    and 2 samples of delay, one without dither and one with the friction dither: the delay found exactly, the
    replayed command matching the recorded current within 0.05 % of its RMS (the transducers' tare over the first
    10 ms is all that differs) and the next best delay far off."""
    machine = random_machine(np.random.default_rng(7))
    dither = friction_dither(default_parameters().at_g(G), controller.Ts_s)
    runs = [noise_test(machine, controller, 3.0, 0.3, 11, delay_samples=delay),
            noise_test(machine, controller, 3.0, 0.3, 12, delay_samples=delay, dither=dither)]
    found = identify_delay(runs, controller, machine.valve.current_limit, dither=dither)
    assert found.samples == delay
    assert found.residual <= 1e-2 * MATCH_MAX
    assert abs(found.next_samples - delay) == 1 and found.next_residual >= 10.0 * SEPARATION * found.residual
    assert found.as_dict()["value"] == delay


def test_the_delay_of_a_slower_controller_is_in_its_samples():
    """GPC-RST at 200 Hz recorded at 5 kHz: its command held between its samples, the delay of 2 of its samples
    found exactly (it reads the displacement alone, untared: the replay is exact)."""
    controller = design("gpc-rst", default_parameters().at_g(G))
    machine = random_machine(np.random.default_rng(7))
    dt = 2e-4
    drive = broadband_drive(machine, 10000, dt, (1.0, 100.0), safety=0.3, seed=4)
    sensors = dataclasses.replace(NOISE, seed=4, delay_samples=2)
    res = simulate(build_plant(machine), controller, drive, sample_time_s=dt, sensors=sensors)
    run = LabRun("gpc.csv", dt, {"current_a": res.current_a, "reference_m": drive,
                                 "displacement_m": res.displacement_m + sensors.noise(("displacement_m",), 10000)[:, 0]})
    found = identify_delay([run], controller, machine.valve.current_limit)
    assert round(controller.Ts_s / dt) == 25 and found.samples == 2
    assert found.residual <= 1e-6 * MATCH_MAX and found.next_residual >= 0.01


def test_the_delay_of_another_controller_is_refused(controller):
    """The current of a run through the three-variable design replayed through that design with 20 % more gain and
    through lqg-ltr: refused as not the controller's output; a dithered run whose dither is not given: refused,
    asking for it."""
    machine = random_machine(np.random.default_rng(7))
    dither = friction_dither(default_parameters().at_g(G), controller.Ts_s)
    plain = [noise_test(machine, controller, 3.0, 0.3, 11)]
    for other in (dataclasses.replace(controller, C=1.2 * controller.C, D=1.2 * controller.D),
                  design("lqg-ltr", default_parameters().at_g(G))):
        with pytest.raises(SimulationError, match=f"not the output of the controller {other.name}"):
            identify_delay(plain, other, machine.valve.current_limit)
    dithered = [noise_test(machine, controller, 3.0, 0.3, 12, dither=dither)]
    with pytest.raises(SimulationError, match="dither the runs had and was not given"):
        identify_delay(dithered, controller, machine.valve.current_limit)


def interval_misses(machine, ident) -> dict:
    """(identified − true) / σ of every identified parameter and derived quantity the truth is known of."""
    z = {key: (entry.value - value_of(machine, key)) / entry.std for key, entry in ident.parameters.items()
         if entry.value is not None}
    oil = ident.derived["oil_column_frequency_hz"]
    z["oil_column_frequency_hz"] = (oil["value"] - hydraulic_natural_frequency_hz(machine)) / oil["std"]
    return z


def test_identify_cli_writes_machine_and_json(controller, tmp_path):
    machine = default_parameters().at_g(G)  # the plumbing, on a machine the fit starts at
    files = [str(write_lab_file(tmp_path / f"t{seed}.csv", noise_test(machine, controller, 8.0, level, seed)))
             for seed, level in enumerate(LEVELS, start=1)]
    saved = tmp_path / "design.json"
    saved.write_text(controller.to_json(), encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["identify", *files, "--g", str(G), "--out", str(out), "--json",
                                       "--max-evaluations", "20", "--validate", files[0],
                                       "--controller-file", str(saved), "--delay-samples", "2"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)  # the progress is on stderr only
    stages = [line for line in result.stderr.splitlines() if line.startswith("identify: ")]
    assert [line.split(":")[1] for line in stages] == [" frequency responses and linear fits of 2 test(s)",
                                                       " time-domain fit"]  # issue 27: a line per stage
    assert f"{summary['evaluations']} evaluations" in stages[1]
    entry = summary["parameters"]["valve.natural_frequency"]
    assert entry["unit"] == "Hz" and entry["std"] > 0.0
    assert set(summary["derived"]) == {"oil_column_frequency_hz", "moving_mass_kg", "no_load_velocity_m_s",
                                       "delay_samples"}
    delay = summary["derived"]["delay_samples"]
    assert delay["value"] == NOISE.delay_samples and delay["next_best"]["residual"] > SEPARATION * delay["residual"]
    assert set(summary["fit"][files[0]]["nrmse"]) == {"acceleration_m_s2", "load_pressure_pa", "displacement_m"}
    assert load_parameters(out / "machine.toml").centrifuge.g_level == G
    assert summary["validation"]["delay_samples"] == 2 and summary["validation"]["delay_from"] == "--delay-samples"
    assert any(w.startswith("--delay-samples 2 disagrees with the delay the runs show") for w in summary["warnings"])
    validation = summary["validation"]["identified"]
    assert set(validation["nrmse"]) == set(validation["noise_floor"]) == {"current_a", "load_pressure_pa",
                                                                          "displacement_m"}
    assert set(validation["in_band"]["nrmse"]) == set(validation["in_band"]["noise_floor"]) == {
        "current_a", "load_pressure_pa"}
    assert 0.0 <= validation["psa_within_10pct"] <= 1.0
    assert not list(out.glob("*.png"))  # --json alone draws nothing


def test_identify_cli_refuses_a_design_that_did_not_run(controller, tmp_path):
    """--controller-file of a design that did not run the tests (lqg-ltr): refused with its residuals, before the
    fit; one that cannot be replayed (the tests have no reference_m): said why."""
    machine = default_parameters().at_g(G)
    run = noise_test(machine, controller, 4.0, 0.3, 5)
    test = str(write_lab_file(tmp_path / "t.csv", run))
    saved = tmp_path / "design.json"
    saved.write_text(design("lqg-ltr", machine).to_json(), encoding="utf-8")
    args = ["identify", test, "--g", str(G), "--json", "--controller-file", str(saved)]
    wrong = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "a")])
    assert wrong.exit_code != 0 and "Traceback" not in wrong.output
    assert "not the output of the controller lqg-ltr" in wrong.output and "next best" in wrong.output
    bare = str(write_lab_file(tmp_path / "bare.csv", LabRun("bare.csv", run.dt_s, {
        name: run.channel(name) for name in run.channels if name != "reference_m"})))
    saved.write_text(controller.to_json(), encoding="utf-8")
    unreplayed = CliRunner().invoke(main, [*args[:1], bare, *args[2:], "--out", str(tmp_path / "b")])
    assert unreplayed.exit_code != 0 and "no run has reference_m" in unreplayed.output


@pytest.mark.parametrize("case", [{"model": "laminar"}, {"extra_delay": 1}], ids=["laminar-box", "extra-delay"])
def test_identify_refuses_a_wrong_model_structure(controller, case):
    """Data of a laminar box fitted with the rigid model, and data whose valve gets the current one sample after it
    is recorded: refused, naming the channel whose refit error is far above its noise, and with the uncertainty
    inflated by that excess (never small error bars on a wrong fit)."""
    machine = random_machine(np.random.default_rng(1))
    runs = [noise_test(machine, controller, 6.0, level, seed, **case) for seed, level in enumerate(LEVELS, start=1)]
    ident = identify_machine(runs, g_level=G, window_s=3.0)
    assert ident.refused is not None and "acceleration_m_s2 refits with NRMSE" in ident.refused
    assert ident.uncertainty_inflation > 5.0


def test_identify_refuses_a_test_without_response(tmp_path):
    run = LabRun("flat.csv", 2e-4, {"current_a": np.zeros(50000), "displacement_m": np.zeros(50000)})
    with pytest.raises(Exception, match="flat.csv"):
        identify_machine([run], g_level=G)


@pytest.mark.skipif(not os.environ.get("SHAKETABLE_IDENTIFY_MACHINES"), reason="long randomised budget: set "
                    "SHAKETABLE_IDENTIFY_MACHINES=N")
def test_identify_many_random_machines(controller):
    rng = np.random.default_rng(2024)
    worst, covered, refused = {}, {}, 0
    for _ in range(int(os.environ["SHAKETABLE_IDENTIFY_MACHINES"])):
        machine = random_machine(rng)
        seeds = rng.integers(1, 10_000, 2)
        runs = [noise_test(machine, controller, 60.0, level, int(s)) for s, level in zip(seeds, LEVELS)]
        ident = identify_machine(runs, g_level=G)
        refused += ident.refused is not None
        for name, ratio in check_recovery(machine, ident).items():
            worst[name] = max(worst.get(name, 0.0), abs(ratio - 1.0))
        for key, z in interval_misses(machine, ident).items():
            covered.setdefault(key, []).append(abs(z) <= 2.0)
    print("refused", refused)
    print("worst relative error", worst)
    print("fraction of +/-2 sigma intervals holding the truth", {k: float(np.mean(v)) for k, v in covered.items()})
    assert refused == 0
    for name, err in worst.items():
        assert err <= (0.25 if "friction" in name else 0.05), (name, err)
    for key, held in covered.items():
        assert np.mean(held) >= 0.9, (key, np.mean(held))  # ±2σ holds 95 % of truths; 90 % allows for N
