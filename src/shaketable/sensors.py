"""The measurement chain: sensor noise on each named channel and the controller's computation delay.

A real shaker's controller reads a displacement transducer (LVDT), an
accelerometer and a differential pressure transducer, each with its own
noise, and its output reaches the valve a whole number of controller
samples after the measurements it was computed from. :class:`Sensors`
describes both; the defaults (no noise, no delay) are the paper's
assumptions ("the delay between the signals generated in the computer and
the movement is negligible").

Noise is white, Gaussian, of the given RMS, drawn independently per channel
from ``numpy.random.SeedSequence(seed)`` spawned by channel, so adding a
noisy channel does not change another channel's noise.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .errors import SimulationError
from .plants.base import OUTPUTS
from .settings import Settings, setting


@dataclass(frozen=True)
class Sensors(Settings):
    """Noise RMS on each named output channel (its unit) and the controller's output delay."""

    displacement_m: float = setting(0.0, low=0.0, doc="Displacement sensor noise RMS, m.")
    velocity_m_s: float = setting(0.0, low=0.0, doc="Velocity channel noise RMS, m/s.")
    acceleration_m_s2: float = setting(0.0, low=0.0, doc="Accelerometer noise RMS, m/s^2.")
    load_pressure_pa: float = setting(0.0, low=0.0, doc="Load-pressure transducer noise RMS, Pa.")
    spool: float = setting(0.0, low=0.0, doc="Spool-position (LVDT of the valve) noise RMS, normalised opening.")
    delay_samples: int = setting(0, low=0, high=1000,
                                 doc="Computation delay: the controller's command reaches the valve this many "
                                     "controller samples after the measurements it used.")
    seed: int = setting(0, low=0, doc="Seed of the noise generator.")

    def noise_rms(self, channel: str) -> float:
        """Noise RMS of a named channel (:data:`~shaketable.plants.base.OUTPUTS`)."""
        if channel not in OUTPUTS:
            raise SimulationError(f"no sensor channel {channel!r}; channels are {', '.join(OUTPUTS)}")
        return float(getattr(self, channel))

    def noise(self, channels: tuple[str, ...], n_samples: int) -> np.ndarray:
        """Noise samples (n_samples × len(channels)), each column in its channel's unit."""
        out = np.zeros((n_samples, len(channels)))
        streams = np.random.SeedSequence(self.seed).spawn(len(OUTPUTS))
        for j, name in enumerate(channels):
            rms = self.noise_rms(name)
            if rms > 0.0:
                out[:, j] = np.random.default_rng(streams[OUTPUTS.index(name)]).normal(0.0, rms, n_samples)
        return out

    def as_dict(self) -> dict:
        """Plain dict of the fields (for JSON summaries)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
