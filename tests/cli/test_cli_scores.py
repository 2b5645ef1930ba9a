"""``shaketable simulate``: the band it scores, what the scores leave out, an iteration the machine's limits stop,
``--amplitude-scale``, nonphysical scales and bands, and a figure that fails (issue 22)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from signals_helper import wavelet

from shaketable.cli import main
from shaketable.motion import synthetic_record


def _invoke(args, out):
    return CliRunner().invoke(main, ["simulate", *args, "--out", str(out), "--json"])


def test_scores_in_the_prototype_band_warn_of_the_rest_and_survive_a_failed_figure(tmp_path):
    """The synthetic record at 20 g, from a file named with mathtext: scored over 0.1-10 Hz x 20 (not its whole
    2-500 Hz), the PGA and the PSA beyond 200 Hz said to be off, the acceleration figure drawn whatever the title,
    and the run's results kept when the other figure cannot be written."""
    record = tmp_path / "quake$^$.txt"
    np.savetxt(record, synthetic_record().acceleration_m_s2)
    out = tmp_path / "out"
    (out / "simulation.png").mkdir(parents=True)  # a folder where the figure goes: it cannot be written
    (out / "simulation.png" / "keep").write_text("")
    res = _invoke([str(record), "--dt-s", "0.01", "--units", "m/s2", "--g", "20"], out)
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    m = summary["metrics"]
    assert (m["psa_band_lo_hz"], m["psa_band_hi_hz"]) == pytest.approx((2.0, 200.0))
    assert summary["metrics_band_hz"] == pytest.approx([2.0, 200.0]) and summary["reference"]["band_hz"] == [2.0, 500.0]
    assert "0.1-10 Hz of engineering interest for soil" in summary["metrics_band_how"]
    assert abs(m["pga_ratio"] - 1.0) > 0.1 and summary["psa_outside_band"]["psa_ratio_min"] < 0.9
    warnings = summary["warnings"]
    assert any(w.startswith(f"PGA ratio {m['pga_ratio']:.2f}") for w in warnings)
    assert any(w.startswith("outside the scored band 2-200 Hz the PSA ratio") for w in warnings)
    assert any("simulation.png was not drawn" in w for w in warnings)
    for w in warnings:
        assert f"shaketable: warning: {w}" in res.stderr
    assert (out / "acceleration.png").stat().st_size > 0 and str(out / "acceleration.png") in summary["files"]
    assert str(out / "simulation.png") not in summary["files"]


BAND = "--psa-band-hz: the band must be two finite frequencies 0 <= LO < HI"


@pytest.mark.parametrize("args, words", [
    (["--psa-band-hz", "-5", "10"], f"{BAND} Hz, got -5 and 10"),
    (["--psa-band-hz", "nan", "10"], f"{BAND} Hz, got nan and 10"),
    (["--psa-band-hz", "10", "inf"], f"{BAND} Hz, got 10 and inf"),
    (["--psa-band-hz", "0", "0"], f"{BAND} Hz, got 0 and 0"),
    (["--time-scale", "1e200"], "time_scale must be a number from 0.001 to 1000 (a physical scale)"),
    (["--length-scale", "1e-320"], "length_scale must be a number from 0.001 to 1000 (a physical scale)"),
    (["--peak-mm", "1e-300"], "--peak-mm 1e-300 is 1.3e-302 times the record's peak displacement (76.7 mm): the "
                              "amplitude scale must be from 1e-09 to 1e+09"),  # 1e-303 m / 0.0767 m
    (["--amplitude-scale", "1e300"], "amplitude_scale must be a number from 1e-09 to 1e+09"),
    (["--amplitude-scale", "0"], "amplitude_scale must be a number from"),
    (["--peak-mm", "3", "--amplitude-scale", "0.5"], "give either --peak-mm or --amplitude-scale, not both"),
    (["--peak-mm", "-3"], "--peak-mm must be a positive number of mm"),
])
def test_nonphysical_scales_and_bands_are_one_line(tmp_path, args, words):
    res = _invoke(["synthetic", "--g", "10", *args], tmp_path)
    assert res.exit_code == 1, res.output
    assert f"shaketable: error: {words}" in res.output and "Traceback" not in res.output


def test_an_iteration_the_machine_cannot_play_says_so_and_the_scale_it_names_plays(tmp_path):
    """A near-fault pulse (prototype PGV 1.57 m/s) at 10 g needs 1.45 times the machine's no-load velocity: the
    corrections are limited to zero, and the warning names the limit and the amplitude scale that fits, which
    ``--amplitude-scale`` plays."""
    dt = 0.005
    t = dt * np.arange(int(12.0 / dt) + 1)
    record = tmp_path / "pulse.txt"
    np.savetxt(record, wavelet(t, d0=0.25, f0=1.0, tc=6.0, width=0.6)[2])
    source = [str(record), "--dt-s", str(dt), "--units", "m/s2", "--g", "10"]
    res = _invoke([*source, "--iterate", "2"], tmp_path / "iterated")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    limits = summary["iteration_limits"]
    assert limits["stalled"] and limits["steps"][-1] == 0.0
    assert limits["limited_by"][-1]["limit"] == "velocity" and limits["limited_by"][-1]["utilisation"] > 1.4
    assert limits["max_amplitude_scale"] == pytest.approx(summary["capacity"]["max_amplitude_scale"])
    (stall,) = [w for w in summary["warnings"] if "drive iteration could not move" in w]
    assert "velocity limit" in stall and "not a converged result" in stall
    scale = float(stall.rsplit("--amplitude-scale ", 1)[1].rstrip(")"))
    assert 0.99 * limits["max_amplitude_scale"] <= scale <= limits["max_amplitude_scale"]
    res = _invoke([*source, "--amplitude-scale", str(scale)], tmp_path / "scaled")
    assert res.exit_code == 0, res.output
    played = json.loads(res.stdout)
    assert played["reference"]["amplitude_scale"] == scale
    assert played["reference"]["peak_velocity_m_s"] == pytest.approx(
        scale * summary["reference"]["peak_velocity_m_s"], rel=1e-9)
    util = played["capacity"]["utilisation"]
    assert max(util[k] for k in ("stroke", "velocity", "flow", "force", "force_velocity", "current")) <= 1.0


def test_a_controller_named_with_mathtext_is_drawn_as_written(tmp_path):
    """A saved design renamed ``gpc$^$``: its name in the acceleration figure's title is no mathtext to parse."""
    design = CliRunner().invoke(main, ["design", "gpc-rst", "--g", "10", "--json"])
    assert design.exit_code == 0, design.output
    saved = json.loads(design.stdout)
    saved["name"] = "gpc$^$"
    path = tmp_path / "design.json"
    path.write_text(json.dumps(saved))
    res = _invoke(["synthetic", "--g", "10", "--peak-mm", "3", "--controller-file", str(path)], tmp_path / "out")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["controller"] == "gpc$^$" and not any("not drawn" in w for w in summary["warnings"])
    assert str(tmp_path / "out" / "acceleration.png") in summary["files"]
