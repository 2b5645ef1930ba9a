"""An identified machine: its parameters with their uncertainty, what the fit saw, its parameter file.

:class:`Identification` holds the identified parameter set (a complete
:class:`~shaketable.params.ShakerParameters`), every fitted parameter's value
and ±1σ or the reason the data cannot tell it, the correlations of the pairs
that trade off, the derived quantities a lab tunes with (each with its σ, by
the delta method on the covariance), the per-test refit errors and the
verdict on the model. :meth:`Identification.write_toml` writes the
``machine.toml`` that ``--file`` and ``--plant-file`` take.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..linearize import hydraulic_natural_frequency_hz, no_load_flow
from ..params import ShakerParameters, parameters_as_dict, parameters_toml
from .delay import NOT_IDENTIFIED
from .space import MOVING_MASS, UNITS, ParameterSpace

#: Pairs whose correlation is reported: |ρ| at least this.
CORRELATION_SHOWN = 0.5
#: A parameter > 0 whose relative σ exceeds this is not told by the data.
RELATIVE_STD_MAX = 0.5

#: Derived quantities reported (name → function of a parameter set).
DERIVED = {
    "oil_column_frequency_hz": hydraulic_natural_frequency_hz,
    "moving_mass_kg": lambda p: p.moving_mass,
    "no_load_velocity_m_s": lambda p: no_load_flow(p) / p.actuator.piston_area,
}


@dataclass(frozen=True)
class IdentifiedParameter:
    """One fitted parameter: SI ``value`` and ``std`` (None when not identified), ``unit``, and ``status``
    (``"identified"`` or why the data cannot tell it)."""

    key: str
    value: float | None
    std: float | None
    unit: str
    status: str

    def as_dict(self) -> dict:
        return {"value": self.value, "std": self.std, "unit": self.unit, "status": self.status}


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`shaketable.identify.identify_machine` (module docstring).

    Attributes
    ----------
    params : ShakerParameters
        The identified machine: every identified parameter at its value, the others as in the base set.
    model : str
        The plant model fitted.
    sources : list of str
        The tests identified from.
    parameters : dict
        Key → :class:`IdentifiedParameter` (the moving mass under ``"moving_mass"``).
    correlations : dict
        ``"a / b"`` → correlation of the pair, for |ρ| ≥ :data:`CORRELATION_SHOWN`.
    derived : dict
        Name → ``{"value", "std", "unit"}``.
    fit : dict
        Test → each fitted channel's NRMSE and its noise floor.
    refused : str or None
        Why the model was refused (its refit error far above the noise), None when accepted.
    frf : list
        The measured responses (:class:`~shaketable.identify.frf.MeasuredFrf`) and ``frf_misfit`` their linear fit's
        RMS log misfit.
    """

    params: ShakerParameters
    model: str
    sources: list
    parameters: dict
    correlations: dict
    derived: dict
    fit: dict
    refused: str | None
    frf: list = field(repr=False, default_factory=list)
    frf_misfit: float = float("nan")
    base_origin: str = "the default parameter set"
    evaluations: int = 0
    wall_time_s: float = 0.0
    converged: bool = True
    uncertainty_inflation: float = 1.0
    cost_roughness: float = 0.0

    def as_dict(self) -> dict:
        """The JSON summary: ``parameters`` by TOML key, ``derived`` (the computation delay not identified: the
        recorded current is after it, :data:`.delay.NOT_IDENTIFIED`), ``fit``, ``correlations``, ``refused``."""
        params = {}
        for key, entry in self.parameters.items():
            if key == MOVING_MASS:
                continue
            params[key] = entry.as_dict()
        return {"model": self.model, "tests": list(self.sources), "parameters": params,
                "moving_mass": self.parameters[MOVING_MASS].as_dict() if MOVING_MASS in self.parameters else None,
                "derived": {**self.derived, "delay_samples": dict(NOT_IDENTIFIED)},
                "correlations": self.correlations, "fit": self.fit,
                "frf_log_misfit": self.frf_misfit, "refused": self.refused, "evaluations": self.evaluations,
                "converged": self.converged, "uncertainty_inflation": self.uncertainty_inflation,
                "cost_roughness": self.cost_roughness,
                "wall_time_s": self.wall_time_s}

    def toml(self) -> str:
        """A complete parameter file of the identified machine (the layout of ``shaketable params --toml``), every
        identified entry's ``source`` naming the tests and its ±1σ."""
        tests = ", ".join(Path(s).name for s in self.sources)
        how = f"identified from {tests} ({self.model} model with valve friction, time-domain fit)"
        mass = self.parameters.get(MOVING_MASS)
        lines = [f"# shaketable machine identified from {tests} ({self.model} model).",
                 "# Identified entries say so in their source, with their 1-sigma; the others are kept from "
                 f"{self.base_origin}.", ""]
        if self.refused:
            lines.insert(1, f"# REFUSED: {self.refused}")
        sources = {}
        for key in (f"{section}.{name}" for section, entries in parameters_as_dict(self.params).items()
                    for name in entries):
            found = self.parameters.get(key)
            if found is not None:
                sources[key] = (f"{how}: {found.value:.6g} +/- {found.std:.2g} {found.unit} (1 sigma)"
                                if found.value is not None
                                else f"not identified ({found.status}); as in {self.base_origin}")
            elif key in ("table.table_mass", "laminar_box.plate_mass", "laminar_box.sand_density") and mass:
                sources[key] = (f"scaled with every moving mass so that the moving mass is {mass.value:.5g} +/- "
                                f"{mass.std:.2g} kg (1 sigma), {how}" if mass.value is not None
                                else f"not identified ({mass.status}); as in {self.base_origin}")
        return parameters_toml(self.params, sources, f"as in {self.base_origin}", lines)

    def write_toml(self, path: str | Path) -> Path:
        """Write :meth:`toml` to ``path``."""
        path = Path(path)
        path.write_text(self.toml(), encoding="utf-8")
        return path


def parameter_entries(space: ParameterSpace, theta: np.ndarray, cov: np.ndarray, at_bound: np.ndarray
                      ) -> dict[str, IdentifiedParameter]:
    """Every fitted key's :class:`IdentifiedParameter`: identified, or why not (pinned at a bound, σ too large,
    not told apart from 0)."""
    values = space.values(theta)
    d = space.derivative(theta)
    std = np.sqrt(np.maximum(np.diag(d @ cov @ d.T), 0.0))
    out = {}
    for j, key in enumerate(space.keys):
        v, s = values[key], float(std[j])
        linear = key in ("actuator.viscous_friction", "actuator.leakage_coefficient",
                                                     "valve.friction_per_acceleration")
        if at_bound[j]:
            status = f"pinned at a bound of the fit ({v:.4g} {UNITS[key]}): the data do not hold it inside its range"
        elif not math.isfinite(s):
            status = "the data do not excite it (singular fit)"
        elif linear and v < 2.0 * s:
            status = f"not told apart from 0 ({v:.3g} +/- {s:.2g} {UNITS[key]})"
        elif not linear and s > RELATIVE_STD_MAX * v:
            status = f"too little excitation: +/- {s / v:.0%} (1 sigma)"
        else:
            status = "identified"
        ok = status == "identified"
        out[key] = IdentifiedParameter(key, v if ok else None, s if ok else None, UNITS[key], status)
    return out


def correlations(space: ParameterSpace, theta: np.ndarray, cov: np.ndarray) -> dict[str, float]:
    """``"a / b"`` → correlation for the pairs with |ρ| ≥ :data:`CORRELATION_SHOWN`."""
    jac = space.derivative(theta)
    cov = jac @ cov @ jac.T
    d = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    rho = cov / np.outer(d, d)
    return {f"{a} / {b}": float(rho[i, j]) for i, a in enumerate(space.keys) for j, b in enumerate(space.keys)
            if i < j and abs(rho[i, j]) >= CORRELATION_SHOWN}


def derived_quantities(space: ParameterSpace, theta: np.ndarray, cov: np.ndarray) -> dict[str, dict]:
    """:data:`DERIVED` at θ with σ by the delta method (central differences in θ, one-sided at a bound)."""
    units = {"oil_column_frequency_hz": "Hz", "moving_mass_kg": "kg", "no_load_velocity_m_s": "m/s"}
    lo, hi = space.bounds
    out = {}
    for name, fn in DERIVED.items():
        value = float(fn(space.params(theta)))
        grad = np.zeros(theta.size)
        for j in range(theta.size):
            up, down = theta.copy(), theta.copy()
            up[j], down[j] = min(theta[j] + 1e-5, hi[j]), max(theta[j] - 1e-5, lo[j])
            grad[j] = (fn(space.params(up)) - fn(space.params(down))) / (up[j] - down[j])
        out[name] = {"value": value, "std": float(math.sqrt(max(grad @ cov @ grad, 0.0))), "unit": units[name]}
    return out
