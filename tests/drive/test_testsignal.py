"""``shaketable testsignal``: the identification drive a lab plays, in the lab-file format, in its band and within
the machine's limits."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable.cli import main
from shaketable.labdata import read_lab_file
from shaketable.params import default_parameters


@pytest.mark.parametrize("kind", ["noise", "sweep"])
def test_the_drive_reads_back_in_its_band_within_the_limits(tmp_path, kind):
    band, safety = (3.0, 120.0), 0.25
    res = CliRunner().invoke(main, ["testsignal", "--kind", kind, "--band", *map(str, band), "--g", "20",
                                    "--duration-s", "8", "--safety", str(safety), "--out", str(tmp_path / "d.csv"),
                                    "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    run = read_lab_file(out["file"], required=("drive_displacement_m", "drive_velocity_m_s",
                                               "drive_acceleration_m_s2"))
    assert run.dt_s == pytest.approx(2e-4) and run.duration_s == pytest.approx(8.0)
    x = run.channel("drive_displacement_m")
    assert abs(x[0]) < 1e-12 and abs(x[-1]) < 1e-9 * np.max(np.abs(x))  # at rest at both ends
    f = np.fft.rfftfreq(x.size, run.dt_s)
    power = np.abs(np.fft.rfft(x)) ** 2
    inside = (f >= band[0]) & (f <= band[1])
    assert power[inside].sum() / power.sum() > 0.99
    octaves = [(f >= lo) & (f < 2 * lo) for lo in (4.0, 16.0, 50.0)]  # the whole band is excited, not one corner
    per_octave = [power[o].sum() for o in octaves]  # noise: flat (more an octave up); sweep: the same an octave
    assert min(per_octave) > 0.05 * max(per_octave)
    params = default_parameters().at_g(20)
    half_stroke = params.actuator.stroke / 2
    assert out["peaks"]["displacement_m"] == pytest.approx(np.max(np.abs(x)), rel=1e-6)
    assert out["peaks"]["displacement_m"] <= safety * half_stroke * (1 + 1e-6)
    for limit in ("stroke", "velocity", "current"):
        assert 0.0 < out["utilisation"][limit] <= safety * (1 + 1e-6), limit
    assert max(out["utilisation"][k] for k in ("stroke", "velocity", "current")) == pytest.approx(safety, rel=1e-3)
    assert out["peaks"]["current_a"] <= safety * params.valve.current_limit


def test_a_band_beyond_nyquist_is_refused_in_one_line(tmp_path):
    res = CliRunner().invoke(main, ["testsignal", "--band", "10", "3000", "--out", str(tmp_path / "d.csv")])
    assert res.exit_code == 1 and res.stderr.startswith("shaketable: error: identification band 10-3000 Hz")
    assert not (tmp_path / "d.csv").exists()
