"""The campaign spec: a TOML file saying what varies, what is run and what is kept.

Layout (every table optional but ``[campaign]``; units as in a parameter file,
:mod:`shaketable.units`; paths and globs absolute, or relative to the spec's folder)::

    [campaign]
    name = "robustness"
    samples = 50            # draws of the varied parameters (Monte Carlo)
    seed = 2026             # numpy SeedSequence entropy
    parameters_file = "my.toml"   # base parameter set (default: the shipped one)
    g_levels = [10, 20]
    benches = ["ideal"]     # presets of shaketable.machine
    drive = "none"          # a drive of shaketable.drive.DRIVES: none | inverse | feedforward | iteration | ...
    iterations = 3          # runs corrected, with a drive that corrects itself (at most MAX_ITERATIONS)
    dither = "auto"         # none | auto | a current in mA
    friction = true
    metrics = ["nrmse", "psa_within_10pct"]   # kept, and the only ones computed (default: every metric of
                                              # shaketable.metrics.METRICS, the registered ones included)
    histories = ["displacement_m"]            # channels kept, one NPZ per run

    [reference]             # Table 1 scaling of each record
    time_scale = "g"        # "g" (N_t = N, Table 1) or a number
    peak_mm = 5.0           # normalise the peak displacement (or length_scale = "time_scale" | number)
    rate_hz = 5000.0
    trim = 1e-3

    [records]
    files = ["a.AT2", { path = "sct.txt", component = "EW", units = "g", dt_s = 0.01 }]
    globs = ["records/*.AT2", "/data/quakes/**/*.AT2"]   # each must match a record file (not .md)
    paper = ["mexico"]      # found in SHAKETABLE_RECORDS
    synthetic_seeds = [0, 1]
    synthetic_duration_s = 20.0   # without any record key: one synthetic motion, seed 0

    [parameters."actuator.bulk_modulus"]   # a dotted key of the parameter file
    dist = "uniform"        # fixed | list | uniform | normal | lognormal
    low = 70000
    high = 130000
    unit = "psi"
    design = false          # true: the controller is designed knowing the drawn value

    [parameters."sensors.displacement_m"]  # sensor noise RMS, as shaketable.sensors.Sensors
    dist = "list"
    values = [0.0, 2.0]
    unit = "mm"

    [controllers.gpc-rst]   # registered controllers and their settings
    n2 = 8

    [[criteria]]            # acceptance criteria of the robustness tables
    metric = "psa_within_10pct"
    op = ">="               # default: the metric's better way (<= lower, >= higher is better)
    threshold = 0.8

Every mistake is a :class:`SpecError` naming the file, the key and the reason,
raised before anything is computed or allocated (:func:`parse_campaign_spec`;
what needs the records and the parameter file, :func:`shaketable.campaign.run.prepare`,
before any worker starts). Sizes are bounded so that a campaign fits a
24 GiB machine of a few workers (measured: a run holds about 155 bytes per
reference sample per simulation it keeps, up to 620 with the iterated drive of
3 corrections; the parent about 120-290 bytes per reference sample of each
record and g-level, and every worker a copy; planning takes 0.7 kB and 1.2 ms a
run): :data:`MAX_RUNS`, :data:`MAX_ITERATIONS`, :data:`MAX_REFERENCE_SAMPLES`
and :data:`MAX_CAMPAIGN_SAMPLES`.

A drawn key that no run would play is refused rather than reported beside a
result that does not depend on it: ``centrifuge.g_level`` (the g-levels are
``campaign.g_levels``: a run's reference is scaled and its controller designed
at its g-level), a key only some plant models read (:data:`MODEL_KEYS`) when a
bench of the campaign is of another model, the valve friction's keys
(:data:`FRICTION_KEYS`) with ``friction = false`` or a g-level of 0 (eq. 2's
friction scales with the g-level), and a count (``laminar_box.n_plates``,
``sensors.delay_samples``) drawn from a continuous distribution or given a
value that is not a whole number.
"""

from __future__ import annotations

import dataclasses
import glob
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..machine import BENCHES
from ..controllers.registry import CONTROLLERS
from ..errors import ShaketableError, SpecError, UnitError
from ..metrics import PSA_TOLERANCE, metric_names, metric_spec
from ..motion import PAPER_EARTHQUAKES
from ..motion.records import MAX_SAMPLES, acceleration_unit, check_time_step
from ..motion.scaling import default_time_scale
from ..params import parameter_fields, parameter_ranges
from ..sensors import Sensors
from ..settings import setting_fields
from ..units import si_unit, to_si

#: Dimension of each sensor field that a campaign may vary (``sensors.<field>``).
SENSOR_DIMENSIONS = {"displacement_m": "length", "velocity_m_s": "velocity", "acceleration_m_s2": "acceleration",
                     "load_pressure_pa": "pressure", "spool": "dimensionless", "delay_samples": "count"}

#: Histories a run may keep (:meth:`shaketable.simulate.SimulationResult.columns` and the desired motion).
HISTORIES = ("t_s", "reference_m", "displacement_m", "velocity_m_s", "acceleration_m_s2", "load_pressure_pa",
             "spool", "current_a", "command_a", "desired_m", "desired_acceleration_m_s2")

#: Criteria used when the spec gives none: the issue-10 targets of a good shake.
DEFAULT_CRITERIA = (
    {"metric": "psa_within_10pct", "op": ">=", "threshold": 0.8,
     "label": f"PSA within ±{PSA_TOLERANCE:.0%} at 80 % of the periods"},
    {"metric": "nrmse", "op": "<=", "threshold": 0.1, "label": "displacement NRMSE <= 0.1"},
)

#: Most runs a campaign may have (draws × controllers × g-levels × records × benches): its plan then holds
#: about 0.7 GB and takes some 20 min to make, its runs 1.6 h on two cores at 173 runs/s.
MAX_RUNS = 1_000_000

#: Most corrections of the iterated drive (every run of it is kept until the last is scored).
MAX_ITERATIONS = 10

#: Most samples of one model-scale reference (a run): 400 s at the default 5 kHz, i.e. 400 s of prototype
#: motion at 1 g and 400 N s at N g; a run then holds up to 0.3 GB, 3.4 GB iterated 10 times.
MAX_REFERENCE_SAMPLES = 2_000_000

#: Most samples of all the references together (every record at every g-level: the parent and every worker hold
#: them all, about 2.9 GB each at most): the package's bound on any history built from a record.
MAX_CAMPAIGN_SAMPLES = MAX_SAMPLES

#: Time step of the synthetic motion (:func:`shaketable.motion.synthetic_record`'s default), s.
SYNTHETIC_DT_S = 0.01

#: Keys that only some plant models read, and those models: the rigid payload of eq. 7 carries the box's mass
#: but not its shear stiffness nor its damping.
MODEL_KEYS = {"laminar_box.shear_wave_velocity": ("laminar",), "laminar_box.damping_ratio": ("laminar",)}

#: Keys of eq. 2's valve friction (zero without friction, and at 0 g).
FRICTION_KEYS = ("valve.friction_per_acceleration", "valve.stribeck_ratio", "valve.stribeck_velocity")

#: Why each drawn key no run would play is refused (module docstring).
NOT_DRAWN = {"centrifuge.g_level": "a run's g-level is one of campaign.g_levels (its reference is scaled and its "
                                   "controller designed at it): list the g-levels there"}

_DIST_FIELDS = {"fixed": ("value",), "list": ("values",), "uniform": ("low", "high"), "normal": ("mean", "std"),
                "lognormal": ("median", "sigma")}


_KIND_NAMES = {float: "a number", int: "a whole number", str: "a string", bool: "true or false"}



@dataclass(frozen=True)
class Distribution:
    """How one parameter varies; numbers in SI (``sigma`` of a lognormal: of the natural log, no unit).

    Attributes
    ----------
    key : str
        Dotted key: ``section.name`` of the parameter file, or ``sensors.<field>``.
    kind : str
        ``fixed``, ``list``, ``uniform``, ``normal`` or ``lognormal``.
    args : tuple of float
        ``(value,)``, the list's values, ``(low, high)``, ``(mean, std)``, ``(median, sigma)``.
    design : bool
        Whether the controller is designed knowing the drawn value (else only the machine has it).
    range : tuple of float or None
        A widened range for the parameter file's check, SI (``range = [lo, hi]`` in the entry's unit).
    """

    key: str
    kind: str
    args: tuple[float, ...]
    design: bool = False
    range: tuple[float, float] | None = None

    @property
    def varies(self) -> bool:
        """Whether draws can differ."""
        return self.kind not in ("fixed",) and not (self.kind == "list" and len(set(self.args)) == 1)


@dataclass(frozen=True)
class RecordSource:
    """One record of the campaign: a file (with its channel options), a paper earthquake or a synthetic seed."""

    label: str
    path: Path | None = None
    paper: str | None = None
    seed: int | None = None
    duration_s: float = 20.0
    component: str | int | None = None
    units: str | None = None
    dt_s: float | None = None


@dataclass(frozen=True)
class ReferenceRule:
    """How each record becomes the table's reference (:func:`~shaketable.motion.prepare_reference`).

    ``time_scale`` None is Table 1's ``N_t = N``; ``peak_m`` normalises the
    peak displacement (then ``length_scale`` is 1), else ``length_scale``
    (None: the time scale) applies.
    """

    time_scale: float | None = None
    length_scale: float | None = None
    peak_m: float | None = 0.005
    sample_time_s: float = 2e-4
    trim: float | None = 1e-3


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign spec (module docstring)."""

    name: str
    origin: str
    samples: int
    seed: int
    parameters_file: Path | None
    distributions: tuple[Distribution, ...]
    records: tuple[RecordSource, ...]
    g_levels: tuple[float, ...]
    reference: ReferenceRule
    controllers: tuple[tuple[str, Any], ...]
    benches: tuple[str, ...] = ("ideal",)
    drive: str = "none"
    iterations: int = 3
    dither: str | float = "auto"
    friction: bool = True
    metrics: tuple[str, ...] = field(default_factory=metric_names)  # every metric of the catalogue
    histories: tuple[str, ...] = ()
    criteria: tuple[dict, ...] = DEFAULT_CRITERIA

    def with_samples(self, samples: int) -> CampaignSpec:
        """The same campaign with another number of draws (the first draws are the same)."""
        if isinstance(samples, bool) or not (isinstance(samples, int) and samples >= 1):
            raise SpecError(f"samples: must be a whole number >= 1, got {samples!r}")
        spec = dataclasses.replace(self, samples=samples)
        _check_runs(spec, "samples")
        return spec

    @property
    def runs(self) -> int:
        """Runs of the campaign: draws × controllers × g-levels × records × benches."""
        return self.samples * len(self.controllers) * len(self.g_levels) * len(self.records) * len(self.benches)


def load_campaign_spec(path: str | Path) -> CampaignSpec:
    """Read and check a campaign spec file (module docstring)."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise SpecError(f"{path}: cannot read the campaign spec ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not UTF-8 text; save the spec as UTF-8") from None
    return parse_campaign_spec(text, str(path), path.parent)


def parse_campaign_spec(text: str, origin: str = "<string>", base: Path = Path(".")) -> CampaignSpec:
    """Parse the TOML text of a campaign spec; relative paths are taken from ``base``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{origin}: not valid TOML ({exc})") from None
    _known(data, ("campaign", "reference", "records", "parameters", "controllers", "criteria"), origin, "")
    camp = _table(data, "campaign", origin, required=True)
    _known(camp, ("name", "samples", "seed", "parameters_file", "g_levels", "benches", "drive", "iterations",
                  "dither", "friction", "metrics", "histories"), origin, "campaign.")
    g_levels = tuple(_number(g, "campaign.g_levels", origin)
                     for g in _list(camp, "g_levels", origin, [10.0], "campaign."))
    highest = parameter_ranges()["centrifuge.g_level"][1]
    for g in g_levels:
        if not (g == 0.0 or 1.0 <= g <= highest):
            raise SpecError(f"{origin}: campaign.g_levels: {g:g} must be 0 (not spinning) or 1 to {highest:g}")
    benches = tuple(_choice(b, BENCHES, "campaign.benches", origin)
                    for b in _list(camp, "benches", origin, ["ideal"], "campaign."))
    for key, values in (("g_levels", g_levels), ("benches", benches)):
        if len(set(values)) != len(values):
            raise SpecError(f"{origin}: campaign.{key}: {next(v for v in values if values.count(v) > 1)!r} is given "
                            "twice")
    params_file = camp.get("parameters_file")
    if params_file is not None and not isinstance(params_file, str):
        raise SpecError(f"{origin}: campaign.parameters_file: must be a path (a string)")
    dither = camp.get("dither", "auto")
    if isinstance(dither, str):
        dither = _choice(dither, ("none", "auto"), "campaign.dither", origin)
    else:
        dither = _number(dither, "campaign.dither", origin) * 1e-3
        if dither < 0.0:
            raise SpecError(f"{origin}: campaign.dither: a current in mA must be >= 0")
    friction = camp.get("friction", True)
    if not isinstance(friction, bool):
        raise SpecError(f"{origin}: campaign.friction: must be true or false")
    criteria = tuple(_criterion(c, i, origin)
                     for i, c in enumerate(_list(data, "criteria", origin, list(DEFAULT_CRITERIA))))
    known = metric_names()  # the catalogue as it is now: a metric registered after import included
    metrics = tuple(_choice(m, known, "campaign.metrics", origin)
                    for m in _list(camp, "metrics", origin, known, "campaign."))
    for c in criteria:
        if c["metric"] not in metrics:
            raise SpecError(f"{origin}: criteria: metric {c['metric']!r} is not among campaign.metrics")
    from ..drive import DRIVES  # the registry as it is now (a drive registered by the user's code included)

    drive = _choice(camp.get("drive", "none"), tuple(DRIVES), "campaign.drive", origin)
    reference = _reference(_table(data, "reference", origin), origin)
    parameters = _table(data, "parameters", origin)
    spec = CampaignSpec(
        name=_string(camp.get("name", Path(origin).stem), "campaign.name", origin),
        origin=origin,
        samples=_count(camp.get("samples", 1), "campaign.samples", origin, 1),
        seed=_count(camp.get("seed", 0), "campaign.seed", origin, 0),
        parameters_file=None if params_file is None else base / params_file,
        distributions=tuple(_distribution(k, v, origin, benches, friction, g_levels) for k, v in parameters.items()),
        records=_records(_table(data, "records", origin), origin, base, reference, g_levels),
        g_levels=g_levels,
        reference=reference,
        controllers=_controllers(_table(data, "controllers", origin), origin),
        benches=benches,
        drive=drive,
        iterations=_count(camp.get("iterations", 3), "campaign.iterations", origin, 1, MAX_ITERATIONS),
        dither=dither, friction=friction, metrics=metrics,
        histories=tuple(_choice(h, HISTORIES, "campaign.histories", origin)
                        for h in _list(camp, "histories", origin, [], "campaign.")),
        criteria=criteria,
    )
    _check_runs(spec, "campaign.samples", origin)
    return spec


def _check_runs(spec: CampaignSpec, key: str, origin: str | None = None) -> None:
    """Refuse more than :data:`MAX_RUNS` runs, naming ``key`` (the draws)."""
    if spec.runs > MAX_RUNS:
        where = f"{origin}: {key}" if origin else key
        raise SpecError(f"{where}: {spec.samples} draws make {spec.runs} runs (× {len(spec.controllers)} "
                        f"controllers × {len(spec.g_levels)} g-levels × {len(spec.records)} records × "
                        f"{len(spec.benches)} benches), more than the {MAX_RUNS} a campaign may have: split it")


def model_time_scale(rule: ReferenceRule, g_level: float) -> float:
    """The time scale N_t a reference of ``rule`` is played at, at ``g_level``
    (:func:`~shaketable.motion.scaling.default_time_scale`)."""
    return default_time_scale(g_level, rule.time_scale)


def _known(table: dict, keys: tuple[str, ...], origin: str, prefix: str) -> None:
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise SpecError(f"{origin}: {prefix}{unknown[0]}: unknown key (known: {', '.join(keys)})")


def _table(data: dict, key: str, origin: str, required: bool = False) -> dict:
    if key not in data:
        if required:
            raise SpecError(f"{origin}: missing table [{key}]")
        return {}
    if not isinstance(data[key], dict):
        raise SpecError(f"{origin}: {key}: must be a table")
    return data[key]


def _list(table: dict, key: str, origin: str, default, prefix: str = "") -> list:
    """``table[key]`` (or ``default``) as a list: a scalar, a table or, where the default is not empty, an empty list
    is refused naming ``prefix + key``."""
    value = table.get(key, default)
    if not isinstance(value, (list, tuple)) or not value and default:
        raise SpecError(f"{origin}: {prefix}{key}: must be a {'non-empty ' if default else ''}list, got "
                        f"{_shown(value)}")
    return list(value)


def _shown(value) -> str:
    """``repr(value)``, cut to 60 characters (a message stays one short line)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value, key: str, origin: str) -> float:
    number = None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            number = float(value)
        except OverflowError:  # an integer beyond any float
            pass
    if number is None or not math.isfinite(number):
        raise SpecError(f"{origin}: {key}: must be a finite number, got {_shown(value)}")
    return number


def _count(value, key: str, origin: str, lowest: int, highest: int = 2**63 - 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lowest:
        raise SpecError(f"{origin}: {key}: must be a whole number >= {lowest}, got {_shown(value)}")
    if value > highest:
        raise SpecError(f"{origin}: {key}: {value} is more than the {highest} allowed")
    return value


def _string(value, key: str, origin: str) -> str:
    if not isinstance(value, str) or not value:
        raise SpecError(f"{origin}: {key}: must be a non-empty string, got {_shown(value)}")
    return value


def _choice(value, choices, key: str, origin: str) -> str:
    if not isinstance(value, str) or value not in choices:
        raise SpecError(f"{origin}: {key}: {_shown(value)} is not one of {', '.join(choices)}")
    return value


def _dimension(key: str, origin: str) -> str:
    """The quantity of a dotted parameter key (for its units)."""
    section, _, name = key.partition(".")
    if section == "sensors":
        if name not in SENSOR_DIMENSIONS:
            raise SpecError(f"{origin}: parameters.{key}: unknown sensor (known: {', '.join(SENSOR_DIMENSIONS)})")
        return SENSOR_DIMENSIONS[name]
    sections = parameter_fields()
    if section not in sections:
        raise SpecError(f"{origin}: parameters.{key}: unknown section {section!r} (known: "
                        f"{', '.join([*sections, 'sensors'])})")
    fields = sections[section]
    if name not in fields:
        raise SpecError(f"{origin}: parameters.{key}: unknown key (known: {', '.join(fields)})")
    dimension = fields[name]["dimension"]
    if dimension == "choice":
        raise SpecError(f"{origin}: parameters.{key}: a choice cannot be drawn; set it in campaign.parameters_file")
    return dimension


def _played(key: str, kind: str, dimension: str, where: str, benches: tuple[str, ...], friction: bool,
            g_levels: tuple[float, ...]) -> None:
    """Refuse a drawn key that some run of the campaign would not play (module docstring)."""
    if key in NOT_DRAWN:
        raise SpecError(f"{where}: cannot be drawn: {NOT_DRAWN[key]}")
    for bench in benches:
        model = BENCHES[bench].model
        if model not in MODEL_KEYS.get(key, (model,)):
            raise SpecError(f"{where}: cannot be drawn on bench {bench!r}: its {model} plant does not read it (only "
                            f"the {', '.join(MODEL_KEYS[key])} plant does); run those benches in a campaign of "
                            "their own")
    if key in FRICTION_KEYS and not friction:
        raise SpecError(f"{where}: cannot be drawn with campaign.friction = false: the plant has no valve friction")
    if key in FRICTION_KEYS and 0.0 in g_levels:
        raise SpecError(f"{where}: cannot be drawn with a g-level of 0 in campaign.g_levels: eq. 2's valve friction "
                        "scales with the g-level and is zero at 0 g")
    if kind not in ("fixed", "list") and dimension == "count":
        raise SpecError(f"{where}.dist: a count is drawn with dist = 'fixed' or 'list' of whole numbers, not "
                        f"{kind!r}")


def _distribution(key: str, entry, origin: str, benches: tuple[str, ...], friction: bool,
                  g_levels: tuple[float, ...]) -> Distribution:
    where = f"{origin}: parameters.{key}"
    dimension = _dimension(key, origin)
    if not isinstance(entry, dict):
        raise SpecError(f"{where}: must be a table with dist = ...")
    kind = _choice(entry.get("dist"), tuple(_DIST_FIELDS), f"parameters.{key}.dist", origin)
    fields = _DIST_FIELDS[kind]
    _known(entry, ("dist", "unit", "design", "range", *fields), origin, f"parameters.{key}.")
    _played(key, kind, dimension, where, benches, friction, g_levels)
    unit = entry.get("unit", si_unit(dimension))
    if not isinstance(unit, str):
        raise SpecError(f"{where}.unit: must be a unit (a string), got {_shown(unit)}")
    design = entry.get("design", False)
    if not isinstance(design, bool):
        raise SpecError(f"{where}.design: must be true or false")
    if design and key.startswith("sensors."):
        raise SpecError(f"{where}.design: sensors are the machine's, a design does not know them")
    missing = [f for f in fields if f not in entry]
    if missing:
        raise SpecError(f"{where}: dist = {kind!r} needs {', '.join(fields)} (missing {missing[0]})")

    def si(value, name: str) -> float:
        try:
            number = to_si(_number(value, f"parameters.{key}.{name}", origin), unit, dimension)
        except UnitError as exc:
            raise SpecError(f"{where}.unit: {exc}") from None
        if not math.isfinite(number):
            raise SpecError(f"{where}.{name}: {_shown(value)} {unit} is beyond any number in SI")
        return number

    if kind == "list":
        values = entry["values"]
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}.values: must be a non-empty list of numbers")
        args = tuple(si(v, "values") for v in values)
    elif kind == "lognormal":
        args = (si(entry["median"], "median"), _number(entry["sigma"], f"parameters.{key}.sigma", origin))
    else:
        args = tuple(si(entry[f], f) for f in fields)
    if kind == "uniform" and not args[0] < args[1]:
        raise SpecError(f"{where}: low must be below high")
    if kind == "uniform" and not math.isfinite(args[1] - args[0]):
        raise SpecError(f"{where}: high - low is beyond any number; draw within the key's range")
    if kind == "normal" and not args[1] > 0.0:
        raise SpecError(f"{where}.std: must be > 0")
    if kind == "lognormal" and not (args[0] > 0.0 and args[1] > 0.0):
        raise SpecError(f"{where}: median and sigma must be > 0")
    widened = None
    if "range" in entry:
        given = entry["range"]
        if not isinstance(given, list) or len(given) != 2:
            raise SpecError(f"{where}.range: must be [lo, hi] in the entry's unit")
        widened = (si(given[0], "range"), si(given[1], "range"))
        if not widened[0] < widened[1]:
            raise SpecError(f"{where}.range: lo must be below hi")
    lo, hi = widened or parameter_ranges().get(key, (0.0, math.inf))[:2]
    bounded = {"fixed": args, "list": args, "uniform": args}.get(kind, ())
    for value in bounded:
        if not lo <= value <= hi:
            raise SpecError(f"{where}: {value:.6g} {si_unit(dimension)} is outside the key's range {lo:.4g} to "
                            f"{hi:.4g} (widen it with range = [lo, hi])")
        if dimension == "count" and value != int(value):
            raise SpecError(f"{where}: {value:g} is not a whole number (a count)")
        if key.startswith("sensors."):
            name = key.partition(".")[2]
            field_value: dict[str, Any] = {name: int(value) if dimension == "count" else value}
            try:
                Sensors(**field_value)
            except ShaketableError as exc:
                raise SpecError(f"{where}: {exc}") from None
    return Distribution(key, kind, args, design, widened)


def _file_entry(entry, index: int, origin: str, base: Path) -> RecordSource:
    """One entry of ``records.files``: a path, or a table of the path and the channel options."""
    key = f"records.files[{index}]"
    if isinstance(entry, str):
        entry = {"path": entry}
    if not isinstance(entry, dict) or "path" not in entry:
        raise SpecError(f"{origin}: {key}: each entry is a path or {{ path = ..., component = ... }}, got "
                        f"{_shown(entry)}")
    _known(entry, ("path", "component", "units", "dt_s"), origin, f"{key}.")
    path = base / _string(entry["path"], f"{key}.path", origin)
    component, units, dt_s = entry.get("component"), entry.get("units"), entry.get("dt_s")
    if component is not None and (isinstance(component, bool) or not isinstance(component, (str, int))):
        raise SpecError(f"{origin}: {key}.component: must be a channel name or a column number, got "
                        f"{_shown(component)}")
    try:
        if units is not None:
            acceleration_unit(_string(units, f"{key}.units", origin), f"{origin}: {key}.units")
        if dt_s is not None:
            dt_s = _number(dt_s, f"{key}.dt_s", origin)
            check_time_step(dt_s, f"{origin}: {key}.dt_s")
    except ShaketableError as exc:
        raise SpecError(str(exc)) from None
    return RecordSource(path.name, path=path, component=component, units=units, dt_s=dt_s)


def _glob(pattern: str, index: int, origin: str, base: Path) -> list[RecordSource]:
    """The record files a pattern of ``records.globs`` matches (absolute, or relative to ``base``), sorted;
    refused when it matches none (folders and ``.md`` notes are not records)."""
    key = f"records.globs[{index}]"
    pattern = _string(pattern, key, origin)
    found = sorted(Path(base, p) for p in glob.glob(pattern, root_dir=base, recursive=True))
    files = [p for p in found if p.is_file() and p.suffix.lower() != ".md"]
    if not files:
        where = "" if Path(pattern).is_absolute() else f" in {base.resolve()} (the spec's folder)"
        what = "no record file, only folders or .md notes," if found else "no file"
        raise SpecError(f"{origin}: {key}: {pattern!r} matches {what}{where}")
    return [RecordSource(p.name, path=p) for p in files]


def _records(table: dict, origin: str, base: Path, reference: ReferenceRule,
             g_levels: tuple[float, ...]) -> tuple[RecordSource, ...]:
    keys = ("files", "globs", "paper", "synthetic_seeds")
    _known(table, (*keys, "synthetic_duration_s"), origin, "records.")
    out: list[RecordSource] = []
    for i, entry in enumerate(_list(table, "files", origin, [], "records.")):
        out.append(_file_entry(entry, i, origin, base))
    for i, pattern in enumerate(_list(table, "globs", origin, [], "records.")):
        out += _glob(pattern, i, origin, base)
    for name in _list(table, "paper", origin, [], "records."):
        out.append(RecordSource(_choice(name, tuple(PAPER_EARTHQUAKES), "records.paper", origin), paper=name))
    duration = _number(table.get("synthetic_duration_s", 20.0), "records.synthetic_duration_s", origin)
    if duration <= 0.0:
        raise SpecError(f"{origin}: records.synthetic_duration_s: must be > 0")
    longest = MAX_SAMPLES * SYNTHETIC_DT_S
    if duration > longest:
        raise SpecError(f"{origin}: records.synthetic_duration_s: {duration:g} s is more than the {longest:g} s "
                        f"({MAX_SAMPLES} samples of {SYNTHETIC_DT_S:g} s) a motion may have")
    for seed in _list(table, "synthetic_seeds", origin, [], "records."):
        seed = _count(seed, "records.synthetic_seeds", origin, 0, 2**64 - 1)
        out.append(RecordSource(f"synthetic-{seed}", seed=seed, duration_s=duration))
    if not out and any(k in table for k in keys):
        raise SpecError(f"{origin}: records: {', '.join(k for k in keys if k in table)} name no record; name one, "
                        "or leave [records] out for one synthetic motion")
    if not out:
        out.append(RecordSource("synthetic-0", seed=0, duration_s=duration))
    if any(r.seed is not None for r in out):
        for g in g_levels:
            samples = duration / model_time_scale(reference, g) / reference.sample_time_s
            if samples > MAX_REFERENCE_SAMPLES:
                raise SpecError(f"{origin}: records.synthetic_duration_s: {duration:g} s is {samples:.4g} samples at "
                                f"model scale at {g:g} g (reference.time_scale, reference.rate_hz), more than the "
                                f"{MAX_REFERENCE_SAMPLES} a run may have")
    labels = [r.label for r in out]
    if len(set(labels)) != len(labels):
        twice = next(x for x in labels if labels.count(x) > 1)
        raise SpecError(f"{origin}: records: {twice!r} is named twice")
    return tuple(out)


def _reference(table: dict, origin: str) -> ReferenceRule:
    """The ``[reference]`` table (an unknown string for a scale is refused as not a number)."""
    _known(table, ("time_scale", "length_scale", "peak_mm", "rate_hz", "trim"), origin, "reference.")
    time_scale = table.get("time_scale", "g")
    time_scale = None if time_scale == "g" else _number(time_scale, "reference.time_scale", origin)
    length = table.get("length_scale")
    peak = table.get("peak_mm", None if length is not None else 5.0)
    if peak is not None and length is not None:
        raise SpecError(f"{origin}: reference: give either peak_mm or length_scale, not both")
    length = None if length in (None, "time_scale") else _number(length, "reference.length_scale", origin)
    rate = _number(table.get("rate_hz", 5000.0), "reference.rate_hz", origin)
    trim = table.get("trim", 1e-3)
    for name, value in (("time_scale", time_scale), ("length_scale", length), ("rate_hz", rate),
                        ("peak_mm", None if peak is None else _number(peak, "reference.peak_mm", origin))):
        if value is not None and not value > 0.0:
            raise SpecError(f"{origin}: reference.{name}: must be > 0")
    if trim is not False:
        trim = _number(trim, "reference.trim", origin)
        if not 0.0 < trim < 1.0:
            raise SpecError(f"{origin}: reference.trim: a fraction of the peaks in (0, 1), or false, got {trim:g}")
    return ReferenceRule(time_scale, length, None if peak is None else peak * 1e-3, 1.0 / rate,
                         None if trim is False else trim)


def _controllers(table: dict, origin: str) -> tuple[tuple[str, Any], ...]:
    if not table:
        table = {"lqg-ltr": {}, "gpc-rst": {}}
    out = []
    for name, given in table.items():
        entry = CONTROLLERS.get(name)
        if entry is None:
            raise SpecError(f"{origin}: controllers.{name}: not a registered controller ({', '.join(CONTROLLERS)})")
        if not isinstance(given, dict):
            raise SpecError(f"{origin}: controllers.{name}: must be a table of settings")
        kinds = {f.name: f.kind for f in setting_fields(entry.settings)}
        for key, value in given.items():
            if key not in kinds:
                raise SpecError(f"{origin}: controllers.{name}.{key}: unknown setting (known: {', '.join(kinds)})")
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool) if kinds[key] is float
                  else isinstance(value, kinds[key]) and not (kinds[key] is int and isinstance(value, bool)))
            if not ok:
                raise SpecError(f"{origin}: controllers.{name}.{key}: must be {_KIND_NAMES[kinds[key]]}, got "
                                f"{_shown(value)}")
        try:
            settings = entry.settings(**{k: _number(v, f"controllers.{name}.{k}", origin) if kinds[k] is float else v
                                         for k, v in given.items()})
        except ShaketableError as exc:
            raise SpecError(f"{origin}: controllers.{name}: {exc}") from None
        out.append((name, settings))
    return tuple(out)


#: The op of a criterion that gives none: from the way its metric is better
#: (:attr:`shaketable.metrics.MetricSpec.better`).
_BETTER_OP: dict[str | None, str] = {"lower": "<=", "higher": ">="}


def _criterion(entry, index: int, origin: str) -> dict:
    where = f"{origin}: criteria[{index}]"
    if not isinstance(entry, dict):
        raise SpecError(f"{where}: must be a table with metric, op, threshold")
    _known(entry, ("metric", "op", "threshold", "label"), origin, f"criteria[{index}].")
    metric = _choice(entry.get("metric"), metric_names(), f"criteria[{index}].metric", origin)
    better = metric_spec(metric).better
    if "op" not in entry and better not in _BETTER_OP:
        raise SpecError(f"{origin}: criteria[{index}].op: give one (>= or <=): {metric} is not better one way")
    op = _choice(entry.get("op", _BETTER_OP.get(better)), (">=", "<="), f"criteria[{index}].op", origin)
    threshold = _number(entry.get("threshold"), f"criteria[{index}].threshold", origin)
    label = entry.get("label", f"{metric} {op} {threshold:g}")
    return {"metric": metric, "op": op, "threshold": threshold,
            "label": _string(label, f"criteria[{index}].label", origin)}

