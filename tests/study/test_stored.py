"""The study's results kept in the design cache (shaketable.study.stored): a study run again recomputes only what
changed, and reads back exactly what it computed (issue 27)."""

from __future__ import annotations

import dataclasses
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from shaketable.design_cache import CACHE_ENV, NO_CACHE_ENV
from shaketable.machine import BENCHES
from shaketable.params import default_parameters
from shaketable.study import StudySettings, load_motions, run_paper_study

#: A short study (two records, the two cheapest designs, one bench, one iterated case a record): every kind of task.
SETTINGS = StudySettings(synthetic_duration_s=1.0, controllers=("gpc-rst", "feedback-linearisation"),
                         beyond_paper=False, iterations=1, iteration_g_levels=(10.0,), iteration_bench="ideal",
                         iteration_controller="gpc-rst", benches=(BENCHES["ideal"],))
MOTIONS = {name: m for name, m in load_motions(None, None, SETTINGS)[0].items() if name in ("mammoth", "mexico")}
KINDS = ("cells", "iterated", "envelopes", "checks")


def _study(settings: StudySettings = SETTINGS, motions=MOTIONS, envelopes: bool = True):
    """The study in this process (where its tasks are counted)."""
    notes = {name: "left out" for name in ("umbria", "mammoth", "mexico") if name not in motions}
    with ThreadPoolExecutor(2) as pool:
        return run_paper_study(default_parameters(), motions, notes, settings=settings, executor=pool,
                               envelopes=envelopes)


def _mammoth(result) -> list[dict]:
    """The rows of the cells on the Mammoth Lakes record (two: Table 2's column for each controller), but the
    runs' wall times."""
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in _scored(result.summary)
            if r["record"] == "mammoth"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A design cache of this module's, holding the short study's results (its first run)."""
    path = tmp_path_factory.mktemp("stored")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CACHE_ENV, str(path))
        first = _study()
    return path, first


@pytest.fixture
def counted(monkeypatch, folder):
    """That cache, and the study's tasks counted as they run: cells (by controller), iterated cases, envelopes,
    capacity checks."""
    import shaketable.study.paper as study

    monkeypatch.setenv(CACHE_ENV, str(folder[0]))
    runs: dict[str, list] = {kind: [] for kind in KINDS}

    def count(kind, real, key=lambda *a: None):
        def counting(*args, **kwargs):
            runs[kind].append(key(*args))
            return real(*args, **kwargs)
        return counting

    monkeypatch.setattr(study, "run_case", count("cells", study.run_case, lambda case, *_: case.controller))
    monkeypatch.setattr(study, "run_iterated", count("iterated", study.run_iterated))
    monkeypatch.setattr(study, "sine_envelope", count("envelopes", study.sine_envelope))
    monkeypatch.setattr(study, "capacity_verdicts", count("checks", study.capacity_verdicts))
    return runs, folder[0], folder[1]


def _scored(summary: dict) -> list[dict]:
    """The rows of the cells run."""
    return [r for t in ("table2", "table3", "table4") for r in summary[t] if r.get("nrmse") is not None]


def test_a_study_run_again_reads_every_result_and_computes_none(counted):
    runs, _, first = counted
    again = _study()
    assert runs == {kind: [] for kind in KINDS}
    assert json.dumps(first.summary) == json.dumps(again.summary)  # the wall times too: the runs' own
    assert len(_scored(first.summary)) == 16 and len(first.summary["iterated"]) == 4
    assert first.histories and first.histories.keys() == again.histories.keys() and all(
        np.array_equal(first.histories[k][c], again.histories[k][c]) for k in first.histories
        for c in first.histories[k])
    assert len(first.envelopes) == 4 and all(np.array_equal(first.envelopes[g], again.envelopes[g])
                                             for g in first.envelopes)


def test_no_cache_computes_everything(counted, monkeypatch):
    runs, _, first = counted
    monkeypatch.setenv(NO_CACHE_ENV, "1")
    again = _study(motions={"mammoth": MOTIONS["mammoth"]}, envelopes=False)  # one record: the test's time
    assert {kind: len(v) for kind, v in runs.items()} == {"cells": 2, "iterated": 1, "envelopes": 0, "checks": 1}
    assert _mammoth(first) == _mammoth(again)


def test_a_changed_controller_setting_recomputes_that_controller_s_cells_alone(counted):
    runs, _, _ = counted
    fl = SETTINGS.settings_of("feedback-linearisation")
    slower = dataclasses.replace(fl, integral_fraction=0.5 * fl.integral_fraction)
    _study(dataclasses.replace(SETTINGS, controller_settings=(("feedback-linearisation", slower),)))
    assert runs["cells"] == ["feedback-linearisation"] * 8
    assert not runs["iterated"] and not runs["envelopes"]  # GPC's, the machine's: unchanged
    assert len(runs["checks"]) == 7  # each reference checked against the bandwidth of every cell's loop


def test_an_edited_record_recomputes_its_tasks_alone(counted):
    runs, _, first = counted
    factor = {name: 1.0 + 1e-6 * (name == "mammoth") for name in MOTIONS}  # one record edited, consistently
    _study(motions={name: dataclasses.replace(m, acceleration_m_s2=m.acceleration_m_s2 * factor[name],
                                              velocity_m_s=m.velocity_m_s * factor[name],
                                              displacement_m=m.displacement_m * factor[name])
                    for name, m in MOTIONS.items()})
    assert len(runs["cells"]) == len(_mammoth(first)) == 2
    assert len(runs["iterated"]) == len(runs["checks"]) == 1 and not runs["envelopes"]


def test_a_corrupt_entry_is_computed_again_and_replaced(counted):
    runs, folder, first = counted
    entries = sorted(folder.glob("*.npz"))
    kept = {path: path.read_bytes() for path in entries}
    for path in entries:
        path.write_bytes(kept[path][:100])  # cut short, as by a full disk
    mammoth = {"mammoth": MOTIONS["mammoth"]}  # one record: the test's time
    again = _study(motions=mammoth, envelopes=False)
    assert {kind: len(v) for kind, v in runs.items()} == {"cells": 2, "iterated": 1, "envelopes": 0, "checks": 1}
    assert _mammoth(first) == _mammoth(again)  # computed again
    for kind in runs:
        runs[kind].clear()
    _study(motions=mammoth, envelopes=False)
    assert runs == {kind: [] for kind in KINDS}  # replaced by whole entries


def test_numba_is_set_up_before_the_study_forks_its_workers_only_when_they_compute(monkeypatch, tmp_path):
    """Issue 27: a study that computes sets numba up once (shaketable._jit.load_numba) before forking its own
    workers, which inherit it; one that reads every result back, or runs on a given executor, does not."""
    import shaketable.study.paper as study

    calls: list[int] = []
    monkeypatch.setattr(study, "load_numba", lambda: calls.append(1))
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    notes = {"umbria": "left out"}
    first = run_paper_study(default_parameters(), MOTIONS, notes, settings=SETTINGS, jobs=2)
    assert calls == ([1] if study.FORKS else []) and len(_scored(first.summary)) == 16
    run_paper_study(default_parameters(), MOTIONS, notes, settings=SETTINGS, jobs=2)
    assert calls == ([1] if study.FORKS else [])  # every result read back: no worker, no numba
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "other"))
    _study()
    assert calls == ([1] if study.FORKS else [])  # a given executor's workers were not forked from here
