"""Machine presets (issue 28): each reproduces its published envelope in capacity's sine envelope, within 10 %;
``--machine NAME|FILE`` wherever ``--file`` is taken; ``params --machine`` lists them."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.params import default_parameters, load_parameters
from shaketable.presets import envelope_rows, machine_file, machine_presets

PRESETS = ("paper", "ifsttar-class", "zju400-class")


@pytest.fixture(scope="module")
def rows():
    return {name: envelope_rows(preset) for name, preset in machine_presets().items()}


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_the_presets_are_the_three_machines_and_complete_parameter_sets():
    presets = machine_presets()
    assert tuple(presets) == PRESETS
    assert presets["paper"].parameters() == default_parameters()
    for name in PRESETS[1:]:
        text = presets[name].path().read_text(encoding="utf-8")
        assert "SIZED" in text and "published" in text  # how each unpublished entry was sized, each figure's source
        load_parameters(presets[name].path())  # a complete, checked parameter set


@pytest.mark.parametrize("name", PRESETS)
def test_each_preset_reproduces_its_published_envelope_within_10_percent(rows, name):
    quantities = {r.figure.quantity for r in rows[name]}
    assert "band_top" in quantities
    if name != "paper":  # the paper publishes its bandwidth only
        assert {"payload", "acceleration", "velocity"} <= quantities
    for r in rows[name]:
        assert r.figure.source
        assert abs(r.ratio - 1.0) <= 0.10, (name, r.figure.quantity, r.figure.shown(), r.figure.shown(r.model))


def test_a_sizing_slip_is_seen_by_the_envelope(rows):
    """The check is the model's: half the IFSTTAR-class valve flow misses the published velocity by far."""
    import dataclasses

    preset = machine_presets()["ifsttar-class"]
    p = preset.parameters()
    slow = dataclasses.replace(p, valve=dataclasses.replace(p.valve, rated_flow=p.valve.rated_flow / 2))
    velocity = next(r for r in envelope_rows(preset, slow) if r.figure.quantity == "velocity")
    assert velocity.ratio < 0.6


def test_machine_option_reads_a_preset_or_a_file_on_any_command(tmp_path):
    result = run("params", "--machine", "zju400-class", "--json")
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["parameters"]["valve"]["natural_frequency"]["value"] == 200.0
    own = tmp_path / "mine.toml"
    own.write_text(machine_file("ifsttar-class").read_text(encoding="utf-8"), encoding="utf-8")
    result = run("linearize", "--machine", str(own), "--json")
    assert result.exit_code == 0, result.stderr
    assert run("params", "--machine", "ifsttar-class", "--toml").stdout == own.read_text(encoding="utf-8")


@pytest.mark.parametrize("args, words", [
    (("linearize", "--machine", "nope"), ("--machine nope", "paper, ifsttar-class, zju400-class")),
    (("params", "--machine", "paper", "--file", "x.toml"), ("--file or --machine",)),
    (("linearize", "--machine"), ("--machine", "preset name")),
])
def test_machine_option_errors_are_one_line(args, words):
    result = run(*args)
    assert result.exit_code == 1
    assert result.stdout == "" and len(result.stderr.strip().splitlines()) == 1
    for w in words:
        assert w in result.stderr


def test_params_machine_lists_the_presets_with_published_against_model():
    result = run("params", "--machine", "--json")
    assert result.exit_code == 0, result.stderr
    listed = json.loads(result.stdout)["machines"]
    assert tuple(listed) == PRESETS
    velocity = next(r for r in listed["zju400-class"]["envelope"] if r["quantity"] == "velocity")
    assert velocity["at_hz"] == 30.0 and velocity["published"] == pytest.approx(1.88)
    assert velocity["model"] == pytest.approx(1.88, rel=0.10)
