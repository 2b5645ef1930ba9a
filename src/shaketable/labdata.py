"""A lab's recorded run of its machine: one :class:`LabRun` read from, or written to, a test file.

A lab records its shaker (an identification drive, a shake) as columns:
time, the valve command, the table displacement, acceleration and load
pressure, the reference the controller was given. The files read are

* **CSV**: a header naming each column with its unit as a suffix, as
  ``simulate`` writes them (``t_s,reference_m,displacement_m,velocity_m_s,
  acceleration_m_s2,load_pressure_pa,spool,current_a,...``); the separator is
  the header's (``,``, ``;`` or a tab), lines starting with ``#`` are comments;
* **.npz** (``numpy.savez``) and **.mat** (MATLAB, ``scipy.io.loadmat``): one
  variable a column, by the same names (a ``units`` struct, as
  :func:`shaketable.export.write_columns` writes it, is skipped);
* **.txt** and **.dat**, text in one of three layouts (:data:`LAYOUTS`), told
  apart by their first line:

  - ``columns``: whitespace-separated columns under a header line
    (``t_s displacement_mm acceleration_g``), read as a CSV is; the header
    may be followed by a line of units (``s mm m/s^2``), which name the
    columns' units (``time PosL`` over ``s mm`` is ``time_s``, ``PosL_mm``);
  - ``period``: the sample period (s) alone on the first line, then one
    column per channel and no names (what MTS-class controllers import): the
    reader names the columns (``names``);
  - ``lnec``: the layout LNEC's table software exports, a header block of
    ``Name:``, ``Type:``, ``Unit:``, ``No. of Samples:`` and ``Time step [s]:``
    lines, tab-separated per channel, then ``Data:``, a line of the channel
    names and tab-separated rows; a channel's quantity is its ``Type:`` when
    that is one the reader knows (``Displacement``, ``Acceleration``,
    ``Reference``, ...), else its name, and its unit the ``Unit:``.

  In both LNEC-style headers a channel named as LNEC's files name them is
  the quantity its name starts with (:data:`CHANNEL_ALIASES`: ``PosL``,
  ``DispX`` a displacement, ``AccL`` an acceleration, ``RefL`` the
  reference), in the unit the file
  gives; a file that gives none is refused (the unit is never guessed).

  :func:`write_lab_file` writes each (``.txt`` the ``period`` layout unless told).

Other units are read through the suffixes :data:`shaketable.units.COLUMN_SUFFIXES`
knows (``t_ms``, ``displacement_mm``, ``acceleration_g``, ``load_pressure_bar``,
``current_ma``, ...) and converted to SI, so a :class:`LabRun` holds every
channel by its SI name (``displacement_mm`` becomes ``displacement_m``).
The time column is ``t_*`` or ``time_*``, equally spaced and increasing.

Everything a file holds is used or refused: a file without a header, a
column with an unknown suffix or a unit of the wrong kind
(``displacement_g``), a non-numeric or non-finite cell, a ragged line, a time
column that is missing, not increasing or not uniform, a column named twice
or fewer than :data:`MIN_SAMPLES` samples end the read with one
:class:`~shaketable.errors.LabDataError` line naming the file, the line or
column and the reason (as :mod:`shaketable.motion.records` does for
records). Nothing is dropped, padded or clipped.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

import numpy as np

from .errors import LabDataError
from .units import COLUMN_SUFFIXES, UNITS, column_unit, si_suffix, si_unit, to_si

#: Fewest samples a lab run may hold.
MIN_SAMPLES = 16
#: Largest departure of one time step from the file's median step, as a fraction of it (a logger's jitter and the
#: rounding of the printed times stay well below; a dropped or doubled sample is a whole step).
TIME_STEP_TOLERANCE = 0.01
#: Columns without a unit (the spool stroke and the feedforward gain ``simulate`` writes).
DIMENSIONLESS = frozenset({"spool", "feedforward_gain"})
#: Dimension the last word of a column's quantity implies (``load_pressure`` -> pressure): a unit of another
#: dimension (``displacement_g``) is refused. A quantity not listed takes its unit's dimension.
QUANTITY_DIMENSIONS = {
    "t": "time", "time": "time", "displacement": "length", "reference": "length", "desired": "length",
    "position": "length", "velocity": "velocity", "acceleration": "acceleration", "pressure": "pressure",
    "current": "current", "command": "current",
}
#: The quantity a channel named as LNEC's files name them stands for (``PosL``, ``DispX``: displacement; ``AccL``:
#: acceleration; ``RefL``: the reference), by the name's start (case-blind), for a name whose last word is no quantity of
#: :data:`QUANTITY_DIMENSIONS`; its unit is the file's own (a units line, the ``Unit:`` line), refused when absent.
CHANNEL_ALIASES = {"pos": "displacement", "disp": "displacement", "acc": "acceleration", "ref": "reference"}
_ALIAS = re.compile(r"(" + "|".join(CHANNEL_ALIASES) + r")[a-z0-9_]*")
#: The file formats read and written, by suffix.
SUFFIXES = (".csv", ".npz", ".mat", ".txt", ".dat")
#: The layouts of a text file (.txt, .dat; module docstring), and the one each suffix is written in by default.
LAYOUTS = ("columns", "period", "lnec")
DEFAULT_LAYOUT = {".txt": "period", ".dat": "columns"}
#: The header lines of LNEC's layout, in order, and the line that ends it.
LNEC_HEADER = ("Name:", "Type:", "Unit:", "No. of Samples:", "Time step [s]:")
LNEC_DATA = "Data:"


@dataclass(frozen=True, eq=False)
class LabRun:
    """One recorded run of a machine, uniformly sampled, every channel in SI units.

    Parameters
    ----------
    source : str
        Where it came from (a file path), named by every error about it.
    dt_s : float
        Sample period, s (> 0).
    channels : dict of str to numpy.ndarray
        The histories by their SI column names, the ones ``simulate`` writes
        (``current_a``, ``displacement_m``, ``acceleration_m_s2``,
        ``load_pressure_pa``, ``reference_m``, ``velocity_m_s``, ...), equal
        lengths of at least :data:`MIN_SAMPLES`, finite (stored read-only).
    t0_s : float
        Time of the first sample, s.
    """

    source: str
    dt_s: float
    channels: Mapping[str, np.ndarray]
    t0_s: float = 0.0
    _names: tuple[str, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = self.source or "lab run"
        dt = float(self.dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise LabDataError(f"{where}: the sample period must be a positive number of s, got {self.dt_s!r}")
        if not math.isfinite(float(self.t0_s)):
            raise LabDataError(f"{where}: the start time must be finite, got {self.t0_s!r}")
        channels: dict[str, np.ndarray] = {}
        sizes: set[int] = set()
        for name, values in self.channels.items():
            canonical = _si_name(name, where)
            if canonical != name:
                raise LabDataError(f"{where}: channel {name!r} is not in SI units (name it {canonical!r})")
            if _is_time(name):
                raise LabDataError(f"{where}: channel {name!r} is time: give it as dt_s and t0_s")
            x = np.array(values, dtype=float)  # a private copy
            if x.ndim != 1:
                raise LabDataError(f"{where}: channel {name!r} must be one-dimensional, got shape {x.shape}")
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                raise LabDataError(f"{where}: channel {name!r}, sample {bad[0] + 1}: {x[bad[0]]} is not finite")
            x.flags.writeable = False
            channels[name], sizes = x, sizes | {x.size}
        if not channels:
            raise LabDataError(f"{where}: no channel besides time")
        if len(sizes) != 1:
            raise LabDataError(f"{where}: channels of unequal lengths {sorted(sizes)}")
        if (n := sizes.pop()) < MIN_SAMPLES:
            raise LabDataError(f"{where}: {n} samples, a lab run needs at least {MIN_SAMPLES}")
        object.__setattr__(self, "dt_s", dt)
        object.__setattr__(self, "t0_s", float(self.t0_s))
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "_names", tuple(channels))

    @property
    def npts(self) -> int:
        """Number of samples."""
        return int(next(iter(self.channels.values())).size)

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, s, from :attr:`t0_s`."""
        return self.t0_s + self.dt_s * np.arange(self.npts)

    @property
    def duration_s(self) -> float:
        """Time spanned by the samples, ``(npts - 1) * dt_s``, s."""
        return (self.npts - 1) * self.dt_s

    def __contains__(self, name: str) -> bool:
        return name in self.channels

    def channel(self, name: str) -> np.ndarray:
        """The channel ``name`` (its SI name, e.g. ``"current_a"``), or a :class:`LabDataError` naming the file,
        the column missing and the columns it has."""
        if name not in self.channels:
            raise LabDataError(f"{self.source or 'lab run'}: no column {name!r} (or the same quantity in another "
                               f"unit); the file has {', '.join(self._names)}")
        return self.channels[name]

    def require(self, names: Iterable[str]) -> LabRun:
        """This run, after checking that it holds every channel of ``names`` (:meth:`channel`'s error)."""
        for name in names:
            self.channel(name)
        return self

    def columns(self) -> dict[str, np.ndarray]:
        """The columns as ``simulate`` writes them: ``t_s`` first, then every channel."""
        return {"t_s": self.time_s, **self.channels}


def read_lab_file(path: str | Path, required: Iterable[str] = (), names: Iterable[str] | None = None) -> LabRun:
    """Read one lab test file (CSV, ``.npz``, ``.mat`` or text, by its suffix; module docstring).

    Parameters
    ----------
    path : str or Path
        The file.
    required : iterable of str
        SI names of the channels the caller needs (e.g. ``("current_a",
        "displacement_m")``); a file without one of them is refused.
    names : iterable of str, optional
        Column names (with their units) of a text file in the ``period``
        layout, which has none (a file that names its columns is read by its own names).

    Returns
    -------
    LabRun
        Every channel in SI units by its SI name, the time column as
        ``dt_s`` (its mean step) and ``t0_s``.

    Raises
    ------
    LabDataError
        If the file cannot be read as a lab run (one line: the file, the
        line or column, and the reason).
    """
    path = Path(path)
    kind = path.suffix.lower()
    if kind not in SUFFIXES:
        raise LabDataError(f"{path}: a lab test file is {', '.join(SUFFIXES)}, not {path.suffix or 'without a suffix'!r}")
    try:
        if kind == ".csv":
            raw = _read_csv(path)
        elif kind in (".txt", ".dat"):
            raw = _read_text(path, None if names is None else list(names))
        elif kind == ".npz":
            raw = _read_npz(path)
        else:
            raw = _read_mat(path)
    except OSError as exc:
        raise LabDataError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    return _lab_run(path, raw, raw.lines is not None).require(required)


def write_lab_file(path: str | Path, run: LabRun, layout: str | None = None, digits: int = 9) -> Path:
    """Write ``run`` as a lab test file (CSV, ``.npz``, ``.mat`` or text, by the suffix of ``path``), ``t_s``
    first, as ``simulate`` writes its histories (:func:`shaketable.export.write_columns`); returns the path.

    A text file (.txt, .dat) is written in ``layout`` (:data:`LAYOUTS`; default :data:`DEFAULT_LAYOUT` of its
    suffix): ``period`` (the sample period, then the channels, no names nor time), ``lnec`` (each channel's quantity
    as its name and type, its SI unit) or ``columns`` (a header line of the column names, whitespace-separated).
    Numbers in text have ``digits`` significant digits (17: read back bit for bit).
    """
    from .export import write_columns

    path = Path(path)
    kind = path.suffix.lower()
    if kind not in SUFFIXES:
        raise LabDataError(f"{path}: a lab test file is {', '.join(SUFFIXES)}, not {path.suffix or 'without a suffix'!r}")
    if kind not in DEFAULT_LAYOUT:
        if layout is not None:
            raise LabDataError(f"{path}: a layout is for a text file (.txt, .dat), not {kind}")
        return write_columns(run.columns(), path, kind.lstrip("."), digits=digits)
    layout = DEFAULT_LAYOUT[kind] if layout is None else layout
    if layout not in LAYOUTS:
        raise LabDataError(f"{path}: layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    from .output import write_text

    fmt = f"%.{digits}g"
    data = np.column_stack(list(run.channels.values()))
    if layout == "period":
        head = [repr(run.dt_s)]
    elif layout == "columns":
        data = np.column_stack([run.time_s, data])
        head = [" ".join(run.columns())]
    else:
        quantities = [(_dimension(n, str(path)) or (n, "dimensionless", "-"))[:2] for n in run.channels]
        head = ["\t".join([LNEC_HEADER[0], *(q for q, _ in quantities)]),
                "\t".join([LNEC_HEADER[1], *(q.replace("_", " ").capitalize() for q, _ in quantities)]),
                "\t".join([LNEC_HEADER[2], *(si_unit(d) if d != "dimensionless" else "-" for _, d in quantities)]),
                "\t".join([LNEC_HEADER[3], *([str(run.npts)] * len(quantities))]),
                "\t".join([LNEC_HEADER[4], *([repr(run.dt_s)] * len(quantities))]),
                LNEC_DATA, "\t".join(q for q, _ in quantities)]
    sep = "\t" if layout == "lnec" else " "
    rows = [sep.join(fmt % v for v in row) for row in data.tolist()]
    return write_text(path, "\n".join(head + rows) + "\n")


# --------------------------------------------------------------------------- columns

def _is_time(si_name: str) -> bool:
    return si_name in ("t_s", "time_s")


def _quantity(name: str) -> str:
    """The quantity a column's name (without its unit) stands for: its :data:`CHANNEL_ALIASES` one, or itself."""
    lower = name.lower()
    alias = _ALIAS.fullmatch(lower)
    if alias is None or lower.rpartition("_")[2] in QUANTITY_DIMENSIONS:
        return name
    return CHANNEL_ALIASES[alias.group(1)]


def _dimension(name: str, where: str) -> tuple[str, str, str] | None:
    """The quantity (:func:`_quantity`), dimension and unit of column ``name`` (None for a dimensionless one),
    checked."""
    if name in DIMENSIONLESS:
        return None
    parsed = column_unit(name)
    if parsed is None:
        suffix = name.rpartition("_")[2] if "_" in name else ""
        known = ", ".join(sorted(COLUMN_SUFFIXES))
        what = f"unknown unit suffix {suffix!r}" if suffix else "no unit suffix"
        aliased = not suffix and _quantity(name).lower() != name.lower()
        alias = f" (a {_quantity(name)}: its unit is not guessed)" if aliased else ""
        raise LabDataError(f"{where}: column {name!r}{alias}: {what} (name it QUANTITY_UNIT with a unit of {known}, "
                           "or give a units line under the header)")
    quantity, dimension, unit = parsed
    quantity = _quantity(quantity)
    implied = QUANTITY_DIMENSIONS.get(quantity.lower().rpartition("_")[2])
    if implied is not None and implied != dimension:
        raise LabDataError(f"{where}: column {name!r}: {unit} is a unit of {dimension}, but {quantity} is a "
                           f"{implied} (use a unit of {', '.join(u for u in UNITS[implied] if u)})")
    return quantity, dimension, unit


def _si_name(name: str, where: str) -> str:
    """The SI name of column ``name`` (``displacement_mm`` -> ``displacement_m``)."""
    parsed = _dimension(name, where)
    if parsed is None:
        return name
    quantity, dimension, _ = parsed
    return f"{quantity.lower()}_{si_suffix(dimension)}"


@dataclass
class _Raw:
    """A file's columns before the checks: names as written, values, and where each sample is (CSV lines)."""

    names: list[str]
    values: list[np.ndarray]
    lines: np.ndarray | None = None  # the file line of each sample (CSV), else None
    layout: str = ""  # a text file's layout (LAYOUTS)

    def at(self, k: int) -> str:
        return f"line {self.lines[k]}" if self.lines is not None else f"sample {k + 1}"


def _lab_run(path: Path, raw: _Raw, csv: bool) -> LabRun:
    what = "column" if csv else "variable"
    si: list[str] = []
    factors: list[float] = []
    for name in raw.names:
        parsed = _dimension(name, str(path))
        canonical = name if parsed is None else f"{parsed[0].lower()}_{si_suffix(parsed[1])}"
        if canonical in si:
            first = raw.names[si.index(canonical)]
            raise LabDataError(f"{path}: {what}s {first!r} and {name!r} are the same quantity {canonical!r}")
        si.append(canonical)
        factors.append(1.0 if parsed is None else to_si(1.0, parsed[2], parsed[1]))
    times = [k for k, name in enumerate(si) if _is_time(name)]
    if not times:
        raise LabDataError(f"{path}: no time column (t_s, or t_ms, time_s, ...) among {', '.join(raw.names)}")
    if len(times) > 1:
        raise LabDataError(f"{path}: two time columns, {raw.names[times[0]]!r} and {raw.names[times[1]]!r}")
    n = raw.values[0].size if raw.values else 0
    if n < MIN_SAMPLES:
        raise LabDataError(f"{path}: {n} samples, a lab run needs at least {MIN_SAMPLES}")
    for name, x in zip(raw.names, raw.values, strict=True):
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise LabDataError(f"{path}, {raw.at(int(bad[0]))}, {what} {name!r}: {x[bad[0]]} is not a finite number")
    k_t = times[0]
    t = raw.values[k_t] * factors[k_t]
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0.0)
    if back.size:
        k = int(back[0])
        raise LabDataError(f"{path}, {raw.at(k + 1)}: time {t[k + 1]:.9g} s does not increase from the "
                           f"{t[k]:.9g} s of {raw.at(k)} (the time column must increase)")
    typical = float(np.median(steps))
    off = np.flatnonzero(np.abs(steps - typical) > TIME_STEP_TOLERANCE * typical)
    if off.size:
        k = int(off[0])
        raise LabDataError(f"{path}, {raw.at(k + 1)}: time step {steps[k]:.6g} s where the file's is {typical:.6g} "
                           f"s (the time column must be uniform: a sample dropped or doubled?)")
    dt = float(t[-1] - t[0]) / (n - 1)  # the mean step: the printed times' rounding averages out
    channels = {name: x * f for k, (name, x, f) in enumerate(zip(si, raw.values, factors, strict=True)) if k != k_t}
    if not channels:
        raise LabDataError(f"{path}: no channel besides the time column {raw.names[k_t]!r}")
    return LabRun(str(path), dt, channels, float(t[0]))


# --------------------------------------------------------------------------- formats

_DELIMITERS = (",", ";", "\t")
_NUMBER = re.compile(r"\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\s*")


def _read_csv(path: Path) -> _Raw:
    text = path.read_bytes().decode("utf-8", errors="replace").removeprefix("\ufeff")
    rows = [(k + 1, line) for k, line in enumerate(text.splitlines())
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise LabDataError(f"{path}: the file is empty")
    return _columns(path, rows)


def _columns(path: Path, rows: list[tuple[int, str]]) -> _Raw:
    """The columns under a header line (``rows``: the file's numbered lines, comments and blank ones out); a line of
    units may follow the header (module docstring)."""
    header_line, header = rows[0]
    delimiter = next((d for d in _DELIMITERS if d in header), None)  # none: whitespace
    names = [c.strip().strip('"').strip() for c in header.split(delimiter)]
    if any(_NUMBER.fullmatch(c) for c in names):
        raise LabDataError(f"{path}, line {header_line}: no header (the first line must name the columns with "
                           "their units, e.g. t_s,current_a,displacement_m)")
    if len(rows) > 1 and not any(_NUMBER.fullmatch(c) for c in rows[1][1].split(delimiter)):
        units_line, units = rows[1][0], [c.strip().strip('"').strip() for c in rows[1][1].split(delimiter)]
        if len(units) != len(names):
            raise LabDataError(f"{path}, line {units_line}: {len(units)} units where the header names "
                               f"{len(names)} columns")
        names = [_with_unit(path, units_line, name, unit) for name, unit in zip(names, units, strict=True)]
        rows = rows[1:]
    for k, name in enumerate(names):
        if not name:
            raise LabDataError(f"{path}, line {header_line}: column {k + 1} has no name")
        if names.index(name) != k:
            raise LabDataError(f"{path}, line {header_line}: column {name!r} is named twice")
    return _body(path, names, rows[1:], delimiter)


def _unit_suffix(unit: str) -> str:
    """The column-name suffix of a unit as a header spells it (``m/s^2``, ``m/s2``, ``[mm]`` -> ``m_s2``, ``mm``)."""
    return unit.strip("[]() ").lower().replace("²", "2").replace("^", "").replace("/", "_").replace("*", "_")


def _with_unit(path: Path, line: int, name: str, unit: str) -> str:
    """Column ``name`` of a header whose units line gives ``unit``: ``name_suffix`` (a dimensionless column, unit
    ``-`` or ``1``, keeps its name), refused when the unit is unknown."""
    suffix = _unit_suffix(unit)
    if suffix in ("", "-", "1"):
        return name
    if suffix not in COLUMN_SUFFIXES:
        raise LabDataError(f"{path}, line {line}, column {name!r}: unknown unit {unit!r} (one of "
                           f"{', '.join(sorted(COLUMN_SUFFIXES))})")
    return f"{name}_{suffix}"


def _read_text(path: Path, names: list[str] | None) -> _Raw:
    """A .txt or .dat file in the layout its first line says (module docstring)."""
    text = path.read_bytes().decode("utf-8", errors="replace").removeprefix("\ufeff")
    rows = [(k + 1, line) for k, line in enumerate(text.splitlines())
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise LabDataError(f"{path}: the file is empty")
    first = rows[0][1].strip()
    if first.startswith(LNEC_HEADER[0]):
        return _read_lnec(path, rows)
    if _NUMBER.fullmatch(first):
        return _read_period(path, rows, names)
    raw = _columns(path, rows)
    raw.layout = "columns"
    return raw


def _read_period(path: Path, rows: list[tuple[int, str]], names: list[str] | None) -> _Raw:
    """The ``period`` layout: the sample period (s), then unnamed columns, named by ``names``."""
    dt = float(rows[0][1])
    if not (math.isfinite(dt) and dt > 0.0):
        raise LabDataError(f"{path}, line {rows[0][0]}: the sample period must be a positive number of s, got "
                           f"{rows[0][1].strip()!r}")
    if names is None:
        raise LabDataError(f"{path}, line {rows[0][0]}: a sample period and unnamed columns: say what the columns "
                           "are (their names with units)")
    if any(_is_time(_si_name(n, str(path))) for n in names):
        raise LabDataError(f"{path}: its first line is the sample period: the columns hold no time")
    raw = _body(path, names, rows[1:], None)
    n = raw.values[0].size if raw.values else 0
    return _Raw(["t_s", *names], [dt * np.arange(n), *raw.values], raw.lines, "period")


def _read_lnec(path: Path, rows: list[tuple[int, str]]) -> _Raw:
    """LNEC's layout: the header block, ``Data:``, the names' line, tab-separated rows (module docstring)."""
    fields: dict[str, tuple[int, list[str]]] = {}
    k = 0
    while k < len(rows) and rows[k][1].strip() != LNEC_DATA:
        line, text = rows[k]
        key = next((h for h in LNEC_HEADER if text.startswith(h)), None)
        if key is None:
            raise LabDataError(f"{path}, line {line}: {text.strip()[:40]!r} is not a header line (one of "
                               f"{', '.join(LNEC_HEADER)}, then {LNEC_DATA})")
        fields[key] = (line, [c.strip() for c in text[len(key):].strip("\t ").split("\t")])
        k += 1
    missing = [h for h in LNEC_HEADER if h not in fields]
    if missing or k + 1 >= len(rows):
        raise LabDataError(f"{path}: the header block lacks {', '.join(missing) or LNEC_DATA + ' and the names line'}")
    channels = fields[LNEC_HEADER[0]][1]
    for key in LNEC_HEADER[1:]:
        line, cells = fields[key]
        if len(cells) != len(channels):
            raise LabDataError(f"{path}, line {line}: {len(cells)} entries where {LNEC_HEADER[0]} names "
                               f"{len(channels)} channels")
    names_line, data_names = rows[k + 1][0], [c.strip() for c in rows[k + 1][1].split("\t")]
    if data_names != channels:
        raise LabDataError(f"{path}, line {names_line}: the data's columns {data_names} are not the channels "
                           f"{channels} of {LNEC_HEADER[0]}")
    line, steps = fields[LNEC_HEADER[4]]
    try:
        dts = {float(x) for x in steps}
    except ValueError:
        raise LabDataError(f"{path}, line {line}: the time steps {steps} are not numbers") from None
    if len(dts) != 1:
        raise LabDataError(f"{path}, line {line}: the channels' time steps {sorted(dts)} differ (one rate a file)")
    names = []
    for name, kind, unit in zip(channels, fields[LNEC_HEADER[1]][1], fields[LNEC_HEADER[2]][1], strict=True):
        quantity = kind.strip().lower().replace(" ", "_")
        known = quantity.rpartition("_")[2] in QUANTITY_DIMENSIONS
        names.append(_with_unit(path, fields[LNEC_HEADER[2]][0], quantity if known else name, unit))
    body = _body(path, names, rows[k + 2:], "\t")
    line, counts = fields[LNEC_HEADER[3]]
    n = body.values[0].size
    if any(c.strip() != str(n) for c in counts):
        raise LabDataError(f"{path}, line {line}: {LNEC_HEADER[3]} says {', '.join(counts)}, the data has {n} rows")
    dt = dts.pop()
    return _Raw(["t_s", *names], [dt * np.arange(n), *body.values], body.lines, "lnec")


def _body(path: Path, names: list[str], rows: list[tuple[int, str]], delimiter: str | None) -> _Raw:
    """The rows of numbers under the header, one column a name (:func:`_locate_bad_cell` for a bad one)."""
    lines = np.array([k for k, _ in rows], dtype=np.int64)
    body = [line for _, line in rows]
    try:
        data = np.loadtxt(body, delimiter=delimiter, dtype=float, ndmin=2) if body else np.empty((0, len(names)))
    except ValueError:
        data = None
    if data is None or data.shape[1] != len(names):
        _locate_bad_cell(path, names, rows, delimiter)  # raises
    return _Raw(names, [np.ascontiguousarray(data[:, k]) for k in range(len(names))], lines)


def _locate_bad_cell(path: Path, names: list[str], rows: list[tuple[int, str]], delimiter: str | None) -> NoReturn:
    """Raise the error of the first ragged line or non-numeric cell (numpy's fast read refused the file)."""
    for lineno, line in rows:
        cells = line.split(delimiter)
        if len(cells) != len(names):
            raise LabDataError(f"{path}, line {lineno}: {len(cells)} cells where the header names {len(names)} "
                               "columns")
        for name, cell in zip(names, cells, strict=True):
            if _NUMBER.fullmatch(cell) is None and cell.strip().lower() not in ("nan", "inf", "-inf", "+inf"):
                shown = cell.strip() if len(cell.strip()) <= 40 else cell.strip()[:37] + "..."
                raise LabDataError(f"{path}, line {lineno}, column {name!r}: {shown!r} is not a number")
    raise LabDataError(f"{path}: cannot be read as columns of numbers")


def _read_npz(path: Path) -> _Raw:
    try:
        with np.load(path, allow_pickle=False) as archive:
            items = [(name, archive[name]) for name in archive.files]
    except ValueError as exc:
        raise LabDataError(f"{path}: not a numpy .npz archive of numeric arrays ({exc})") from None
    return _variables(path, items)


def _read_mat(path: Path) -> _Raw:
    from scipy.io import loadmat

    try:
        data = loadmat(path, squeeze_me=False)
    except (ValueError, TypeError, NotImplementedError) as exc:
        raise LabDataError(f"{path}: not a MATLAB .mat file scipy can read ({exc})") from None
    # the `units` struct write_columns adds, and MATLAB's own __header__, __version__, __globals__
    return _variables(path, [(k, v) for k, v in data.items() if not k.startswith("__") and k != "units"])


def _variables(path: Path, items: list[tuple[str, np.ndarray]]) -> _Raw:
    """The columns of a binary file: each variable a numeric vector (n, (n, 1) or (1, n)), equal lengths."""
    if not items:
        raise LabDataError(f"{path}: the file holds no variable")
    names, values = [], []
    for name, value in items:
        a = np.asarray(value)
        if a.dtype.kind not in "biuf" or a.ndim > 2 or (a.ndim == 2 and min(a.shape) != 1):
            raise LabDataError(f"{path}: variable {name!r} is not a vector of real numbers (dtype {a.dtype}, "
                               f"shape {a.shape})")
        names.append(name)
        values.append(a.astype(float).ravel())
    sizes = {v.size for v in values}
    if len(sizes) != 1:
        lengths = ", ".join(f"{n} {v.size}" for n, v in zip(names, values, strict=True))
        raise LabDataError(f"{path}: variables of unequal lengths ({lengths})")
    return _Raw(names, values)
