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
from shaketable.identify import identify_machine, predict_run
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
               extra_delay: int = 0) -> LabRun:
    """A noise test through the controller as a lab records it: the valve current and the transducers' signals,
    on the plant ``model``; with ``extra_delay`` samples the valve receives the recorded current that much later
    (an amplifier's delay the model does not have)."""
    dt = controller.Ts_s
    n = int(round(seconds / dt))
    drive = broadband_drive(machine, n, dt, BAND_HZ, safety=safety, seed=seed)
    sensors = dataclasses.replace(NOISE, seed=seed)
    res = simulate(build_plant(machine, model), controller, drive, sample_time_s=dt, sensors=sensors)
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


def test_identified_machine_predicts_a_held_out_shake(identified, controller):
    """A real record at 10 g through the same controller with dither: the identified machine predicts the valve
    current and the load pressure (means removed) within NRMSE 0.05 beyond the sensors' noise and 3 times closer
    than the default set, the displacement within 0.02, the PSA within ±10 % at 90 % of the periods up to 50 Hz."""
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
    scores = {which: predict_run(params, held, controller, delay_samples=1, dither=dither)
              for which, params in (("identified", ident.params), ("base", base))}

    def beyond_noise(which, name):  # the prediction's error beyond what the recorded channel's noise leaves
        nrmse, floor = scores[which]["nrmse"][name], scores[which]["noise_floor"][name]
        return float(np.sqrt(max(nrmse**2 - floor**2, 0.0)))

    for name in ("current_a", "load_pressure_pa"):
        assert beyond_noise("identified", name) <= 0.05, (name, scores)
        assert beyond_noise("base", name) >= 3.0 * beyond_noise("identified", name), (name, scores)
    assert scores["identified"]["nrmse"]["displacement_m"] <= 0.02, scores
    assert scores["identified"]["psa_within_10pct"] >= 0.9, scores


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
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["identify", *files, "--g", str(G), "--out", str(out), "--json",
                                       "--max-evaluations", "20", "--validate", files[0]])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    entry = summary["parameters"]["valve.natural_frequency"]
    assert entry["unit"] == "Hz" and entry["std"] > 0.0
    assert set(summary["derived"]) == {"oil_column_frequency_hz", "moving_mass_kg", "no_load_velocity_m_s"}
    assert set(summary["fit"][files[0]]["nrmse"]) == {"acceleration_m_s2", "load_pressure_pa", "displacement_m"}
    assert load_parameters(out / "machine.toml").centrifuge.g_level == G
    validation = summary["validation"]["identified"]
    assert set(validation["nrmse"]) == set(validation["noise_floor"]) == {"current_a", "load_pressure_pa",
                                                                          "displacement_m"}
    assert 0.0 <= validation["psa_within_10pct"] <= 1.0
    assert not list(out.glob("*.png"))  # --json alone draws nothing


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
