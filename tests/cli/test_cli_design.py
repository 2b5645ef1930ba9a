"""``shaketable design lqg-ltr|gpc-rst``."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.controllers.gpc import GpcSettings
from shaketable.controllers.three_variable import ThreeVariableSettings


def _run(*args):
    return CliRunner().invoke(main, ["design", *args])


def test_lqg_ltr_json_keys():
    res = _run("lqg-ltr", "--json", "--g", "40")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    for key in ("Aa", "Ba", "Ca", "G", "Kf", "Kc", "q", "rho", "Ts_s", "controller", "analysis"):
        assert key in data
    assert set(data["controller"]) >= {"A", "B", "C", "D"}
    assert len(data["controller"]["B"][0]) == 2 and len(data["controller"]["D"][0]) == 2
    a = data["analysis"]
    assert a["stable"] is True and a["gain_margin_db"] > 0 and a["phase_margin_deg"] > 0
    assert a["closed_loop_bandwidth_hz"] > 0 and data["g_level"] == 40.0


def test_gpc_rst_json_keys_and_options():
    res = _run("gpc-rst", "--json", "--n2", "30", "--lam", "4.5")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    for key in ("Ts_s", "plant", "R", "S", "T", "analysis"):
        assert key in data
    assert set(data["plant"]) == {"A", "B"}
    assert data["settings"]["n2"] == 30 and data["settings"]["lam"] == 4.5
    assert set(data["analysis"]) >= {"stable", "gain_margin_db", "phase_margin_deg", "closed_loop_bandwidth_hz"}


def test_human_summary():
    res = _run("gpc-rst")
    assert res.exit_code == 0 and "phase margin" in res.output and "S(z^-1)" in res.output
    res = _run("lqg-ltr", "--target-bandwidth-hz", "16")
    assert res.exit_code == 0 and "target 16 Hz" in res.output


def test_summary_groups_the_preview_channels_and_names_the_nonlinear_steps():
    gpc = _run("gpc-rst", "--g", "10")
    n2 = GpcSettings().n2
    assert gpc.exit_code == 0 and f"reference_displacement_m[+2..+{n2}]" in gpc.output
    tvc = _run("three-variable", "--g", "10")
    ahead = round(ThreeVariableSettings().preview_s * ThreeVariableSettings().sample_rate_hz)
    assert tvc.exit_code == 0 and f"reference_velocity_m_s[+0..+{ahead}]" in tvc.output
    assert "flow linearisation: on" in tvc.output and "adaptive feedforward gain: on" in tvc.output
    off = _run("three-variable", "--g", "10", "--feedforward", "first-order", "--no-flow-linearisation")
    assert off.exit_code == 0, off.output
    assert "first-order feedforward" in off.output and "flow linearisation: off" in off.output
    assert "adaptive feedforward gain: off" in off.output


@pytest.mark.parametrize("args,word", [
    (("gpc-rst", "--sample-rate-hz", "2000", "--lam-si", "1e-6"), "sample_rate_hz"),
    (("gpc-rst", "--n2", "0"), "n2"),
    (("lqg-ltr", "--rho", "-1"), "rho"),
    (("lqg-ltr", "--g", "50"), "stall force"),  # the default actuator cannot hold its load at 50 g
])
def test_bad_design_is_one_line_and_exit_1(args, word):
    res = _run(*args)
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and word in lines[0] and lines[0].startswith("shaketable: error:")


def test_parameter_file_is_used(default_data, to_toml, tmp_path):
    default_data["actuator"]["leakage_coefficient"]["value"] = 1e-12  # leakage: open-loop unstable at g > 0
    default_data["centrifuge"]["g_level"]["value"] = 20.0
    path = tmp_path / "leaky.toml"
    path.write_text(to_toml(default_data))
    res = _run("lqg-ltr", "--json", "--file", str(path))
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["g_level"] == 20.0 and data["analysis"]["stable"] is True
    assert data["analysis"]["dc_tracking_gain"] == pytest.approx(1.0, abs=1e-6)
