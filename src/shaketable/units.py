"""Unit conversion at the edges of the package.

Everything inside ``shaketable`` is SI. Files, the command line and plots may
use the units engineers quote (psi, L/min, g, cm/s², ...): this module is the
one place that knows their factors, so that a parameter file can say
``supply_pressure = { value = 3000, unit = "psi" }`` and the model receives
pascals.

Each unit belongs to one *dimension* (``"pressure"``, ``"flow"``, ...). A
conversion is refused when the unit does not belong to the dimension asked
for, which is how a parameter file with a wrong unit is rejected.
"""

from __future__ import annotations

from .errors import UnitError

#: Standard acceleration of gravity, m/s² (CGPM 1901, exact).
STANDARD_GRAVITY = 9.80665

PSI_PA = 6894.757293168361  # 1 lbf/in² in Pa (NIST SP 811)

#: ``{dimension: {unit: factor to SI}}``. The SI unit of each dimension has factor 1.
UNITS: dict[str, dict[str, float]] = {
    "dimensionless": {"1": 1.0, "-": 1.0, "": 1.0},
    "count": {"count": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "frequency": {"Hz": 1.0, "kHz": 1e3},
    "angular_frequency": {"rad/s": 1.0},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "area": {"m^2": 1.0, "cm^2": 1e-4, "mm^2": 1e-6},
    "volume": {"m^3": 1.0, "L": 1e-3, "cm^3": 1e-6},
    "mass": {"kg": 1.0, "g": 1e-3},
    "density": {"kg/m^3": 1.0, "g/cm^3": 1e3},
    "velocity": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    "acceleration": {"m/s^2": 1.0, "cm/s^2": 1e-2, "g": STANDARD_GRAVITY},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": 1e5, "psi": PSI_PA},
    "flow": {"m^3/s": 1.0, "L/min": 1e-3 / 60.0, "L/s": 1e-3},
    "current": {"A": 1.0, "mA": 1e-3},
    "damping": {"N*s/m": 1.0},
    "force": {"N": 1.0, "kN": 1e3},
    "stiffness": {"N/m": 1.0},
    "time_squared_per_length": {"s^2/m": 1.0},
    "rate": {"1/s": 1.0},
    "leakage": {"m^3/(s*Pa)": 1.0},
}

#: Unit suffixes of a column name (``displacement_mm``, ``acceleration_g``, ``load_pressure_bar``): ``{suffix:
#: (dimension, unit of UNITS)}``, the letters after the quantity's name, lower case, ``/`` and ``^`` spelt ``_``
#: and nothing; the first of each dimension is its SI spelling, the one ``simulate`` writes (``t_s``,
#: ``velocity_m_s``, ``acceleration_m_s2``, ``load_pressure_pa``, ``current_a``).
COLUMN_SUFFIXES: dict[str, tuple[str, str]] = {
    "s": ("time", "s"), "ms": ("time", "ms"),
    "m": ("length", "m"), "mm": ("length", "mm"), "cm": ("length", "cm"),
    "m_s": ("velocity", "m/s"), "mm_s": ("velocity", "mm/s"), "cm_s": ("velocity", "cm/s"),
    "m_s2": ("acceleration", "m/s^2"), "cm_s2": ("acceleration", "cm/s^2"), "g": ("acceleration", "g"),
    "pa": ("pressure", "Pa"), "kpa": ("pressure", "kPa"), "mpa": ("pressure", "MPa"), "bar": ("pressure", "bar"),
    "psi": ("pressure", "psi"),
    "a": ("current", "A"), "ma": ("current", "mA"),
}


def column_unit(name: str) -> tuple[str, str, str] | None:
    """Split a column name into its quantity, dimension and unit by its longest known suffix.

    ``column_unit("displacement_mm")`` is ``("displacement", "length", "mm")``,
    ``column_unit("velocity_m_s")`` ``("velocity", "velocity", "m/s")``; None when
    the name ends in no suffix of :data:`COLUMN_SUFFIXES` (matched case-blind).
    """
    lower = name.lower()
    for suffix in sorted(COLUMN_SUFFIXES, key=len, reverse=True):
        stem = lower.removesuffix("_" + suffix)
        if stem != lower and stem:
            return name[: len(stem)], *COLUMN_SUFFIXES[suffix]
    return None


def si_suffix(dimension: str) -> str:
    """The column-name suffix of the SI unit of ``dimension`` (``"acceleration"`` -> ``"m_s2"``)."""
    return next(s for s, (dim, unit) in COLUMN_SUFFIXES.items() if dim == dimension and UNITS[dim][unit] == 1.0)


def to_si(value: float, unit: str, dimension: str) -> float:
    """Convert ``value`` given in ``unit`` to the SI unit of ``dimension``.

    Parameters
    ----------
    value : float
        The number as written in the file or on the command line.
    unit : str
        Its unit, e.g. ``"psi"``.
    dimension : str
        The dimension the quantity must have, a key of :data:`UNITS`.

    Returns
    -------
    float
        ``value`` in SI units.

    Raises
    ------
    UnitError
        If ``unit`` is not a unit of ``dimension``.
    """
    table = UNITS[dimension]
    if unit not in table:
        accepted = ", ".join(repr(u) for u in table if u)
        raise UnitError(f"unit {unit!r} is not a unit of {dimension} (use one of {accepted})")
    return float(value) * table[unit]


def si_unit(dimension: str) -> str:
    """The SI unit symbol of ``dimension`` (the one whose factor is 1)."""
    return next(u for u, f in UNITS[dimension].items() if f == 1.0)
