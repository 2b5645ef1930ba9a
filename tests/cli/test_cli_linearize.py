"""``shaketable linearize``: JSON keys (stable for users' scripts) and the operating point."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.params import default_parameters


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_linearize_json_keys():
    result = run("linearize", "--json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert {"A", "B", "C", "states", "inputs", "operating_point"} <= set(data)
    assert data["states"] == ["y", "y_dot", "p_L", "x_v", "x_v_dot"]
    assert data["inputs"][0] == "i"
    a, b, c = np.array(data["A"]), np.array(data["B"]), np.array(data["C"])
    assert a.shape == (5, 5) and b.shape == (5, 2) and c.shape == (1, 5)
    # B's first column is the valve current: it drives the spool, w_n² / i_max
    v = default_parameters().valve
    wn = 2 * math.pi * v.natural_frequency
    assert b[:, 0] == pytest.approx([0, 0, 0, 0, wn**2 / v.rated_current])
    assert b[1, 1] == pytest.approx(1.0)  # u2, the centrifugal acceleration, pushes the table
    op = data["operating_point"]
    p = default_parameters()
    assert op["g_level"] == 10.0
    assert op["p_L"] == pytest.approx(-p.moving_mass * 10 * 9.80665 / p.actuator.piston_area)
    assert op["u2"] == pytest.approx(10 * 9.80665)


def test_linearize_operating_point_options():
    data = json.loads(run("linearize", "--json", "--g", "0", "--spool", "0.5", "--load-pressure-mpa", "3",
                          "--velocity-m-s", "0.2").stdout)
    op = data["operating_point"]
    assert op["x_v"] == 0.5 and op["p_L"] == pytest.approx(3e6) and op["y_dot"] == 0.2
    assert op["i"] == pytest.approx(0.5 * default_parameters().valve.rated_current)
    a = np.array(data["A"])
    assert a[2, 2] < 0.0  # open spool: K_c > 0 damps the load pressure
    assert a[1, 0] == 0.0  # not spinning


def test_linearize_laminar_and_text():
    data = json.loads(run("linearize", "--json", "--model", "laminar").stdout)
    n = 2 * default_parameters().laminar_box.n_plates + 3
    assert len(data["states"]) == n and np.array(data["A"]).shape == (n, n)
    text = run("linearize")
    assert text.exit_code == 0 and "A =" in text.stdout and "eigenvalues" in text.stdout


def test_linearize_bad_file(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[valve]\n")
    result = run("linearize", "--json", "--file", str(path))
    assert result.exit_code != 0 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and str(path) in result.stderr


@pytest.mark.parametrize("option", ["--spool", "--load-pressure-mpa", "--velocity-m-s"])
def test_linearize_non_finite_operating_point_is_one_line(option):
    result = run("linearize", option, "nan")
    assert result.exit_code == 1 and "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shaketable: error: ") and "finite" in lines[0]
