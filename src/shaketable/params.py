"""Physical parameters of the shaker, loaded from TOML and checked.

The package ships one documented default set (``data/default.toml``); a user's
file of the same layout replaces it everywhere a parameter set is used. Each
entry of a file is ``key = { value = ..., unit = "...", source = "..." }``.
Values are converted to SI on loading (:mod:`shaketable.units`), so inside the
package every attribute below is in SI: Hz, A, m³/s, Pa, m², m³, kg, m, m/s,
N·s/m, ...

Loading rejects, naming the file, the key and the reason:

- unknown keys and sections, missing keys;
- a unit that is not a unit of the key's quantity;
- nonphysical values (≤ 0 mass, area, volume, modulus, frequency; a damping
  ratio outside its range; a tank pressure not below the supply; a chamber too
  small to hold the half-stroke's swept volume; ...);
- values outside the key's physical range (:func:`parameter_ranges`: each key
  has one, in SI, with its reason), which keeps every set the loader accepts
  within what the models can solve.

A user who needs a value beyond a key's range widens it explicitly in that
entry: ``stroke = { value = 3, unit = "m", range = [0.001, 5] }`` (the range in
the entry's unit). The hard rules above (> 0, ...) still apply.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ._jit import python
from .errors import ParameterError, UnitError
from .hydraulics import signed_sqrt
from .similitude import centrifugal_acceleration
from .units import si_unit, to_si

# Value rules: name -> (test, reason shown when it fails)
_RULES = {
    "positive": (lambda v: v > 0.0, "must be > 0"),
    "nonnegative": (lambda v: v >= 0.0, "must be >= 0"),
    "damping": (lambda v: 0.0 < v < 5.0, "must be in (0, 5)"),
    "soil_damping": (lambda v: 0.0 <= v < 0.5, "must be in [0, 0.5)"),
    "plates": (lambda v: v == int(v) and v >= 2, "must be a whole number >= 2"),
    "axis": (lambda v: v in ("radial", "circumferential"), "must be 'radial' or 'circumferential'"),
}


def _p(dimension: str, rule: str, doc: str, lo: float | None = None, hi: float | None = None,
       why: str = "") -> Any:
    """Declare a parameter field: its quantity (for units), its value rule, its meaning, and
    its physical range ``[lo, hi]`` (SI) with the reason for it."""
    return field(metadata={"dimension": dimension, "rule": rule, "doc": doc, "range": (lo, hi), "why": why})


@dataclass(frozen=True)
class ServoValve:
    """Servo-valve: 2nd-order spool dynamics with friction (eq. 2) and orifice flow (eq. 3).

    The spool position is normalised: 1 is the rated opening, reached in steady
    state at the rated current.
    """

    natural_frequency: float = _p("frequency", "positive", "spool natural frequency w_n/2pi, Hz", 1.0, 2000.0,
                                   "from large multi-stage valves (a few Hz) to fast direct-drive valves (~1 kHz)")
    damping_ratio: float = _p("dimensionless", "damping", "spool damping ratio xi", 0.05, 3.0,
                               "2nd-order fits of spool responses give 0.3 to 1.5")
    rated_current: float = _p("current", "positive", "current giving the rated opening (i_max), A", 1e-3, 10.0,
                               "torque motors take 10-200 mA, proportional solenoids up to a few A")
    current_limit: float = _p("current", "positive", "saturation of the valve current, A", 1e-3, 10.0,
                               "valve amplifiers deliver 10 mA to a few A")
    rated_flow: float = _p("flow", "positive", "flow at rated opening and rated drop, m^3/s", 1e-6, 0.2,
                            "servo-valves are rated from 0.1 L/min to some 10 000 L/min")
    rated_pressure_drop: float = _p("pressure", "positive", "total valve drop of the rating, Pa", 1e5, 7e7,
                                     "ratings are given at 1 to 700 bar (usually 35 or 70 bar)")
    spool_limit: float = _p("dimensionless", "positive", "opening beyond which ports open no more", 0.1, 10.0,
                             "port openings are a fraction to a few times the rated opening")
    friction_per_acceleration: float = _p(
        "time_squared_per_length", "nonnegative", "beta / u2 of eq. 2, s^2/m", 0.0, 0.01,
        "the paper's 0.0005 s^2/m times 20: beyond it friction at 100 g outweighs the rated drive"
    )
    stribeck_ratio: float = _p("dimensionless", "nonnegative", "static/Coulomb excess of eq. 2", 0.0, 10.0,
                                "static friction is at most a few times the Coulomb level")
    stribeck_velocity: float = _p("rate", "positive", "spool velocity scale of eq. 2, 1/s", 1e-6, 1e3,
                                   "spool velocities range from micro-strokes to 1000 strokes per second")
    laminar_transition_pressure: float = _p(
        "pressure", "positive", "drop below which orifice flow is laminar, Pa", 1e3, 1e7,
        "orifice flow turns laminar at 0.01 to 100 bar"
    )

    @property
    def flow_coefficient(self) -> float:
        """K_v of eq. 3, m³/(s √Pa): the rated flow over the root of the rated drop (linear below the laminar
        transition, :func:`shaketable.hydraulics.signed_sqrt`)."""
        return self.rated_flow / python(signed_sqrt)(self.rated_pressure_drop, self.laminar_transition_pressure)


@dataclass(frozen=True)
class Supply:
    """Ideal hydraulic supply (accumulator-backed pump) and return."""

    supply_pressure: float = _p("pressure", "positive", "supply pressure p_s, Pa", 1e6, 7e7,
                                 "hydraulic supplies run at 10 to 700 bar")
    tank_pressure: float = _p("pressure", "nonnegative", "return pressure p_t, Pa", 0.0, 1e7,
                               "return lines hold at most a few bar, boosted returns up to 100 bar")


@dataclass(frozen=True)
class Actuator:
    """Symmetric double-rod cylinder with compressible oil (eqs. 4-5)."""

    piston_area: float = _p("area", "positive", "piston annulus area A, m^2", 1e-5, 0.1,
                             "cylinders from 4 mm to 360 mm bore")
    chamber_volume: float = _p("volume", "positive", "oil volume of one chamber at mid-stroke, m^3", 1e-7, 0.1,
                                "from 0.1 cm^3 to 100 L of oil on one side of the piston")
    bulk_modulus: float = _p("pressure", "positive", "effective bulk modulus E, Pa", 1e7, 3e9,
                              "from aerated oil in soft hoses (~100 MPa) to oil in steel (~2 GPa)")
    leakage_coefficient: float = _p("leakage", "nonnegative", "cross-port leakage, m^3/(s Pa)", 0.0, 1e-10,
                                     "1e-10 leaks 100 L/min at 170 bar: a seal leaking more is gone")
    viscous_friction: float = _p("damping", "nonnegative", "viscous friction C_v, N s/m", 0.0, 1e5,
                                  "1e5 N s/m takes 100 kN at 1 m/s, more than the cylinders above push")
    stroke: float = _p("length", "positive", "total stroke, m", 1e-3, 2.0,
                        "shakers stroke from 1 mm to a couple of metres")


@dataclass(frozen=True)
class Table:
    """The slip table: everything the piston moves apart from the laminar box."""

    table_mass: float = _p("mass", "positive", "table, box base and rod, kg", 0.1, 1e4,
                            "centrifuge tables weigh 0.1 kg to 10 t")


@dataclass(frozen=True)
class LaminarBox:
    """Laminar box of stacked plates confining sand (eq. 6)."""

    n_plates: int = _p("count", "plates", "number of plates, n", 2, 200,
                        "laminar boxes stack 10 to 100 rings; 200 bodies are 403 states")
    plate_mass: float = _p("mass", "positive", "mass of one empty plate, kg", 1e-3, 1e3,
                            "a ring weighs 1 g to 1 t")
    inner_length: float = _p("length", "positive", "inside length along shaking, m", 0.01, 10.0,
                              "boxes are 1 cm to 10 m inside")
    inner_width: float = _p("length", "positive", "inside width across shaking, m", 0.01, 10.0,
                             "boxes are 1 cm to 10 m inside")
    height: float = _p("length", "positive", "soil height, m", 0.01, 10.0, "soil models are 1 cm to 10 m tall")
    sand_density: float = _p("density", "positive", "sand density, kg/m^3", 100.0, 5000.0,
                              "from light fills to heavy mineral sands")
    shear_wave_velocity: float = _p("velocity", "positive", "sand shear-wave velocity V_s, m/s", 1.0, 3000.0,
                                     "from very soft clay to rock")
    damping_ratio: float = _p("dimensionless", "soil_damping", "sand damping ratio at mode 1", 0.0, 0.45,
                               "soil damping is 0 to 30 %")

    @property
    def layer_thickness(self) -> float:
        """Thickness h of the sand layer carried by one plate, m."""
        return self.height / self.n_plates

    @property
    def layer_mass(self) -> float:
        """Mass of one plate with its sand layer, kg."""
        return self.plate_mass + self.sand_density * self.inner_length * self.inner_width * self.layer_thickness

    @property
    def total_mass(self) -> float:
        """Mass of the filled box, kg."""
        return self.n_plates * self.layer_mass

    @property
    def shear_stiffness(self) -> float:
        """Plate-to-plate spring k of eq. 6, N/m: ``k = ρ V_s² L W / h`` (shear of one layer)."""
        modulus = self.sand_density * self.shear_wave_velocity**2
        return modulus * self.inner_length * self.inner_width / self.layer_thickness

    @property
    def first_mode_frequency(self) -> float:
        """First shear mode of the soil column on a rigid base, Hz: ``V_s / (4 H)``."""
        return self.shear_wave_velocity / (4.0 * self.height)


@dataclass(frozen=True)
class Centrifuge:
    """The centrifuge and the test's g-level (eq. 1)."""

    radius: float = _p("length", "positive", "radius from spin axis to table, m", 0.1, 20.0,
                        "centrifuges spin at 0.1 m (drums) to 10 m radius")
    g_level: float = _p("dimensionless", "nonnegative", "centrifugal acceleration N, in g", 0.0, 1000.0,
                         "no centrifuge reaches 1000 g at its payload")
    axis: str = _p("choice", "axis", "'radial' or 'circumferential' shaking axis")


@dataclass(frozen=True)
class ShakerParameters:
    """A complete parameter set. Build it with :func:`load_parameters`."""

    valve: ServoValve
    supply: Supply
    actuator: Actuator
    table: Table
    laminar_box: LaminarBox
    centrifuge: Centrifuge

    @property
    def moving_mass(self) -> float:
        """Rigid moving mass M of eq. 7: table plus filled laminar box, kg."""
        return self.table.table_mass + self.laminar_box.total_mass

    def at_g(self, g_level: float) -> ShakerParameters:
        """The same shaker at another g-level (N ≥ 0)."""
        value = float(g_level)
        if not math.isfinite(value) or value < 0.0:
            raise ParameterError(f"centrifuge.g_level: must be a finite number >= 0, got {g_level:.4g}")
        lo, hi = parameter_ranges()["centrifuge.g_level"][:2]
        if value > hi:
            raise ParameterError(f"centrifuge.g_level: {value:.4g} is outside its range {lo:g} to {hi:g}")
        params = dataclasses.replace(self, centrifuge=dataclasses.replace(self.centrifuge, g_level=value))
        _check_leak_is_held(params, "g-level change")
        return params


_SECTIONS: dict[str, type] = {
    "valve": ServoValve,
    "supply": Supply,
    "actuator": Actuator,
    "table": Table,
    "laminar_box": LaminarBox,
    "centrifuge": Centrifuge,
}


def parameter_ranges() -> dict[str, tuple[float, float, str]]:
    """Physical range of every numeric key, ``{"section.key": (lo, hi, reason)}``, SI units."""
    return {f"{section}.{f.name}": (*f.metadata["range"], f.metadata["why"])
            for section, cls in _SECTIONS.items() for f in dataclasses.fields(cls)
            if f.metadata["range"][0] is not None}


#: The metadata of every key of a parameter file, ``{section: {key: metadata}}`` (read-only mappings).
_METADATA = {section: {f.name: f.metadata for f in dataclasses.fields(cls)} for section, cls in _SECTIONS.items()}


def parameter_fields() -> dict[str, dict[str, dict]]:
    """Every key of a parameter file, ``{section: {key: metadata}}``; the metadata holds its ``dimension``
    (:mod:`shaketable.units`), ``rule``, physical ``range`` (SI) and the reason ``why``."""
    return {section: {name: dict(meta) for name, meta in keys.items()} for section, keys in _METADATA.items()}


def replace_parameters(params: ShakerParameters, values: dict[str, float], origin: str,
                       ranges: dict[str, tuple[float, float]] | None = None) -> ShakerParameters:
    """``params`` with the numeric entries of dotted keys ``values`` (SI) replaced, checked as a parameter file is.

    Each value must meet its key's rule and lie in its physical range, or in
    ``ranges[key]`` (SI) when given (a parameter file's ``range = [lo, hi]``);
    the keys not replaced keep their values as accepted; the checks that
    involve several keys run on the result. Errors name ``origin`` and the key.
    """
    changed: dict[str, dict] = {}
    for key, value in values.items():
        section, _, name = key.partition(".")
        meta = _METADATA.get(section, {}).get(name)
        if meta is None:
            raise ParameterError(f"{origin}: {key}: unknown key")
        if meta["dimension"] == "choice":
            raise ParameterError(f"{origin}: {key}: a choice is not a number")
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ParameterError(f"{origin}: {key}: value must be a number, got {_short(value)}")
        bounds = (ranges or {}).get(key)
        checked = _checked(key, float(value), f"{float(value):.6g} {si_unit(meta['dimension'])}", meta,
                           meta["range"] if bounds is None else bounds, bounds is not None, origin)
        changed.setdefault(section, {})[name] = checked
    new = dataclasses.replace(params, **{section: dataclasses.replace(getattr(params, section), **entries)
                                         for section, entries in changed.items()})
    _check_consistency(new, origin)
    return new


def default_parameters_toml() -> str:
    """Text of the shipped default parameter file (what ``shaketable params --toml`` prints)."""
    return resources.files("shaketable").joinpath("data/default.toml").read_text(encoding="utf-8")


def default_parameters() -> ShakerParameters:
    """The shipped default parameter set."""
    return parse_parameters(default_parameters_toml(), "default.toml")


def load_parameters(path: str | Path | None = None) -> ShakerParameters:
    """Load a parameter file, or the default set when ``path`` is None.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file of the layout of ``shaketable params --toml``.

    Raises
    ------
    ParameterError
        For an unreadable file, unknown or missing keys, wrong units and
        nonphysical values; the message names the file and the key.
    """
    if path is None:
        return default_parameters()
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read parameter file ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[: exc.start].count(b"\n") + 1
        raise ParameterError(f"{path}, line {line}: not UTF-8 text (byte {exc.object[exc.start]:#04x}); "
                             "save the file as UTF-8") from exc
    return parse_parameters(text, str(path))


def parse_parameters(text: str, origin: str = "<string>") -> ShakerParameters:
    """Parse and check the TOML text of a parameter file (see :func:`load_parameters`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{origin}: not valid TOML ({exc})") from exc
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"{origin}: unknown section [{unknown[0]}] (known: {', '.join(_SECTIONS)})")
    groups = {}
    for section, cls in _SECTIONS.items():
        if section not in data:
            raise ParameterError(f"{origin}: missing section [{section}]")
        groups[section] = _parse_section(cls, section, data[section], origin)
    params = ShakerParameters(**groups)
    _check_consistency(params, origin)
    return params


def _parse_section(cls: type, section: str, entries: Any, origin: str):
    if not isinstance(entries, dict):
        raise ParameterError(f"{origin}: [{section}] must be a table")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(entries) - set(names))
    if unknown:
        raise ParameterError(
            f"{origin}: {section}.{unknown[0]}: unknown key (known: {', '.join(names)})"
        )
    values = {}
    for f in dataclasses.fields(cls):
        key = f"{section}.{f.name}"
        if f.name not in entries:
            raise ParameterError(f"{origin}: {key}: missing")
        values[f.name] = _parse_entry(key, entries[f.name], f.metadata, origin)
    return cls(**values)


def _parse_entry(key: str, entry: Any, meta: Mapping[str, Any], origin: str) -> str | float:
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
        raise ParameterError(f"{origin}: {key}: must be {{ value = ..., unit = \"...\" }}")
    extra = sorted(set(entry) - {"value", "unit", "source", "range"})
    if extra:
        raise ParameterError(f"{origin}: {key}: unknown field {extra[0]!r} (use value, unit, source, range)")
    if not isinstance(entry.get("source", ""), str):
        raise ParameterError(f"{origin}: {key}: source must be a string")
    value, unit, dimension = entry["value"], entry["unit"], meta["dimension"]
    test, reason = _RULES[meta["rule"]]
    if dimension == "choice":
        if unit != "-":
            raise ParameterError(f"{origin}: {key}: unit must be \"-\" (a choice has no unit), got {unit!r}")
        if "range" in entry:
            raise ParameterError(f"{origin}: {key}: a choice has no range")
        if not isinstance(value, str) or not test(value):
            raise ParameterError(f"{origin}: {key}: {value!r} {reason}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{origin}: {key}: value must be a number, got {_short(value)}")
    try:
        si = to_si(value, str(unit), dimension)
    except UnitError as exc:
        raise ParameterError(f"{origin}: {key}: {exc}") from exc
    except OverflowError as exc:  # an integer beyond any float
        raise ParameterError(f"{origin}: {key}: value {_short(value)} is too large for a number") from exc
    return _checked(key, si, f"{value:.6g} {unit}", meta, _range(key, entry, meta, str(unit), dimension, origin),
                     "range" in entry, origin)


def _checked(key: str, si: float, shown: str, meta: Mapping[str, Any], bounds: tuple[float, float], widened: bool,
             origin: str) -> float:
    """A numeric value in SI checked against its key's rule and its range ``bounds`` (widened or physical);
    ``shown`` is the value as the user gave it."""
    test, reason = _RULES[meta["rule"]]
    if not math.isfinite(si):
        raise ParameterError(f"{origin}: {key}: {shown} is not a finite number in SI; it {reason}")
    if not test(si):
        raise ParameterError(f"{origin}: {key}: {shown} {reason}")
    lo, hi = bounds
    if not lo <= si <= hi:
        where = "the range given" if widened else f"its range ({meta['why']})"
        raise ParameterError(f"{origin}: {key}: {shown} is outside {where}, {lo:.4g} to {hi:.4g} "
                             f"{si_unit(meta['dimension'])}; widen it with range = [lo, hi] in the entry")
    return int(si) if meta["dimension"] == "count" else si


def _short(value: Any) -> str:
    """A value for an error message, cut to 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _range(key: str, entry: dict, meta: Mapping[str, Any], unit: str, dimension: str, origin: str) -> tuple[float, float]:
    """The entry's range in SI: its own ``range = [lo, hi]`` (in its unit) or the key's physical range."""
    if "range" not in entry:
        return meta["range"]
    given = entry["range"]
    if (not isinstance(given, list) or len(given) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in given)):
        raise ParameterError(f"{origin}: {key}: range must be [lo, hi], two numbers in the entry's unit")
    try:
        lo, hi = (to_si(v, unit, dimension) for v in given)
    except OverflowError:  # an integer beyond any float
        lo = hi = math.inf
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"{origin}: {key}: range [{_short(given[0])}, {_short(given[1])}] must be finite "
                             "with lo < hi")
    return lo, hi


def _check_consistency(p: ShakerParameters, origin: str) -> None:
    """Checks that involve several keys."""
    if p.supply.tank_pressure >= p.supply.supply_pressure:
        raise ParameterError(
            f"{origin}: supply.tank_pressure: must be below supply.supply_pressure "
            f"({p.supply.tank_pressure:.4g} Pa >= {p.supply.supply_pressure:.4g} Pa)"
        )
    _check_leak_is_held(p, origin)
    swept = p.actuator.piston_area * p.actuator.stroke / 2.0
    if p.actuator.chamber_volume <= swept:
        raise ParameterError(
            f"{origin}: actuator.chamber_volume: {p.actuator.chamber_volume:.4g} m^3 cannot hold the "
            f"half-stroke's swept volume piston_area x stroke / 2 = {swept:.4g} m^3"
        )


def _check_leak_is_held(p: ShakerParameters, origin: str) -> None:
    """With leakage, the valve must pass the leak at the load pressure holding the centrifugal load.

    At rest ``A p_L = -M N g`` (radial axis) and the spool opens until the flow
    of eq. 3 replaces the leak ``C_l |p_L|``; beyond the full port opening (or
    the available drop) there is no rest state. Without leakage the stall
    force alone decides, which :meth:`~shaketable.plants.PlantModel.equilibrium`
    checks.
    """
    leak, v, s = p.actuator.leakage_coefficient, p.valve, p.supply
    if leak == 0.0 or p.centrifuge.axis != "radial":
        return
    load_pa = p.moving_mass * centrifugal_acceleration(p.centrifuge.g_level) / p.actuator.piston_area
    drop = s.supply_pressure - s.tank_pressure - load_pa
    capacity = v.flow_coefficient * v.spool_limit * python(signed_sqrt)(drop, v.laminar_transition_pressure)
    if leak * load_pa >= capacity:
        raise ParameterError(
            f"{origin}: actuator.leakage_coefficient: holding the centrifugal load at {p.centrifuge.g_level:g} g "
            f"takes p_L = {load_pa / 1e6:.4g} MPa, whose leak {leak * load_pa * 6e4:.4g} L/min is more than the "
            f"fully open valve passes at the drop left ({max(capacity, 0.0) * 6e4:.4g} L/min): no rest state "
            "(lower the leakage or the g-level)"
        )


def parameters_as_dict(p: ShakerParameters) -> dict[str, dict[str, dict[str, Any]]]:
    """The parameters as ``{section: {key: {"value": v, "unit": SI unit, "doc": meaning, "range": [lo, hi]}}}``
    (``range`` the key's physical range in SI, absent for a choice)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for section in _SECTIONS:
        group = getattr(p, section)
        out[section] = {}
        for f in dataclasses.fields(group):
            dim = f.metadata["dimension"]
            unit = "-" if dim == "choice" else si_unit(dim)
            out[section][f.name] = {"value": getattr(group, f.name), "unit": unit, "doc": f.metadata["doc"]}
            if f.metadata["range"][0] is not None:
                out[section][f.name]["range"] = list(f.metadata["range"])
    return out


def parameters_toml(p: ShakerParameters, sources: Mapping[str, str], default_source: str,
                    header: list[str] | None = None) -> str:
    """A complete parameter file of ``p`` (the layout of ``shaketable params --toml``, SI units), each entry's
    ``source`` from ``sources`` (by dotted key) or ``default_source``, after the comment lines ``header``."""
    lines = list(header or [])
    for section, entries in parameters_as_dict(p).items():
        lines.append(f"[{section}]")
        for name, entry in entries.items():
            value = entry["value"]
            shown = f'"{value}"' if isinstance(value, str) else (str(value) if isinstance(value, int)
                                                                    else repr(float(value)))
            source = sources.get(f"{section}.{name}", default_source).replace("\\", "\\\\").replace('"', "'")
            lines.append(f'{name} = {{ value = {shown}, unit = "{entry["unit"]}", source = "{source}" }}')
        lines.append("")
    return "\n".join(lines)
