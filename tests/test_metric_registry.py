"""The metric catalogue: a metric registered from here is computed, shown and kept by every output (issue 23)."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from shaketable.campaign import SpecError, parse_campaign_spec, run_campaign
from shaketable.cli import main
from shaketable.errors import ParameterError
from shaketable.metrics import (METRICS, VIEWS, MetricSpec, metric_names, reference_target, register_metric,
                                score_run)
from shaketable.motion import prepare_reference, process, synthetic_record
from shaketable.params import default_parameters
from shaketable.report import markdown_iterated, markdown_table
from shaketable.simulate import SimulationResult
from shaketable.study import StudySettings, paper_cases, run_case


def peak_table_velocity(target, result) -> float:
    """Largest table speed of the run, m/s (a metric the package does not have)."""
    return float(np.max(np.abs(result.velocity_m_s)))


PEAK_VELOCITY = MetricSpec("peak_table_velocity_m_s", "peak table velocity", "m/s", "{:.4g}", better=None,
                           shown_unit="mm/s", shown_scale=1e3, views=frozenset({"study", "simulate"}),
                           compute=peak_table_velocity)


@pytest.fixture(scope="module")
def registered():
    register_metric(PEAK_VELOCITY)
    yield PEAK_VELOCITY
    del METRICS[PEAK_VELOCITY.name]


def test_a_registered_metric_is_in_simulate_json_and_printed(registered, tmp_path):
    args = ["simulate", "synthetic", "--g", "20", "--controller", "gpc-rst", "--no-friction"]
    res = CliRunner().invoke(main, [*args, "--json", "--out", str(tmp_path / "json")])
    assert res.exit_code == 0, res.output
    value = json.loads(res.stdout)["metrics"][registered.name]
    run = pd.read_csv(tmp_path / "json" / "simulation.csv")
    assert value == pytest.approx(np.max(np.abs(run["velocity_m_s"])), rel=1e-8)  # the CSV's 9 digits
    printed = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "text")])
    assert printed.exit_code == 0, printed.output
    assert f"  {registered.name:16s} {value:.4g}" in printed.stdout.splitlines()


def test_a_registered_metric_is_a_campaign_column_and_criterion(registered, tmp_path):
    spec = parse_campaign_spec(f"""
[campaign]
name = "velocity"
samples = 1
g_levels = [20]
histories = ["velocity_m_s"]
[records]
synthetic_seeds = [3]
synthetic_duration_s = 2.0
[controllers.gpc-rst]
[[criteria]]
metric = "{registered.name}"
op = "<="
threshold = 1.0
""", "velocity.toml")
    assert registered.name in spec.metrics  # every metric by default, the registered one included
    with ThreadPoolExecutor(1) as pool:
        result = run_campaign(spec, tmp_path / "velocity", executor=pool, workers=1)
    folder = result.files[0].parent
    stored = pd.read_parquet(folder / "results.parquet")
    run_id = stored["run_id"].iloc[0]
    with np.load(folder / "histories" / f"{run_id}.npz") as h:
        assert stored[registered.name].iloc[0] == np.max(np.abs(h["velocity_m_s"]))
    assert set(result.tables["probability"]["metric"]) == {registered.name}


def test_a_registered_metric_is_in_the_study_s_rows_and_tables(registered):
    settings = StudySettings(synthetic_duration_s=4.0)
    motion = process(synthetic_record(seed=2, duration_s=4.0))
    case = next(c for c in paper_cases() if c.table == "table2" and c.controller == "gpc-rst")
    row, res = run_case(case, default_parameters(), motion, settings)
    assert row[registered.name] == np.max(np.abs(res.velocity_m_s))
    md = markdown_table("table2", [row])
    header = next(line for line in md.splitlines() if line.startswith("| Case |"))
    assert "| peak table velocity (mm/s) |" in header
    cells = next(line for line in md.splitlines() if line.startswith(f"| {case.column} |")).split(" | ")
    position = header.split(" | ").index("peak table velocity (mm/s)")
    assert cells[position] == f"{row[registered.name] * 1e3:.4g}"


def test_score_run_gives_every_metric_of_the_catalogue_in_its_order():
    ref = prepare_reference(process(synthetic_record(seed=1, duration_s=2.0)), g_level=20.0, sample_time_s=2e-4)
    zeros = np.zeros_like(ref.time_s)  # a run that tracks exactly: the reference itself, with no command
    perfect = SimulationResult(ref.time_s, ref.displacement_m, ref.displacement_m, ref.velocity_m_s,
                               ref.acceleration_m_s2, zeros, zeros, zeros, zeros, 0.0, False, 0.0, 0.0)
    scores = score_run(reference_target(ref), perfect)
    assert list(scores) == list(metric_names())
    assert scores["nrmse"] == 0.0 and scores["acc_nrmse"] == 0.0 and scores["psa_within_10pct"] == 1.0
    some = score_run(reference_target(ref), perfect, ["psa_ratio_min"])
    assert "psa_ratio_min" in some and "index_eq17" not in some  # a costly metric not asked for is not computed
    with pytest.raises(ParameterError, match="unknown metric 'psa'"):
        score_run(reference_target(ref), perfect, ["psa"])


@pytest.mark.parametrize("name", list(METRICS))
def test_every_metric_of_the_catalogue_is_shown_and_named_with_its_unit(name):
    spec = METRICS[name]
    assert set(spec.views) <= set(VIEWS) and spec.better in ("lower", "higher", "one", None)
    assert spec.show(None) == "n/a" and spec.show(0.5)
    assert spec.unit == "" or spec.shown_unit, "a dimensional metric says its unit in the tables"


def test_the_iterated_table_reads_the_catalogue():
    row = {"record_label": "r", "g_level": 20.0, "bench": "realistic", "controller": "gpc-rst", "iteration": 0,
           **dict.fromkeys(metric_names("iterated"), 0.5)}
    md = markdown_iterated({"iterated": [row], "settings": {"iterations": 1}})
    assert all(METRICS[n].heading in md for n in metric_names("iterated"))


@pytest.mark.parametrize("spec, message", [
    (MetricSpec("nrmse", "again", compute=peak_table_velocity), "already registered"),
    (MetricSpec("x_m", "x", "m", source="displacement"), "its own compute"),
    (MetricSpec("x_m", "x", "m"), "its own compute"),
    (MetricSpec("x_m", "x", "m", views=frozenset({"paper"}), compute=peak_table_velocity), "unknown view 'paper'"),
    (MetricSpec("x_m", "x", "m", views=frozenset({"iterated"}), compute=peak_table_velocity), "built-in scores"),
    (MetricSpec("x_m", "x", "m", better="up", compute=peak_table_velocity), "better must be"),
    (MetricSpec("x_m", "x", "m", format="{:.3q}", compute=peak_table_velocity), "cannot show a number"),
])
def test_a_bad_registration_is_refused_and_leaves_the_catalogue_alone(spec, message):
    before = dict(METRICS)
    with pytest.raises(ParameterError, match=message):
        register_metric(spec)
    assert METRICS == before


@pytest.mark.parametrize("metric, op", [("nrmse", "<="), ("psa_within_10pct", ">=")])
def test_a_criterion_without_op_takes_the_way_its_metric_is_better(metric, op):
    spec = parse_campaign_spec(f'[campaign]\n[[criteria]]\nmetric = "{metric}"\nthreshold = 0.5\n', "c.toml")
    assert spec.criteria[0]["op"] == op and spec.criteria[0]["label"] == f"{metric} {op} 0.5"


def test_a_criterion_without_op_on_a_metric_best_at_one_is_refused():
    with pytest.raises(SpecError, match=r"c.toml: criteria\[0\].op: give one .*pga_ratio"):
        parse_campaign_spec('[campaign]\n[[criteria]]\nmetric = "pga_ratio"\nthreshold = 0.9\n', "c.toml")
