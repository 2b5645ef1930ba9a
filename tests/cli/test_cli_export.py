"""``shaketable export DESIGN.json --to c``, ``design NAME --export DIR`` and ``simulate --controller-c DIR``
(issue 26)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from shaketable.cli import main

sys.path.insert(0, str(Path(__file__).parent.parent / "codegen"))
from compiler_helper import compiler  # noqa: E402


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def gpc_export(tmp_path_factory):
    """gpc-rst at 20 g (the cheapest design, the shortest synthetic record) designed with --export: its folder."""
    compiler()
    out = tmp_path_factory.mktemp("gpc")
    res = _run("design", "gpc-rst", "--g", "20", "--export", out)
    assert res.exit_code == 0, res.output
    assert "samples: largest difference 0 of the peak command" in res.output
    return out


def test_design_export_writes_the_code_the_vectors_and_the_coefficients(gpc_export):
    names = {p.name for p in gpc_export.iterdir()}
    assert {"gpc_rst.h", "gpc_rst.c", "main.c", "golden.csv", "design.json", "export.json", "coefficients"} <= names
    manifest = json.loads((gpc_export / "export.json").read_text())
    assert manifest["precision"] == "double" and manifest["sample_time_s"] == 0.005
    # the auto dither at the controller's 200 Hz: 200 Hz does not fit, a square wave at its Nyquist frequency does
    assert manifest["dither"] == {"waveform": "square", "amplitude_a": pytest.approx(12.36e-3, rel=1e-3),
                                  "frequency_hz": 100.0}
    header = (gpc_export / "gpc_rst.h").read_text()
    for api in ("#define ST_N_MEASUREMENTS 1", "#define ST_N_REFERENCES 24", "void st_reset(st_state *s);",
                "double st_step(st_state *s, const double y[ST_N_MEASUREMENTS], const double r[ST_N_REFERENCES]);",
                "extern const double st_sample_time_s;"):
        assert api in header


def test_export_single_precision_from_the_saved_design(gpc_export, tmp_path):
    res = _run("export", gpc_export / "design.json", "--to", "c", "--out", tmp_path, "--precision", "single",
               "--dither-ma", "0", "--json")
    assert res.exit_code == 0, res.output
    manifest = json.loads(res.stdout)
    assert manifest["precision"] == "single" and manifest["dither"]["amplitude_a"] == 0.0
    assert manifest["check"].endswith("(tolerance 1e-05)")
    assert "typedef float st_real;" in (tmp_path / "gpc_rst.h").read_text()


def test_simulate_runs_the_compiled_code(gpc_export, tmp_path):
    """One CLI run on the compiled code (the metrics' equality with the Python controller's is checked by
    tests/codegen on the same loop, and on Mexico City below)."""
    res = _run("simulate", "synthetic", "--g", "20", "--bench", "realistic", "--json", "--controller-c", gpc_export,
               "--out", tmp_path)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["controller_c"].endswith("(gpc-rst, double)") and out["controller"] == "gpc-rst"
    assert 0.0 < out["metrics"]["nrmse"] < 1.0


@pytest.mark.skipif(not os.environ.get("SHAKETABLE_SLOW"), reason="four designs and eight runs of Mexico City: "
                    "set SHAKETABLE_SLOW")
@pytest.mark.parametrize("name", ["lqg-ltr", "gpc-rst", "three-variable", "feedback-linearisation"])
def test_mexico_city_at_10_g_on_the_compiled_code_scores_as_on_the_python_controller(name, tmp_path):
    """The issue's check: the closed loop run with --controller-c gives the Python controller's metrics to 1e-9
    (Mexico City, 10 g, realistic bench)."""
    from records_helper import real_records

    real_records()
    compiler()
    res = _run("design", name, "--g", "10", "--export", tmp_path / "c")
    assert res.exit_code == 0, res.output
    common = ["simulate", "mexico", "--g", "10", "--bench", "realistic", "--json"]
    c = _run(*common, "--controller-c", tmp_path / "c", "--out", tmp_path / "runc")
    py = _run(*common, "--controller-file", tmp_path / "c" / "design.json", "--out", tmp_path / "runpy")
    assert c.exit_code == 0 and py.exit_code == 0, c.output + py.output
    a, b = json.loads(c.stdout)["metrics"], json.loads(py.stdout)["metrics"]
    worst = max(abs(a[k] - v) / abs(v) for k, v in b.items() if isinstance(v, float) and v != 0.0)
    print(f"{name}: largest relative difference of a metric {worst:.3g}")
    assert worst <= 1e-9


def test_bad_uses_are_one_line_errors(gpc_export, tmp_path):
    res = _run("simulate", "synthetic", "--controller-c", gpc_export, "--controller-file", gpc_export / "design.json",
               "--out", tmp_path)
    assert res.exit_code == 1 and "not both" in res.output
    res = _run("simulate", "synthetic", "--controller-c", gpc_export, "--iterate", "1", "--out", tmp_path)
    assert res.exit_code == 1 and "plain loop" in res.output
    res = _run("simulate", "synthetic", "--controller-c", tmp_path, "--out", tmp_path / "x")
    assert res.exit_code == 1 and "design.json" in res.output
    (tmp_path / "notes.json").write_text("{}")
    res = _run("export", tmp_path / "notes.json", "--out", tmp_path / "e")
    assert res.exit_code == 1 and "missing key 'controller'" in res.output
    res = _run("export", gpc_export / "design.json", "--out", tmp_path / "e", "--dither-ma", "lots")
    assert res.exit_code == 1 and "--dither-ma" in res.output
    assert all("Traceback" not in r.output for r in [res])
