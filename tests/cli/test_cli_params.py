"""``shaketable params``: JSON keys, the printed default file, --file, --g, errors."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.params import default_parameters, parse_parameters

PSI = 0.45359237 * 9.80665 / 0.0254**2
DERIVED_KEYS = {"open_loop_bandwidth_hz", "hydraulic_natural_frequency_hz", "max_velocity_m_s", "max_force_n"}


def run(*args):
    return CliRunner().invoke(main, list(args))


def assert_one_line_error(result, *words):
    assert result.exit_code != 0
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for w in words:
        assert w in lines[0]


def test_params_json_keys_and_values():
    result = run("params", "--json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert set(data) >= {"parameters", "derived"}
    assert DERIVED_KEYS <= set(data["derived"])
    assert set(data["parameters"]) == {"valve", "supply", "actuator", "table", "laminar_box", "centrifuge"}
    supply = data["parameters"]["supply"]["supply_pressure"]
    assert supply["unit"] == "Pa" and supply["value"] == pytest.approx(3000 * PSI)
    assert 60.0 <= data["derived"]["open_loop_bandwidth_hz"] <= 100.0
    d = data["derived"]
    p = default_parameters()
    a = p.actuator
    assert d["max_force_n"] == pytest.approx(a.piston_area * (p.supply.supply_pressure - p.supply.tank_pressure))
    w_h = math.sqrt(2 * a.piston_area**2 * a.bulk_modulus / (a.chamber_volume * p.moving_mass))
    assert d["hydraulic_natural_frequency_hz"] == pytest.approx(w_h / (2 * math.pi))
    assert all(isinstance(v, (int, float)) for v in d.values())


def test_params_text():
    result = run("params")
    assert result.exit_code == 0
    for word in ("[valve]", "supply_pressure", "[derived]", "open_loop_bandwidth_hz"):
        assert word in result.stdout


def test_params_toml_round_trips_to_the_default():
    result = run("params", "--toml")
    assert result.exit_code == 0
    assert parse_parameters(result.stdout, "printed.toml") == default_parameters()


def test_params_file_with_other_units_gives_the_same_set(tmp_path):
    text = run("params", "--toml").stdout
    old = 'supply_pressure = { value = 3000.0, unit = "psi"'
    assert old in text
    path = tmp_path / "bar.toml"
    path.write_text(text.replace(old, f'supply_pressure = {{ value = {3000 * PSI / 1e5!r}, unit = "bar"'))
    a = json.loads(run("params", "--json", "--file", str(path)).stdout)
    b = json.loads(run("params", "--json").stdout)
    assert a["parameters"]["supply"]["supply_pressure"]["value"] == pytest.approx(
        b["parameters"]["supply"]["supply_pressure"]["value"], rel=1e-14)
    assert a["derived"] == pytest.approx(b["derived"], rel=1e-9)


def test_params_g_option():
    data = json.loads(run("params", "--json", "--g", "40").stdout)
    assert data["parameters"]["centrifuge"]["g_level"]["value"] == 40.0
    assert data["derived"]["static_load_n"] == pytest.approx(default_parameters().moving_mass * 40 * 9.80665)


def test_bad_file_is_one_line_on_stderr(tmp_path):
    text = run("params", "--toml").stdout
    path = tmp_path / "bad.toml"
    path.write_text(text.replace('unit = "psi", source = "paper: ideal', 'unit = "L", source = "paper: ideal'))
    assert_one_line_error(run("params", "--file", str(path)), str(path), "supply.supply_pressure", "'L'")
    path.write_text("\n".join(line for line in text.splitlines() if not line.startswith("bulk_modulus")))
    assert_one_line_error(run("params", "--json", "--file", str(path)), "actuator.bulk_modulus", "missing")
    path.write_text("[valve\n")
    assert_one_line_error(run("params", "--file", str(path)), "not valid TOML")


def test_missing_file_and_bad_g_are_one_line():
    assert_one_line_error(run("params", "--file", "/nonexistent/shaker.toml"), "/nonexistent/shaker.toml")
    assert_one_line_error(run("params", "--g", "-3"), "g_level")
