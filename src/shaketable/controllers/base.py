"""The one compiled form of every controller: a discrete-time linear system plus a current limit.

Every design ends as::

    x[k+1] = A x[k] + B v[k]
    u[k]   = C x[k] + D v[k],        v = [r_1 … r_p, m_1 … m_q]

with ``r`` the reference channels the controller reads (:attr:`references`:
``"displacement_m"`` for the paper's two designs; velocity and acceleration
references for a three-variable controller), ``m`` its measured channels
(:attr:`measurements`, named outputs of the plant,
:data:`~shaketable.plants.base.OUTPUTS`) and ``u`` the valve current (A), which
the valve amplifier limits at the machine's own current limit
(``current_limit_a`` is the limit the design was made for: a run checks it
against the machine's, never uses it in the machine's place). The state is the
controller's own (well-scaled) coordinates; it starts at zero. ``D`` is
generally non-zero: ``u[k]`` uses the measurements sampled at the same
instant (the computation delay, if any, is the bench's:
:class:`~shaketable.sensors.Sensors`).

A design exports to JSON (:meth:`DiscreteController.to_json`): sample time,
the four matrices with the names of their inputs, the design's own
quantities (gains, polynomials, settings) and its analysis, so that a
real-time target can load it with any JSON reader. Infinite numbers are
written as ``null``; complex numbers as ``{"re": [...], "im": [...]}``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from ..errors import DesignError
from ..plants.base import OUTPUTS
from ..serialization import dumps, plain
from .adaptation import ReferenceGainAdaptation
from .flow_linearisation import FlowLinearisation

_Dataclass = TypeVar("_Dataclass")

#: Reference channels a controller may read: the desired table motion and its derivatives.
REFERENCE_CHANNELS = ("displacement_m", "velocity_m_s", "acceleration_m_s2")


def preview_channel(name: str) -> tuple[str, int]:
    """``(channel, k)`` of a reference channel name: ``"displacement_m+3"`` is ``r[k+3]``, k in controller samples.

    A name without ``+k`` reads the present sample (k = 0). The future of the
    reference is known because the record is prepared before the test; past
    the record's end it is held at the last value
    (:func:`shaketable.simulate.reference_channels`).

    Raises
    ------
    DesignError
        If the channel is not in :data:`REFERENCE_CHANNELS` or k is not a whole number >= 1.
    """
    base, plus, ahead = name.partition("+")
    if base not in REFERENCE_CHANNELS or (plus and not (ahead.isdigit() and int(ahead) >= 1)):
        raise DesignError(f"reference channel {name!r}: must be one of {', '.join(REFERENCE_CHANNELS)}, "
                          "optionally with +k (k >= 1 controller samples of preview)")
    return base, int(ahead) if plus else 0
#: Name of the controller output.
CONTROLLER_OUTPUT = "valve_current_a"


@dataclass(frozen=True)
class DiscreteController:
    """A discrete-time linear controller, inputs ``[references…, measurements…]``, output valve current (A).

    Attributes
    ----------
    name : str
        The design's registry name (``"lqg-ltr"``, ``"gpc-rst"``, ...).
    Ts_s : float
        Sample time, s.
    A, B, C, D : ndarray
        ``x[k+1] = A x[k] + B v[k]``, ``u[k] = C x[k] + D v[k]``, ``v`` the
        reference then the measured channels. Shapes (n, n), (n, p+q), (1, n), (1, p+q).
    current_limit_a : float
        The valve current limit of the design model (``params.valve.current_limit``), A:
        what the design assumed; the simulated valve is limited at its own.
    design : dict
        Everything the JSON export carries: sample time, gains or polynomials,
        settings and analysis (SI units, keys documented by each design).
    references : tuple of str
        Reference channels read, in order (:data:`REFERENCE_CHANNELS`).
    measurements : tuple of str
        Measured plant outputs read, in order (:data:`~shaketable.plants.base.OUTPUTS`).
    flow_linearisation : FlowLinearisation or None
        If set, the current sent to the valve is ``u`` times the factor of
        :mod:`~shaketable.controllers.flow_linearisation` at the measured load
        pressure; default none.
    feedforward_adaptation : ReferenceGainAdaptation or None
        If set, the gain on the feedforward terms is adapted during the run
        (:mod:`~shaketable.controllers.adaptation`); default none. These two
        are the only nonlinear steps of a controller.
    """

    name: str
    Ts_s: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    current_limit_a: float
    design: dict = field(default_factory=dict)
    references: tuple[str, ...] = ("displacement_m",)
    measurements: tuple[str, ...] = ("displacement_m",)
    flow_linearisation: FlowLinearisation | None = None
    feedforward_adaptation: ReferenceGainAdaptation | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "references", tuple(self.references))
        object.__setattr__(self, "measurements", tuple(self.measurements))
        for r in self.references:
            preview_channel(r)
        bad = [m for m in self.measurements if m not in OUTPUTS]
        if bad or not self.measurements or len(set(self.measurements)) < len(self.measurements):
            raise DesignError(f"{self.name}: measurements must be distinct plant outputs among {', '.join(OUTPUTS)}; "
                              f"got {list(self.measurements)}")
        n = np.atleast_2d(np.asarray(self.A, dtype=float)).shape[0]
        nv = self.n_inputs
        shapes = {"A": (n, n), "B": (n, nv), "C": (1, n), "D": (1, nv)}
        for key, shape in shapes.items():
            m = np.asarray(getattr(self, key), dtype=float)
            if n == 0 or m.size != shape[0] * shape[1]:
                raise DesignError(f"{self.name}: controller matrix {key} must have shape {shape}, got {m.shape}")
            m = m.reshape(shape)
            if not np.all(np.isfinite(m)):
                raise DesignError(f"{self.name}: controller matrix {key} is not finite")
            object.__setattr__(self, key, m)
        if not (self.Ts_s > 0.0 and math.isfinite(self.Ts_s)):
            raise DesignError(f"{self.name}: sample time must be positive, got {self.Ts_s}")
        fl = self.flow_linearisation
        if fl is not None and not (0 <= fl.channel < len(self.measurements)
                                   and self.measurements[fl.channel] == "load_pressure_pa"):
            raise DesignError(f"{self.name}: the flow linearisation reads measurement {fl.channel}, which is not "
                              f"load_pressure_pa (measurements {list(self.measurements)})")
        if self.feedforward_adaptation is not None:
            self.feedforward_adaptation.check(self)

    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return self.A.shape[0]

    @property
    def sample_rate_hz(self) -> float:
        """Sample rate 1/Ts, Hz."""
        return 1.0 / self.Ts_s

    @property
    def n_inputs(self) -> int:
        """Number of inputs, reference plus measured channels."""
        return len(self.references) + len(self.measurements)

    @property
    def input_names(self) -> list[str]:
        """Names of the inputs in order: ``reference_<channel>`` then ``measured_<channel>``."""
        return [f"reference_{r}" for r in self.references] + [f"measured_{m}" for m in self.measurements]

    def to_control(self):
        """The controller as a discrete python-control ``StateSpace`` with named inputs and output."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.Ts_s, inputs=self.input_names,
                          outputs=[CONTROLLER_OUTPUT], name=self.name)

    def as_dict(self) -> dict:
        """The JSON-ready content: design quantities plus the controller matrices."""
        out = dict(plain(self.design))
        out["name"] = self.name
        out["Ts_s"] = float(self.Ts_s)
        out["current_limit_a"] = float(self.current_limit_a)
        out["controller"] = {
            "A": plain(self.A), "B": plain(self.B), "C": plain(self.C), "D": plain(self.D),
            "inputs": self.input_names, "output": CONTROLLER_OUTPUT,
            "flow_linearisation": None if self.flow_linearisation is None else self.flow_linearisation.as_dict(),
            "feedforward_adaptation": (None if self.feedforward_adaptation is None
                                       else self.feedforward_adaptation.as_dict()),
        }
        return out

    def to_json(self, indent: int | None = 2) -> str:
        """JSON text of :meth:`as_dict` (strict JSON: no NaN or Infinity)."""
        return dumps(self.as_dict(), indent)

    @classmethod
    def from_json(cls, text: str, source: str = "controller JSON") -> DiscreteController:
        """Rebuild a controller from :meth:`to_json` output, every entry checked (the design dict is kept as read).

        Parameters
        ----------
        text : str
            The JSON text.
        source : str
            What the text is (e.g. ``"--controller-file design.json"``): every error starts with it.

        Raises
        ------
        DesignError
            One line naming ``source`` and the key: text that is not JSON, a missing
            key, an entry of the wrong JSON type, a ragged or mis-shaped matrix, a
            non-finite number, a sample time or current limit that is not positive,
            a g-level that is negative, inputs that are not the reference channels
            then the measured ones.
        """
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise DesignError(f"{source}: not JSON ({str(exc)[:120]})") from None
        try:
            return cls._from_dict(data)
        except DesignError as exc:
            raise DesignError(f"{source}: {exc}") from None

    @classmethod
    def _from_dict(cls, data) -> DiscreteController:
        """:meth:`from_json` of the parsed JSON (its errors without the source)."""
        data = dict(_object(data, "the file"))
        ctrl = _object(_entry(data, "controller", "the file"), "controller")
        name = _entry(data, "name", "the file")
        if not isinstance(name, str):
            raise DesignError(f"name: must be a string, got {_json_type(name)}")
        if "g_level" in data:
            _number(data["g_level"], "g_level", low=0.0)
        ts = _number(_entry(data, "Ts_s", "the file"), "Ts_s", positive=True)
        limit = _number(_entry(data, "current_limit_a", "the file"), "current_limit_a", positive=True)
        references, measurements = _inputs(_entry(ctrl, "inputs", "controller"))
        A, B, C, D = (_matrix(_entry(ctrl, key, "controller"), f"controller.{key}") for key in "ABCD")
        flow = _optional_dataclass(ctrl, "flow_linearisation", FlowLinearisation)
        adaptation = _optional_dataclass(ctrl, "feedforward_adaptation", ReferenceGainAdaptation)
        for key in ("name", "Ts_s", "current_limit_a", "controller"):
            del data[key]
        return cls(name=name, Ts_s=ts, current_limit_a=limit, design=data, references=references,
                   measurements=measurements, A=A, B=B, C=C, D=D, flow_linearisation=flow,
                   feedforward_adaptation=adaptation)


def _json_type(value) -> str:
    """The JSON type of a parsed value, for messages."""
    kinds = {bool: "a boolean", str: "a string", list: "an array", dict: "an object", type(None): "null"}
    return kinds.get(type(value), "a number")


def _object(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise DesignError(f"{where}: must be a JSON object, got {_json_type(value)}")
    return value


def _entry(data: dict, key: str, where: str):
    if key not in data:
        raise DesignError(f"{where}: missing key {key!r}")
    return data[key]


def _number(value, where: str, *, positive: bool = False, low: float = -math.inf) -> float:
    """``value`` as a finite float (> 0 if ``positive``, >= ``low``); a boolean or a string is not a number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DesignError(f"{where}: must be a number, got {_json_type(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise DesignError(f"{where}: must be a finite number, got {value!r}")
    if (positive and not number > 0.0) or number < low:
        raise DesignError(f"{where}: must be {'> 0' if positive else f'>= {low:g}'}, got {number:g}")
    return number


def _matrix(value, where: str) -> np.ndarray:
    """An array of rows of finite numbers, all rows of one length."""
    if not isinstance(value, list) or not all(isinstance(row, list) for row in value):
        raise DesignError(f"{where}: must be an array of rows (arrays of numbers), got {_json_type(value)}")
    if len({len(row) for row in value}) > 1:
        raise DesignError(f"{where}: rows of different lengths {sorted({len(row) for row in value})}")
    return np.array([[_number(x, f"{where}[{i}][{j}]") for j, x in enumerate(row)] for i, row in enumerate(value)],
                    dtype=float).reshape(len(value), len(value[0]) if value else 0)


def _inputs(value) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The reference and measured channels of ``controller.inputs``: ``reference_*`` names, then ``measured_*``."""
    if not isinstance(value, list) or not all(isinstance(n, str) for n in value):
        raise DesignError(f"controller.inputs: must be an array of strings, got {_json_type(value)}")
    p = sum(1 for n in value if n.startswith("reference_"))
    if not all(n.startswith("reference_") for n in value[:p]) or \
            not all(n.startswith("measured_") for n in value[p:]):
        raise DesignError("controller.inputs: must be the reference_<channel> names, then the measured_<channel> "
                          f"ones; got {value}")
    return (tuple(n.removeprefix("reference_") for n in value[:p]),
            tuple(n.removeprefix("measured_") for n in value[p:]))


def _optional_dataclass(ctrl: dict, key: str, kind: type[_Dataclass]) -> _Dataclass | None:
    """``controller.<key>`` read as a ``kind`` (:func:`_fields`), None when absent or null."""
    value = ctrl.get(key)
    return None if value is None else kind(**_fields(kind, value, f"controller.{key}"))


def _fields(kind: type, value, where: str) -> dict:
    """The fields of dataclass ``kind`` read from a JSON object, each checked against its annotation
    (``int``, ``float``, or a tuple of them)."""
    value = _object(value, where)
    hints = typing.get_type_hints(kind)
    fields = {f.name: f for f in dataclasses.fields(kind)}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise DesignError(f"{where}: unknown key {unknown[0]!r}")
    out = {}
    for name, f in fields.items():
        if name in value:
            out[name] = _typed(hints[name], value[name], f"{where}.{name}")
        elif f.default is dataclasses.MISSING:
            raise DesignError(f"{where}: missing key {name!r}")
    return out


def _typed(hint, value, where: str):
    if typing.get_origin(hint) is tuple:
        kinds = typing.get_args(hint)
        if not isinstance(value, list) or len(value) != len(kinds):
            raise DesignError(f"{where}: must be an array of {len(kinds)} numbers, got {_json_type(value)}"
                              + (f" of {len(value)}" if isinstance(value, list) else ""))
        return tuple(_typed(k, v, f"{where}[{i}]") for i, (k, v) in enumerate(zip(kinds, value)))
    if hint is not int:
        return _number(value, where)
    if isinstance(value, bool) or not isinstance(value, int):
        raise DesignError(f"{where}: must be a whole number, got {value if isinstance(value, float) else _json_type(value)}")
    return value


@dataclass(frozen=True)
class ControllerType:
    """A controller design as registered in :data:`shaketable.controllers.registry.CONTROLLERS`.

    Attributes
    ----------
    name : str
        Registry key (``--controller NAME``, ``shaketable design NAME``).
    summary : str
        One line for help texts.
    settings : type
        Frozen dataclass of the design's settings (:class:`~shaketable.settings.Settings`): every field
        declared with :func:`~shaketable.settings.setting`, whose metadata documents and bounds it (the
        command line's options and their help are generated from it).
    design : callable
        ``design(params, settings) -> DiscreteController`` at
        ``params.centrifuge.g_level``; raises
        :class:`~shaketable.errors.DesignError` for a design without margin. Called through
        :func:`shaketable.controllers.registry.design`, which attaches the design's g-level and analysis.
    describe : callable
        ``describe(controller) -> list[str]``: the design's own quantities as
        lines of text (``shaketable design NAME`` prints them).
    in_paper : bool
        One of the paper's two controllers (the study marks the others as
        beyond the paper).
    """

    name: str
    summary: str
    settings: type
    design: Callable[..., DiscreteController]
    describe: Callable[[DiscreteController], list[str]]
    in_paper: bool = False
