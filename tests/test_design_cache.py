"""The design cache (issue 27): a design is computed once, read back equal to the fresh one, and an entry that is not
whole is recomputed, never used."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner

from shaketable import design_cache
from shaketable.cli import main
from shaketable.controllers.registry import CONTROLLERS, controller_type, design
from shaketable.motion import prepare_reference, process, synthetic_record
from shaketable.plants import build_plant
from shaketable.serialization import plain
from shaketable.simulate import simulate


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder of this test, the cache on."""
    folder = tmp_path / "designs"
    monkeypatch.setenv(design_cache.CACHE_ENV, str(folder))
    monkeypatch.delenv(design_cache.NO_CACHE_ENV, raising=False)
    return folder


@pytest.fixture(scope="module")
def p10():
    from shaketable.params import default_parameters

    return default_parameters().at_g(10.0)


def _entries(folder):
    return sorted(folder.glob("*.json")) if folder.exists() else []


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_a_design_read_back_is_the_fresh_one_and_simulates_bit_for_bit(name, cache, p10, monkeypatch):
    monkeypatch.setenv(design_cache.NO_CACHE_ENV, "1")
    fresh = design(name, p10)
    assert _entries(cache) == []  # the cache off stores nothing
    monkeypatch.delenv(design_cache.NO_CACHE_ENV)
    design(name, p10)  # computed and stored
    assert len(_entries(cache)) == 1
    read = design(name, p10)
    for key in "ABCD":
        assert np.array_equal(getattr(read, key), getattr(fresh, key))
    assert (read.Ts_s, read.references, read.measurements, read.current_limit_a) == (
        fresh.Ts_s, fresh.references, fresh.measurements, fresh.current_limit_a)
    assert (read.flow_linearisation, read.feedforward_adaptation) == (
        fresh.flow_linearisation, fresh.feedforward_adaptation)
    assert read.design == plain(fresh.design)
    assert controller_type(name).describe(read) == controller_type(name).describe(fresh)
    ref = prepare_reference(process(synthetic_record(0, duration_s=0.4)), g_level=10.0, sample_time_s=2e-4)
    plant = build_plant(p10, "rigid")
    a = simulate(plant, fresh, ref.channels(), sample_time_s=2e-4)
    b = simulate(plant, read, ref.channels(), sample_time_s=2e-4)
    assert np.array_equal(a.acceleration_m_s2, b.acceleration_m_s2)
    assert all(np.array_equal(x, b.columns()[k]) for k, x in a.columns().items())


def test_the_second_design_is_read_from_the_entry(cache, p10):
    design("gpc-rst", p10)
    (path,) = _entries(cache)
    entry = json.loads(path.read_text())
    entry["design"]["marker"] = "read from the cache"
    path.write_text(json.dumps(entry))
    assert design("gpc-rst", p10).design["marker"] == "read from the cache"


def test_the_key_holds_the_settings_the_parameters_and_the_g_level(cache, p10):
    entry = controller_type("gpc-rst")
    design("gpc-rst", p10)
    design("gpc-rst", p10.at_g(20.0))
    design("gpc-rst", dataclasses.replace(p10, table=dataclasses.replace(p10.table, table_mass=16.0)))
    settings = entry.settings()
    first = dataclasses.fields(settings)[0].name
    design("gpc-rst", p10, dataclasses.replace(settings, **{first: getattr(settings, first) + 1}))
    design("gpc-rst", p10)  # the first again: no new entry
    assert len(_entries(cache)) == 4


@pytest.mark.parametrize("damage", ["truncated", "empty", "not a controller", "other key"])
def test_an_entry_that_is_not_whole_is_recomputed_never_used(damage, cache, p10):
    good = design("gpc-rst", p10)
    (path,) = _entries(cache)
    text = path.read_text()
    entry = json.loads(text)
    if damage == "truncated":
        path.write_text(text[: len(text) // 2])
    elif damage == "empty":
        path.write_text("")
    elif damage == "not a controller":
        entry["controller"]["controller"]["A"] = "oops"
        path.write_text(json.dumps(entry))
    else:
        entry["key"] = entry["key"].replace("gpc-rst", "lqg-ltr")
        entry["design"]["marker"] = "another design's"
        path.write_text(json.dumps(entry))
    again = design("gpc-rst", p10)
    assert np.array_equal(again.A, good.A) and again.design == good.design
    assert json.loads(path.read_text()) == json.loads(text)  # the entry is whole again
    assert [p.name for p in cache.iterdir()] == [path.name]  # no temporary file left


def test_a_folder_that_cannot_be_written_leaves_the_design_computed_with_a_warning(tmp_path, monkeypatch, p10):
    blocked = tmp_path / "a file"
    blocked.write_text("")
    monkeypatch.setenv(design_cache.CACHE_ENV, str(blocked / "designs"))
    monkeypatch.delenv(design_cache.NO_CACHE_ENV, raising=False)
    with pytest.warns(UserWarning, match="cannot store a design"):
        ctrl = design("gpc-rst", p10)
    assert ctrl.name == "gpc-rst"


def test_a_controller_registered_from_outside_the_package_is_not_cached(cache, p10, monkeypatch):
    entry = CONTROLLERS["gpc-rst"]
    monkeypatch.setitem(CONTROLLERS, "gpc-rst", dataclasses.replace(entry, design=lambda p, s: entry.design(p, s)))
    design("gpc-rst", p10)
    assert _entries(cache) == []


def test_no_cache_designs_afresh_and_stores_nothing(cache):
    result = CliRunner().invoke(main, ["design", "gpc-rst", "--g", "10", "--json", "--no-cache"])
    assert result.exit_code == 0, result.output
    assert _entries(cache) == []
    assert design_cache.enabled()  # the option does not outlive its command
    result = CliRunner().invoke(main, ["design", "gpc-rst", "--g", "10", "--json"])
    assert result.exit_code == 0 and len(_entries(cache)) == 1


def test_an_analysis_at_another_delay_is_computed_once_and_read_back_the_same(cache, p10, monkeypatch):
    from shaketable.controllers.saved import analysed

    ctrl = design("gpc-rst", p10)  # analysed by its design at one sample of delay
    monkeypatch.setenv(design_cache.NO_CACHE_ENV, "1")
    fresh = analysed(ctrl, p10, 0).design["analysis"]
    monkeypatch.delenv(design_cache.NO_CACHE_ENV)
    before = set(_entries(cache))
    assert analysed(ctrl, p10, 0).design["analysis"] == fresh
    (path,) = set(_entries(cache)) - before
    entry = json.loads(path.read_text())
    entry["value"]["marker"] = "read from the cache"
    path.write_text(json.dumps(entry))
    assert analysed(ctrl, p10, 0).design["analysis"]["marker"] == "read from the cache"
    path.write_text(path.read_text()[:40])  # truncated: recomputed
    assert analysed(ctrl, p10, 0).design["analysis"] == fresh


# -- what simulate recomputes identically at every run: the record's filtering and resampling, its capacity check --

def _reference(cached: bool):
    return prepare_reference(synthetic_record(3, duration_s=2.0), g_level=10.0, sample_time_s=2e-4, cached=cached)


def _same_reference(a, b) -> None:
    for motion_a, motion_b in ((a, b), (a.processed, b.processed)):
        for name in ("displacement_m", "velocity_m_s", "acceleration_m_s2"):
            assert np.array_equal(getattr(motion_a, name), getattr(motion_b, name)), name
        assert (motion_a.dt_s, motion_a.t0_s, motion_a.report) == (motion_b.dt_s, motion_b.t0_s, motion_b.report)
    assert (a.band_hz, a.processed.band_hz, a.scored_band_hz) == (b.band_hz, b.processed.band_hz, b.scored_band_hz)


def _npz(folder):
    return sorted(folder.glob("*.npz")) if folder.exists() else []


def test_a_reference_filtered_and_resampled_once_is_read_back_bit_for_bit_and_simulates_so(cache, p10, monkeypatch):
    from shaketable.motion import processing, resampling

    fresh = _reference(cached=False)
    assert _npz(cache) == []  # a library call leaves no file
    stored = _reference(cached=True)
    assert len(_npz(cache)) == 2  # the filtered record, the resampled acceleration
    _same_reference(stored, fresh)

    def not_again(*args):
        raise AssertionError("computed again")

    monkeypatch.setattr(processing, "_filtered", not_again)
    monkeypatch.setattr(resampling, "_resampled", not_again)
    read = _reference(cached=True)
    _same_reference(read, fresh)
    plant, ctrl = build_plant(p10, "rigid"), design("gpc-rst", p10)
    a = simulate(plant, ctrl, fresh.channels(), sample_time_s=2e-4)
    b = simulate(plant, ctrl, read.channels(), sample_time_s=2e-4)
    assert all(np.array_equal(x, b.columns()[k]) for k, x in a.columns().items())


@pytest.mark.parametrize("damage", ["truncated", "empty", "other key", "an array missing"])
def test_a_filtered_or_resampled_entry_that_is_not_whole_is_recomputed_never_used(damage, cache):
    fresh = _reference(cached=True)
    entries = _npz(cache)
    for path in entries:
        data = path.read_bytes()
        if damage == "truncated":
            path.write_bytes(data[: len(data) // 2])
        elif damage == "empty":
            path.write_bytes(b"")
        else:
            with np.load(path) as npz:
                arrays = {name: npz[name] for name in npz.files}
            entry = json.loads(str(arrays["__entry__"][()]))
            if damage == "other key":
                entry["key"] = entry["key"].replace("format", "formats")
            else:
                arrays.pop(entry["arrays"][0])
            arrays["__entry__"] = np.array(json.dumps(entry))
            for name in arrays:
                if name != "__entry__":
                    arrays[name] = arrays[name] * 2.0  # what a foreign entry would hold
            with path.open("wb") as f:
                np.savez(f, **arrays)
    again = _reference(cached=True)
    _same_reference(again, fresh)
    assert _npz(cache) == entries and [p.name for p in cache.iterdir() if p.name.startswith(".")] == []
    _same_reference(_reference(cached=True), fresh)  # the entries are whole again


def test_no_cache_filters_and_resamples_afresh_and_stores_nothing(cache, monkeypatch):
    monkeypatch.setenv(design_cache.NO_CACHE_ENV, "1")
    _same_reference(_reference(cached=True), _reference(cached=False))
    assert not cache.exists() or list(cache.iterdir()) == []


def test_a_runs_capacity_check_is_computed_once_and_read_back_the_same(cache, p10, monkeypatch):
    from shaketable import capacity
    from shaketable.machine import bench_preset

    bench = dataclasses.replace(bench_preset("ideal"), sensors=bench_preset("realistic").sensors)  # rigid, delay 1
    machine, ref, ctrl = bench.machine(p10), _reference(cached=False), design("gpc-rst", p10)

    def run():
        return capacity.run_capacity(machine, ref, "gpc-rst", ctrl, bench.sensors.delay_samples, tracking=True,
                                     model=bench.model)

    monkeypatch.setenv(design_cache.NO_CACHE_ENV, "1")
    fresh = run()
    monkeypatch.delenv(design_cache.NO_CACHE_ENV)
    before = set(_entries(cache))
    stored = run()
    (path,) = [p for p in set(_entries(cache)) - before if "run capacity" in p.read_text()]  # beside its analysis
    monkeypatch.setattr(capacity, "check_capacity", lambda *a, **k: pytest.fail("checked again"))
    read = run()
    for report in (stored, read):
        assert json.dumps(report.as_dict()) == json.dumps(fresh.as_dict())
        assert report.verdict_lines() == fresh.verdict_lines() and report.capacity == fresh.capacity
    path.write_text(path.read_text()[:40])  # truncated: checked again
    monkeypatch.undo()
    monkeypatch.setenv(design_cache.CACHE_ENV, str(cache))
    assert json.dumps(run().as_dict()) == json.dumps(fresh.as_dict())


def test_a_kept_capacity_report_with_no_cache_is_computed_every_time_and_stored_nowhere(cache, p10, monkeypatch):
    """``capacity --no-cache`` (the cache off): each check computed afresh, as the cached one reads back, no file."""
    from shaketable import capacity

    ref, calls = _reference(cached=False), []

    def check():
        calls.append(1)
        return capacity.check_capacity(p10, ref, controllers={}, search_g_level=False)

    key = design_cache.entry_key(kind="capacity check", case="a test's")
    monkeypatch.setenv(design_cache.NO_CACHE_ENV, "1")
    off = [capacity.kept_report(key, check) for _ in range(2)]
    assert len(calls) == 2 and (not cache.exists() or list(cache.iterdir()) == [])
    monkeypatch.delenv(design_cache.NO_CACHE_ENV)
    on = [capacity.kept_report(key, check) for _ in range(2)]
    assert len(calls) == 3 and len(_entries(cache)) == 1
    assert off[0] == off[1] == on[0] == on[1]
    assert json.dumps(on[1].as_dict()) == json.dumps(check().as_dict())


def test_a_repeated_simulate_loads_neither_scipy_signal_nor_python_control(cache, tmp_path, monkeypatch):
    """Issue 27: importing scipy.signal costs most of a second of a warm ``simulate``; a run that repeats another
    reads the record's filtering and resampling and its capacity check from the cache, and its design. Its FFTs are
    numpy's (scipy.fft would load scipy.special and scipy's array-API layer: 0.1-0.2 s)."""
    from commands_helper import loaded_by

    args = ["simulate", "synthetic", "--g", "40", "--controller", "gpc-rst", "--json"]
    monkeypatch.chdir(tmp_path)
    assert CliRunner().invoke(main, args).exit_code == 0  # fills the cache
    assert loaded_by(args, ("scipy.signal", "control", "scipy.fft", "scipy.special"), tmp_path) == []
