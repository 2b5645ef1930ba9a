"""Fuzzed campaign specs: read as a campaign that can be run, or refused in one line naming the file.

Each example starts from a spec using every table and makes none to four
edits: a value replaced by a plausible one or by another type or size
(integers beyond 64 bits, ±1e308, 5e-324, nan, inf, strings, booleans,
lists, tables), a key deleted or unknown, a table turned into a scalar, a
drawn key of any section (``centrifuge.g_level`` and the sensors included)
with any distribution, record files and globs of any kind. The spec's folder
holds a file that is not a record, a ``.md`` note and a folder, for the
globs; file names and patterns hold no ``/`` (nothing outside that folder is
read). The bytes are sometimes spoiled (Latin-1, NUL, a BOM, truncation).

The property: either a :class:`CampaignSpec` whose numbers are finite, with
at least one record and at most :data:`~shaketable.campaign.spec.MAX_RUNS`
runs, for which :func:`shaketable.campaign.run.prepare` (the checks made
before any worker starts; run when the spec's references are short) returns
or raises the same kind of error; or a :class:`SpecError` of one line
starting with the spec's path. Any other exception fails the test.
"""
from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

from conftest import dump_toml
from fuzz_helper import fuzz_settings
from hypothesis import event, given
from hypothesis import strategies as st

from shaketable.campaign import SpecError, load_campaign_spec
from shaketable.campaign.run import prepare
from shaketable.campaign.spec import MAX_RUNS, SENSOR_DIMENSIONS, model_time_scale
from shaketable.params import parameter_fields

BASE = {
    "campaign": {"name": "fuzz", "samples": 2, "seed": 1, "g_levels": [10, 20], "benches": ["ideal"],
                 "drive": "none", "iterations": 2, "dither": "auto", "friction": True,
                 "metrics": ["nrmse", "psa_within_10pct"], "histories": ["displacement_m"]},
    "reference": {"time_scale": "g", "peak_mm": 5.0, "rate_hz": 2000.0, "trim": 1e-3},
    "records": {"synthetic_seeds": [0], "synthetic_duration_s": 2.0},
    "parameters": {"actuator.bulk_modulus": {"dist": "uniform", "low": 60000, "high": 120000, "unit": "psi"},
                   "sensors.displacement_m": {"dist": "list", "values": [0, 2], "unit": "mm"}},
    "controllers": {"gpc-rst": {"n2": 8}},
    "criteria": [{"metric": "nrmse", "op": "<=", "threshold": 0.2}],
}
DRAWN_KEYS = sorted([f"{s}.{k}" for s, fields in parameter_fields().items() for k in fields]
                    + [f"sensors.{k}" for k in SENSOR_DIMENSIONS])
WORDS = ["auto", "none", "g", "time_scale", "uniform", "normal", "lognormal", "list", "fixed", "mm", "psi", "Pa",
         "kg", "a.AT2", "notes.md", "sub", "*", "**", "*.AT2", "*.md", "s*", "[", "mexico", "synthetic-0", "ideal",
         "realistic", "iteration", "feedforward", "nrmse", "<=", ">=", "EW", "g", "m/s2", "", " ", "0.01", "\\"]
#: Where an edit may go: a path of keys (an int is a list index).
SPOTS = [("campaign", k) for k in BASE["campaign"]] + [("campaign", "parameters_file"), ("campaign", "g_levels", 0)] \
    + [("reference", k) for k in ("time_scale", "length_scale", "peak_mm", "rate_hz", "trim")] \
    + [("records", k) for k in ("files", "globs", "paper", "synthetic_seeds", "synthetic_duration_s")] \
    + [("parameters", "actuator.bulk_modulus", k) for k in ("low", "high", "unit", "dist", "range", "design")] \
    + [("parameters", "sensors.displacement_m", k) for k in ("values", "unit")] \
    + [("controllers", "gpc-rst", "n2"), ("controllers", "gpc-rst"), ("criteria", 0, "threshold"),
       ("criteria", 0, "metric"), ("criteria", 0, "label"), ("criteria", 0)] \
    + [(t,) for t in BASE]

text = st.text(st.characters(max_codepoint=0xFFFF, exclude_categories=["Cs"], exclude_characters="/"), max_size=8)
number = st.one_of(st.floats(), st.integers(-10**30, 10**30), st.sampled_from([2**64, -2**63 - 1, 10**400]),
                   st.sampled_from([0, 1, -1, 0.0, -0.0, 5e-324, 1e-300, 1e308, -1e308, 1e7, 10**7, 0.5, 2.5]))
scalar = st.one_of(number, st.booleans(), st.sampled_from(WORDS), text)
value = st.recursive(scalar, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                      st.dictionaries(st.sampled_from(["path", "component", "units",
                                                                                       "dt_s", "dist", "value", "x"]),
                                                                      inner, max_size=3)), max_leaves=6)
plausible = st.one_of(st.integers(0, 30), st.floats(1e-3, 1e5), st.sampled_from(WORDS), st.lists(st.integers(0, 30),
                                                                                                  max_size=3))
file_entry = st.one_of(st.sampled_from(["a.AT2", "notes.md", "sub", "missing.AT2"]), text, value,
                       st.fixed_dictionaries({"path": st.sampled_from(["a.AT2", "missing.txt"])},
                                             optional={"component": scalar, "units": scalar, "dt_s": scalar}))


@st.composite
def drawn(draw):
    """A drawn key of any section with any distribution, mostly well formed."""
    entry = {"dist": draw(st.sampled_from(["fixed", "list", "uniform", "normal", "lognormal", "beta"]))}
    for field in draw(st.lists(st.sampled_from(["value", "values", "low", "high", "mean", "std", "median", "sigma",
                                                 "unit", "range", "design"]), max_size=4, unique=True)):
        entry[field] = draw(st.one_of(number, st.lists(number, max_size=3), scalar))
    return draw(st.sampled_from(DRAWN_KEYS)), entry


def _set(data, spot: tuple, new) -> None:
    """Put ``new`` at ``spot`` (the deleted marker removes the key), making missing tables on the way."""
    *head, last = spot
    for key in head:
        if isinstance(data, dict):
            data = data.setdefault(key, {})
        elif isinstance(data, list) and isinstance(key, int) and key < len(data):
            data = data[key]
        else:
            return
    if isinstance(data, dict):
        if new is _DELETED:
            data.pop(last, None)
        else:
            data[last] = new
    elif isinstance(data, list) and isinstance(last, int) and last < len(data) and new is not _DELETED:
        data[last] = new


_DELETED = object()


@st.composite
def campaign_spec(draw):
    """(bytes of a spec file, whether they were spoiled)."""
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.integers(0, 9))
        if kind == 9:
            _set(data, draw(st.sampled_from(SPOTS)), _DELETED)
        elif kind == 1:
            key, entry = draw(drawn())
            _set(data, ("parameters", key), entry)
        elif kind == 2:
            _set(data, ("records", "files"), draw(st.lists(file_entry, max_size=3)))
        elif kind == 3:
            _set(data, ("records", "globs"), draw(st.lists(st.one_of(st.sampled_from(WORDS), text), max_size=2)))
        elif kind == 4:
            _set(data, (draw(st.sampled_from([*BASE, "extra"])), draw(st.sampled_from(["x", "name", "samples"]))),
                 draw(scalar))
        else:
            _set(data, draw(st.sampled_from(SPOTS)), draw(st.one_of(plausible, value)))
    raw = dump_toml(data).encode("utf-8")
    spoiled = draw(st.integers(0, 14)) == 14  # 1 in 15 (Hypothesis favours 0)
    if spoiled:
        at = draw(st.integers(0, len(raw)))
        raw = draw(st.sampled_from([raw[:at] + b"\xe9" + raw[at:], b"\xef\xbb\xbf" + raw, raw[:at] + b"\x00" + raw[at:],
                                    raw[:at]]))
    return raw, spoiled


def _check_refused(exc: SpecError, path: Path) -> None:
    message = str(exc)
    # one line; at most the path, a key, a value cut to 60 characters and the list of every metric name
    assert message.startswith(f"{path}: ") and "\n" not in message and len(message) < 1000, message


def _check_accepted(spec) -> None:
    assert spec.records and 1 <= spec.runs <= MAX_RUNS
    assert all(math.isfinite(x) for d in spec.distributions for x in d.args + (d.range or ()))
    assert all(g == 0.0 or 1.0 <= g for g in spec.g_levels) and spec.reference.sample_time_s > 0.0
    assert all(math.isfinite(c["threshold"]) for c in spec.criteria)


@fuzz_settings(150)
@given(campaign_spec())
def test_a_fuzzed_campaign_spec_reads_or_is_refused_in_one_line(case):
    raw, spoiled = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.toml"
        path.write_bytes(raw)
        (Path(folder) / "a.AT2").write_text("not a record\n")
        (Path(folder) / "notes.md").write_text("notes\n")
        (Path(folder) / "sub").mkdir()
        try:
            spec = load_campaign_spec(path)
        except SpecError as exc:
            _check_refused(exc, path)
            event("refused" if not spoiled else "spoiled, refused")
            return
        _check_accepted(spec)
        short = all(r.seed is not None for r in spec.records) and len(spec.g_levels) <= 3 and all(
            r.duration_s / model_time_scale(spec.reference, g) / spec.reference.sample_time_s < 1e5
            for r in spec.records for g in spec.g_levels)
        if not short:
            event("accepted")
            return
        try:
            prepare(spec)
        except SpecError as exc:
            _check_refused(exc, path)
            event("accepted, refused by prepare")
            return
        event("accepted and prepared")
