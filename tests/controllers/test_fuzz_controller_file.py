"""Fuzzed controller files (issue 22): loading one either succeeds or raises the project's one-line error.

Each example takes a saved design (the LQG-LTR at 10 g, or the flow-linearised three-variable controller, which
carries the nested entries of the flow linearisation and the adaptation) and tampers with up to four of its
entries anywhere in the file: a wrong JSON type, a NaN or an infinity (written as the JSON literals), a huge or
tiny number, a matrix of another shape, a ragged row, a missing key. The property:
:meth:`DiscreteController.from_json` returns a controller whose matrices are finite and whose current limit and
sample time are positive, or raises :class:`~shaketable.errors.DesignError` of one line naming the file; any
other exception fails. A run-time load (:func:`shaketable.controllers.saved.load_for_run`: the stability and
analysis checks) is fuzzed the same way with a smaller budget.
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
from fuzz_helper import fuzz_settings
from hypothesis import event, given
from hypothesis import strategies as st

from shaketable.controllers import DiscreteController, design_controller
from shaketable.controllers.saved import load_for_run
from shaketable.errors import DesignError
from shaketable.params import default_parameters

SOURCE = "--controller-file fuzzed.json"
P10 = default_parameters().at_g(10)


@functools.cache
def designs() -> dict[str, dict]:
    """The saved designs tampered with (the three-variable one carries the flow linearisation and the adaptation)."""
    out = {name: json.loads(design_controller(name, P10).to_json()) for name in ("lqg-ltr", "three-variable")}
    assert out["three-variable"]["controller"]["flow_linearisation"] is not None
    assert out["three-variable"]["controller"]["feedforward_adaptation"] is not None
    return out


#: Values put in place of an entry: wrong types, non-finite and extreme numbers, shapes.
VALUES = st.one_of(
    st.sampled_from([None, True, False, "", "0.04", "NaN", [], [[]], {}, 0, -1, 1, 2**70, -0.04, 1e-300, 1e308,
                     -1e308, math.nan, math.inf, -math.inf, [[1.0]], [[1.0], [2.0, 3.0]], [[math.nan]],
                     ["reference_displacement_m"], [1, 2], {"re": [1.0], "im": [0.0]}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**80), 2**80),
    st.text(max_size=5),
)


def _paths(data, prefix=()) -> list[tuple]:
    """Every key path of the file (objects and arrays), down to two levels into the matrices."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        path = (*prefix, key)
        out.append(path)
        if isinstance(value, (dict, list)) and len(path) < 4:
            out += _paths(value, path)
    return out


@st.composite
def tampered(draw, names: tuple[str, ...] = ("lqg-ltr", "three-variable")) -> str:
    """A design's JSON with up to four entries replaced or removed."""
    data = json.loads(json.dumps(designs()[draw(st.sampled_from(names))]))
    for _ in range(draw(st.integers(1, 4))):
        paths = _paths(data)
        if not paths:
            break
        *parents, last = draw(st.sampled_from(paths))
        target = data
        try:
            for key in parents:
                target = target[key]
            if draw(st.booleans()) and isinstance(target, dict):
                del target[last]
                event("removed a key")
            else:
                target[last] = draw(VALUES)
        except (KeyError, IndexError, TypeError):  # an earlier edit changed the path
            continue
    return json.dumps(data)  # NaN and infinities as the JSON literals NaN, Infinity


def _check_loaded(text: str, load):
    try:
        ctrl = load(text)
    except DesignError as exc:
        message = str(exc)
        assert message.startswith(SOURCE) and "\n" not in message, message
        event("refused")
        return None
    event("loaded")
    for m in (ctrl.A, ctrl.B, ctrl.C, ctrl.D):
        assert np.all(np.isfinite(m))
    assert math.isfinite(ctrl.current_limit_a) and ctrl.current_limit_a > 0.0
    assert math.isfinite(ctrl.Ts_s) and ctrl.Ts_s > 0.0
    return ctrl


@fuzz_settings(120)
@given(tampered())
def test_a_tampered_file_loads_or_is_one_error_line(text):
    _check_loaded(text, lambda t: DiscreteController.from_json(t, SOURCE))


@fuzz_settings(12)
@given(tampered(("lqg-ltr",)))
def test_a_tampered_file_is_checked_for_the_run_or_refused(text):
    _check_loaded(text, lambda t: load_for_run(t, SOURCE, P10, P10)[0])
