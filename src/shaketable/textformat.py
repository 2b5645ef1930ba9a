"""A table of numbers as the text of C's ``%.{digits}g``, compiled: the bytes ``np.savetxt(fmt="%.9g")`` writes.

Python formats a float in about a third of a microsecond, which for a run's histories (1.3 million numbers) is the
0.35 s a repeated ``simulate`` spends writing its CSV (issue 27). Here one compiled loop finds each number's
decimal digits and another writes the text of all of them, byte for byte the text Python's ``%`` gives.

Each number's ``digits`` significant digits are those of the exact value rounded to nearest: a finite non-zero
``x`` with decimal exponent ``e`` (``10**e <= |x| < 10**(e + 1)``) is scaled to ``s = |x| * 10**(digits - 1 - e)``
by at most two multiplications or divisions by exact powers of ten (``10**k``, ``k <= 22``), so ``s`` is the exact
value rounded at most twice, within two units of its last place; where that could decide the rounding (``s`` within
:data:`TIE_MARGIN` units of its last place of a half), for what is too small or too large for two powers of ten
(``|x|`` below about ``10**(digits - 45)`` or above ``10**(44 + digits)``), NaN and the infinities, the number is
formatted by Python's ``%`` instead: the text is the same either way, the compiled loop only faster. The scaled value
is an exact integer up to :data:`MAX_DIGITS` digits; beyond them (``17``: every float read back as it was) all the
rows are Python's ``%`` at once.

A table of fewer than :data:`COMPILED_NUMBERS` numbers is Python's ``%`` at once, compiled loops not loaded: Python
formats it in 0.15 s, where loading the loops into a process that has loaded no other compiled function takes
0.35 s (numba's own set-up), and compiling them on a first run 1.5 s (the study's CSV files, 0.2 million numbers,
written by a process that computes nothing compiled: issue 27).

A table of at least twice :data:`THREAD_NUMBERS` numbers is formatted in parts of consecutive rows (each of at least
that many), one a thread, up to one a core (the compiled loops release Python's lock): the same bytes, joined in order.

Then the text follows C's ``%g`` (C11 7.21.6.1): with ``X`` the exponent of the rounded value, the fixed notation
with ``digits - 1 - X`` decimals where ``-4 <= X < digits``, else ``d.ddde±XX`` (at least two exponent digits),
trailing zeros and a trailing decimal point removed; ``-`` on a negative number, ``-0`` included.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ._jit import jit_inline, jit_llvm_inline, jit_nogil, ready
from .errors import ParameterError

#: Most significant digits formatted by the compiled loop: ``10**15 < 2**53``, an exact integer once scaled.
MAX_DIGITS = 15

#: Units in the last place of the scaled value within which a half is left to Python's ``%`` (the scaling's own
#: error is at most two: two roundings of half a unit relative to the value, a unit at most of its last place each).
TIE_MARGIN = 4.0

#: :data:`TIE_MARGIN` units in the last place, relative to the scaled value.
_MARGIN = TIE_MARGIN * 2.0 ** -52

#: The exact powers of ten of a float64: 1e0 ... 1e22.
_POW10 = np.array([10.0 ** k for k in range(23)])

#: Fewest numbers of a table the compiled loops format (:func:`format_rows`; module docstring): a run's histories
#: (1.3 million numbers, 0.4 s of Python's ``%``, 0.1 s compiled) are theirs.
COMPILED_NUMBERS = 500_000

#: Numbers a thread formats at the least (:func:`format_rows`): a smaller table is one part, formatted by the caller.
THREAD_NUMBERS = 250_000

#: Kinds of a number (:func:`_decimals`): digits found, zero, left to Python.
_DIGITS, _ZERO, _PYTHON = 0, 1, 2

_ASCII_0, _MINUS, _PLUS, _POINT, _E, _COMMA, _NEWLINE = (ord(c) for c in "0-+.e,\n")


@jit_llvm_inline
def _scaled(a: float, k: int) -> float:
    """``a * 10**k`` by at most two exact powers of ten (each product or quotient rounded once), or -1.0 where
    ``|k| > 44``."""
    if 0 <= k <= 22:
        return a * _POW10[k]
    if -22 <= k < 0:
        return a / _POW10[-k]
    if 22 < k <= 44:
        return a * _POW10[22] * _POW10[k - 22]
    if -44 <= k < -22:
        return a / _POW10[22] / _POW10[-k - 22]
    return -1.0


@jit_nogil
def _decimals(values, digits):
    """Each value's ``digits`` significant digits as an integer, its decimal exponent and its kind
    (:data:`_DIGITS`, :data:`_ZERO` or :data:`_PYTHON`: the module docstring)."""
    n = values.size
    mantissa = np.zeros(n, np.int64)
    exponent = np.zeros(n, np.int64)
    kind = np.full(n, _PYTHON, np.uint8)
    low = _POW10[digits - 1]
    high = _POW10[digits]
    for i in range(n):
        a = abs(values[i])
        if a == 0.0:
            kind[i] = _ZERO
            continue
        if not a < math.inf:  # NaN, infinities
            continue
        e = int(math.floor(math.log10(a)))
        s = _scaled(a, digits - 1 - e)
        if s >= high:
            e += 1
            s = _scaled(a, digits - 1 - e)
        elif s < low:
            e -= 1
            s = _scaled(a, digits - 1 - e)
        if not low <= s < high:
            continue
        whole = math.floor(s)
        frac = s - whole  # exact: s < 2**53
        if abs(frac - 0.5) <= _MARGIN * s:
            continue
        m = int(whole) + (1 if frac > 0.5 else 0)
        if m == int(high):  # 9.99...95 rounds up to the next power of ten
            m = int(low)
            e += 1
        mantissa[i] = m
        exponent[i] = e
        kind[i] = _DIGITS
    return mantissa, exponent, kind


@jit_inline
def _put(out, pos, m, count, point_after):
    """Write the ``count`` decimal digits of the integer ``m`` at ``out[pos]``, a ``.`` after the first
    ``point_after`` of them if that leaves any; returns the position after them."""
    point = count - point_after if point_after < count else -1  # digits after the point
    length = count + (1 if point > 0 else 0)
    k = pos + length - 1
    for j in range(count):
        if j == point:
            out[k] = _POINT
            k -= 1
        out[k] = _ASCII_0 + m % 10
        m //= 10
        k -= 1
    return pos + length


@jit_nogil
def _text(values, mantissa, exponent, kind, digits, columns, python_text, python_ends):
    """The bytes of the rows: each value's text (:func:`_decimals`'s digits, or the next of ``python_text``,
    ending at ``python_ends``), ``,`` between the ``columns`` values of a row and a newline after each."""
    n = values.size
    out = np.empty(n * (digits + 8) + python_text.size, np.uint8)
    pos = 0
    start = 0
    j = 0
    column = 0
    for i in range(n):
        if kind[i] == _PYTHON:
            end = python_ends[j]
            for q in range(start, end):  # element by element: a slice copy compiles its shape check's message (2 s)
                out[pos] = python_text[q]
                pos += 1
            start = end
            j += 1
        else:
            if math.copysign(1.0, values[i]) < 0.0:
                out[pos] = _MINUS
                pos += 1
            if kind[i] == _ZERO:
                out[pos] = _ASCII_0
                pos += 1
            else:
                m = mantissa[i]
                last = digits - 1  # the last significant digit: trailing zeros are not written
                while last > 0 and m % 10 == 0:
                    m //= 10
                    last -= 1
                x = exponent[i]
                if 0 <= x < digits:  # fixed notation, x + 1 digits before the point
                    pos = _put(out, pos, m, last + 1, x + 1)
                    for _ in range(x - last):
                        out[pos] = _ASCII_0
                        pos += 1
                elif -4 <= x < 0:  # fixed notation, 0.000ddd
                    out[pos] = _ASCII_0
                    out[pos + 1] = _POINT
                    pos += 2
                    for _ in range(-x - 1):
                        out[pos] = _ASCII_0
                        pos += 1
                    pos = _put(out, pos, m, last + 1, last + 1)
                else:  # d.ddde±XX
                    pos = _put(out, pos, m, last + 1, 1)
                    out[pos] = _E
                    out[pos + 1] = _MINUS if x < 0 else _PLUS
                    pos += 2
                    x = abs(x)
                    width = 3 if x >= 100 else 2
                    for k in range(width - 1, -1, -1):
                        out[pos + k] = _ASCII_0 + x % 10
                        x //= 10
                    pos += width
        column += 1
        if column == columns:
            out[pos] = _NEWLINE
            column = 0
        else:
            out[pos] = _COMMA
        pos += 1
    return out[:pos]


def format_rows(table: np.ndarray, digits: int) -> bytes:
    """The rows of the 2-D float ``table`` as text: its numbers as ``%.{digits}g`` formats them, ``,`` between the
    numbers of a row, a newline after each row (``np.savetxt(..., delimiter=",", fmt=f"%.{digits}g")``'s bytes).

    Raises
    ------
    ParameterError
        If ``table`` is not 2-D or ``digits`` is not a whole number >= 1.
    """
    table = np.ascontiguousarray(table, dtype=float)
    if table.ndim != 2:
        raise ParameterError(f"format_rows: a 2-D table, got {table.ndim} dimension(s)")
    if not (isinstance(digits, int) and digits >= 1):
        raise ParameterError(f"format_rows: digits must be a whole number >= 1, got {digits!r}")
    if table.size == 0:
        return b"\n" * table.shape[0]
    if digits > MAX_DIGITS or table.size < COMPILED_NUMBERS:  # every number Python's: one ``%`` of all the rows
        spec = f"%.{digits}g"
        return ((",".join([spec] * table.shape[1]) + "\n") * table.shape[0] % tuple(table.ravel().tolist())).encode(
            "ascii")
    ready(_decimals, (table.ravel(), digits), "the text writer")  # the notice of _text too, compiled next on a first run
    parts = max(1, min(os.cpu_count() or 1, table.size // THREAD_NUMBERS, table.shape[0]))
    rows = np.linspace(0, table.shape[0], parts + 1).astype(int).tolist()
    if parts == 1:
        return _format_part(table, digits).tobytes()
    with ThreadPoolExecutor(parts - 1) as pool:
        rest = [pool.submit(_format_part, table[a:b], digits) for a, b in zip(rows[1:-1], rows[2:])]
        first = _format_part(table[:rows[1]], digits)
        return b"".join([first.data] + [part.result().data for part in rest])


def _format_part(table: np.ndarray, digits: int) -> np.ndarray:
    """The text of the rows of ``table`` (C-contiguous, ``digits`` <= :data:`MAX_DIGITS`): its bytes, uint8."""
    values = table.ravel()
    mantissa, exponent, kind = _decimals(values, digits)
    spec = f"%.{digits}g"
    left = [spec % v for v in values[kind == _PYTHON].tolist()]
    python_ends = np.cumsum([len(t) for t in left], dtype=np.int64)
    python_text = np.frombuffer("".join(left).encode("ascii"), np.uint8)
    return _text(values, mantissa, exponent, kind, digits, table.shape[1], python_text, python_ends)
