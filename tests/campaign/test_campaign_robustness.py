"""Robustness tables against an independent computation: numpy counts, argmin/argmax, scipy.stats.spearmanr."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from shaketable.campaign import robustness_tables

CRITERIA = [{"metric": "psa_within_10pct", "op": ">=", "threshold": 0.8, "label": "psa"},
            {"metric": "nrmse", "op": "<=", "threshold": 0.1, "label": "nrmse"}]


@pytest.fixture(scope="module")
def runs():
    rng = np.random.default_rng(4)
    n = 60
    rows = []
    for controller in ("a", "b"):
        for g in (10.0, 20.0):
            e = rng.uniform(4e8, 8e8, n)
            m = rng.normal(15.0, 2.0, n)
            nrmse = 1e-10 * e * (1.0 if controller == "a" else 0.5) + rng.normal(0, 0.002, n) - 0.02 + 0.002 * g
            psa = np.clip(1.0 - 0.02 * (m - 15.0) ** 2 + rng.normal(0, 0.05, n), 0, 1)
            status = np.where(rng.uniform(size=n) < 0.1, "unstable", "ok")
            status[:2] = "error"
            nrmse[status == "error"] = np.nan
            psa[status == "error"] = np.nan
            rows.append(pd.DataFrame({"run_id": [f"{controller}{g:g}-{i}" for i in range(n)], "controller": controller,
                                      "g_level": g, "record": "r", "bench": "ideal", "status": status,
                                      "message": np.where(status == "ok", "", "why " + status), "param.e": e,
                                      "param.m": m, "param.fixed": 1.0, "nrmse": nrmse, "psa_within_10pct": psa}))
    return pd.concat(rows, ignore_index=True)


def test_probability_counts_every_run_made(runs):
    table = robustness_tables(runs, CRITERIA, ["nrmse", "psa_within_10pct"])["probability"]
    assert len(table) == 2 * 2 * 2
    for _, row in table.iterrows():
        group = runs[(runs["controller"] == row["controller"]) & (runs["g_level"] == row["g_level"])]
        values = group[row["metric"]].to_numpy()
        ok = group["status"].to_numpy() == "ok"
        met = ok & (values >= 0.8 if row["op"] == ">=" else values <= 0.1)
        assert (row["runs"], row["met"]) == (len(group), met.sum())
        assert row["probability"] == pytest.approx(met.sum() / len(group))


def test_worst_case_is_the_worst_finished_run_with_its_parameters(runs):
    table = robustness_tables(runs, CRITERIA, ["nrmse"])["worst_case"]
    for _, row in table.iterrows():
        group = runs[(runs["controller"] == row["controller"]) & (runs["g_level"] == row["g_level"])
                     & (runs["status"] == "ok")]
        values = group[row["metric"]].to_numpy()
        k = np.argmin(values) if row["metric"] == "psa_within_10pct" else np.argmax(values)
        assert row["worst"] == values[k] and row["run_id"] == group["run_id"].iloc[k]
        assert row["param.e"] == group["param.e"].iloc[k] and row["param.m"] == group["param.m"].iloc[k]
        assert "param.fixed" not in row  # a parameter that does not vary is not one of the worst case's


def test_sensitivity_is_spearman_over_finished_runs(runs):
    table = robustness_tables(runs, CRITERIA, ["nrmse", "psa_within_10pct"])["sensitivity"]
    assert list(table.columns[:5]) == ["controller", "g_level", "bench", "metric", "parameter"]
    assert set(table["parameter"]) == {"e", "m"}
    for _, row in table.iterrows():
        group = runs[(runs["controller"] == row["controller"]) & (runs["g_level"] == row["g_level"])
                     & (runs["status"] == "ok")]
        expected = stats.spearmanr(group[f"param.{row['parameter']}"], group[row["metric"]]).statistic
        assert row["spearman"] == pytest.approx(expected, abs=1e-12)
    strong = table[(table["metric"] == "nrmse") & (table["parameter"] == "e")]["spearman"]
    assert np.all(strong > 0.7)  # the metric built to follow e does


def test_instabilities_count_each_status(runs):
    table = robustness_tables(runs, CRITERIA, ["nrmse"])["instabilities"]
    for _, row in table.iterrows():
        group = runs[(runs["controller"] == row["controller"]) & (runs["g_level"] == row["g_level"])]
        counts = group["status"].value_counts()
        assert (row["runs"], row["ok"], row["unstable"], row["error"]) == (
            len(group), counts.get("ok", 0), counts.get("unstable", 0), counts.get("error", 0))
        assert row["first_error"] == "why error" and row["first_unstable"] in ("", "why unstable")
