"""The compiled ``%.{digits}g`` text of a table (issue 27: a repeated simulate's CSV): byte for byte Python's."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.errors import ParameterError
from shaketable import textformat
from shaketable.textformat import MAX_DIGITS, format_rows

RNG = np.random.default_rng(27)

#: Every kind of float64: random bit patterns (NaNs, infinities, subnormals, huge), a normal spread over 120 decades,
#: exact halves and a 5 kHz time grid (ties of the rounding), the edges of the powers of ten and of %g's notations.
VALUES = {
    "bits": RNG.integers(0, 2 ** 64, size=20_000, dtype=np.uint64).view(np.float64),
    "decades": RNG.normal(size=20_000) * 10.0 ** RNG.integers(-60, 60, size=20_000),
    "ties": np.concatenate([np.arange(-2000, 2000) / 16.0, np.arange(4000) * 2e-4, np.round(RNG.normal(size=4000), 3)]),
    "edges": np.array([0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 0.5, 1.5, 2.5, 0.125, 1e-5, 1e-4, 9.9999999995,
                       999999999.5, 99999999.95, 1e16, 1e22, 1e23, 5e-324, 1.7976931348623157e308, 1.0, 10.0,
                       0.00009999999995, 1e9, 1e8, 123456789.0, -1.25e-7, 2.0 ** 60, 1 / 3, -5295722.0, 1e100,
                       -1e-100, 123456789012345678.0, 7e-15, 3.0]),
}


@pytest.fixture(autouse=True)
def compiled_from_any_size(monkeypatch):
    """The compiled loops format every table of these tests, however small (textformat.COMPILED_NUMBERS)."""
    monkeypatch.setattr(textformat, "COMPILED_NUMBERS", 0)


def python_rows(table: np.ndarray, digits: int) -> bytes:
    """The rows as Python's ``%`` formats them (the writer before issue 27)."""
    row = ",".join([f"%.{digits}g"] * table.shape[1]) + "\n"
    return ((row * table.shape[0]) % tuple(table.ravel().tolist())).encode("ascii")


@pytest.mark.parametrize("digits", [1, 3, 6, 9, MAX_DIGITS, MAX_DIGITS + 1, 17])
@pytest.mark.parametrize("name", list(VALUES))
def test_rows_are_python_s_text_byte_for_byte(name, digits):
    values = VALUES[name]
    table = values[: values.size - values.size % 5].reshape(-1, 5)
    assert format_rows(table, digits) == python_rows(table, digits)


def test_a_run_s_histories_are_formatted_by_the_compiled_loop():
    """Issue 27: a run's numbers (9 digits, 1e-14 to 1e7 in size) are the compiled loop's, not Python's: only what
    has no exact power of ten (below about 1e-36 at 9 digits), NaN and the infinities are left to it."""
    from shaketable.textformat import _PYTHON, _decimals

    t = np.arange(2000) * 2e-4
    table = np.column_stack([t, 1e-3 * np.sin(40 * t) * t ** 4, -5.3e6 + 1e5 * np.cos(7 * t), np.ones_like(t)])
    _, _, kind = _decimals(table.ravel(), 9)
    assert np.count_nonzero(kind == _PYTHON) == 0
    assert format_rows(table, 9) == python_rows(table, 9)


def test_a_table_in_parts_is_the_table_s_text(monkeypatch):
    """A big table is formatted in parts of rows, a thread each (textformat.THREAD_NUMBERS): the same bytes, in order,
    whatever the parts' boundaries (a Python-formatted number and an uneven split included)."""
    monkeypatch.setattr(textformat.os, "cpu_count", lambda: 3)
    values = np.concatenate([VALUES["bits"][:3000], VALUES["decades"][:3001], VALUES["edges"]])
    table = values[: values.size - values.size % 7].reshape(-1, 7)
    for numbers in (table.size // 2, table.size // 3, table.size // 3 + 5):
        monkeypatch.setattr(textformat, "THREAD_NUMBERS", numbers)
        assert format_rows(table, 9) == python_rows(table, 9)


def test_shapes_and_bad_digits():
    assert format_rows(np.zeros((3, 0)), 9) == b"\n\n\n" == python_rows(np.zeros((3, 0)), 9)
    assert format_rows(np.zeros((0, 4)), 9) == b""
    with pytest.raises(ParameterError, match="2-D"):
        format_rows(np.zeros(4), 9)
    with pytest.raises(ParameterError, match="digits"):
        format_rows(np.zeros((2, 2)), 0)


#: In a fresh process: a table one number short of the compiled loops' least, then one at it.
BY_SIZE = ("import sys\nimport numpy as np\nfrom shaketable.textformat import COMPILED_NUMBERS, format_rows\n"
           "small = format_rows(np.full((COMPILED_NUMBERS - 1, 1), 0.1), 9)\nbefore = 'numba' in sys.modules\n"
           "big = format_rows(np.full((COMPILED_NUMBERS, 1), 0.1), 9)\n"
           "print(before, 'numba' in sys.modules, small == b'0.1\\n' * (COMPILED_NUMBERS - 1), big[-8:] == b'0.1\\n0.1\\n')\n")


def test_a_small_table_is_python_s_text_without_loading_numba():
    """Issue 27: a table of fewer than COMPILED_NUMBERS numbers (the study's CSV files) is Python's text, the compiled
    loops not loaded (0.35 s of a process that loads nothing else compiled, 1.5 s of compiling on a first run); a
    table of that many is theirs."""
    import os
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", BY_SIZE], capture_output=True, text=True, check=True,
                         env={k: v for k, v in os.environ.items() if k != "SHAKETABLE_INTERPRETED"})
    assert run.stdout.split() == ["False", "True", "True", "True"], run.stderr
