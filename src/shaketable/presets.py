"""Machine presets: real centrifuge shakers as complete parameter sets, and their published envelopes.

``--machine NAME`` (any command that takes ``--file``) reads the parameter
file of a preset of :func:`machine_presets`, listed in the package's
``data/machines.toml``:

``paper``
    The paper's shaker (``data/default.toml``, the default set).
``ifsttar-class``
    A shaker of the class of the IFSTTAR / Université Gustave Eiffel
    centrifuge earthquake simulator: 400 kg payload with its ~120 kg box, up to
    80 g, 1 m/s, 30-300 Hz.
``zju400-class``
    A shaker of the class of the ZJU-400 centrifuge shaking table: 500 kg,
    40 g shaking, 1.88 m/s at 30 Hz, 10 mm, 10-200 Hz.

Each preset's published figures carry their source in ``machines.toml`` and
in its parameter file; the entries nobody published (valve, piston, volumes)
are sized from them, each ``source`` saying how (force from payload × peak
acceleration, piston area from force and supply, valve flow from velocity,
volumes from stroke, valve bandwidth to the band). :func:`envelope_rows`
sets each published figure against the one the model gives: the sine
envelope of :func:`shaketable.capacity.sine_capacity_m_s2` at the preset's
g-level, the band's top against the highest frequency the machine tracks
(:meth:`shaketable.capacity.Capacity.tracking_limit`, no controller).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ParameterError
from .params import ShakerParameters, load_parameters
from .units import to_si

#: The quantities a published figure may give (``machines.toml``), with the dimension of its unit.
QUANTITIES = {"payload": "mass", "acceleration": "acceleration", "velocity": "velocity", "displacement": "length",
              "band_low": "frequency", "band_top": "frequency"}

#: Frequencies per decade of the grid on which the envelope's largest acceleration and velocity are sought.
ENVELOPE_POINTS_PER_DECADE = 40


@dataclass(frozen=True)
class PublishedFigure:
    """One figure of a machine's published envelope: ``value`` in SI, ``unit`` the one it was published in,
    ``at_hz`` the frequency it holds at (None: its extreme over the band)."""

    quantity: str
    value: float
    unit: str
    source: str
    at_hz: float | None = None

    def shown(self, si_value: float | None = None) -> str:
        """``si_value`` (default the figure's) in the published unit, ``"40 g"``."""
        value = self.value if si_value is None else si_value
        return f"{value / to_si(1.0, self.unit, QUANTITIES[self.quantity]):.4g} {self.unit}"


@dataclass(frozen=True)
class MachinePreset:
    """A preset: its name, parameter file (in the package data), title, band (Hz) and published figures."""

    name: str
    file: str
    title: str
    band_hz: tuple[float, float]
    published: tuple[PublishedFigure, ...]

    def path(self) -> Path:
        """The preset's parameter file."""
        return Path(str(resources.files("shaketable").joinpath("data", self.file)))

    def parameters(self) -> ShakerParameters:
        """The preset's parameter set."""
        return load_parameters(self.path())


def machine_presets() -> dict[str, MachinePreset]:
    """Every preset of ``data/machines.toml``, by name."""
    text = resources.files("shaketable").joinpath("data/machines.toml").read_text(encoding="utf-8")
    return {name: _preset(name, entry) for name, entry in tomllib.loads(text).items()}


def _preset(name: str, entry: dict) -> MachinePreset:
    figures = []
    for fig in entry["published"]:
        if fig["quantity"] not in QUANTITIES:
            raise ParameterError(f"machines.toml: [{name}]: unknown quantity {fig['quantity']!r} "
                                 f"(known: {', '.join(QUANTITIES)})")
        figures.append(PublishedFigure(fig["quantity"], to_si(fig["value"], fig["unit"], QUANTITIES[fig["quantity"]]),
                                       fig["unit"], fig["source"], fig.get("at_hz")))
    lo, hi = entry["band_hz"]
    return MachinePreset(name, entry["file"], entry["title"], (float(lo), float(hi)), tuple(figures))


def machine_file(machine: str) -> Path:
    """``--machine NAME|FILE``: a preset's parameter file, or the file ``machine`` names.

    Raises
    ------
    ParameterError
        When ``machine`` is neither a preset nor an existing file.
    """
    presets = machine_presets()
    if machine in presets:
        return presets[machine].path()
    path = Path(machine)
    if not path.is_file():
        raise ParameterError(f"--machine {machine}: neither a preset ({', '.join(presets)}) nor a parameter file")
    return path


@dataclass(frozen=True)
class EnvelopeRow:
    """A published figure against the model's (SI); ``ratio`` model / published."""

    figure: PublishedFigure
    model: float
    how: str

    @property
    def ratio(self) -> float:
        return self.model / self.figure.value

    def as_dict(self) -> dict:
        f = self.figure
        return {"quantity": f.quantity, "published": f.value, "published_as": f.shown(), "at_hz": f.at_hz,
                "model": self.model, "model_as": f.shown(self.model), "ratio": self.ratio, "how": self.how, "source": f.source}


def envelope_rows(preset: MachinePreset, params: ShakerParameters | None = None) -> list[EnvelopeRow]:
    """Each published figure of ``preset`` against the one the model of ``params`` (default the preset's own set,
    at its g-level) gives (module docstring)."""
    from .capacity import machine_capacity, sine_capacity_m_s2  # here: listing the presets needs no scipy.signal

    p = preset.parameters() if params is None else params
    lo, hi = preset.band_hz
    f = np.logspace(math.log10(lo), math.log10(hi), int(ENVELOPE_POINTS_PER_DECADE * math.log10(hi / lo)) + 1)
    w = 2.0 * math.pi * f
    accel = sine_capacity_m_s2(p, f)
    rows = []
    for fig in preset.published:
        at = None if fig.at_hz is None else float(sine_capacity_m_s2(p, np.array([fig.at_hz]))[0])
        w_at = None if fig.at_hz is None else 2.0 * math.pi * fig.at_hz
        if fig.quantity == "payload":
            model, how = p.laminar_box.total_mass, "the filled laminar box (laminar_box)"
        elif fig.quantity == "acceleration":
            k = int(np.argmax(accel))
            model, how = float(accel[k]), f"sine envelope's largest in {lo:g}-{hi:g} Hz (at {f[k]:.3g} Hz)"
        elif fig.quantity == "velocity" and at is not None and w_at is not None:
            model, how = at / w_at, f"sine envelope at {fig.at_hz:g} Hz"
        elif fig.quantity == "velocity":
            k = int(np.argmax(accel / w))
            model, how = float(accel[k] / w[k]), f"sine envelope's largest (at {f[k]:.3g} Hz)"
        elif fig.quantity == "displacement" and at is not None and w_at is not None:
            model, how = at / w_at**2, f"sine envelope at {fig.at_hz:g} Hz"
        elif fig.quantity == "band_low":
            from .linearize import no_load_flow

            model = no_load_flow(p) / p.actuator.piston_area / (2.0 * math.pi * p.actuator.stroke / 2.0)
            how = "no-load velocity / (2 pi half stroke): where the velocity limit meets the stroke"
        elif fig.quantity == "band_top":
            hz, what = machine_capacity(p, 1.0 / (20.0 * hi), {}).tracking_limit()
            model, how = (math.nan if hz is None else hz), f"highest frequency tracked: {what}"
        else:
            raise ParameterError(f"machines.toml: [{preset.name}]: {fig.quantity} needs at_hz")
        rows.append(EnvelopeRow(fig, float(model), how))
    return rows
