"""``shaketable drive init|next|status`` and ``play`` (issue 25): a rehearsal by files on the command line."""

from __future__ import annotations

import json

from click.testing import CliRunner

from shaketable.cli import main

G = "40"


def _run(*args):
    res = CliRunner().invoke(main, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_init_play_next_status_and_undo(tmp_path):
    project = tmp_path / "p"
    first = _run("drive", "init", "synthetic", "--g", G, "--no-friction", "--noise-um", "2", "--accel-noise-m-s2",
                 "0.05", "--out", project, "--json")
    assert first["drive"] == str(project / "drive_00.csv") and first["target"] == str(project / "target.csv")
    assert max(first["utilisation"].values()) <= 1.0
    assert (project / "drive_00.txt").read_text().splitlines()[0] == repr(first["sample_time_s"])
    played = _run("play", first["drive"], "--g", G, "--no-friction", "--noise-um", "2", "--accel-noise-m-s2", "0.05",
                  "--out", tmp_path / "r0.csv", "--json")
    step = _run("drive", "next", project, "--response", played["response"], "--json")
    assert step["iteration"] == 0 and step["drive"] == str(project / "drive_01.csv")
    assert set(step["scores"]) >= {"nrmse", "acc_nrmse", "psa_within_10pct", "psa_ratio_min", "psa_ratio_max",
                                   "pga_ratio"}
    status = _run("drive", "status", project, "--json")
    assert [row["iteration"] for row in status["iterations"]] == [0, 1]
    assert status["iterations"][0]["nrmse"] == step["scores"]["nrmse"]
    assert (project / "report.html").read_text().count("data:image/png") == 3
    refused = CliRunner().invoke(main, ["drive", "next", str(project), "--response", played["response"]])
    assert refused.exit_code == 1 and "the response to drive_00.csv (iteration 0)" in refused.stderr
    back = _run("drive", "next", project, "--undo", "--json")
    assert back["drive"] == str(project / "drive_00.csv") and not (project / "drive_01.csv").exists()
