"""Strong-motion record readers: one :class:`Record` from any file format held.

Formats read (detected from the content, not the file name):

* **PEER NGA AT2**, both header variants. NGA-West2: four header lines, the
  fourth ``NPTS=   5999, DT=   .0050 SEC,`` (trailing comma optional);
  NGA-West1: the fourth ``7991    0.0050    NPTS, DT``. The data follow, any
  number of values a line. The third line states the units ("... IN UNITS OF
  G"); a velocity or displacement series (VT2/DT2) is refused.
* **Whitespace columns**: a time column followed by one or more acceleration
  channels (e.g. the SCT file: time, N-S, E-W, vertical, in g), or a single
  acceleration column with the time step given by the caller. Lines starting
  with ``#``, ``%`` or ``!`` are comments. The time column must be equally
  spaced to within the precision it is printed with.

Everything a file holds is used: a point count that disagrees with the header,
a non-numeric or non-finite token, a missing or zero time step, an empty file,
unequal time steps or ragged columns end the read with a
:class:`~shaketable.errors.RecordError` naming the file, the line and the
reason. Nothing is dropped or padded.

Numbers are read as plain ASCII decimals (``-0.012``, ``1.5E-03``): Python's
looser ``float()`` spellings (``1_000``, ``nan``, non-ASCII digits) are refused.
A record must be plausible as a ground motion: a time step within
:data:`DT_RANGE_S`, a peak below :data:`MAX_ABS_ACCEL_G` (a larger one is
almost always a file in cm/s² read as g) and not all zero.

Accelerations are returned in m/s² (:func:`shaketable.units.to_si`).
"""

from __future__ import annotations

import contextlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RecordError
from ..units import STANDARD_GRAVITY, to_si
from .catalog import catalog_entry
from .motion import Motion, integrate

#: Accepted spellings of acceleration units → key of ``shaketable.units.UNITS["acceleration"]``.
UNIT_ALIASES: dict[str, str] = {
    "g": "g",
    "m/s2": "m/s^2",
    "m/s^2": "m/s^2",
    "m/s/s": "m/s^2",
    "m/s²": "m/s^2",
    "m/sec/sec": "m/s^2",
    "cm/s2": "cm/s^2",
    "cm/s^2": "cm/s^2",
    "cm/s/s": "cm/s^2",
    "cm/s²": "cm/s^2",
    "cm/sec/sec": "cm/s^2",
    "cm/sec2": "cm/s^2",
    "gal": "cm/s^2",
}

_COMMENT_PREFIXES = ("#", "%", "!")

#: Time steps a record may have, s: strong-motion instruments sample at 10 kHz to 1 Hz.
DT_RANGE_S = (1.0e-4, 1.0)
#: Largest |acceleration| a record may hold, in g: ten times the largest ground motion
#: ever recorded (about 4 g); a larger peak is a unit mistake, not an earthquake.
MAX_ABS_ACCEL_G = 50.0
#: Most samples of any history the package builds from a record (pads and resampling
#: included): 10 million, 80 MB an array, i.e. 28 hours at 100 samples a second.
MAX_SAMPLES = 10_000_000


@dataclass(frozen=True, eq=False)
class Record(Motion):
    """One acceleration time history as read, uniformly sampled, in SI units: a :class:`~shaketable.motion.motion.Motion`.

    Parameters
    ----------
    dt_s : float
        Time step, s (> 0).
    acceleration_m_s2 : numpy.ndarray
        Ground acceleration, m/s², one value a sample (stored read-only).
    event, station, component : str
        Metadata as far as the file (or the catalog) gives it.
    source : str
        Where the record came from: a file path, or a description for a
        synthetic motion.
    t0_s : float
        Time of the first sample, s (the SCT file starts at 0.02 s; AT2 files
        at 0).
    file_units : str
        Units the values had in the file (``"g"``, ``"m/s^2"``, ``"cm/s^2"``).

    Attributes
    ----------
    velocity_m_s, displacement_m : numpy.ndarray
        The exact integrals of the acceleration from rest (:func:`~shaketable.motion.motion.integrate`), read-only: they drift,
        as a raw record's do; only those of :func:`~shaketable.motion.process` mean anything.
    """

    displacement_m: np.ndarray = field(init=False, repr=False)
    velocity_m_s: np.ndarray = field(init=False, repr=False)
    event: str = ""
    station: str = ""
    component: str = ""
    source: str = ""
    file_units: str = "m/s^2"
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        dt = float(self.dt_s)
        where = self.source or "record"
        if not math.isfinite(dt) or dt <= 0.0:
            raise RecordError(f"{where}: time step must be positive, got {self.dt_s}")
        check_time_step(dt, where)
        acc = np.array(self.acceleration_m_s2, dtype=float)  # a private copy
        if acc.ndim != 1 or acc.size < 2:
            raise RecordError(f"{where}: an acceleration history needs at least 2 samples in one dimension")
        if not np.all(np.isfinite(acc)):
            raise RecordError(f"{where}: acceleration holds non-finite values")
        peak = float(np.max(np.abs(acc)))
        if peak == 0.0:
            raise RecordError(f"{where}: every acceleration value is zero (a motion with no signal)")
        if peak > MAX_ABS_ACCEL_G * STANDARD_GRAVITY:
            raise RecordError(f"{where}: peak acceleration {peak / STANDARD_GRAVITY:.4g} g is beyond "
                              f"{MAX_ABS_ACCEL_G:g} g (wrong units?)")
        vel, disp = integrate(acc, dt)
        for name, array in (("acceleration_m_s2", acc), ("velocity_m_s", vel), ("displacement_m", disp)):
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        object.__setattr__(self, "dt_s", dt)
        object.__setattr__(self, "t0_s", float(self.t0_s))

    def label(self) -> str:
        """A short human label: event, station, component."""
        parts = [p for p in (self.event, self.station, self.component) if p]
        return ", ".join(parts) if parts else Path(self.source).name or "record"


def check_time_step(dt_s: float, where: str) -> None:
    """Refuse a time step outside :data:`DT_RANGE_S` (``where`` names the file and line)."""
    lo, hi = DT_RANGE_S
    if not lo <= dt_s <= hi:
        raise RecordError(f"{where}: time step {dt_s:.4g} s is outside the {lo:g} to {hi:g} s of strong-motion records")


def acceleration_unit(units: str, where: str) -> str:
    """Normalise an acceleration unit spelling to a key of the unit table.

    Raises
    ------
    RecordError
        If the spelling is unknown (``where`` names the file or option).
    """
    key = UNIT_ALIASES.get(units.strip().lower().replace(" ", ""))
    if key is None:
        accepted = "g, m/s2, cm/s2 (gal)"
        raise RecordError(f"{where}: unknown acceleration unit {units!r} (use one of {accepted})")
    return key


def load_record(
    path: str | Path,
    component: int | str | None = None,
    units: str | None = None,
    dt_s: float | None = None,
    *,
    time_column: bool | None = None,
) -> Record:
    """Read one acceleration record from a file, detecting its format.

    Parameters
    ----------
    path : str or Path
        The file.
    component : int or str, optional
        Which acceleration channel of a multi-channel column file: a 1-based
        channel number (the time column is not counted: the SCT E-W channel
        is 2) or a channel name known to the catalog (``"NS"``, ``"EW"``,
        ``"UD"`` for the SCT file). Needed when the file has more than one
        channel and the catalog names no default. For an AT2 file (one
        channel) it may be omitted, ``1``, or the header's component name.
    units : str, optional
        Units of the values in the file: ``"g"``, ``"m/s2"`` or ``"cm/s2"``.
        AT2 files state theirs (a different value here is an error); column
        files take it from here or from the catalog, else it is an error.
    dt_s : float, optional
        Time step, s. Required for a single-column file (or with
        ``time_column=False``); for an AT2 file or a file with a time column
        it must agree with the file if given.
    time_column : bool, optional
        Whether the first of several columns is time. Default: yes when the
        file has two or more columns.

    Returns
    -------
    Record
        Acceleration in m/s², with the file's metadata.

    Raises
    ------
    RecordError
        If the file cannot be read as a record (the message names the file,
        the line where relevant and the reason).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RecordError(f"{path}: cannot read the file ({exc.strerror or exc})") from exc
    text = raw.decode("utf-8", errors="replace").removeprefix("\ufeff")
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise RecordError(f"{path}: the file is empty")
    if dt_s is not None:
        dt_s = float(dt_s)
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise RecordError(f"{path}: the time step given must be positive, got {dt_s}")
        check_time_step(dt_s, f"{path}: the time step given")
    if _find_at2_header(lines) is not None:
        return _read_at2(path, lines, component, units, dt_s)
    return _read_columns(path, lines, component, units, dt_s, time_column)


# --------------------------------------------------------------------------- AT2

_NPTS_LINE = re.compile(r"\bNPTS\b", re.IGNORECASE)
_WEST2 = re.compile(
    r"NPTS\s*=\s*(?P<npts>[^,\s]*)\s*,?\s*(?:DT\s*=\s*(?P<dt>[^,\s]*))?", re.IGNORECASE
)
_WEST1 = re.compile(r"^\s*(?P<npts>\S+)(?:\s+(?P<dt>\S+))?\s+NPTS\b", re.IGNORECASE)
_AT2_UNITS = re.compile(r"IN\s+UNITS\s+OF\s+(?P<units>.+?)\s*$", re.IGNORECASE)


def _find_at2_header(lines: list[str]) -> int | None:
    """Index of the NPTS/DT header line within the first lines, if any."""
    for i, line in enumerate(lines[:8]):
        if _NPTS_LINE.search(line):
            return i
    return None


def _read_at2(
    path: Path, lines: list[str], component: int | str | None, units: str | None, dt_s: float | None
) -> Record:
    index = _find_at2_header(lines)
    assert index is not None
    lineno = index + 1
    match = _WEST2.search(lines[index]) or _WEST1.search(lines[index])
    if match is None:
        raise RecordError(f"{path}, line {lineno}: cannot read NPTS and DT from the header {lines[index].strip()!r}")
    npts_tok, dt_tok = match.group("npts"), match.group("dt")
    if dt_tok is not None and dt_tok.upper().startswith("SEC"):
        dt_tok = ""
    where = f"{path}, line {lineno}"
    npts = _header_value(npts_tok, "NPTS", int, where)
    if npts < 2:
        raise RecordError(f"{where}: NPTS = {npts}, a record needs at least 2 points")
    dt = _header_value(dt_tok, "DT", float, where)
    if not math.isfinite(dt) or dt <= 0.0:
        raise RecordError(f"{path}, line {lineno}: DT = {dt_tok} must be a positive time step")
    check_time_step(dt, where)
    if dt_s is not None and not math.isclose(dt_s, dt, rel_tol=1e-9):
        raise RecordError(f"{path}, line {lineno}: the header gives DT = {dt} s, not the {dt_s} s asked for")

    header = lines[:index]
    kind = " ".join(header).upper()
    for wrong in ("VELOCITY", "DISPLACEMENT"):
        if wrong in kind:
            raise RecordError(f"{path}: the header says this is a {wrong.lower()} time series, not acceleration")
    file_units = _at2_units(path, header)
    if file_units is None:
        if units is None:
            raise RecordError(f"{path}: the header (lines 1-{index}) states no units such as 'IN UNITS OF G'; "
                              "give them (g, m/s2 or cm/s2)")
        file_units = acceleration_unit(units, str(path))
    elif units is not None and acceleration_unit(units, str(path)) != file_units:
        raise RecordError(f"{path}: the header gives the units as {file_units}, not {units}")

    event, station, comp = _at2_metadata(header)
    _check_single_channel(path, component, comp)

    tokens: list[str] = []
    value_lines: list[int] = []
    for i in range(index + 1, len(lines)):
        line_tokens = lines[i].split()
        tokens.extend(line_tokens)
        value_lines.extend([i + 1] * len(line_tokens))
        if len(tokens) > npts:
            _numbers(tokens, value_lines, path)  # a bad number before the extra ones is named first
            raise RecordError(
                f"{path}, line {i + 1}: more values than NPTS = {npts} given on line {lineno}"
            )
    values = _numbers(tokens, value_lines, path)
    if len(values) != npts:
        raise RecordError(
            f"{path}: {len(values)} values found but the header (line {lineno}) gives NPTS = {npts}"
        )
    accel = _checked_accel(path, values, file_units, value_lines)
    return Record(
        dt_s=dt,
        acceleration_m_s2=accel,
        event=event,
        station=station,
        component=comp,
        source=str(path),
        file_units=file_units,
    )


_DATE_OR_TIME = re.compile(r"\d{1,2}/\d{1,2}/\d{2,4}|\b\d{1,2}:\d{2}\b")


def _at2_units(path: Path, header: list[str]) -> str | None:
    """Units stated by an AT2 header: "... IN UNITS OF G", else a unit written on the line
    before the NPTS line (``ACCELERATION TIME SERIES, CM/S/S``); None if it states none."""
    for n, line in enumerate(header):
        m = _AT2_UNITS.search(line)
        if m:
            return acceleration_unit(m.group("units").rstrip(" ,."), f"{path}, line {n + 1}")
    if len(header) >= 3:
        for token in re.split(r"[,;\s()]+", header[-1]):
            key = UNIT_ALIASES.get(token.strip(" .:").lower())
            if key is not None:
                return key
    return None


_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: A character no :data:`_DECIMAL` holds, but the space between tokens (of those characters, Python's float() reads
#: exactly the strings :data:`_DECIMAL` matches: tested).
_NOT_DECIMAL = re.compile(r"[^0-9+\-.eE ]")
_INTEGER = re.compile(r"\+?[0-9]+")


def _header_value(token: str | None, name: str, convert: type, where: str):
    """A header number (plain ASCII), or a RecordError saying it is missing or malformed."""
    if not token:
        raise RecordError(f"{where}: {name} is missing")
    pattern = _INTEGER if convert is int else _DECIMAL
    if pattern.fullmatch(token) is None:
        kind = "an integer" if convert is int else "a number"
        raise RecordError(f"{where}: {name} {_shown(token)} is not {kind}")
    return convert(token)


def _shown(token: str) -> str:
    """A token for an error message, cut to 40 characters."""
    return repr(token) if len(token) <= 40 else repr(token[:37] + "...")


def _checked_accel(path: Path, values: np.ndarray, file_units: str, lines: list[int]) -> np.ndarray:
    """The values in m/s², refusing a peak beyond :data:`MAX_ABS_ACCEL_G` at the line that holds it."""
    factor = to_si(1.0, file_units, "acceleration")
    big = np.flatnonzero(np.abs(values) > MAX_ABS_ACCEL_G * STANDARD_GRAVITY / factor)  # before any overflow
    if big.size:
        k = int(big[0])
        raise RecordError(f"{path}, line {lines[k]}: {values[k]:.6g} {file_units} is beyond {MAX_ABS_ACCEL_G:g} g, "
                          "more than any ground motion (wrong units?)")
    return values * factor


def _at2_metadata(header: list[str]) -> tuple[str, str, str]:
    """Event, station and component from the second AT2 header line.

    The line reads "event, date[, time], station, component", e.g. West2
    ``Mammoth Lakes-05, 5/26/1980, Convict Creek, 90`` or West1
    ``LOMA PRIETA 10/18/89 00:05, GILROY GAVILAN COLL, 067 (CDMG STATION 47006)``:
    everything up to the last part holding a date or a time is the event, the
    last part the component (a trailing parenthesis goes to the station).
    """
    if len(header) < 2:
        return "", "", ""
    parts = [p.strip() for p in header[1].split(",")]
    if len(parts) < 3:
        return header[1].strip(), "", ""
    last, extra = parts[-1], ""
    if "(" in last:
        last, extra = last.split("(", 1)[0].strip(), " (" + last.split("(", 1)[1].strip()
    dated = [i for i, part in enumerate(parts[:-1]) if _DATE_OR_TIME.search(part)]
    split = dated[-1] + 1 if dated and dated[-1] < len(parts) - 2 else 1
    return ", ".join(parts[:split]), ", ".join(parts[split:-1]) + extra, last


def _check_single_channel(path: Path, component: int | str | None, name: str) -> None:
    if component is None:
        return
    if isinstance(component, str) and name and component.strip().upper() == name.upper():
        return  # the header's name, which is often an azimuth such as "90"
    if isinstance(component, str) and component.strip().isdigit():
        component = int(component)
    if isinstance(component, int):
        if component != 1:
            raise RecordError(f"{path}: the file has one channel, so component {component} does not exist")
        return
    if name and component.strip().upper() != name.upper():
        raise RecordError(f"{path}: the file holds component {name!r}, not {component!r}")


def _numbers(tokens: list[str], lines: list[int], path: Path) -> np.ndarray:
    """The data tokens as numbers, each checked as :func:`_number` checks it (``lines``: each token's line): one
    match of them all and one conversion where every one is a plain finite decimal (Mexico City's 33 000 numbers
    read 0.057 -> 0.029 s, issue 27), else token by token, the first bad one named."""
    if _NOT_DECIMAL.search(" ".join(tokens)) is None:  # then float() reads a token if and only if it is a _DECIMAL
        with contextlib.suppress(ValueError):
            values = np.array(list(map(float, tokens)), dtype=float)
            if np.all(np.isfinite(values)):
                return values
    return np.array([_number(tok, path, line) for tok, line in zip(tokens, lines)], dtype=float)


def _number(token: str, path: Path, lineno: int) -> float:
    plain = _DECIMAL.fullmatch(token) is not None
    if not plain and token.lstrip("+-").lower() not in ("nan", "inf", "infinity"):
        raise RecordError(f"{path}, line {lineno}: {_shown(token)} is not a number")
    if not plain or not math.isfinite(value := float(token)):
        raise RecordError(f"{path}, line {lineno}: {_shown(token)} is not a finite number")
    return value


# ----------------------------------------------------------------------- columns


def _read_columns(
    path: Path,
    lines: list[str],
    component: int | str | None,
    units: str | None,
    dt_s: float | None,
    time_column: bool | None,
) -> Record:
    entry = catalog_entry(path)
    tokens: list[str] = []
    linenos: list[int] = []
    tokens0: list[str] = []  # each data line's first token
    width = 0
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped or stripped.startswith(_COMMENT_PREFIXES):
            continue
        line_tokens = stripped.replace(",", " ").split()
        if not line_tokens:
            raise RecordError(f"{path}, line {i + 1}: a data line of separators only, no number")
        if not linenos:
            width = len(line_tokens)
        elif len(line_tokens) != width:
            _numbers(tokens, np.repeat(linenos, width).tolist(), path)  # a bad number above is named first
            raise RecordError(
                f"{path}, line {i + 1}: {len(line_tokens)} columns where the first data line "
                f"(line {linenos[0]}) has {width}"
            )
        tokens.extend(line_tokens)
        tokens0.append(line_tokens[0])
        linenos.append(i + 1)
    if not linenos:
        raise RecordError(f"{path}: the file holds no data lines")
    data = _numbers(tokens, np.repeat(linenos, width).tolist(), path).reshape(len(linenos), width)

    if time_column is None:
        time_column = entry.time_column if entry is not None else width >= 2
    if time_column and width < 2:
        raise RecordError(f"{path}: one column only, so there is no time column and acceleration channel")
    n_channels = width - 1 if time_column else width
    names = entry.channels if entry is not None and len(entry.channels) == n_channels else ()

    # the channel
    channel = _channel_index(path, component, n_channels, names, entry.default_channel if entry else None)
    # the time step
    t0 = 0.0
    if time_column:
        t0, dt = _time_step(path, data[:, 0], linenos, tokens0)
        if dt_s is not None and not math.isclose(dt_s, dt, rel_tol=1e-6):
            raise RecordError(f"{path}: the time column has a step of {dt:g} s, not the {dt_s} s given")
    else:
        if dt_s is None:
            raise RecordError(
                f"{path}: no time column ({width} column{'s' if width > 1 else ''} of acceleration); "
                "give the time step (dt)"
            )
        dt = dt_s
    if data.shape[0] < 2:
        raise RecordError(f"{path}, line {linenos[0]}: only one sample")
    # the units
    if units is not None:
        file_units = acceleration_unit(units, str(path))
    elif entry is not None and entry.units:
        file_units = entry.units
    else:
        raise RecordError(f"{path}: the file does not state its units; give them (g, m/s2 or cm/s2)")

    col = data[:, channel + (1 if time_column else 0)]
    comp_name = names[channel] if names else (f"channel {channel + 1}" if n_channels > 1 else "")
    return Record(
        dt_s=dt,
        acceleration_m_s2=_checked_accel(path, col, file_units, linenos),
        event=entry.event if entry else "",
        station=entry.station if entry else "",
        component=comp_name,
        source=str(path),
        t0_s=t0,
        file_units=file_units,
    )


def _channel_index(
    path: Path, component: int | str | None, n_channels: int, names: tuple[str, ...], default: str | None
) -> int:
    if component is None:
        if n_channels == 1:
            return 0
        if default is not None and default in names:
            return names.index(default)
        known = f" or a name: {', '.join(names)}" if names else ""
        raise RecordError(
            f"{path}: {n_channels} acceleration channels; choose one as the component (1 to {n_channels}{known})"
        )
    if isinstance(component, str) and component.strip().lstrip("+-").isdigit():
        component = int(component)
    if isinstance(component, int):
        if not 1 <= component <= n_channels:
            raise RecordError(
                f"{path}: component {component} does not exist; the file has channels 1 to {n_channels}"
            )
        return component - 1
    upper = [n.upper() for n in names]
    key = component.strip().upper().replace("-", "")
    if key in upper:
        return upper.index(key)
    if names:
        raise RecordError(f"{path}: no channel named {component!r}; the channels are {', '.join(names)}")
    raise RecordError(
        f"{path}: channel names are unknown for this file; give the component as a number 1 to {n_channels}"
    )


def _decimals(token: str) -> int | None:
    """Digits after the decimal point of a fixed-point token, None for exponent notation."""
    if "e" in token.lower():
        return None
    return len(token.split(".")[1]) if "." in token else 0


def _time_step(path: Path, t: np.ndarray, linenos: list[int], tokens: list[str]) -> tuple[float, float]:
    """First time and step of a time column, refusing unequal steps.

    Each step may differ from the median step by the rounding of the printed
    times (one unit of the last printed decimal, as for the SCT file, whose
    steps read 0.01999 to 0.02001), but never by more than 1 % of the step
    nor need it be closer than 1e-6 of it.
    """
    if t.size < 2:
        raise RecordError(f"{path}, line {linenos[0]}: only one sample")
    steps = np.diff(t)
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0.0:
        raise RecordError(f"{path}: the time column does not increase (first {t[0]}, last {t[-1]})")
    digits = [d for d in (_decimals(tok) for tok in tokens[: min(len(tokens), 50)]) if d is not None]
    reference = float(np.median(steps))
    tol = max(1.0e-6 * dt, min(1.01 * 10.0 ** (-max(digits)) if digits else 0.0, 0.01 * dt))
    bad = np.flatnonzero(np.abs(steps - reference) > tol)
    if bad.size:
        k = int(bad[0])
        raise RecordError(
            f"{path}, line {linenos[k + 1]}: times are not equally spaced "
            f"(step {steps[k]:.6g} s after t = {t[k]:.6g} s, where the steps are {reference:.6g} s)"
        )
    # a step printed to a given precision is taken at that precision
    if digits:
        dt = round(dt, max(digits) + 3)
    check_time_step(dt, f"{path}, line {linenos[1]}")
    return float(t[0]), float(dt)
