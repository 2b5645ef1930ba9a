"""Shared fixtures: the default parameter set, its TOML data, and a writer for edited copies."""

from __future__ import annotations

import copy
import dataclasses
import json
import tomllib

import pytest

from shaketable.params import default_parameters, default_parameters_toml


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, float) and v != v:
        return "nan"
    if isinstance(v, float) and abs(v) == float("inf"):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def dump_toml(data: dict) -> str:
    """Write ``{section: {key: entry}}`` as TOML (entries as inline tables or plain values)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for section, entries in data.items():
        if isinstance(entries, dict):
            lines.append(f"[{section}]")
            lines.extend(f"{k} = {_toml_value(e)}" for k, e in entries.items())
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
