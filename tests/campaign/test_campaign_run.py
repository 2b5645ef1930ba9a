"""Running campaigns: one row per run, results independent of workers and chunking, resume, failures kept as rows."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pandas as pd
import pytest

from campaign_helper import SPEC, run_small
from shaketable.campaign import SpecError, parse_campaign_spec, run_campaign
from shaketable.campaign.sampling import draw
from shaketable.campaign.store import Store
from shaketable.campaign.run import load_motions, references

@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    """The small campaign, uninterrupted, one run per chunk."""
    return run_small(tmp_path_factory.mktemp("campaign"), "one", chunk_size=1)


def test_one_row_per_run_with_case_keys_drawn_values_and_metrics(reference_run):
    res = reference_run.results
    spec = parse_campaign_spec(SPEC, "small.toml")
    assert len(res) == 6 and res["run_id"].is_unique and list(res["sample"]) == list(range(6))
    assert set(res["controller"]) == {"gpc-rst"} and set(res["g_level"]) == {20.0}
    assert set(res["record"]) == {"synthetic-3"} and set(res["bench"]) == {"ideal"} and set(res["status"]) == {"ok"}
    for i, row in res.iterrows():
        drawn = draw(spec.distributions, spec.seed, i)
        assert row["param.actuator.bulk_modulus"] == drawn["actuator.bulk_modulus"]
        assert row["param.sensors.displacement_m"] == drawn["sensors.displacement_m"]
    assert np.all(np.isfinite(res[list(spec.metrics)].to_numpy(dtype=float)))
    assert res["nrmse"].nunique() == 6  # each draw is its own machine
    motion = load_motions(spec)["synthetic-3"]  # what each run simulated: the reference's duration at 20 g
    duration = references(spec, {"synthetic-3": motion})[("synthetic-3", 20.0)].time_s[-1]
    assert np.allclose(res["simulated_time_s"], duration) and set(res["substeps"]) <= set(range(1, 201))
    assert reference_run.ran == 6 and reference_run.reused == 0 and reference_run.designs == 1
    timing = reference_run.timing
    assert np.all(timing["run_s"] >= timing["kernel_s"] + timing["metrics_s"]) and np.all(timing["kernel_s"] > 0)
    # CPU times of the worker's thread (issue 27: what sharing the cores costs a run, apart from waiting): the
    # compiled loop's within the run's, the run's no more than its wall time (a millisecond of clock granularity)
    assert np.all(timing["kernel_cpu_s"] > 0) and np.all(timing["cpu_s"] >= timing["kernel_cpu_s"])
    assert np.all(timing["cpu_s"] <= timing["run_s"] + 1e-3)


def test_files_results_histories_and_tables(reference_run):
    folder = reference_run.files[0].parent
    assert pd.read_parquet(folder / "results.parquet").equals(reference_run.results)
    assert len(pd.read_csv(folder / "results.csv")) == 6
    for name in ("probability", "worst_case", "sensitivity", "instabilities"):
        assert (folder / "tables" / f"{name}.csv").is_file()
    for run_id in reference_run.results["run_id"]:
        with np.load(folder / "histories" / f"{run_id}.npz") as h:
            assert set(h.files) == {"displacement_m", "desired_m"}
            rms = np.sqrt(np.mean((h["displacement_m"] - h["desired_m"]) ** 2) / np.mean(h["desired_m"] ** 2))
            nrmse = reference_run.results.set_index("run_id").loc[run_id, "nrmse"]
            assert rms == pytest.approx(nrmse, rel=1e-9)


def test_results_do_not_depend_on_workers_or_chunking(reference_run, tmp_path):
    other = run_small(tmp_path, "two", workers=2, chunk_size=4)
    pd.testing.assert_frame_equal(other.results, reference_run.results)


def test_resume_after_an_interruption_does_only_the_missing_runs_and_gives_the_same_results(reference_run, tmp_path):
    class Interrupted(Exception):
        pass

    def stop(done, total):
        if done >= 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        run_small(tmp_path, "cut", chunk_size=2, progress=stop)
    saved = len(Store(tmp_path / "cut").chunk_files())
    assert 1 <= saved < 3 and not (tmp_path / "cut" / "results.parquet").exists()
    with pytest.raises(SpecError, match="holds runs of a campaign already; pass --resume"):
        run_small(tmp_path, "cut")
    resumed = run_small(tmp_path, "cut", chunk_size=2, resume=True)
    assert resumed.ran == 6 - 2 * saved and resumed.reused == 2 * saved
    pd.testing.assert_frame_equal(resumed.results, reference_run.results)
    again = run_small(tmp_path, "cut", resume=True)
    assert again.ran == 0 and again.designs == 0
    pd.testing.assert_frame_equal(again.results, reference_run.results)


def test_more_samples_keep_the_first_runs(reference_run, tmp_path):
    more = run_small(tmp_path, "more", SPEC.replace("samples = 6", "samples = 8"))
    pd.testing.assert_frame_equal(more.results.iloc[:6], reference_run.results)


def test_unstable_and_failed_runs_are_rows_counted_never_hidden(tmp_path):
    text = SPEC.replace('[parameters."sensors.displacement_m"]\ndist = "uniform"\nlow = 0\nhigh = 5\nunit = "mm"', """
[parameters."sensors.delay_samples"]
dist = "list"
values = [0, 30]

[parameters."table.table_mass"]
dist = "normal"
mean = 2
std = 5
unit = "kg"
""")
    spec = parse_campaign_spec(text, "small.toml")
    drawn = [draw(spec.distributions, spec.seed, i) for i in range(spec.samples)]
    res = run_small(tmp_path, "bad", text)
    rows = res.results
    bad_mass = [d["table.table_mass"] < 0.1 for d in drawn]
    assert list(rows["status"] == "error") == bad_mass and any(bad_mass)
    assert all("table.table_mass" in m for m in rows.loc[rows["status"] == "error", "message"])
    assert np.all(np.isnan(rows.loc[rows["status"] == "error", "nrmse"]))
    unstable = rows["status"] == "unstable"
    assert unstable.any() and set(rows.loc[unstable, "param.sensors.delay_samples"]) == {30.0}
    assert all("ran away" in m or "diverged" in m for m in rows.loc[unstable, "message"])
    counts = res.tables["instabilities"].iloc[0]
    assert (counts["runs"], counts["ok"], counts["unstable"], counts["error"]) == (
        6, int((rows["status"] == "ok").sum()), int(unstable.sum()), sum(bad_mass))
    prob = res.tables["probability"].iloc[0]
    assert prob["runs"] == 6 and prob["met"] <= (rows["status"] == "ok").sum()


def test_designs_are_made_once_per_distinct_design_model(tmp_path):
    text = SPEC.replace('dist = "uniform"\nlow = 60000\nhigh = 120000\nunit = "psi"',
                        'dist = "list"\nvalues = [80000, 100000]\nunit = "psi"\ndesign = true')
    res = run_small(tmp_path, "designs", text)
    assert res.designs == 2 and res.results["param.actuator.bulk_modulus"].nunique() == 2


def test_report_spectra_replay_the_worst_and_median_runs(reference_run, tmp_path):
    res = run_small(tmp_path, "spectra", chunk_size=3, spectra=True)
    assert [s["label"].split(": ")[1].split()[0] for s in res.spectra] == ["worst", "median"]
    rows = res.results.set_index("run_id")
    worst, median = (rows.loc[s["run_id"], "nrmse"] for s in res.spectra)
    assert worst == rows["nrmse"].max() and rows["nrmse"].min() <= median <= worst  # the criterion is nrmse <= 0.75
    for s in res.spectra:
        assert s["period_s"].shape == s["target"].shape == s["achieved"].shape and np.all(s["target"] > 0)
        within = np.mean(np.abs(s["achieved"] / s["target"] - 1.0) <= 0.1)
        assert within == rows.loc[s["run_id"], "psa_within_10pct"]  # the run played again is the run scored
    pd.testing.assert_frame_equal(res.results, reference_run.results)


def test_a_design_model_made_impossible_by_its_draw_fails_its_runs_only(tmp_path):
    text = SPEC.replace('[parameters."sensors.displacement_m"]\ndist = "uniform"\nlow = 0\nhigh = 5\nunit = "mm"', """
[parameters."table.table_mass"]
dist = "normal"
mean = 2
std = 5
unit = "kg"
design = true
""")
    res = run_small(tmp_path, "design", text)
    rows = res.results
    bad = rows["param.table.table_mass"] < 0.1
    assert bad.any() and (~bad).any()
    assert set(rows.loc[bad, "status"]) == {"error"} and set(rows.loc[~bad, "status"]) == {"ok"}
    assert all(m.startswith("design model of gpc-rst at 20 g:") and "table.table_mass" in m
               for m in rows.loc[bad, "message"])


def test_a_saved_chunk_reads_back_as_its_rows_failures_and_timings_included(tmp_path):
    rows = [{"run_id": "a", "sample": 0, "g_level": 20.0, "status": "ok", "message": "", "nrmse": 0.25,
             "param.actuator.bulk_modulus": 6.9e8},
            {"run_id": "b", "sample": 1, "g_level": 20.0, "status": "error", "message": "design of lqg-ltr: singular",
             "nrmse": np.nan, "param.actuator.bulk_modulus": 4.1e8}]
    timings = [{"kernel_s": 0.01, "metrics_s": 0.002, "run_s": 0.02, "kernel_cpu_s": 0.009, "cpu_s": 0.018},
               {"kernel_s": 0.0, "metrics_s": 0.0, "run_s": 0.001, "kernel_cpu_s": 0.0, "cpu_s": 0.001}]
    store = Store(tmp_path)
    store.write_chunk([{"row": r, "histories": None, **t} for r, t in zip(rows, timings)])
    expected = pd.DataFrame([{**r, **t} for r, t in zip(rows, timings)])
    pd.testing.assert_frame_equal(store.finished(), expected)


def test_a_chunk_saved_before_the_cpu_timings_reads_back_with_them_missing(tmp_path):
    """A folder resumed from chunks saved before the runs' CPU was timed: their CPU columns are NaN, the rest kept."""
    store = Store(tmp_path)
    old = {"kernel_s": 0.01, "metrics_s": 0.002, "run_s": 0.02}
    store.write_chunk([{"row": {"run_id": "a", "sample": 0, "status": "ok", "message": "", "nrmse": 0.25},
                        "histories": None, **old, "kernel_cpu_s": 0.009, "cpu_s": 0.018}])
    table = pd.read_parquet(store.chunk_files()[0]).drop(columns=["kernel_cpu_s", "cpu_s"])
    table.to_parquet(store.chunk_files()[0], index=False)
    results, timing = store.collect(["a"])
    assert list(timing.columns) == ["run_id", "kernel_s", "metrics_s", "run_s", "kernel_cpu_s", "cpu_s"]
    assert timing.loc[0, ["kernel_s", "metrics_s", "run_s"]].tolist() == list(old.values())
    assert timing[["kernel_cpu_s", "cpu_s"]].isna().all(axis=None) and results.loc[0, "nrmse"] == 0.25


def test_default_chunks_shrink_towards_the_end_and_hold_every_run_once():
    from shaketable.campaign.run import _chunks

    runs = list(range(1000))
    chunks = _chunks(runs, None, 2)
    sizes = [len(c) for c in chunks]
    assert [r for c in chunks for r in c] == runs
    assert sizes[0] == 50 and sizes == sorted(sizes, reverse=True) and sizes[-1] <= 4
    # Each chunk costs the parent's CPU, taken from the workers' cores (issue 27): 200 runs on 2 workers in 14
    # chunks (a quarter of the runs left per worker made 23), the last ones still short.
    few = [len(c) for c in _chunks(runs[:200], None, 2)]
    assert len(few) == 14 and sum(few) == 200 and max(few[-4:]) <= 4, few
    assert [len(c) for c in _chunks(runs[:10], 3, 2)] == [3, 3, 3, 1]
    assert [len(c) for c in _chunks(runs[:8], None, 8)] == [1] * 8  # a small campaign keeps every worker busy
    with pytest.raises(SpecError, match="chunk_size: must be at least 1"):
        _chunks(runs, 0, 2)


def _no_cluster():
    raise AssertionError("a cluster was opened")


@pytest.mark.parametrize("reference, g_levels, message", [
    ("time_scale = 0.1", "[10]", r"reference: long\.txt at 10 g: 2\.473e\+06 samples at model scale .* more than the "
                                 r"2000000 a run may have"),
    ("time_scale = 0.2", "[1, 2, 3, 4, 5, 6, 7, 8, 9]",
     r"reference: long\.txt at 9 g: the references come to more than the 10000000 samples a campaign may hold"),
])
def test_references_too_long_are_refused_before_they_are_made(tmp_path, reference, g_levels, message):
    """Issue 22: a campaign's size is refused before its memory is taken (bounds: shaketable.campaign.spec)."""
    t = np.arange(1000) * 0.01  # s: 10 s of record, 49.5 s once padded and trimmed
    np.savetxt(tmp_path / "long.txt", 0.1 * np.sin(2 * np.pi * 2 * t) * np.sin(np.pi * t / 10))
    text = (f"[campaign]\ng_levels = {g_levels}\n[reference]\n{reference}\n"
            '[records]\nfiles = [{ path = "long.txt", units = "g", dt_s = 0.01 }]\n')
    spec = parse_campaign_spec(text, "c.toml", tmp_path)
    tracemalloc.start()
    try:
        with pytest.raises(SpecError, match=rf"^c\.toml: {message}"):
            run_campaign(spec, tmp_path / "out", cluster=_no_cluster)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 30e6  # bytes: the record read and trimmed, no reference of 8 bytes x millions of samples made


def test_a_record_source_with_nothing_to_read_is_refused_not_drawn_at_random():
    # a RecordSource built in Python without a file, a paper earthquake or a seed: once a fresh random
    # synthetic record (seed None), another on every call; now the spec's error
    import dataclasses

    from shaketable.campaign.spec import RecordSource

    spec = dataclasses.replace(parse_campaign_spec(SPEC, "small.toml"), records=(RecordSource("bare"),))
    with pytest.raises(SpecError, match=r"small.toml: records: bare: no file, paper earthquake or synthetic seed"):
        load_motions(spec)
