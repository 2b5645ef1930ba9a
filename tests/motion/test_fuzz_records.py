"""Fuzzed records: every mutant of a real record is read with the file's values, or refused in one line.

The sources are the files of SHAKETABLE_RECORDS, cut to their first data
lines (NPTS adjusted) so that every example stays small; without the folder
the test writes AT2 (both header variants) and column files itself. Each
example applies a few mutations (lines deleted, duplicated, swapped, inserted;
tokens replaced by tricky ones; header units and NPTS/DT changed; bytes
inserted; truncation) and reads the result. The property: either a
:class:`Record` whose samples are exactly the numbers written in the file, in
the units the header writes, with the header's NPTS and DT, or a
:class:`RecordError` whose single-line message names the file. Any other
exception fails the test.
"""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np
from fuzz_helper import fuzz_settings
from hypothesis import event, given
from hypothesis import strategies as st

from shaketable.errors import RecordError
from shaketable.motion import load_record, records_dir
from shaketable.units import STANDARD_GRAVITY

DATA_LINES = 12  # data lines kept of each real record

TRICKY = ["nan", "inf", "-inf", "1e999", "1_000", "\u0661\u0662", "\uff11\uff12", "0x10", "1e200", "-1e200",
          "0", "00", ".", "-", "+1.", "1e-9", "1e300", "NPTS", "DT=", ",", "1.0e-3", "\U0001d7d9", "1,5",
          "0.0", "-0.0", "5e-324", "1.7976931348623157e308", "\ufeff", "\x00", "SEC", "12345678901234567890"]
UNIT_LINES = ["ACCELERATION TIME SERIES IN UNITS OF G", "ACCELERATION TIME SERIES, CM/S/S",
              "ACCELERATION TIME SERIES IN UNITS OF CM/S2", "ACCELERATION TIME SERIES IN UNITS OF M/S/S",
              "VELOCITY TIME SERIES IN UNITS OF CM/S", "ACCELERATION TIME SERIES", "IN UNITS OF FURLONGS", "",
              "ACCELERATION TIME SERIES IN UNITS OF GAL", "ACCELERATION, G"]
FACTORS = {"g": STANDARD_GRAVITY, "cm/s^2": 0.01, "m/s^2": 1.0}
STATED = {"g": r"\bG\b", "cm/s^2": r"CM/S|\bGAL\b", "m/s^2": r"(?<!C)M/S"}
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
SCT = "sct190985.txt"


def _cut_at2(lines: list[str]) -> str:
    """The header and the first data lines of an AT2 file, its NPTS made to match."""
    head = next(i for i, line in enumerate(lines[:8]) if "NPTS" in line.upper())
    data = lines[head + 1:head + 1 + DATA_LINES]
    npts = sum(len(line.split()) for line in data)
    header = re.sub(r"\d+", str(npts), lines[head], count=1)
    return "\n".join(lines[:head] + [header] + data) + "\n"


def _written_sources() -> dict[str, str]:
    t = np.arange(60) * 0.01
    values = 0.1 * np.sin(2 * np.pi * 2.0 * t)
    rows = ["".join(f"{v:15.7E}" for v in values[i:i + 5]) for i in range(0, 60, 5)]
    west2 = ["PEER NGA STRONG MOTION DATABASE RECORD", "Written, 1/1/2000, Here, 90",
             "ACCELERATION TIME SERIES IN UNITS OF G", "NPTS=     60, DT=   .0100 SEC,"] + rows
    west1 = ["PEER STRONG MOTION DATABASE RECORD. PROCESSING BY PACIFIC ENGINEERING.",
             "WRITTEN 01/01/00 00:00, HERE, 000", "ACCELERATION TIME HISTORY IN UNITS OF G",
             "60    0.0100    NPTS, DT"] + rows
    columns = [f"{0.02 * (k + 1):11.5f} {v:11.5f} {-v:11.5f} {0.5 * v:11.5f}" for k, v in enumerate(values)]
    return {"west2.AT2": "\n".join(west2) + "\n", "west1.AT2": "\n".join(west1) + "\n",
            SCT: "\n".join(columns) + "\n"}


def _sources() -> dict[str, str]:
    folder = records_dir()
    if folder is None or not folder.is_dir():
        return _written_sources()
    sources = {}
    for path in sorted(folder.iterdir()):
        if path.suffix.upper() == ".AT2":
            sources[path.name] = _cut_at2(path.read_text(encoding="utf-8", errors="replace").splitlines())
        elif path.name == SCT:
            sources[path.name] = "\n".join(path.read_text().splitlines()[:60]) + "\n"
    return sources or _written_sources()


SOURCES = _sources()

token = st.one_of(st.sampled_from(TRICKY), st.text(max_size=8),
                  st.floats(allow_nan=False, allow_infinity=False).map(repr),
                  st.integers(-10**6, 10**6).map(str))


@st.composite
def mutation(draw, lines: list[str], columns: bool):
    """One mutation of the text ``lines`` (of a column file if ``columns``), applied in place."""
    n = len(lines)
    kind = draw(st.sampled_from(["delete", "duplicate", "swap", "insert", "token", "units", "npts", "dt",
                                 "truncate", "scale", "zero", "blank"]))
    i = draw(st.integers(0, max(n - 1, 0)))
    if kind == "delete" and n:
        del lines[i]
    elif kind == "duplicate" and n:
        lines.insert(i, lines[i])
    elif kind == "swap" and n:
        j = draw(st.integers(0, n - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "insert":
        lines.insert(i, " ".join(draw(st.lists(token, max_size=4))))
    elif kind == "token" and n:
        parts = lines[i].split()
        if parts:
            parts[draw(st.integers(0, len(parts) - 1))] = draw(token)
            lines[i] = " ".join(parts)
    elif kind == "units" and n > 2:
        lines[2] = draw(st.sampled_from(UNIT_LINES))
    elif kind in ("npts", "dt"):
        for k, line in enumerate(lines[:8]):
            if "NPTS" in line.upper():
                numbers = re.findall(r"[0-9.]+(?:[eE][-+]?[0-9]+)?", line)
                if numbers:
                    old = numbers[0] if kind == "npts" or len(numbers) < 2 else numbers[1]
                    lines[k] = line.replace(old, draw(token), 1)
                break
    elif kind == "truncate" and n:
        lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
        del lines[i + 1:]
    elif kind in ("scale", "zero"):  # every acceleration value (columns: all but time)
        factor = 0.0 if kind == "zero" else draw(st.sampled_from([1e-300, 1e3, 1e200, -1.0]))
        for k in range(0 if columns else 4, n):
            parts = lines[k].split()
            if parts and all(NUMBER.fullmatch(p) for p in parts):
                keep = parts[:1] if columns else []
                lines[k] = " ".join(keep + [f"{float(p) * factor:.6E}" for p in parts[len(keep):]])
    elif kind == "blank" and n:
        lines[i] = ""


@st.composite
def mutant(draw):
    """(file name, bytes) of a mutated source."""
    name = draw(st.sampled_from(sorted(SOURCES)))
    lines = SOURCES[name].splitlines()
    for _ in range(draw(st.integers(1, 4))):
        draw(mutation(lines, name == SCT))
    data = ("\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n"]))).encode("utf-8")
    if draw(st.integers(0, 9)) == 0:  # raw bytes: Latin-1, BOM, NUL, binary
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.sampled_from([b"\xe9", b"\xef\xbb\xbf", b"\x00", b"\xff\xfe", bytes(range(256))])) \
            + data[at:]
    return name, data


def _check_at2(record, text: str) -> None:
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines[:8]) if re.search(r"\bNPTS\b", line, re.IGNORECASE))
    header = " ".join(lines[:head])
    assert re.search(STATED[record.file_units], header, re.IGNORECASE), (record.file_units, header)
    tokens = [tok for line in lines[head + 1:] for tok in line.split()]
    assert all(NUMBER.fullmatch(tok) for tok in tokens), tokens
    values = np.array([float(tok) for tok in tokens])
    np.testing.assert_array_equal(record.acceleration_m_s2, values * FACTORS[record.file_units])
    numbers = re.findall(r"(?<![\w.])[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?", lines[head])
    assert record.npts == len(values) == int(numbers[0])
    assert record.dt_s == float(numbers[1])


def _check_columns(record, text: str) -> None:
    rows = [line.replace(",", " ").split() for line in text.splitlines()
            if line.strip() and not line.strip().startswith(("#", "%", "!"))]
    assert all(NUMBER.fullmatch(tok) for row in rows for tok in row), rows
    data = np.array([[float(tok) for tok in row] for row in rows])
    assert record.file_units == "g"  # the catalog's units of the SCT file
    np.testing.assert_array_equal(record.acceleration_m_s2, data[:, 2] * STANDARD_GRAVITY)  # E-W
    assert record.t0_s == data[0, 0]
    assert math.isclose(record.dt_s, (data[-1, 0] - data[0, 0]) / (len(data) - 1), rel_tol=1e-4)


@fuzz_settings(80)
@given(mutant())
def test_a_mutated_record_is_read_exactly_or_refused_in_one_line(case):
    name, data = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(data)
        try:
            record = load_record(path, component="EW" if name == SCT else None)
        except RecordError as exc:
            message = str(exc)
            assert message.startswith(str(path)), message
            assert "\n" not in message and len(message) < 400, message
            event("refused")
            return
    event("read")
    text = data.decode("utf-8", errors="replace").removeprefix("\ufeff")
    if name == SCT:
        _check_columns(record, text)
    else:
        _check_at2(record, text)
