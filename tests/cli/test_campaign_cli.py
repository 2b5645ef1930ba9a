"""``shaketable campaign``: the shipped example end to end (fewer draws), resume, and bad input as one line."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from shaketable.campaign.store import Store
from shaketable.campaign import executors
from shaketable.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "robustness.toml"


def test_the_shipped_example_end_to_end_then_resumed(tmp_path):
    out = tmp_path / "out"
    run = CliRunner().invoke(main, ["campaign", str(EXAMPLE), "--out", str(out), "--samples", "1", "--workers", "2"])
    assert run.exit_code == 0, run.output
    results = pd.read_parquet(out / "results.parquet")
    assert len(results) == 2 * 2 and set(results["controller"]) == {"three-variable", "gpc-rst"}
    assert set(results["g_level"]) == {5.0, 10.0} and results["status"].isin(["ok", "unstable", "error"]).all()
    assert {f"param.{k}" for k in ("actuator.bulk_modulus", "table.table_mass", "valve.friction_per_acceleration",
                                   "sensors.displacement_m")} <= set(results.columns)
    assert "campaign robustness: 4 runs (4 run now, 0 found done, 4 designs)" in run.output
    assert (out / "report.html").is_file() or "no HTML report" in run.output
    probability = pd.read_csv(out / "tables" / "probability.csv")
    assert len(probability) == 2 * 2 * 3 and probability["probability"].between(0, 1).all()

    again = CliRunner().invoke(main, ["campaign", str(EXAMPLE), "--out", str(out), "--samples", "1", "--workers", "1",
                                      "--resume", "--json"])
    assert again.exit_code == 0, again.output
    summary = json.loads(again.stdout)
    assert (summary["runs"], summary["ran"], summary["reused"], summary["designs"]) == (4, 0, 4, 0)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), results)

    refused = CliRunner().invoke(main, ["campaign", str(EXAMPLE), "--out", str(out), "--samples", "1"])
    assert refused.exit_code == 1 and "pass --resume to finish it" in refused.stderr


def test_a_bad_spec_is_one_line_on_stderr(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text("[campaign]\nsamples = -1\n")
    run = CliRunner().invoke(main, ["campaign", str(spec), "--out", str(tmp_path / "out")])
    assert run.exit_code == 1
    assert run.stderr == f"shaketable: error: {spec}: campaign.samples: must be a whole number >= 1, got -1\n"


def test_interrupted_half_way_then_resumed_finishes_only_the_rest_with_the_same_results(tmp_path):
    from campaign_helper import SPEC, run_small

    # 96 runs in halving chunks (48, 24, 12, ...): after the first chunk, half the runs are left, so that Ctrl-C lands
    # half way on a loaded machine too (with 16, then 48 runs, the rest finished before this poll saw the first chunk
    # in full runs of the suite)
    text = SPEC.replace("samples = 6", "samples = 96")
    spec = tmp_path / "small.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "shaketable", "campaign", str(spec), "--out", str(out), "--workers", "1"]
    # its own process group, which Ctrl-C at a terminal signals whole (the command and its cluster's workers)
    # A SIGINT this process ignores would be the child's too, whatever it asks for: Ctrl-C would then do nothing.
    inherited = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, inherited)
    deadline = time.monotonic() + 300
    store = Store(out)
    while not store.chunk_files() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert first.poll() is None, first.communicate()
    seen = len(store.finished())
    os.killpg(first.pid, signal.SIGINT)  # Ctrl-C, half way (the spec keeps histories: while one is written)
    _, stderr = first.communicate(timeout=120)
    done = len(store.finished())
    assert first.returncode == 130 and 1 <= done < 96 and not (out / "results.parquet").exists(), (
        first.returncode, seen, done, inherited, stderr)
    # issue 22: one line, no traceback of the command nor of its workers (a first run's notices of its compiling aside)
    stderr = "".join(line for line in stderr.splitlines(True) if not line.startswith("shaketable: compiling "))
    assert stderr == (f"shaketable: interrupted: the runs finished are kept in {out}; finish them with "
                      f"'shaketable campaign {spec} --out {out} --resume'\n"), stderr

    resumed = subprocess.run([*command, "--resume", "--json"], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads(resumed.stdout)
    assert (summary["runs"], summary["ran"], summary["reused"]) == (96, 96 - done, done)
    whole = run_small(tmp_path, "whole", text, workers=2)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), whole.results)


@pytest.mark.parametrize("text, message", [
    ('[campaign]\n[records]\nfiles = ["missing.AT2"]\n', r"records: missing\.AT2: "),
    ('[campaign]\nparameters_file = "missing.toml"\n', r"campaign\.parameters_file: "),
    ("[campaign]\ndither = 500\n", r"campaign\.dither: 500 mA is beyond the valve's current limit"),
])
def test_every_input_is_checked_before_the_cluster_starts(tmp_path, monkeypatch, text, message):
    """Issue 22: some mistakes were found only after the Dask cluster had started."""
    opened = []

    def cluster(*args, **kwargs):
        opened.append(args)
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(executors, "dask_executor", cluster)  # imported by the command when it runs
    spec = tmp_path / "c.toml"
    spec.write_text(text)
    run = CliRunner().invoke(main, ["campaign", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    assert run.exit_code == 1 and not opened, run.output
    assert re.match(rf"shaketable: error: {re.escape(str(spec))}: {message}", run.stderr), run.stderr
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.output
