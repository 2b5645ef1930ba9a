"""``shaketable play`` (issue 25): a drive file played through a simulated machine dithers by default where the
capacity check finds it friction-limited, as ``simulate`` does."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.labdata import LabRun, read_lab_file, write_lab_file
from shaketable.motion import prepare_reference, process, synthetic_record

G = 40.0
DT = 2e-4


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    """The synthetic record at 40 g as a drive file (its stuck fraction without dither 0.96 on the design model)."""
    ref = prepare_reference(process(synthetic_record(0)), g_level=G, sample_time_s=DT)
    path = tmp_path_factory.mktemp("play") / "drive.csv"
    return write_lab_file(path, LabRun("drive", DT, {"drive_displacement_m": ref.displacement_m}), digits=17)


def _play(drive, out, *options):
    res = CliRunner().invoke(main, ["play", str(drive), "--g", f"{G:g}", *options, "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    run = read_lab_file(summary["response"])
    x, y = run.channel("reference_m"), run.channel("displacement_m")
    return summary, float(np.sqrt(np.mean((y - x) ** 2) / np.mean(x**2)))


@pytest.mark.skipif(not os.environ.get("SHAKETABLE_SLOW"), reason="three plays, each designing the controller "
                    "(8 s): SHAKETABLE_SLOW=1 runs it; the default suite checks the default dither in the rehearsal "
                    "of tests/cli/test_cli_drive.py")
def test_play_dithers_a_friction_limited_drive_by_default_as_simulate_does(drive, tmp_path):
    summary, nrmse = _play(drive, tmp_path / "auto.csv")
    assert summary["dither"]["default_remedy"] and summary["dither"]["auto"]
    assert summary["dither"]["frequency_hz"] == pytest.approx(200.0)
    stuck, stuck_nrmse = _play(drive, tmp_path / "none.csv", "--dither-ma", "0")
    assert stuck["dither"] is None
    assert nrmse < 0.5 * stuck_nrmse, (nrmse, stuck_nrmse)  # the spool held by its friction, the table lags
    frictionless, _ = _play(drive, tmp_path / "free.csv", "--no-friction")
    assert frictionless["dither"] is None  # no friction, nothing to remedy
