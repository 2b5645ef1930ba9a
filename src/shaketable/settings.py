"""Settings declared once: each field of a settings dataclass carries its meaning, unit and bounds, checked by one
function.

Every settings class (a controller's, a drive shaper's, the sensors', a bench's, the study's) is a dataclass
deriving from :class:`Settings` whose fields are declared with :func:`setting`::

    @dataclass(frozen=True)
    class PiSettings(Settings):
        crossover_hz: float = setting(4.0, doc="Loop crossover, Hz.", low=0.0, low_open=True)

On construction (:func:`validate`) every declared field is checked against its annotation (``float``, ``int``,
``bool`` or ``str``, optionally ``| None``: a whole number is taken for a ``float`` and stored as one, a float is
never taken for an ``int``, a ``float`` must be finite), its bounds and its choices; a bad value raises
:class:`~shaketable.errors.SettingsError` naming the class, the field and the reason, whichever module the class
lives in. Only what field metadata cannot say (several fields together, the entries of a tuple) is written by hand,
once, in the class's :meth:`Settings.check_settings`.

The same metadata writes the class's numpydoc ``Attributes`` section (appended to its docstring), the command
line's options and their help (:func:`setting_fields`) and a campaign spec's checks of its controller tables.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
import textwrap
from collections.abc import Container
from dataclasses import MISSING, dataclass, field
from typing import Any

from .errors import SettingsError

#: The annotations a setting may have (``X | None`` too), by their text.
KINDS: dict[str, type] = {"float": float, "int": int, "bool": bool, "str": str}


def setting(default: Any = MISSING, *, doc: str, unit: str | None = None, low: float | None = None,
            high: float | None = None, low_open: bool = False, high_open: bool = False,
            choices: Container | None = None, default_factory: Any = MISSING) -> Any:
    """A dataclass field declared as a setting (module docstring).

    Parameters
    ----------
    default, default_factory
        As :func:`dataclasses.field`.
    doc : str
        What the setting is, with its unit and why its default (the help text and the docstring).
    unit : str, optional
        Its unit when the name does not end in it (``"s"``, ``"m^2/A^2"``, ...), shown in the docstring.
    low, high : float, optional
        Bounds of a number (None: unbounded); ``low_open``/``high_open`` exclude the bound itself.
    choices : container, optional
        The values a string (or any) setting may take; a registry (a dict of names) is read when checked, so a
        name registered later is accepted.
    """
    meta = {"doc": doc, "unit": unit, "low": low, "high": high, "low_open": low_open, "high_open": high_open,
            "choices": choices}
    return field(default=default, default_factory=default_factory, metadata={"setting": meta})


class Settings:
    """Base of the settings dataclasses: checked on construction by :func:`validate`; docstring completed from the
    field metadata."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        lines = []
        for name, annotation in cls.__dict__.get("__annotations__", {}).items():
            declared = cls.__dict__.get(name)
            if isinstance(declared, dataclasses.Field) and "setting" in declared.metadata:
                text = textwrap.wrap(_described(declared.metadata["setting"], declared), 110)
                lines += [f"{name} : {_doc_type(annotation)}", *(f"    {line}" for line in text)]
        if lines and "Attributes\n" not in (cls.__doc__ or ""):  # a class documenting its fields itself keeps its text
            cls.__doc__ = ((cls.__doc__ or "").rstrip() + "\n\n    Attributes\n    ----------\n"
                           + "".join(f"    {line}\n" for line in lines))

    def __post_init__(self) -> None:
        validate(self)

    def check_settings(self) -> None:
        """The checks the field metadata cannot express (several fields together, ...): none by default; raise
        :class:`~shaketable.errors.SettingsError` (:func:`refuse`)."""


def refuse(settings: object, name: str, reason: str) -> SettingsError:
    """The error of setting ``name`` of ``settings``: ``"Class.name: reason"`` (raise it)."""
    return SettingsError(f"{type(settings).__name__}.{name}: {reason}")


def validate(settings: Any) -> None:
    """Check (and store as its kind) every field of ``settings`` declared with :func:`setting`, then run its
    :meth:`~Settings.check_settings`; raise :class:`~shaketable.errors.SettingsError` for the first bad value."""
    for f in dataclasses.fields(settings):
        meta = f.metadata.get("setting")
        if meta is None:
            continue
        kind, optional = _kind(f)
        value = getattr(settings, f.name)
        if value is None and optional:
            continue
        checked = _checked(settings, f.name, value, kind, meta)
        if checked is not value:
            object.__setattr__(settings, f.name, checked)
    check = getattr(settings, "check_settings", None)
    if check is not None:
        check()


def _checked(settings: Any, name: str, value: Any, kind: type | None, meta: dict) -> Any:
    """``value`` as a ``kind`` (None: any) within the setting's bounds and choices."""
    if kind is bool and not isinstance(value, bool):
        raise refuse(settings, name, f"must be true or false, got {_shown(value)}")
    if kind is str and not isinstance(value, str):
        raise refuse(settings, name, f"must be a string, got {_shown(value)}")
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise refuse(settings, name, f"must be a whole number, got {_shown(value)}")
        value = int(value)
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise refuse(settings, name, f"must be a number, got {_shown(value)}")
        value = value if type(value) is float else float(value)
        if not math.isfinite(value):
            raise refuse(settings, name, f"must be a finite number, got {value!r}")
    choices = meta["choices"]
    if choices is not None and value not in choices:
        raise refuse(settings, name, f"must be one of {', '.join(map(str, choices))}, got {_shown(value)}")
    if (meta["low"] is not None or meta["high"] is not None) and not _within(value, meta):
        raise refuse(settings, name, f"must be {bounds_text(meta)}, got {_shown(value)}")
    return value


def _within(value: float, meta: dict) -> bool:
    lo, hi = meta["low"], meta["high"]
    above = lo is None or (value > lo if meta["low_open"] else value >= lo)
    below = hi is None or (value < hi if meta["high_open"] else value <= hi)
    return above and below


def bounds_text(meta: dict) -> str:
    """The bounds of a setting's metadata as text: ``"> 0"``, ``"in [0, 1)"``, ``"<= 1000"`` ("" if none)."""
    lo, hi = meta["low"], meta["high"]
    if lo is not None and hi is not None:
        return f"in {'(' if meta['low_open'] else '['}{lo:g}, {hi:g}{')' if meta['high_open'] else ']'}"
    if lo is not None:
        return f"{'>' if meta['low_open'] else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if meta['high_open'] else '<='} {hi:g}"
    return ""


def _doc_type(annotation: object) -> str:
    """An annotation as numpydoc writes a type (``Dither or "auto"``, ``float or None``, ``tuple of Bench``): Sphinx's
    numpy-docstring reader takes ``|``, ``Literal['auto']`` and ``tuple[Bench, ...]`` apart into broken markup."""
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    text = re.sub(r"Literal\[([^\]]*)\]",
                  lambda m: " | ".join('"' + v.strip().strip("'\"") + '"' for v in m.group(1).split(",")), text)
    text = re.sub(r"^tuple\[(.+), \.\.\.\]", r"tuple of \1", text.strip())
    return " or ".join(part.strip() for part in text.split("|"))


def _described(meta: dict, f: dataclasses.Field) -> str:
    """The docstring line of a setting: its text, unit, bounds or choices and default."""
    extra = [f"unit {meta['unit']}"] if meta["unit"] else []
    if bounds_text(meta):
        extra.append(bounds_text(meta))
    if meta["choices"] is not None and isinstance(meta["choices"], (tuple, list, frozenset, set)):
        extra.append("one of " + ", ".join(map(str, meta["choices"])))
    if f.default is not MISSING:
        extra.append(f"default {f.default!r}")
    return meta["doc"] + (f" ({'; '.join(extra)})" if extra else "")


def _kind(f: dataclasses.Field) -> tuple[type | None, bool]:
    """``(kind, optional)`` of a field from its annotation's text: ``float``, ``int``, ``bool``, ``str`` or None
    (another type, whose values only the choices and ``check_settings`` check), and whether None is allowed."""
    text = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    parts = [p.strip() for p in text.split("|")]
    optional = "None" in parts
    rest = [p for p in parts if p != "None"]
    return (KINDS.get(rest[0]) if len(rest) == 1 else None), optional


@dataclass(frozen=True)
class SettingField:
    """One setting as the command line offers it (:func:`setting_fields`).

    Attributes
    ----------
    name : str
        The field's name (the option is ``--name-with-dashes``).
    kind : type
        ``float``, ``int``, ``str`` or ``bool``.
    default : object
        The default (None: none).
    help : str
        The setting's text with its bounds.
    choices : tuple or None
        The values a string setting takes, when it has a fixed list.
    """

    name: str
    kind: type
    default: Any
    help: str
    choices: tuple | None = None


def setting_fields(settings_type: type) -> list[SettingField]:
    """The settings of a settings class (its fields declared with :func:`setting`) as command-line options.

    Raises
    ------
    SettingsError
        For a field that is not declared with :func:`setting` or whose type is not a command-line type.
    """
    out = []
    for f in dataclasses.fields(settings_type):
        meta = f.metadata.get("setting")
        if meta is None:
            raise SettingsError(f"{settings_type.__name__}.{f.name}: not declared with shaketable.settings.setting "
                                "(no documentation or bounds)")
        kind, _ = _kind(f)
        if kind is None:
            raise SettingsError(f"{settings_type.__name__}.{f.name}: type {f.type!r} cannot be a command-line option")
        bounds = bounds_text(meta)
        choices = tuple(meta["choices"]) if isinstance(meta["choices"], (tuple, list)) else None
        out.append(SettingField(f.name, kind, None if f.default is MISSING else f.default,
                                meta["doc"] + (f" Must be {bounds}." if bounds else ""), choices))
    return out


def _shown(value: Any) -> str:
    """A value for an error message, cut to 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
