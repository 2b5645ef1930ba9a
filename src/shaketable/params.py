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
  small to hold the half-stroke's swept volume; ...).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ParameterError
from .units import UnitError, si_unit, to_si

# Value rules: name -> (test, reason shown when it fails)
_RULES = {
    "positive": (lambda v: v > 0.0, "must be > 0"),
    "nonnegative": (lambda v: v >= 0.0, "must be >= 0"),
    "damping": (lambda v: 0.0 < v < 5.0, "must be in (0, 5)"),
    "soil_damping": (lambda v: 0.0 <= v < 0.5, "must be in [0, 0.5)"),
    "plates": (lambda v: v == int(v) and v >= 2, "must be a whole number >= 2"),
    "axis": (lambda v: v in ("radial", "circumferential"), "must be 'radial' or 'circumferential'"),
}


def _p(dimension: str, rule: str, doc: str) -> Any:
    """Declare a parameter field: its quantity (for units), its value rule, its meaning."""
    return field(metadata={"dimension": dimension, "rule": rule, "doc": doc})


@dataclass(frozen=True)
class ServoValve:
    """Servo-valve: 2nd-order spool dynamics with friction (eq. 2) and orifice flow (eq. 3).

    The spool position is normalised: 1 is the rated opening, reached in steady
    state at the rated current.
    """

    natural_frequency: float = _p("frequency", "positive", "spool natural frequency w_n/2pi, Hz")
    damping_ratio: float = _p("dimensionless", "damping", "spool damping ratio xi")
    rated_current: float = _p("current", "positive", "current giving the rated opening (i_max), A")
    current_limit: float = _p("current", "positive", "saturation of the valve current, A")
    rated_flow: float = _p("flow", "positive", "flow at rated opening and rated drop, m^3/s")
    rated_pressure_drop: float = _p("pressure", "positive", "total valve drop of the rating, Pa")
    spool_limit: float = _p("dimensionless", "positive", "opening beyond which ports open no more")
    friction_per_acceleration: float = _p(
        "time_squared_per_length", "nonnegative", "beta / u2 of eq. 2, s^2/m"
    )
    stribeck_ratio: float = _p("dimensionless", "nonnegative", "static/Coulomb excess of eq. 2")
    stribeck_velocity: float = _p("rate", "positive", "spool velocity scale of eq. 2, 1/s")
    laminar_transition_pressure: float = _p(
        "pressure", "positive", "drop below which orifice flow is laminar, Pa"
    )


@dataclass(frozen=True)
class Supply:
    """Ideal hydraulic supply (accumulator-backed pump) and return."""

    supply_pressure: float = _p("pressure", "positive", "supply pressure p_s, Pa")
    tank_pressure: float = _p("pressure", "nonnegative", "return pressure p_t, Pa")


@dataclass(frozen=True)
class Actuator:
    """Symmetric double-rod cylinder with compressible oil (eqs. 4-5)."""

    piston_area: float = _p("area", "positive", "piston annulus area A, m^2")
    chamber_volume: float = _p("volume", "positive", "oil volume of one chamber at mid-stroke, m^3")
    bulk_modulus: float = _p("pressure", "positive", "effective bulk modulus E, Pa")
    leakage_coefficient: float = _p("leakage", "nonnegative", "cross-port leakage, m^3/(s Pa)")
    viscous_friction: float = _p("damping", "nonnegative", "viscous friction C_v, N s/m")
    stroke: float = _p("length", "positive", "total stroke, m")


@dataclass(frozen=True)
class Table:
    """The slip table: everything the piston moves apart from the laminar box."""

    table_mass: float = _p("mass", "positive", "table, box base and rod, kg")


@dataclass(frozen=True)
class LaminarBox:
    """Laminar box of stacked plates confining sand (eq. 6)."""

    n_plates: int = _p("count", "plates", "number of plates, n")
    plate_mass: float = _p("mass", "positive", "mass of one empty plate, kg")
    inner_length: float = _p("length", "positive", "inside length along shaking, m")
    inner_width: float = _p("length", "positive", "inside width across shaking, m")
    height: float = _p("length", "positive", "soil height, m")
    sand_density: float = _p("density", "positive", "sand density, kg/m^3")
    shear_wave_velocity: float = _p("velocity", "positive", "sand shear-wave velocity V_s, m/s")
    damping_ratio: float = _p("dimensionless", "soil_damping", "sand damping ratio at mode 1")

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

    radius: float = _p("length", "positive", "radius from spin axis to table, m")
    g_level: float = _p("dimensionless", "nonnegative", "centrifugal acceleration N, in g")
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
            raise ParameterError(f"centrifuge.g_level: must be a finite number >= 0, got {g_level}")
        return dataclasses.replace(
            self, centrifuge=dataclasses.replace(self.centrifuge, g_level=value)
        )


_SECTIONS: dict[str, type] = {
    "valve": ServoValve,
    "supply": Supply,
    "actuator": Actuator,
    "table": Table,
    "laminar_box": LaminarBox,
    "centrifuge": Centrifuge,
}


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
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read parameter file ({exc.strerror})") from exc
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


def _parse_entry(key: str, entry: Any, meta: dict, origin: str):
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
        raise ParameterError(f"{origin}: {key}: must be {{ value = ..., unit = \"...\" }}")
    extra = sorted(set(entry) - {"value", "unit", "source"})
    if extra:
        raise ParameterError(f"{origin}: {key}: unknown field {extra[0]!r} (use value, unit, source)")
    if not isinstance(entry.get("source", ""), str):
        raise ParameterError(f"{origin}: {key}: source must be a string")
    value, unit, dimension = entry["value"], entry["unit"], meta["dimension"]
    test, reason = _RULES[meta["rule"]]
    if dimension == "choice":
        if not isinstance(value, str) or not test(value):
            raise ParameterError(f"{origin}: {key}: {value!r} {reason}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{origin}: {key}: value must be a number, got {value!r}")
    try:
        si = to_si(value, str(unit), dimension)
    except UnitError as exc:
        raise ParameterError(f"{origin}: {key}: {exc}") from exc
    if not math.isfinite(si) or not test(si):
        raise ParameterError(f"{origin}: {key}: {value} {unit} {reason}")
    return int(si) if dimension == "count" else si


def _check_consistency(p: ShakerParameters, origin: str) -> None:
    """Checks that involve several keys."""
    if p.supply.tank_pressure >= p.supply.supply_pressure:
        raise ParameterError(
            f"{origin}: supply.tank_pressure: must be below supply.supply_pressure "
            f"({p.supply.tank_pressure:.4g} Pa >= {p.supply.supply_pressure:.4g} Pa)"
        )
    swept = p.actuator.piston_area * p.actuator.stroke / 2.0
    if p.actuator.chamber_volume <= swept:
        raise ParameterError(
            f"{origin}: actuator.chamber_volume: {p.actuator.chamber_volume:.4g} m^3 cannot hold the "
            f"half-stroke's swept volume piston_area x stroke / 2 = {swept:.4g} m^3"
        )


def parameters_as_dict(p: ShakerParameters) -> dict[str, dict[str, dict[str, Any]]]:
    """The parameters as ``{section: {key: {"value": v, "unit": SI unit, "doc": meaning}}}``."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for section in _SECTIONS:
        group = getattr(p, section)
        out[section] = {}
        for f in dataclasses.fields(group):
            dim = f.metadata["dimension"]
            unit = "-" if dim == "choice" else si_unit(dim)
            out[section][f.name] = {"value": getattr(group, f.name), "unit": unit, "doc": f.metadata["doc"]}
    return out
