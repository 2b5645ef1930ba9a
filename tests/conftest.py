"""Shared fixtures: the default parameter set, its TOML data, and a writer for edited copies."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import shutil
import tempfile
import tomllib
from pathlib import Path

import pytest

from shaketable.design_cache import CACHE_ENV
from shaketable.params import default_parameters, default_parameters_toml

#: The test modules whose assertions compare floating-point results of the physics and the numerics (plant,
#: integrators, linear algebra, designs, spectra, metrics). They carry the ``numerics`` marker, and ``.ci/run``
#: runs them a second time on other code paths (numba's generic CPU target, numpy without its widest SIMD
#: kernels), so that a tolerance stated at round-off instead of at the problem's scale fails here before it
#: fails on a user's machine of another CPU type.
NUMERIC_MODULES = frozenset({
    "test_adaptation", "test_capacity", "test_codegen", "test_controller_analysis", "test_dither", "test_exponential",
    "test_feedback_linearisation", "test_flow_linearisation", "test_friction", "test_gpc", "test_hydraulics",
    "test_inverse", "test_iteration", "test_linearize", "test_lqg_ltr", "test_metrics",
    "test_plant", "test_preview", "test_processing", "test_robustness", "test_scaling", "test_sensors",
    "test_similitude", "test_simulate", "test_spectra", "test_three_variable",
})


def pytest_configure(config):
    """Refuse a name in :data:`NUMERIC_MODULES` that is no test module (its tests would silently lose the mark), and
    give the session a design cache of its own (:mod:`shaketable.design_cache`; the commands the tests start in
    subprocesses inherit it): the tests never read or write the user's."""
    config._shaketable_cache_dir = tempfile.mkdtemp(prefix="shaketable-test-designs-")
    os.environ[CACHE_ENV] = config._shaketable_cache_dir
    modules = {path.stem for path in Path(__file__).parent.rglob("test_*.py")}
    missing = sorted(NUMERIC_MODULES - modules)
    if missing:
        raise pytest.UsageError(f"tests/conftest.py NUMERIC_MODULES names no test module: {', '.join(missing)}")


def pytest_unconfigure(config):
    """Remove the session's design cache."""
    shutil.rmtree(getattr(config, "_shaketable_cache_dir", ""), ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """Mark the tests of :data:`NUMERIC_MODULES` ``numerics``."""
    for item in items:
        if item.path.stem in NUMERIC_MODULES:
            item.add_marker(pytest.mark.numerics)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, float) and v != v:
        return "nan"
    if isinstance(v, float) and abs(v) == float("inf"):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def dump_toml(data: dict) -> str:
    """Write ``{section: {key: entry}}`` as TOML (entries as inline tables, lists or plain values; every key quoted,
    so that a key with a dot in it is that key, not a dotted one)."""
    lines = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for section, entries in data.items():
        if isinstance(entries, dict):
            lines.append(f"[{json.dumps(section)}]")
            lines.extend(f"{json.dumps(k)} = {_toml_value(e)}" for k, e in entries.items())
            lines.append("")
    return "\n".join(lines)


@pytest.fixture(scope="session")
def default():
    """The shipped default parameter set."""
    return default_parameters()


@pytest.fixture
def default_data():
    """A fresh, editable copy of the shipped file as parsed TOML."""
    return copy.deepcopy(tomllib.loads(default_parameters_toml()))


@pytest.fixture(scope="session")
def to_toml():
    """The TOML writer, for tests that build parameter files."""
    return dump_toml


def replace(params, section: str, **changes):
    """``params`` with some fields of one section replaced (SI values)."""
    return dataclasses.replace(params, **{section: dataclasses.replace(getattr(params, section), **changes)})


@pytest.fixture(scope="session")
def modified():
    """``modified(params, section, **changes)``: a parameter set with some fields replaced."""
    return replace
