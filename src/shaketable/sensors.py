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

import functools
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
        """Noise samples (n_samples × len(channels)), each column in its channel's unit (a new array)."""
        out = np.zeros((n_samples, len(channels)))
        for j, name in enumerate(channels):
            rms = self.noise_rms(name)
            if rms > 0.0:
                out[:, j] = _channel_noise(self.seed, OUTPUTS.index(name), rms, int(n_samples))
        return out

    def as_dict(self) -> dict:
        """Plain dict of the fields (for JSON summaries)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@functools.lru_cache(maxsize=8)
def _channel_noise(seed: int, channel: int, rms: float, n_samples: int) -> np.ndarray:
    """The noise of output channel number ``channel`` (its stream of ``SeedSequence(seed)`` spawned by channel; RMS
    ``rms`` in the channel's unit), read only: kept, as every run of one length on one bench draws the same (a
    study's cells on the realistic bench: 20-70 ms a run of 170 s at 5 kHz the first time, issue 27). The 8 last
    draws are kept for the process's life, whatever their length: 8 bytes a sample each (7 MB at that length)."""
    stream = np.random.SeedSequence(seed).spawn(len(OUTPUTS))[channel]
    column = np.random.default_rng(stream).normal(0.0, rms, n_samples)
    column.flags.writeable = False
    return column
