"""Campaign specs: what a TOML spec says, in SI, and a clear error naming the file and the key for each mistake."""

from __future__ import annotations

import math

import pytest

from shaketable.campaign import SpecError, load_campaign_spec, parse_campaign_spec
from shaketable.campaign.spec import METRICS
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
    assert spec.metrics == METRICS and spec.histories == ()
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
    (_edit('[records]', '[records]\nglobs = ["none/*.AT2"]'), r"records\.globs: 'none/\*\.AT2' matches no file"),
    (_edit("time_scale = 5", "time_scale = -5"), r"reference\.time_scale: must be > 0"),
    (_edit('length_scale = "time_scale"', 'peak_mm = 5\nlength_scale = 2'), r"give either peak_mm or length_scale"),
])
def test_each_mistake_is_one_line_naming_the_file_and_the_key(text, message):
    with pytest.raises(SpecError, match=message) as info:
        parse_campaign_spec(text, "c.toml")
    assert str(info.value).startswith("c.toml") and "\n" not in str(info.value)


def test_an_unreadable_spec_names_the_file(tmp_path):
    with pytest.raises(SpecError, match="cannot read the campaign spec"):
        load_campaign_spec(tmp_path / "missing.toml")
    (tmp_path / "latin1.toml").write_bytes(b"[campaign]\nname = '\xe9'\n")
    with pytest.raises(SpecError, match="latin1.toml: not UTF-8"):
        load_campaign_spec(tmp_path / "latin1.toml")


def test_the_shipped_example_reads():
    from pathlib import Path

    spec = load_campaign_spec(Path(__file__).resolve().parents[1] / "examples" / "robustness.toml")
    runs = spec.samples * len(spec.controllers) * len(spec.g_levels) * len(spec.records) * len(spec.benches)
    assert 150 <= runs <= 250 and all(math.isfinite(c["threshold"]) for c in spec.criteria)
