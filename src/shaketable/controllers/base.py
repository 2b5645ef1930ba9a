"""The one interface of every controller: a discrete-time linear system plus a current limit.

Both designs (LQG-LTR and GPC-RST) end as::

    x[k+1] = A x[k] + B [r[k], y[k]]ᵀ
    u[k]   = C x[k] + D [r[k], y[k]]ᵀ

with ``r`` the reference table displacement (m), ``y`` the measured table
displacement (m) and ``u`` the valve current (A), to be clipped at
``current_limit_a`` by the caller. The state is the controller's own
(well-scaled) coordinates; it starts at zero. ``D`` is generally non-zero:
``u[k]`` uses ``y[k]`` sampled at the same instant (computation time assumed
negligible against the sample time, as in the paper's simulations).

A design exports to JSON (:meth:`DiscreteController.to_json`): sample time,
the four matrices, the design's own quantities (gains, polynomials, settings)
and its analysis, so that a real-time target can load it with any JSON
reader. Infinite numbers are written as ``null``; complex numbers as
``{"re": [...], "im": [...]}``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import DesignError
from ..serialization import dumps, plain

#: Names of the controller inputs, in order.
CONTROLLER_INPUTS = ("reference_m", "measured_displacement_m")
#: Name of the controller output.
CONTROLLER_OUTPUT = "valve_current_a"


@dataclass(frozen=True)
class DiscreteController:
    """A discrete-time linear controller, inputs ``[r, y]`` (m), output valve current (A).

    Attributes
    ----------
    name : str
        ``"lqg-ltr"`` or ``"gpc-rst"``.
    Ts_s : float
        Sample time, s.
    A, B, C, D : ndarray
        ``x[k+1] = A x[k] + B [r[k], y[k]]``, ``u[k] = C x[k] + D [r[k], y[k]]``.
        Shapes (n, n), (n, 2), (1, n), (1, 2).
    current_limit_a : float
        The valve current limit (``params.valve.current_limit``), A.
    design : dict
        Everything the JSON export carries: sample time, gains or polynomials,
        settings and analysis (SI units, keys documented by each design).
    """

    name: str
    Ts_s: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    current_limit_a: float
    design: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = np.atleast_2d(np.asarray(self.A, dtype=float)).shape[0]
        shapes = {"A": (n, n), "B": (n, 2), "C": (1, n), "D": (1, 2)}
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

    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return self.A.shape[0]

    @property
    def sample_rate_hz(self) -> float:
        """Sample rate 1/Ts, Hz."""
        return 1.0 / self.Ts_s

    def output(self, x: np.ndarray, r: float, y: float) -> float:
        """Unclipped valve current ``C x + D [r, y]`` (A) at the current sample."""
        return float(self.C[0] @ x + self.D[0, 0] * r + self.D[0, 1] * y)

    def update(self, x: np.ndarray, r: float, y: float) -> np.ndarray:
        """Next controller state ``A x + B [r, y]``."""
        return self.A @ x + self.B[:, 0] * r + self.B[:, 1] * y

    def run(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Controller output (A, unclipped) for sampled sequences ``r``, ``y`` from a zero state."""
        r = np.asarray(r, dtype=float)
        y = np.asarray(y, dtype=float)
        x = np.zeros(self.n_states)
        u = np.empty(r.shape)
        for k in range(r.size):
            u[k] = self.output(x, r[k], y[k])
            x = self.update(x, r[k], y[k])
        return u

    def as_dict(self) -> dict:
        """The JSON-ready content: design quantities plus the controller matrices."""
        out = dict(plain(self.design))
        out["name"] = self.name
        out["Ts_s"] = float(self.Ts_s)
        out["current_limit_a"] = float(self.current_limit_a)
        out["controller"] = {
            "A": plain(self.A), "B": plain(self.B), "C": plain(self.C), "D": plain(self.D),
            "inputs": list(CONTROLLER_INPUTS), "output": CONTROLLER_OUTPUT,
        }
        return out

    def to_json(self, indent: int | None = 2) -> str:
        """JSON text of :meth:`as_dict` (strict JSON: no NaN or Infinity)."""
        return dumps(self.as_dict(), indent)

    @classmethod
    def from_json(cls, text: str) -> DiscreteController:
        """Rebuild a controller from :meth:`to_json` output (the design dict is kept as read)."""
        try:
            data = json.loads(text)
            ctrl = data.pop("controller")
            return cls(
                name=data.pop("name"), Ts_s=float(data.pop("Ts_s")),
                A=np.array(ctrl["A"], dtype=float),
                B=np.array(ctrl["B"], dtype=float), C=np.array(ctrl["C"], dtype=float),
                D=np.array(ctrl["D"], dtype=float), current_limit_a=float(data.pop("current_limit_a")),
                design=data,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DesignError(f"not a controller JSON export ({exc})") from exc
