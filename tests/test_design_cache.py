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
    entry["analysis"]["marker"] = "read from the cache"
    path.write_text(json.dumps(entry))
    assert analysed(ctrl, p10, 0).design["analysis"]["marker"] == "read from the cache"
    path.write_text(path.read_text()[:40])  # truncated: recomputed
    assert analysed(ctrl, p10, 0).design["analysis"] == fresh
