"""``shaketable simulate`` and ``shaketable paper`` from the command line."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from shaketable.cli import main


@pytest.fixture()
def runner():
    return CliRunner()


def test_simulate_synthetic_json(runner, tmp_path):
    res = runner.invoke(main, ["simulate", "synthetic", "--controller", "gpc-rst", "--g", "20", "--dither", "3",
                               "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    for key in ("index_eq17", "nrmse", "peak_error_m", "delay_s", "rs_ratio", "command_rms_a"):
        assert key in out["metrics"]
    assert out["simulated_time_s"] > 1.0 and out["wall_time_s"] > 0.0
    assert out["reference"]["time_scale"] == 20 and out["reference"]["length_scale"] == 20
    assert out["dither"]["amplitude_a"] == pytest.approx(3e-3)
    assert (tmp_path / "simulation.csv").stat().st_size > 0 and (tmp_path / "simulation.png").stat().st_size > 0


def test_compensation_improves_tracking(runner, tmp_path):
    nrmse = {}
    for flag in ([], ["--compensate"]):
        res = runner.invoke(main, ["simulate", "synthetic", "--g", "20", "--no-friction", "--out", str(tmp_path),
                                   "--json"] + flag)
        assert res.exit_code == 0, res.output
        nrmse[bool(flag)] = json.loads(res.output)["metrics"]["nrmse"]
    assert nrmse[True] < 0.5 * nrmse[False]


def test_simulate_peak_normalisation(runner, tmp_path):
    res = runner.invoke(main, ["simulate", "synthetic", "--g", "10", "--peak-mm", "3", "--no-friction",
                               "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["reference"]["peak_displacement_m"] == pytest.approx(3e-3, rel=0.05)


@pytest.mark.parametrize("args, words", [
    (["simulate", "no-such-file.at2"], "no-such-file.at2"),
    (["simulate", "synthetic", "--g", "1", "--time-scale", "1"], "half stroke"),  # 77 mm PGD at full scale
    (["simulate", "synthetic", "--peak-mm", "3", "--length-scale", "2"], "not both"),
    (["simulate", "synthetic", "--output-rate", "3000"], "whole multiple"),
    (["simulate", "synthetic", "--output-rate", "0"], "--output-rate"),
    (["simulate", "synthetic", "--dither", "-4"], "amplitude"),  # not silently "no dither"
    (["simulate", "synthetic", "--dither", "nan"], "amplitude"),
    (["simulate", "synthetic", "--dither", "4", "--dither-frequency", "4000"], "Nyquist"),  # would alias
    (["simulate", "synthetic", "--noise-um", "-3"], "noise"),  # not silently noiseless
    (["simulate", "synthetic", "--seed", "-1"], "--seed"),
    (["paper", "--records", "no-such-folder"], "no-such-folder"),
    (["paper", "--jobs", "0"], "--jobs"),
])
def test_bad_input_is_one_line(runner, tmp_path, args, words):
    res = runner.invoke(main, args + ["--out", str(tmp_path)])
    assert res.exit_code != 0
    assert words in res.output
    assert "Traceback" not in res.output


def test_paper_with_a_folder_of_no_paper_records_is_one_line(runner, tmp_path):
    folder = tmp_path / "records"
    folder.mkdir()
    res = runner.invoke(main, ["paper", "--records", str(folder), "--out", str(tmp_path / "out"), "--no-progress"])
    assert res.exit_code == 1
    assert "none of the paper's records" in res.output and "Traceback" not in res.output
