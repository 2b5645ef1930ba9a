"""The paper's study: its cases, its summary, its tables and verdicts."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from shaketable.machine import BENCHES
from shaketable.motion import PAPER_EARTHQUAKES, process, synthetic_record
from shaketable.params import default_parameters
from shaketable.metrics import control_effort
from shaketable.report import markdown_table, render_tables, verdicts, write_study
from shaketable.errors import SettingsError, ShaketableError
from shaketable.htmlreport import write_paper_report
from shaketable.study import (FIGURE_CASES, PAPER_INDEX, StudySettings, figure_histories, load_motions, paper_cases,
                              run_case, run_paper_study)
from shaketable.study.paper_data import PAPER_CONTROLLERS as CONTROLLERS

REQUIRED = ("controller", "record", "g_level", "time_scale", "friction", "dither", "index_eq17", "nrmse",
            "paper_index_eq17", "acc_nrmse", "psa_ratio_min", "psa_ratio_max", "psa_within_10pct", "pga_ratio",
            "simulated_time_s", "wall_time_s", "substeps")


def test_cases_cover_every_published_cell_once():
    cases = paper_cases()
    cells = {(c.table, c.column, c.controller) for c in cases}
    published = {(t, col, k) for t, cols in PAPER_INDEX.items() for col, ks in cols.items() for k in ks}
    assert cells == published and len(cases) == len(published) == 18
    for c in cases:
        assert c.paper_index_eq17 == PAPER_INDEX[c.table][c.column][c.controller]


def test_cases_follow_the_paper():
    by = {(c.table, c.column, c.controller): c for c in paper_cases()}
    # Table 2: no centrifugal acceleration, no compression.
    assert all(c.g_level == 0 and c.time_scale == 1 for c in by.values() if c.table == "table2")
    # Table 3: Mexico, no friction; w(t/20) at 20 g.
    t3 = by[("table3", "w(t/20) ap=20g", "lqg-ltr")]
    assert (t3.record, t3.g_level, t3.time_scale, t3.friction) == ("mexico", 20.0, 20.0, False)
    # Table 4: friction, dither in the last column, GPC's lambda divided by 10.
    t4 = by[("table4", "w(t/10) ap=10g +Dither", "gpc-rst")]
    assert (t4.friction, t4.dither, t4.time_scale) == (True, True, 10.0)
    assert dict(t4.settings_factors) == {"lam": 0.1, "lam_si": 0.1}
    assert by[("table4", "w(t/10) ap=10g", "lqg-ltr")].settings_factors == ()


def test_control_effort_of_a_sine():
    dt, f, amp = 1e-4, 5.0, 2e-3
    t = np.arange(0.0, 2.0 + dt / 2, dt)
    u = amp * np.sin(2 * np.pi * f * t)
    e = control_effort(u, dt)
    assert e["command_rms_a"] == pytest.approx(amp / np.sqrt(2), rel=1e-3)
    assert e["command_tv_a"] == pytest.approx(4 * amp * f * 2.0, rel=1e-3)  # 4 A per cycle
    assert e["command_slew_a_s"] == pytest.approx(4 * amp * f, rel=1e-3)


def test_dither_lowers_the_friction_error_at_10g():
    """Table 4's claim on our plant: dither against the valve friction improves tracking."""
    params = default_parameters()
    settings = StudySettings(synthetic_duration_s=8.0)
    motion = process(synthetic_record(seed=2, duration_s=8.0))
    case = next(c for c in paper_cases() if c.table == "table4" and c.controller == "lqg-ltr"
                and c.column == "w(t/10) ap=10g")
    dithered = next(c for c in paper_cases() if c.table == "table4" and c.controller == "lqg-ltr" and c.dither)
    plain, _ = run_case(case, params, motion, settings)
    with_dither, res = run_case(dithered, params, motion, settings)
    assert with_dither["nrmse"] < plain["nrmse"]
    assert with_dither["dither_amplitude_a"] > 0
    assert np.max(np.abs(res.reference_m)) == pytest.approx(settings.peak_displacement_m, rel=0.05)


@pytest.fixture(scope="module")
def synthetic_result():
    settings = StudySettings(synthetic_duration_s=6.0, controllers=CONTROLLERS)
    motions, notes = load_motions(None, None, settings)
    return run_paper_study(default_parameters(), motions, notes, settings=settings, jobs=2, envelopes=True)


@pytest.fixture(scope="module")
def synthetic_study(synthetic_result, tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    write_study(synthetic_result, out)
    return out, synthetic_result.summary, synthetic_result.histories


def test_the_report_s_envelopes_are_computed_in_the_study_s_pool(synthetic_result, monkeypatch):
    """The machine's envelope at each g-level of the paper's tables comes with the study's runs (issue 27): the
    report's figure draws them and computes none after the study."""
    import shaketable.figures.capacity as figures
    from shaketable.capacity import CURVE_FREQUENCIES_HZ

    result = synthetic_result
    rows = [r for t in PAPER_INDEX for r in result.summary[t]]
    assert set(result.envelopes) == {r["g_level"] for r in rows}
    assert all(curve.shape == CURVE_FREQUENCIES_HZ.shape and np.all(curve > 0)
               for curve in result.envelopes.values())

    def not_again(*_args, **_kwargs):
        raise AssertionError("the envelope was computed again")

    monkeypatch.setattr(figures, "sine_capacity_m_s2", not_again)
    fig = figures.study_envelope_figure(default_parameters(), rows, result.histories, result.envelopes)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == len(result.envelopes)


def test_the_report_s_spectra_are_computed_in_the_study_s_pool(synthetic_result, monkeypatch):
    """The PSA of each kept cell and its reference's demand as equivalent sines come with the study's runs (issue
    27: 2.3 s of the report's process after the study, 0.6 s of it loading the response spectrum's compiled code):
    the report's figures read them, the numbers a computation after the study finds, and compute none."""
    import shaketable.capacity as capacity
    import shaketable.figures.capacity as figures
    import shaketable.study.paper as paper

    result = synthetic_result
    assert result.spectra.keys() == result.histories.keys()
    rows = {(t, r["column"], r["controller"]): r for t in PAPER_INDEX for r in result.summary[t]}
    for key, h in result.histories.items():
        again = paper.cell_spectra(rows[key], h)
        assert again.keys() == result.spectra[key].keys() and "psa_target_m_s2" in again
        assert all(np.array_equal(again[name], result.spectra[key][name]) for name in again)

    def not_again(*_args, **_kwargs):
        raise AssertionError("a spectrum was computed again")

    for module, name in ((capacity, "equivalent_sine_m_s2"), (figures, "displacement_demand_m_s2"),
                         (paper, "psa_pair")):
        monkeypatch.setattr(module, name, not_again)
    assert len(paper.psa_spectra(result)) == len(result.histories)
    all_rows = [r for t in PAPER_INDEX for r in result.summary[t]]
    figures.study_envelope_figure(default_parameters(), all_rows, result.histories, result.envelopes,
                                  result.demands())


def test_summary_has_every_cell(synthetic_study):
    out, summary, _ = synthetic_study
    on_disk = json.loads((out / "summary.json").read_text())
    for table, cols in PAPER_INDEX.items():
        rows = on_disk[table]
        assert {(r["column"], r["controller"]) for r in rows} == {(c, k) for c in cols for k in CONTROLLERS}
        for r in rows:
            assert all(key in r for key in REQUIRED)
            assert r["index_eq17"] > 0 and np.isfinite(r["nrmse"])
    for r in on_disk["beyond_paper"]:  # every run's row says what it cost
        assert r["simulated_time_s"] > 0 and r["wall_time_s"] > 0 and r["substeps"] >= 1
    assert set(on_disk["notes"]) == set(PAPER_EARTHQUAKES)  # every motion is labelled synthetic
    assert all("synthetic" in n for n in on_disk["notes"].values())


def test_study_writes_tables_and_figures(synthetic_study):
    out, summary, _ = synthetic_study
    for name in ("tables.md", "table2.csv", "table3.csv", "table4.csv", "figure5.png", "figure6.png",
                 "figure5.csv"):
        assert (out / name).stat().st_size > 0
    md = (out / "tables.md").read_text()
    assert md.count("Orderings:") == 3 and "synthetic" in md
    for value in (3.34e-13, 7.923e-10, 1.315e-10):  # the paper's numbers stand beside ours
        assert f"{value:.4g}" in md


def test_figure_6_alone_draws_the_runs_the_study_computes(synthetic_study):
    """``shaketable figure 6`` runs its cells through the study (the report and the figures run nothing), and they
    are the study's own: the same cells, the same histories as the whole study's (issue 23)."""
    _, _, histories = synthetic_study
    settings = StudySettings(synthetic_duration_s=6.0, controllers=CONTROLLERS)
    alone = figure_histories(default_parameters(), "figure6", None, settings)
    assert set(alone) == {key for key in histories if FIGURE_CASES[key] == "figure6"} and len(alone) == 3
    for key, h in alone.items():
        peak = {name: np.max(np.abs(values)) for name, values in histories[key].items()}
        for name, values in h.items():  # to a millionth of each history's peak (5 mm, the current's, the run's time)
            np.testing.assert_allclose(values, histories[key][name], rtol=0, atol=1e-6 * peak[name], err_msg=name)


def _rows(table, values, nrmse=None):
    rows = []
    for (col, k), v in values.items():
        rows.append({"table": table, "column": col, "controller": k, "index_eq17": v,
                     "nrmse": (nrmse or {}).get((col, k), 0.1), "delay_s": 1e-3,
                     "command_tv_a": 2.0 if k == "lqg-ltr" else 1.0,
                     "closed_loop_bandwidth_hz": 30.0})
    return rows


def test_verdicts_detect_kept_and_broken_orderings():
    cols = list(PAPER_INDEX["table3"])
    # Same ordering as the paper: LQG better everywhere, both growing with compression.
    good = {(c, "lqg-ltr"): 10.0**j for j, c in enumerate(cols)}
    good.update({(c, "gpc-rst"): 2 * 10.0**j for j, c in enumerate(cols)})
    text = verdicts("table3", _rows("table3", good))
    assert all(line.endswith("kept.") and "NOT" not in line for line in text)
    # GPC better in the first column, and a falling LQG index: both reported as not kept.
    bad = dict(good)
    bad[(cols[0], "gpc-rst")] = 0.5
    bad[(cols[2], "lqg-ltr")] = 0.01
    text = verdicts("table3", _rows("table3", bad, nrmse={(cols[0], "lqg-ltr"): 0.01}))
    assert sum("NOT kept" in line for line in text) == 2  # column 1 ordering; LQG trend
    assert any("spectral magnitudes only" in line for line in text)  # the eq. 17 vs NRMSE explanation


def test_table2_verdict_on_the_busier_control_signal():
    rows = _rows("table2", {("mammoth", k): 1e-12 for k in CONTROLLERS})
    assert any("busier" in v and v.endswith("kept.") and "NOT" not in v for v in verdicts("table2", rows))
    for r in rows:
        r["command_tv_a"] = 3.0 - r["command_tv_a"]  # now GPC's is the busier
    assert any("busier" in v and "NOT kept" in v for v in verdicts("table2", rows))


def test_markdown_marks_missing_cells():
    rows = _rows("table2", {("mammoth", k): 1e-12 for k in CONTROLLERS})
    rows += [{"table": "table2", "column": "umbria", "controller": k, "index_eq17": None, "nrmse": None,
              "note": "not available: no Umbria record"} for k in CONTROLLERS]
    md = markdown_table("table2", rows)
    assert "n/a" in md and "not available: no Umbria record" in md
    assert PAPER_EARTHQUAKES["umbria"].label in md


def test_a_further_bench_adds_its_tables_and_leaves_the_paper_s_alone(tmp_path):
    settings = StudySettings(synthetic_duration_s=4.0, controllers=("gpc-rst",), beyond_paper=False)
    motions, notes = load_motions(None, None, settings)
    motions = {"mexico": motions["mexico"]}  # Tables 3-4 and one column of Table 2
    alone = run_paper_study(default_parameters(), motions, notes, settings=settings, jobs=2).summary
    both = run_paper_study(default_parameters(), motions, notes, jobs=2, settings=StudySettings(
        synthetic_duration_s=4.0, controllers=("gpc-rst",), beyond_paper=False,
        benches=(BENCHES["ideal"], BENCHES["realistic"]), iterations=1, iteration_g_levels=(10.0,))).summary
    skip = {"wall_time_s"}
    for table in PAPER_INDEX:
        assert [{k: v for k, v in r.items() if k not in skip} for r in both[table]] == [
            {k: v for k, v in r.items() if k not in skip} for r in alone[table]]
    assert "benches" in alone and not alone["benches"]
    real = both["benches"]["realistic"]
    ran = [r for t in PAPER_INDEX for r in real[t] if r.get("nrmse") is not None]
    assert len(ran) == 7 and all(r["bench"] == "realistic" for r in ran)
    ideal = {(r["table"], r["column"]): r for t in PAPER_INDEX for r in both[t]}
    assert all(r["nrmse"] != ideal[(r["table"], r["column"])]["nrmse"] for r in ran)  # noise, delay, machine
    md = render_tables(both)
    assert "# The same tables on the realistic bench" in md and "bulk modulus × 0.8" in md
    assert md.count("Orderings:") == 6
    files = write_study(type("R", (), {"summary": both, "histories": {}})(), tmp_path)
    assert (tmp_path / "table3_realistic.csv") in files
    # beyond the paper: the drive iteration on the further bench, run 0 and one correction
    assert not alone["iterated"] and alone["settings"]["iterations"] == 0
    runs = both["iterated"]
    assert [(r["record"], r["g_level"], r["iteration"]) for r in runs] == [("mexico", 10.0, 0), ("mexico", 10.0, 1)]
    assert all(r["bench"] == "realistic" and r["controller"] == "three-variable" for r in runs)
    assert all(np.isfinite(r[k]) for r in runs for k in ("nrmse", "acc_nrmse", "psa_within_10pct"))
    assert runs[1]["nrmse"] < runs[0]["nrmse"]  # the correction helps
    assert isinstance(runs[0]["capacity_feasible"], bool) and runs[0]["capacity_binding"]
    assert "## Beyond the paper: drive iteration on the realistic bench" in md
    assert md.count(f"| {PAPER_EARTHQUAKES['mexico'].label} | 10 | ") == 2 and (tmp_path / "iterated.csv") in files
    assert json.loads((tmp_path / "summary.json").read_text())["iterated"] == json.loads(json.dumps(runs))
    page = write_paper_report(tmp_path / "report.html", type("R", (), {"summary": both, "histories": {}})())
    assert "Beyond the paper: drive iteration on the realistic bench" in page.read_text(encoding="utf-8")


def test_iterated_rows_say_which_limit_binds_where_infeasible():
    from shaketable.report import markdown_iterated

    row = {"record": "mexico", "record_label": "Mexico City", "g_level": 40.0, "controller": "three-variable",
           "bench": "realistic", "iteration": None, "capacity_feasible": False, "capacity_binding": "force",
           "capacity_utilisation": 1.7, "note": "no rest state at 40 g"}
    md = markdown_iterated({"iterated": [row], "settings": {"iterations": 3}})
    assert "OUTSIDE: force 1.70" in md and "Mexico City, 40 g: no rest state at 40 g" in md
    assert markdown_iterated({"iterated": []}) == ""


def test_bad_iteration_settings_are_refused():
    with pytest.raises(SettingsError, match="StudySettings.iterations: must be >= 0"):
        StudySettings(iterations=-1)
    with pytest.raises(SettingsError, match="StudySettings.iteration_controller: must be one of lqg-ltr"):
        StudySettings(iteration_controller="nope")
    with pytest.raises(SettingsError, match="StudySettings.iteration_g_levels"):
        StudySettings(iteration_g_levels=(0.0,))


def test_controllers_beyond_the_paper_are_marked():
    rows = _rows("table2", {("mammoth", k): 1e-12 for k in CONTROLLERS + ("three-var",)})
    md = markdown_table("table2", rows)
    assert md.count("THREE-VAR (beyond the paper)") == 2  # in the eq. 17 table and in the metrics table
    assert "LQG-LTR (beyond" not in md and "GPC-RST (beyond" not in md


def test_no_ranking_where_both_controllers_are_outside_capacity():
    cols = list(PAPER_INDEX["table3"])
    values = {(c, "lqg-ltr"): 1.0 for c in cols} | {(c, "gpc-rst"): 2.0 for c in cols}
    rows = _rows("table3", values)
    for r in rows:
        r.update(capacity_feasible=r["column"] != cols[2], capacity_binding="bandwidth", capacity_utilisation=2.5,
                 friction_limited=False)
    text = verdicts("table3", rows)
    last = next(v for v in text if v.startswith(cols[2]))
    assert "no ranking" in last and "outside the machine's capacity" in last and "bandwidth 2.50" in last
    assert "no ranking" not in next(v for v in text if v.startswith(cols[0]))
    md = markdown_table("table3", rows)
    assert "OUTSIDE: bandwidth 2.50" in md and "fits: bandwidth 2.50" in md


def test_a_cell_row_carries_its_capacity_verdict():
    params = default_parameters()
    settings = StudySettings(synthetic_duration_s=4.0)
    motion = process(synthetic_record(seed=2, duration_s=4.0))
    case = next(c for c in paper_cases() if c.table == "table3" and c.controller == "lqg-ltr")
    row, _ = run_case(case, params, motion, settings)
    assert isinstance(row["capacity_feasible"], bool) and row["capacity_binding"] and row["capacity_utilisation"] > 0


def test_each_distinct_controller_and_reference_is_made_once(monkeypatch):
    import shaketable.study.paper as study

    made = {"controllers": [], "references": []}

    def controller(case, params, settings, real=study.case_controller):
        made["controllers"].append((case.g_level, case.controller, case.settings_factors))
        return real(case, params, settings)

    def reference(case, motion, settings, real=study.case_reference):
        made["references"].append((case.record, case.g_level, case.time_scale))
        return real(case, motion, settings)

    monkeypatch.setattr(study, "case_controller", controller)
    monkeypatch.setattr(study, "case_reference", reference)
    settings = StudySettings(synthetic_duration_s=4.0, controllers=("gpc-rst",))
    motions, notes = load_motions(None, None, settings)
    with ThreadPoolExecutor(2) as pool:  # in this process, where the counts are
        result = run_paper_study(default_parameters(), motions, notes, settings=settings, executor=pool)
    cases = [c for c in paper_cases(("gpc-rst",)) if c.record in motions]
    for kind, keys in (("controllers", {(c.g_level, c.controller, c.settings_factors) for c in cases}),
                       ("references", {(c.record, c.g_level, c.time_scale) for c in cases})):
        assert sorted(made[kind]) == sorted(keys), kind  # every one needed, none twice
    # and every cell, compensated ones included, still scored against its own reference
    rows = [r for t in ("table2", "table3", "table4") for r in result.summary[t]] + result.summary["beyond_paper"]
    assert len(rows) == 2 * len(cases) and all(np.isfinite(r["nrmse"]) for r in rows)
    alone, _ = run_case(cases[-1], default_parameters(), motions[cases[-1].record], settings)
    shared = next(r for r in result.summary["table4"] if r["column"] == cases[-1].column)
    assert shared["nrmse"] == alone["nrmse"] and shared["psa_ratio_min"] == alone["psa_ratio_min"]


def test_the_iterated_cases_run_on_the_cells_design_of_their_controller(monkeypatch):
    import dataclasses

    from shaketable.controllers.registry import CONTROLLERS
    from shaketable.study.paper import run_iterated

    tvc = CONTROLLERS["three-variable"]
    designed = []

    def design(params, settings):
        designed.append(params.centrifuge.g_level)
        return tvc.design(params, settings)

    monkeypatch.setitem(CONTROLLERS, "three-variable", dataclasses.replace(tvc, design=design))
    settings = StudySettings(synthetic_duration_s=4.0, controllers=("three-variable",), beyond_paper=False,
                             benches=(BENCHES["ideal"], BENCHES["realistic"]), iterations=1,
                             iteration_g_levels=(10.0,))
    motions, notes = load_motions(None, None, settings)
    motions = {"mexico": motions["mexico"]}
    with ThreadPoolExecutor(2) as pool:  # in this process, where the designs are counted
        summary = run_paper_study(default_parameters(), motions, notes, settings=settings, executor=pool).summary
    assert sorted(designed) == sorted({c.g_level for c in paper_cases(("three-variable",)) if c.record == "mexico"})
    # the same rows as a case that designs its own controller
    alone = run_iterated(("mexico", 10.0, default_parameters(), motions["mexico"], settings))
    skip = {"wall_time_s", "correction_time_s"}
    assert [r["iteration"] for r in summary["iterated"]] == [0, 1]
    assert [{k: v for k, v in r.items() if k not in skip} for r in summary["iterated"]] == [
        {k: v for k, v in r.items() if k not in skip} for r in alone]


def test_a_cell_without_its_motion_or_its_inputs_is_the_projects_error():
    case = paper_cases()[0]
    with pytest.raises(ShaketableError, match=r"cell table2 umbria .*: give its motion or its inputs"):
        run_case(case, default_parameters(), None, StudySettings())


def test_each_reference_s_capacity_is_checked_once_for_its_cells(monkeypatch):
    """The cells of one reference on one bench share one capacity check (issue 27), and each row keeps the verdict
    its own check against its loop alone finds (the check of every cell before)."""
    import shaketable.study.paper as study
    from shaketable.capacity import check_capacity
    from shaketable.controllers.saved import at_delay

    checked = []

    def counted(params, reference, **kwargs):
        checked.append(id(reference))
        return check_capacity(params, reference, **kwargs)

    monkeypatch.setattr(study, "check_capacity", counted)
    import dataclasses

    names = ("gpc-rst", "lqg-ltr")
    further = dataclasses.replace(BENCHES["realistic"], name="noisy", model="rigid")  # its machine, sensors, delay
    settings = StudySettings(synthetic_duration_s=2.0, controllers=names, beyond_paper=False, iterations=0,
                             benches=(BENCHES["ideal"], further))
    motions, notes = load_motions(None, None, settings)
    motions = {"mexico": motions["mexico"]}
    with ThreadPoolExecutor(2) as pool:  # in this process, where the checks are counted
        summary = run_paper_study(default_parameters(), motions, notes, settings=settings, executor=pool).summary
    rows = [r for t in PAPER_INDEX for r in summary[t] + summary["benches"]["noisy"][t] if r.get("nrmse")]
    cells = {(r["bench"], r["record"], r["g_level"], r["time_scale"]) for r in rows}
    assert len(checked) == len(cells) < len(rows)
    params = default_parameters()
    for r in rows:
        case = next(c for c in paper_cases(names) + study.other_bench_cases(names, "noisy")
                    if (c.table, c.column, c.controller, c.bench) == (r["table"], r["column"], r["controller"],
                                                                      r["bench"]))
        p, bench = params.at_g(case.g_level), study._bench(case, settings)
        loop = at_delay(study.case_controller(case, params, settings), p, bench.sensors.delay_samples)
        alone = check_capacity(bench.machine(p), study.case_reference(case, motions["mexico"], settings)[0],
                               controllers={case.controller: lambda _p, loop=loop: loop}, search_g_level=False,
                               search_amplitude=False, model=bench.model)
        assert [r[k] for k in study.CAPACITY_KEYS] == [alone.feasible, alone.binding, alone.utilisation[alone.binding],
                                                       alone.friction_limited and case.friction], r["column"]
