"""Campaign specs: what a TOML spec says, in SI, and a clear error naming the file and the key for each mistake."""

from __future__ import annotations

import math
import tracemalloc

import pytest

from shaketable.campaign import SpecError, load_campaign_spec, parse_campaign_spec
from shaketable.metrics import metric_names
from shaketable.controllers.gpc import GpcSettings
from shaketable.units import PSI_PA

GOOD = """
[campaign]
name = "t"
samples = 7
seed = 3
g_levels = [10, 20]
benches = ["ideal", "realistic"]
drive = "iteration"
iterations = 2
dither = 4.0
metrics = ["nrmse", "psa_within_10pct"]
histories = ["displacement_m"]

[reference]
time_scale = 5
length_scale = "time_scale"
rate_hz = 2500

[records]
files = ["a.AT2", { path = "b.txt", component = "EW", units = "g" }]
paper = ["mexico"]
synthetic_seeds = [4, 5]
synthetic_duration_s = 12.0

[parameters."actuator.bulk_modulus"]
dist = "uniform"
low = 60000
high = 120000
unit = "psi"

[parameters."table.table_mass"]
dist = "normal"
mean = 15
std = 2000
unit = "g"
design = true

[parameters."valve.friction_per_acceleration"]
dist = "lognormal"
median = 0.0005
sigma = 0.5

[parameters."sensors.displacement_m"]
dist = "list"
values = [0, 2, 4]
unit = "mm"

[parameters."actuator.stroke"]
dist = "fixed"
value = 3
unit = "m"
range = [0.001, 5]

[controllers.gpc-rst]
n2 = 8

[[criteria]]
metric = "nrmse"
op = "<="
threshold = 0.2
"""


def test_a_full_spec_reads_in_si(tmp_path):
    spec = parse_campaign_spec(GOOD, "c.toml", tmp_path)
    assert (spec.name, spec.samples, spec.seed, spec.g_levels) == ("t", 7, 3, (10.0, 20.0))
    assert spec.benches == ("ideal", "realistic") and spec.drive == "iteration" and spec.iterations == 2
    assert spec.dither == pytest.approx(4e-3)
    assert spec.metrics == ("nrmse", "psa_within_10pct") and spec.histories == ("displacement_m",)
    assert spec.reference.time_scale == 5.0 and spec.reference.length_scale is None and spec.reference.peak_m is None
    assert spec.reference.sample_time_s == pytest.approx(4e-4)
    labels = [r.label for r in spec.records]
    assert labels == ["a.AT2", "b.txt", "mexico", "synthetic-4", "synthetic-5"]
    assert spec.records[1].path == tmp_path / "b.txt" and spec.records[1].component == "EW"
    assert spec.records[4].seed == 5 and spec.records[4].duration_s == 12.0
    d = {x.key: x for x in spec.distributions}
    assert d["actuator.bulk_modulus"].args == pytest.approx((60000 * PSI_PA, 120000 * PSI_PA))
    assert d["table.table_mass"].args == pytest.approx((0.015, 2.0)) and d["table.table_mass"].design
    assert d["valve.friction_per_acceleration"].args == pytest.approx((0.0005, 0.5))
    assert d["sensors.displacement_m"].args == pytest.approx((0.0, 0.002, 0.004))
    assert d["actuator.stroke"].range == pytest.approx((0.001, 5.0)) and not d["actuator.stroke"].varies
    assert spec.controllers == (("gpc-rst", GpcSettings(n2=8)),)
    assert spec.criteria == ({"metric": "nrmse", "op": "<=", "threshold": 0.2, "label": "nrmse <= 0.2"},)


def test_defaults_are_table_1_a_5_mm_peak_every_metric_and_one_synthetic_motion():
    spec = parse_campaign_spec("[campaign]\n", "c.toml")
    assert spec.samples == 1 and spec.g_levels == (10.0,) and spec.benches == ("ideal",) and spec.drive == "none"
    assert spec.reference.time_scale is None and spec.reference.peak_m == 0.005
    assert spec.metrics == metric_names() and spec.histories == ()
    assert [r.label for r in spec.records] == ["synthetic-0"]
    assert [name for name, _ in spec.controllers] == ["lqg-ltr", "gpc-rst"]
    assert {c["metric"] for c in spec.criteria} == {"psa_within_10pct", "nrmse"}


def test_with_samples_keeps_the_rest():
    spec = parse_campaign_spec(GOOD, "c.toml")
    assert spec.with_samples(3).samples == 3 and spec.with_samples(3).distributions == spec.distributions
    with pytest.raises(SpecError, match="samples"):
        spec.with_samples(0)


def _edit(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


@pytest.mark.parametrize("text, message", [
    ("[campaign\n", r"^c\.toml: not valid TOML"),
    ("", r"^c\.toml: missing table \[campaign\]"),
    ("[campaign]\nsample = 3\n", r"^c\.toml: campaign\.sample: unknown key"),
    ("[campaign]\n[extra]\n", r"^c\.toml: extra: unknown key"),
    (_edit("samples = 7", "samples = 0"), r"campaign\.samples: must be a whole number >= 1"),
    (_edit("samples = 7", "samples = 2.5"), r"campaign\.samples: must be a whole number"),
    (_edit("g_levels = [10, 20]", "g_levels = [0.5]"), r"campaign\.g_levels: 0\.5 must be 0"),
    (_edit("g_levels = [10, 20]", "g_levels = [10, 10.0]"), r"campaign\.g_levels: 10\.0 is given twice"),
    (_edit('benches = ["ideal", "realistic"]', 'benches = ["real"]'), r"campaign\.benches: 'real' is not one of"),
    (_edit('drive = "iteration"', 'drive = "iterate"'), r"campaign\.drive: 'iterate' is not one of none"),
    (_edit("dither = 4.0", "dither = -1"), r"campaign\.dither: a current in mA must be >= 0"),
    (_edit('metrics = ["nrmse", "psa_within_10pct"]', 'metrics = ["nrms"]'), r"campaign\.metrics: 'nrms' is not"),
    (_edit('metrics = ["nrmse", "psa_within_10pct"]', 'metrics = ["psa_within_10pct"]'),
     r"criteria: metric 'nrmse' is not among campaign\.metrics"),
    (_edit('histories = ["displacement_m"]', 'histories = ["position"]'), r"campaign\.histories: 'position'"),
    (_edit('[parameters."actuator.bulk_modulus"]', '[parameters."actuator.bulk"]'),
     r"parameters\.actuator\.bulk: unknown key \(known: piston_area"),
    (_edit('[parameters."actuator.bulk_modulus"]', '[parameters."pump.bulk_modulus"]'),
     r"parameters\.pump\.bulk_modulus: unknown section 'pump'"),
    (_edit('[parameters."sensors.displacement_m"]', '[parameters."sensors.lvdt"]'),
     r"parameters\.sensors\.lvdt: unknown sensor"),
    (_edit('dist = "uniform"', 'dist = "beta"'), r"parameters\.actuator\.bulk_modulus\.dist: 'beta' is not one of"),
    (_edit('unit = "psi"', 'unit = "kg"'), r"parameters\.actuator\.bulk_modulus\.unit: unit 'kg' is not a unit of "
                                           r"pressure"),
    (_edit("high = 120000", "high = 50000"), r"parameters\.actuator\.bulk_modulus: low must be below high"),
    (_edit("high = 120000", "high = 1e9"), r"parameters\.actuator\.bulk_modulus: .* is outside the key's range"),
    (_edit("low = 60000\n", ""), r"parameters\.actuator\.bulk_modulus: dist = 'uniform' needs low, high \(missing "
                                 r"low\)"),
    (_edit("high = 120000", "high = 120000\nmean = 3"), r"parameters\.actuator\.bulk_modulus\.mean: unknown key"),
    (_edit("std = 2000", "std = 0"), r"parameters\.table\.table_mass\.std: must be > 0"),
    (_edit("sigma = 0.5", "sigma = -0.5"), r"parameters\.valve\.friction_per_acceleration: median and sigma"),
    (_edit("values = [0, 2, 4]", "values = []"), r"parameters\.sensors\.displacement_m\.values: must be a non-empty"),
    (_edit('unit = "mm"\n', 'unit = "mm"\ndesign = true\n'), r"sensors\.displacement_m\.design: sensors are the "
                                                              r"machine's"),
    (_edit("range = [0.001, 5]", "range = [5, 0.001]"), r"parameters\.actuator\.stroke\.range: lo must be below"),
    (_edit("n2 = 8", "n3 = 8"), r"controllers\.gpc-rst\.n3: unknown setting"),
    (_edit("n2 = 8", 'n2 = "8"'), r"controllers\.gpc-rst\.n2: must be a whole number"),
    (_edit("[controllers.gpc-rst]", "[controllers.pid]"), r"controllers\.pid: not a registered controller"),
    (_edit('op = "<="', 'op = "<"'), r"criteria\[0\]\.op: '<' is not one of"),
    (_edit('paper = ["mexico"]', 'paper = ["kobe"]'), r"records\.paper: 'kobe' is not one of"),
    (_edit('synthetic_seeds = [4, 5]', 'synthetic_seeds = [4, 4]'), r"records: 'synthetic-4' is named twice"),
    (_edit('[records]', '[records]\nglobs = ["none/*.AT2"]'), r"records\.globs\[0\]: 'none/\*\.AT2' matches no file"),
    (_edit("time_scale = 5", "time_scale = -5"), r"reference\.time_scale: must be > 0"),
    (_edit('length_scale = "time_scale"', 'peak_mm = 5\nlength_scale = 2'), r"give either peak_mm or length_scale"),
])
def test_each_mistake_is_one_line_naming_the_file_and_the_key(text, message):
    with pytest.raises(SpecError, match=message) as info:
        parse_campaign_spec(text, "c.toml")
    assert str(info.value).startswith("c.toml") and "\n" not in str(info.value)


_CRITERION = '[[criteria]]\nmetric = "nrmse"\nop = "<="\nthreshold = 0.2\n'
_FILE = '{ path = "b.txt", component = "EW", units = "g" }'


@pytest.mark.parametrize("text, message", [
    # a scalar, a string or a table where a list is expected
    (_edit("g_levels = [10, 20]", "g_levels = 10"), r"campaign\.g_levels: must be a non-empty list, got 10$"),
    (_edit('benches = ["ideal", "realistic"]', 'benches = "ideal"'), r"campaign\.benches: must be a non-empty list"),
    (_edit('metrics = ["nrmse", "psa_within_10pct"]', 'metrics = "nrmse"'), r"campaign\.metrics: must be a non-emp"),
    (_edit('histories = ["displacement_m"]', 'histories = "displacement_m"'), r"campaign\.histories: must be a list"),
    (_edit('files = ["a.AT2", ' + _FILE + ']', 'files = "a.AT2"'), r"records\.files: must be a list, got 'a\.AT2'"),
    (_edit('paper = ["mexico"]', 'paper = "mexico"'), r"records\.paper: must be a list"),
    (_edit("synthetic_seeds = [4, 5]", "synthetic_seeds = 4"), r"records\.synthetic_seeds: must be a list, got 4"),
    ("criteria = 3\n" + GOOD.replace(_CRITERION, ""), r"c\.toml: criteria: must be a non-empty list, got 3"),
    (_edit("values = [0, 2, 4]", "values = 2"), r"parameters\.sensors\.displacement_m\.values: must be a non-empty"),
    # bad entries of records.files
    (_edit('"a.AT2", ' + _FILE, '"a.AT2", 3'), r"records\.files\[1\]: each entry is a path or .*, got 3$"),
    (_edit('"a.AT2", ' + _FILE, '"a.AT2", { component = "EW" }'), r"records\.files\[1\]: each entry is a path"),
    (_edit('{ path = "b.txt",', '{ path = 3,'), r"records\.files\[1\]\.path: must be a non-empty string, got 3"),
    (_edit('component = "EW"', "component = 1.5"), r"records\.files\[1\]\.component: must be a channel name"),
    (_edit('component = "EW"', "component = true"), r"records\.files\[1\]\.component: must be a channel name"),
    (_edit('units = "g" }', "units = 3 }"), r"records\.files\[1\]\.units: must be a non-empty string, got 3"),
    (_edit('units = "g" }', 'units = "furlongs" }'), r"records\.files\[1\]\.units: .*furlongs"),
    (_edit('units = "g" }', 'units = "g", dt_s = "0.01" }'), r"records\.files\[1\]\.dt_s: must be a finite number"),
    (_edit('units = "g" }', 'units = "g", dt_s = -0.01 }'), r"records\.files\[1\]\.dt_s"),
    (_edit('units = "g" }', 'units = "g", channel = 2 }'), r"records\.files\[1\]\.channel: unknown key"),
    # numbers at the ends of the floats: refused, never inf or nan in SI
    (_edit("low = 60000\nhigh = 120000", "low = -1e308\nhigh = 1e308"),
     r"parameters\.actuator\.bulk_modulus\.low: -1e\+308 psi is beyond any number in SI"),
    (_edit('low = 60000\nhigh = 120000\nunit = "psi"',
           'low = -1e308\nhigh = 1e308\nunit = "Pa"\nrange = [-1e308, 1e308]'),
     r"parameters\.actuator\.bulk_modulus: high - low is beyond any number"),
    (_edit("high = 120000", "high = inf"), r"bulk_modulus\.high: must be a finite number, got inf"),
    (_edit("mean = 15", "mean = nan"), r"parameters\.table\.table_mass\.mean: must be a finite number, got nan"),
    (_edit("samples = 7", "samples = 1e308"), r"campaign\.samples: must be a whole number >= 1, got 1e\+308"),
    (_edit("g_levels = [10, 20]", "g_levels = [1e308]"), r"campaign\.g_levels: 1e\+308 must be 0 \(not spinning\)"),
    (_edit("threshold = 0.2", "threshold = -inf"), r"criteria\[0\]\.threshold: must be a finite number, got -inf"),
    (_edit("rate_hz = 2500", "rate_hz = 1e308"), r"records\.synthetic_duration_s: 12 s is .* samples at model scale"),
    # wrong types
    (_edit("samples = 7", 'samples = "7"'), r"campaign\.samples: must be a whole number >= 1, got '7'"),
    (_edit("seed = 3", "seed = 1.5"), r"campaign\.seed: must be a whole number >= 0, got 1\.5"),
    (_edit("seed = 3", "seed = 1e40"), r"campaign\.seed: must be a whole number >= 0"),
    (_edit('name = "t"', "name = 3"), r"campaign\.name: must be a non-empty string, got 3"),
    (_edit('name = "t"', 'name = "t"\nparameters_file = 3'), r"campaign\.parameters_file: must be a path"),
    (_edit("dither = 4.0", 'dither = "4"'), r"campaign\.dither: '4' is not one of none, auto"),
    (_edit("dither = 4.0", "dither = true"), r"campaign\.dither: must be a finite number, got True"),
    (_edit('name = "t"', 'name = "t"\nfriction = "yes"'), r"campaign\.friction: must be true or false"),
    (_edit("iterations = 2", "iterations = 1000"), r"campaign\.iterations: 1000 is more than the 10 allowed"),
    (_edit("iterations = 2", "iterations = [2]"), r"campaign\.iterations: must be a whole number >= 1"),
    (_edit("n2 = 8", "n2 = 8.5"), r"controllers\.gpc-rst\.n2: must be a whole number, got 8\.5"),
    (_edit("[controllers.gpc-rst]\nn2 = 8", "[controllers]\ngpc-rst = 8"), r"controllers\.gpc-rst: must be a table"),
    (_edit("threshold = 0.2", 'threshold = "0.2"'), r"criteria\[0\]\.threshold: must be a finite number, got '0\.2'"),
    (_edit("threshold = 0.2", "threshold = 0.2\nlabel = 4"), r"criteria\[0\]\.label: must be a non-empty string"),
    (_edit("time_scale = 5", 'time_scale = "G"'), r"reference\.time_scale: must be a finite number, got 'G'"),
    (_edit("rate_hz = 2500", 'rate_hz = 2500\ntrim = "x"'), r"reference\.trim: must be a finite number, got 'x'"),
    (_edit("rate_hz = 2500", "rate_hz = 2500\ntrim = 0"), r"reference\.trim: a fraction of the peaks in \(0, 1\)"),
    (_edit("rate_hz = 2500", "rate_hz = 2500\ntrim = true"), r"reference\.trim: must be a finite number, got True"),
    (_edit('unit = "psi"', "unit = 3"), r"parameters\.actuator\.bulk_modulus\.unit: must be a unit \(a string\)"),
    (_edit('unit = "mm"\n', 'unit = "mm"\ndesign = "yes"\n'), r"sensors\.displacement_m\.design: must be true or"),
    (_edit("range = [0.001, 5]", 'range = [0.001, "5"]'), r"parameters\.actuator\.stroke\.range: must be a finite"),
    (_edit("range = [0.001, 5]", "range = 5"), r"parameters\.actuator\.stroke\.range: must be \[lo, hi\]"),
    (_edit('[parameters."actuator.stroke"]\ndist = "fixed"', '[parameters."actuator.stroke"]\ndist = 3'),
     r"parameters\.actuator\.stroke\.dist: 3 is not one of fixed"),
    ("controllers = 3\n[campaign]\n", r"c\.toml: controllers: must be a table"),
    ("records = [1]\n[campaign]\n", r"c\.toml: records: must be a table"),
])
def test_every_entry_is_type_checked_in_one_line_naming_the_file_and_the_key(text, message):
    """Issue 22: scalars for lists, bad file entries, ±1e308 and wrong types were tracebacks (TypeError, ...)."""
    with pytest.raises(SpecError, match=message) as info:
        parse_campaign_spec(text, "c.toml")
    assert str(info.value).startswith("c.toml: ") and "\n" not in str(info.value) and len(str(info.value)) < 400


@pytest.mark.parametrize("entry, message", [
    ('[parameters."centrifuge.g_level"]\ndist = "list"\nvalues = [10, 20]',
     r"parameters\.centrifuge\.g_level: cannot be drawn: a run's g-level is one of campaign\.g_levels"),
    ('[parameters."laminar_box.n_plates"]\ndist = "uniform"\nlow = 10\nhigh = 20',
     r"parameters\.laminar_box\.n_plates\.dist: a count is drawn with dist = 'fixed' or 'list'"),
    ('[parameters."laminar_box.n_plates"]\ndist = "list"\nvalues = [10, 12.5]',
     r"parameters\.laminar_box\.n_plates: 12\.5 is not a whole number"),
    ('[parameters."laminar_box.shear_wave_velocity"]\ndist = "uniform"\nlow = 100\nhigh = 200',
     r"laminar_box\.shear_wave_velocity: cannot be drawn on bench 'ideal': its rigid plant does not read it"),
])
def test_a_drawn_key_no_run_would_play_is_refused_with_the_reason(entry, message):
    """Issue 22: a drawn centrifuge.g_level was reported beside a result computed at the nominal g-level."""
    with pytest.raises(SpecError, match=message):
        parse_campaign_spec(f"[campaign]\ng_levels = [10]\n{entry}\n", "c.toml")


def test_drawn_friction_is_refused_without_friction_or_at_0_g():
    entry = '[parameters."valve.friction_per_acceleration"]\ndist = "uniform"\nlow = 0.0001\nhigh = 0.001\n'
    with pytest.raises(SpecError, match=r"friction_per_acceleration: cannot be drawn with campaign\.friction = false"):
        parse_campaign_spec(f"[campaign]\nfriction = false\n{entry}", "c.toml")
    with pytest.raises(SpecError, match=r"friction_per_acceleration: cannot be drawn with a g-level of 0"):
        parse_campaign_spec(f"[campaign]\ng_levels = [0, 10]\n{entry}", "c.toml")


@pytest.mark.parametrize("text, message", [
    ("[campaign]\nsamples = 10000000\n", r"campaign\.samples: 10000000 draws make 20000000 runs .* more than the "
                                         r"1000000 a campaign may have"),
    ("[campaign]\n[records]\nsynthetic_duration_s = 1e7\n",
     r"records\.synthetic_duration_s: 1e\+07 s is more than the 100000 s"),
    ("[campaign]\n[records]\nsynthetic_duration_s = 1e5\n",
     r"records\.synthetic_duration_s: 100000 s is 5e\+07 samples at model scale at 10 g"),
    ("[campaign]\n[records]\nsynthetic_seeds = [0, 1]\n[reference]\nrate_hz = 1e9\n",
     r"records\.synthetic_duration_s: 20 s is 2e\+09 samples at model scale"),
])
def test_a_campaign_too_big_for_the_machine_is_refused_before_anything_is_allocated(text, message):
    """Issue 22: samples = 10**7 and synthetic_duration_s = 1e7 took GBs before any refusal (the bounds: spec.py)."""
    tracemalloc.start()
    try:
        with pytest.raises(SpecError, match=message):
            parse_campaign_spec(text, "c.toml")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6  # bytes: a spec's parse, nowhere near the GBs the campaign would take


def test_with_samples_refuses_too_many_runs_too():
    spec = parse_campaign_spec("[campaign]\n", "c.toml")
    with pytest.raises(SpecError, match=r"^samples: 10000000 draws make 20000000 runs"):
        spec.with_samples(10**7)


def _records_folder(tmp_path):
    (tmp_path / "recs" / "sub").mkdir(parents=True)
    for name in ("b.AT2", "a.AT2", "sub/c.AT2", "notes.md"):
        (tmp_path / "recs" / name).write_text("x")
    (tmp_path / "specs").mkdir()
    return tmp_path / "recs"


def test_record_globs_are_absolute_or_relative_to_the_spec_folder(tmp_path, monkeypatch):
    """Issue 22: an absolute glob was a traceback (pathlib's 'Non-relative patterns are unsupported')."""
    recs = _records_folder(tmp_path)
    monkeypatch.chdir(recs / "sub")  # not the spec's folder: relative globs do not depend on it
    spec = tmp_path / "specs" / "c.toml"
    spec.write_text(f'[campaign]\n[records]\nglobs = ["../recs/*.AT2", "{recs.as_posix()}/**/c.AT2"]\n')
    records = load_campaign_spec(spec).records
    assert [r.label for r in records] == ["a.AT2", "b.AT2", "c.AT2"]
    assert [r.path.resolve() for r in records] == [recs / "a.AT2", recs / "b.AT2", recs / "sub" / "c.AT2"]


@pytest.mark.parametrize("records, message", [
    ('globs = ["*.AT2"]', r"records\.globs\[0\]: '\*\.AT2' matches no file in .*specs \(the spec's folder\)$"),
    ('globs = ["../recs/*.md"]', r"globs\[0\]: '\.\./recs/\*\.md' matches no record file, only folders or \.md "
                                 r"notes, in .*specs \(the spec's folder\)$"),
    ('globs = ["../recs/s*"]', r"globs\[0\]: '\.\./recs/s\*' matches no record file, only folders or \.md "
                               r"notes, in .*specs \(the spec's folder\)$"),
    ('globs = ["{recs}/*.txt"]', r"records\.globs\[0\]: '.*/recs/\*\.txt' matches no file$"),
    ("globs = []", r"records: globs name no record; name one, or leave \[records\] out"),
    ("files = []\nsynthetic_seeds = []", r"records: files, synthetic_seeds name no record"),
])
def test_a_record_selection_that_matches_nothing_is_refused(tmp_path, records, message):
    """Issue 22: a glob matching nothing ran every run on the built-in synthetic motion and exited 0."""
    recs = _records_folder(tmp_path)
    spec = tmp_path / "specs" / "c.toml"
    spec.write_text("[campaign]\n[records]\n" + records.replace("{recs}", recs.as_posix()) + "\n")
    with pytest.raises(SpecError, match=message):
        load_campaign_spec(spec)


def test_an_unreadable_spec_names_the_file(tmp_path):
    with pytest.raises(SpecError, match="cannot read the campaign spec"):
        load_campaign_spec(tmp_path / "missing.toml")
    (tmp_path / "latin1.toml").write_bytes(b"[campaign]\nname = '\xe9'\n")
    with pytest.raises(SpecError, match="latin1.toml: not UTF-8"):
        load_campaign_spec(tmp_path / "latin1.toml")


def test_the_shipped_example_reads():
    from pathlib import Path

    spec = load_campaign_spec(Path(__file__).resolve().parents[2] / "examples" / "robustness.toml")
    runs = spec.samples * len(spec.controllers) * len(spec.g_levels) * len(spec.records) * len(spec.benches)
    assert 150 <= runs <= 250 and all(math.isfinite(c["threshold"]) for c in spec.criteria)
