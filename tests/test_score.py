"""``shaketable score`` and :func:`shaketable.score_shake`: a simulated run, recorded from an arbitrary offset with
sensor noise, is aligned to a fraction of a sample and gets the metrics ``simulate --json`` gave it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

import shaketable
from shaketable.cli import main
from shaketable.errors import LabDataError, ParameterError
from shaketable.labdata import LabRun, read_lab_file, write_lab_file
from shaketable.motion import prepare_reference, process, synthetic_record
from shaketable.score import correlation_lag, score_shake, shifted

G = 20
#: The metrics a recording determines as simulate's run does (the displacement-side spectral ratios and the peak
#: error are the displacement sensor's noise, twice differentiated or at its largest draw: see the warning).
ROBUST = ("index_eq17", "nrmse", "rms_error_m", "peak_reference_m", "peak_output_m", "delay_s", "acc_nrmse",
          "pga_ratio", "psa_ratio_min", "psa_ratio_max", "psa_within_10pct", "command_rms_a", "command_tv_a",
          "command_slew_a_s", "psa_band_lo_hz", "psa_band_hi_hz", "band_lo_hz", "band_hi_hz")
SHIFT_INVARIANT = ("pga_ratio", "psa_ratio_min", "psa_ratio_max", "psa_within_10pct", "peak_reference_m")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """simulate --json on the realistic bench (noisy sensors, one sample of delay): its metrics and its CSV."""
    out = tmp_path_factory.mktemp("sim")
    res = CliRunner().invoke(main, ["simulate", "synthetic", "--g", str(G), "--bench", "realistic", "--out", str(out),
                                    "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    return summary, read_lab_file(out / "simulation.csv"), summary["sensors"]


def _reference(dt_s):
    return prepare_reference(process(synthetic_record(0)), g_level=G, sample_time_s=dt_s)


def _recorded(run: LabRun, shift_s: float, noise: dict, rng, channels, t0_s=0.0, tail_s=0.2) -> LabRun:
    """``run`` as a lab records it: from ``shift_s`` before its start (at rest), a fractional sample shift included,
    to ``tail_s`` after its end, with the sensors' noise."""
    lag = shift_s / run.dt_s
    whole = int(np.ceil(lag))
    out = {}
    for name in channels:
        x = run.channel(name)
        padded = np.concatenate([np.full(whole, x[0]), x, np.full(int(tail_s / run.dt_s), x[-1])])
        out[name] = shifted(padded, run.dt_s, whole - lag, padded.size) + rng.normal(0, noise.get(name, 0.0),
                                                                                      padded.size)
    return LabRun("lab", run.dt_s, out, t0_s=t0_s)


def _close(got, want, keys, rel=0.01):
    off = {k: (got[k], want[k]) for k in keys if not got[k] == pytest.approx(want[k], rel=rel)}
    assert not off, off


def test_a_shifted_noisy_run_is_aligned_within_a_sample_and_scores_as_simulate(simulated, tmp_path):
    summary, run, noise = simulated
    ref = _reference(run.dt_s)
    rng = np.random.default_rng(2024)
    for shift in rng.uniform(0.1, 1.0, 4):
        t0 = float(rng.uniform(-5.0, 5.0))
        lab = _recorded(run, shift, noise, rng, ("reference_m", "displacement_m", "acceleration_m_s2", "command_a",
                                                 "current_a"), t0_s=t0)
        back = read_lab_file(write_lab_file(tmp_path / "lab.csv", lab))  # through the file a lab would give
        score = score_shake(ref, back)
        assert score.aligned_on == "reference"
        assert abs(score.alignment_shift_s - (t0 + shift)) < 0.05 * run.dt_s  # a twentieth of a sample
        _close(score.metrics, summary["metrics"], ROBUST)
        assert score.metrics["saturated_fraction"] is None  # what a recording cannot tell is not made up
        assert list(score.metrics) == list(summary["metrics"])


def test_without_the_reference_the_alignment_takes_the_tables_lag_and_says_so(simulated):
    summary, run, noise = simulated
    ref = _reference(run.dt_s)
    own_lag = correlation_lag(ref.acceleration_m_s2, run.channel("acceleration_m_s2"), run.dt_s)
    assert own_lag > 1.0  # the table's acceleration lags its target by several samples
    rng = np.random.default_rng(7)
    for shift in rng.uniform(0.1, 1.0, 3):
        score = score_shake(ref, _recorded(run, shift, noise, rng, ("displacement_m", "acceleration_m_s2")))
        assert score.aligned_on == "acceleration"
        assert abs(score.alignment_shift_s / run.dt_s - (shift / run.dt_s + own_lag)) < 1.0
        _close(score.metrics, summary["metrics"], SHIFT_INVARIANT)
        assert any("lag behind the target is taken away" in w for w in score.warnings)
        assert score.metrics["command_rms_a"] is None
    acc_only = score_shake(ref, _recorded(run, 0.3, noise, rng, ("acceleration_m_s2",)))
    _close(acc_only.metrics, summary["metrics"], SHIFT_INVARIANT[:-1])
    assert acc_only.metrics["nrmse"] is None and any("only the acceleration scores" in w for w in acc_only.warnings)


def test_cli_scores_a_record_target_and_a_target_file_alike(simulated, tmp_path):
    summary, run, noise = simulated
    lab = _recorded(run, 0.42, noise, np.random.default_rng(1), ("reference_m", "displacement_m",
                                                                 "acceleration_m_s2"))
    response = write_lab_file(tmp_path / "lab.npz", lab)
    runner = CliRunner()
    res = runner.invoke(main, ["score", "synthetic", str(response), "--g", str(G), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert set(out) >= {"alignment_shift_s", "metrics", "metrics_band_hz", "warnings"} and "files" not in out
    assert out["alignment_shift_s"] == pytest.approx(0.42, abs=0.05 * run.dt_s)
    _close(out["metrics"], summary["metrics"], ("nrmse", "acc_nrmse", "psa_ratio_min", "psa_ratio_max", "pga_ratio"))
    assert out["metrics_band_hz"] == summary["metrics_band_hz"]
    ref = _reference(run.dt_s)  # the model-scale target as a file: the same scores over the same band
    target = write_lab_file(tmp_path / "target.csv", LabRun("target", ref.dt_s, {
        "displacement_m": ref.displacement_m, "acceleration_m_s2": ref.acceleration_m_s2}))
    res = runner.invoke(main, ["score", str(target), str(response), "--g", str(G), "--json", "--out",
                               str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    from_file = json.loads(res.stdout)
    _close(from_file["metrics"], out["metrics"], ("nrmse", "delay_s", "acc_nrmse", "psa_ratio_min", "psa_ratio_max",
                                                  "psa_within_10pct", "pga_ratio"), rel=1e-6)
    assert from_file["metrics_band_hz"] == pytest.approx(out["metrics_band_hz"])
    assert {p.rsplit("/", 1)[1] for p in from_file["files"]} == {"aligned.csv", "acceleration.png"}
    aligned = read_lab_file(tmp_path / "out" / "aligned.csv")
    assert aligned.npts == ref.npts and "desired_acceleration_m_s2" in aligned


@pytest.mark.parametrize("args, match", [
    (["--g", str(G)], r"sampled every 0\.0004 s, the target every 0\.0002 s"),
    ([], r"a target file has no record to take the scored band from"),
])
def test_cli_refuses_in_one_line(tmp_path, args, match):
    t = np.arange(400) * 2e-4
    write_lab_file(tmp_path / "target.csv", LabRun("t", 2e-4, {"displacement_m": np.sin(40 * t)}))
    write_lab_file(tmp_path / "lab.csv", LabRun("r", 4e-4 if args else 2e-4, {"displacement_m": np.sin(40 * t)}))
    res = CliRunner().invoke(main, ["score", str(tmp_path / "target.csv"), str(tmp_path / "lab.csv"), *args])
    assert res.exit_code == 1
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("shaketable: error: ")
    assert __import__("re").search(match, res.stderr), res.stderr


def test_api_errors_name_what_is_missing():
    t = np.arange(400) * 2e-4
    ref = _reference(2e-4)
    with pytest.raises(LabDataError, match="lab: no column 'acceleration_m_s2'"):
        score_shake(ref, LabRun("lab", 2e-4, {"current_a": np.sin(40 * t)}))
    with pytest.raises(ParameterError, match="align_on: must be one of reference, acceleration, displacement"):
        score_shake(ref, LabRun("lab", 2e-4, {"displacement_m": np.sin(40 * t)}), align_on="pressure")
    assert shaketable.score_shake is score_shake
