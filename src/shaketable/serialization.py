"""Strict JSON output of results: numpy values as Python numbers, non-finite floats as null.

The one conversion used by the command line, the study's ``summary.json``
and the controllers' JSON export.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def plain(obj: Any) -> Any:
    """``obj`` as JSON types: dataclasses and dicts as objects, arrays as lists, numpy scalars as
    numbers, complex numbers as ``{"re", "im"}``, paths as strings, inf/nan as None."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (complex, np.complexfloating)) or (isinstance(obj, np.ndarray) and np.iscomplexobj(obj)):
        return {"re": plain(np.real(obj)), "im": plain(np.imag(obj))}
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj: Any, indent: int | None = 2) -> str:
    """Indented strict JSON of :func:`plain` ``(obj)``."""
    return json.dumps(plain(obj), indent=indent, allow_nan=False)
