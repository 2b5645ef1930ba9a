"""Dither: a high-frequency current added to the controller output against valve friction.

The paper (Table 4, ref. [19]) adds a dither to the valve current to
compensate the friction of the spool (eq. 2), but gives neither its shape,
amplitude nor frequency. What sizes it:

Amplitude
    A spool at rest breaks free when the drive ``w_n² (i/i_max − x_v)``
    exceeds the static friction ``β w_n² (1 + c_s)`` of eq. 2 (``β`` =
    friction per acceleration × N g), i.e. when the current departs from the
    one that holds the spool by more than the *break-away current*
    ``i_max β (1 + c_s)`` (:func:`breakaway_current_a`): 2.1 mA = 5.1 % of
    rated at 10 g, 8.2 mA (21 %) at 40 g with the default valve. A dither of
    at least that amplitude keeps the spool moving, which turns the dead band
    into a smooth (averaged) friction. The default is 3 × break-away: at the
    dither's frequency the spool's inertia absorbs part of the drive, and the
    friction's effect keeps falling well beyond 1 ×. Measured on Mexico City
    at 10 g, Table 1 similitude, three-variable control (its defaults),
    displacement NRMSE on the ideal / realistic bench (:mod:`shaketable.machine`):
    no dither 0.37 / 0.38; 1 × 0.17 / 0.17; 1.5 × 0.10 / 0.11; 2 × 0.067 /
    0.085; 3 × 0.034 / 0.059; 4 × 0.027 / 0.055. 3 × is 6.2 mA (15 % of the
    40 mA current limit) at 10 g, 12.4 mA at 20 g. The price is the table's
    own vibration at the dither frequency (below), which the soil feels:
    2.2 µm at 200 Hz is 3.5 m/s² at 10 g, a PGA ratio of 1.16 on Mexico City
    there, and more at low g-levels, where the target's accelerations are
    small and the friction hardly needs a dither.
Frequency
    Well above the loop's crossover (≈ 20 Hz), so that the loop does not
    fight it (|S| ≈ 1 there), and above the oil-column resonance (62 Hz) so
    that the table hardly moves with it: the default 200 Hz = 2.5 f_n of the
    valve moves the spool at 16 % of the quasi-static amplitude and the table
    by 1.1 µm at 10 g (1.5 × break-away, linear model; 2.2 µm at the default 3 ×).
    The resonance that matters is the table's own
    (:func:`table_resonance_hz`): far above the soil column's frequency the
    box's rings and sand no longer follow the table, and the oil column
    springs the table's mass alone, √(M / m_table) times higher (108 Hz on the
    paper's machine, 796 Hz on ``--machine ifsttar-class``). A dither near it
    shakes the table: the ifsttar-class preset's 300 Hz valve put 2.5 f_n =
    750 Hz on its 796 Hz resonance, 202 m/s² of table acceleration at 750 Hz
    from a 12.4 mA dither (spool 3.1 % open) at 20 g, a PGA ratio of 5.23 on
    Northridge H12180 (iterate 5, realistic bench). The default is therefore
    at least :data:`FREQUENCY_PER_TABLE_RESONANCE` times that resonance, where
    a lightly damped second order passes under half its quasi-static response
    (1 / (1.8² − 1) = 0.45; the paper's 200 Hz is 1.85 times its 108 Hz, so
    its default is unchanged): 1433 Hz on the ifsttar-class preset, PGA ratio
    1.30 there. It must be below the Nyquist frequency of the samples it is
    evaluated at (:meth:`Dither.check_sampling`); beyond it a square wave at
    Nyquist.

The simulator evaluates :meth:`Dither.current` at every sample of its grid
(the valve amplifier's, not only the controller's) and adds it to the
controller output before the current limit. Waveforms have
cosine phase (maximum at t = 0), so that a dither at exactly half the sample
rate alternates ±amplitude instead of sampling its zeros.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import DesignError
from ..linearize import hydraulic_natural_frequency_hz
from ..params import ShakerParameters
from ..settings import Settings, setting
from ..similitude import centrifugal_acceleration

WAVEFORMS = ("sine", "square", "triangle")


@runtime_checkable
class ValveCurrent(Protocol):
    """The interface of a valve-current add-on, what the valve amplifier adds to the controller's output before
    the current limit (:func:`shaketable.simulate.simulate`'s ``dither``): :class:`Dither`,
    :class:`~shaketable.drive.friction.FrictionCompensation`."""

    def current(self, t_s: np.ndarray) -> np.ndarray:
        """The added current (A) at times ``t_s`` (s)."""
        ...

    def on_grid(self, n_samples: int, sample_time_s: float) -> np.ndarray:
        """The added current (A) at the first ``n_samples`` samples of a grid of step ``sample_time_s`` (s)."""
        ...

    def check_sampling(self, sample_time_s: float) -> None:
        """Raise unless it can be evaluated on a grid of step ``sample_time_s`` (s)."""
        ...

#: Default dither amplitude over the break-away current (module docstring).
BREAKAWAY_MARGIN = 3.0
#: Default dither frequency as a multiple of the valve's natural frequency...
FREQUENCY_PER_VALVE_FREQUENCY = 2.5
#: ... and at least this multiple of the table's own oil-column resonance (module docstring).
FREQUENCY_PER_TABLE_RESONANCE = 1.8


@dataclass(frozen=True)
class Dither(Settings, ValveCurrent):
    """Additive dither on the valve current (a :class:`ValveCurrent`)."""

    waveform: str = setting("sine", choices=WAVEFORMS, doc="Shape, cosine phase (value +amplitude at t = 0).")
    amplitude_a: float = setting(0.0, low=0.0, doc="Peak current, A (0 disables the dither).")
    frequency_hz: float = setting(200.0, low=0.0, low_open=True, doc="Frequency, Hz.")

    def current(self, t_s: np.ndarray) -> np.ndarray:
        """Dither current (A) at times ``t_s`` (s)."""
        t = np.asarray(t_s, dtype=float)
        phase = np.mod(self.frequency_hz * t, 1.0)  # cycles, in [0, 1)
        if self.waveform == "sine":
            shape = np.cos(2.0 * math.pi * phase)
        elif self.waveform == "square":
            # +1 on the first half cycle: samples at exactly half a cycle fall on -1.
            shape = np.where(phase < 0.5 - 1e-9, 1.0, -1.0)
            shape = np.where(phase > 1.0 - 1e-9, 1.0, shape)
        else:
            shape = 4.0 * np.abs(phase - 0.5) - 1.0
        return self.amplitude_a * shape

    def on_grid(self, n_samples: int, sample_time_s: float) -> np.ndarray:
        """:meth:`current` (A) at the ``n_samples`` times ``k · sample_time_s`` (s), read-only.

        The last few grids are kept: every run of a campaign or an iteration on
        the same grid reads the same samples.
        """
        return _on_grid(self, int(n_samples), float(sample_time_s))

    def check_sampling(self, sample_time_s: float) -> None:
        """Raise :class:`DesignError` if the dither is not below (or, for a square wave, at) Nyquist."""
        nyquist = 0.5 / sample_time_s
        ok = self.frequency_hz <= nyquist * (1 + 1e-12) if self.waveform == "square" else self.frequency_hz < nyquist
        if not ok:
            raise DesignError(
                f"dither frequency_hz: {self.frequency_hz:g} Hz is not below the Nyquist frequency "
                f"{nyquist:g} Hz of the samples it is evaluated at; lower it or raise the sample rate"
            )


@functools.lru_cache(maxsize=8)
def _on_grid(dither: Dither, n_samples: int, sample_time_s: float) -> np.ndarray:
    samples = dither.current(np.arange(n_samples) * sample_time_s)
    samples.flags.writeable = False
    return samples


def breakaway_current_a(params: ShakerParameters) -> float:
    """Current step (A) that breaks a resting spool free at the parameter set's g-level.

    ``i_max β (1 + c_s)``, β = ``friction_per_acceleration × N g`` (eq. 2).
    """
    v = params.valve
    beta = v.friction_per_acceleration * centrifugal_acceleration(params.centrifuge.g_level)
    return v.rated_current * beta * (1.0 + v.stribeck_ratio)


def table_resonance_hz(params: ShakerParameters) -> float:
    """The oil-column resonance of the table alone, Hz: the rigid payload's
    (:func:`~shaketable.linearize.hydraulic_natural_frequency_hz`) times √(M / m_table), the box's mass left out
    (module docstring)."""
    return hydraulic_natural_frequency_hz(params) * math.sqrt(params.moving_mass / params.table.table_mass)


def default_frequency_hz(params: ShakerParameters) -> float:
    """The default dither frequency, Hz: :data:`FREQUENCY_PER_VALVE_FREQUENCY` times the valve's natural frequency,
    at least :data:`FREQUENCY_PER_TABLE_RESONANCE` times :func:`table_resonance_hz` (module docstring)."""
    return max(FREQUENCY_PER_VALVE_FREQUENCY * params.valve.natural_frequency,
               FREQUENCY_PER_TABLE_RESONANCE * table_resonance_hz(params))


def friction_dither(
    params: ShakerParameters,
    sample_time_s: float,
    margin: float = BREAKAWAY_MARGIN,
    waveform: str = "sine",
    frequency_hz: float | None = None,
) -> Dither:
    """A dither sized against the valve friction at the parameter set's g-level.

    Parameters
    ----------
    params : ShakerParameters
        The shaker (its g-level sets the friction).
    sample_time_s : float
        Sample time the dither is evaluated at (the simulation grid's), s.
    margin : float
        Amplitude over the break-away current (:func:`breakaway_current_a`). Default :data:`BREAKAWAY_MARGIN`.
    waveform : str
        Shape, default ``"sine"``. When the default frequency does not fit below
        Nyquist a square wave at Nyquist (alternating ± each sample) is used.
    frequency_hz : float, optional
        Default :func:`default_frequency_hz` (200 Hz on the paper's machine).
    """
    if not (math.isfinite(margin) and margin >= 0.0):
        raise DesignError(f"dither margin: must be >= 0, got {margin!r}")
    nyquist = 0.5 / sample_time_s
    if frequency_hz is None:
        frequency_hz = default_frequency_hz(params)
        if frequency_hz >= nyquist:
            frequency_hz, waveform = nyquist, "square"
    dither = Dither(waveform, margin * breakaway_current_a(params), frequency_hz)
    dither.check_sampling(sample_time_s)
    return dither
