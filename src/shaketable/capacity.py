"""Capacity: can this shaker play this reference at this g-level, before any simulation?

From a model-scale reference (:func:`shaketable.motion.prepare_reference`) and
a parameter set at its g-level, :func:`check_capacity` computes what the
motion asks of the machine and what the machine has, without running the
closed loop.

Demand (at every sample of the reference, then its peak)
    Of the reference itself, or, given a controller (``tracking``), of the
    motion its loop makes of it (:func:`tracked_motion`: a loop whose
    tracking response peaks above 1 overshoots the reference). The actuator
    force the payload needs, by the plant model's inverse dynamics
    (:attr:`~shaketable.plants.base.PlantDefinition.actuator_force`; ``model``
    of :func:`check_capacity`); for a rigid payload eq. 7 solved for ``A p_L``::

        F = M ÿ + C_v ẏ − M u_2 (a_ax + y / R)

    (inertia of the moving mass, viscous force, the static centrifugal load on
    a radial axis and the −M ω² y of the rotating frame), for the laminar box
    the table body's share plus the pull of the plates above it, driven by the
    table through their modes (:func:`shaketable.plants.laminar.actuator_force`); the load pressure
    ``p_L = F / A``; the valve flow of eqs. 4-5 solved for ``Q_L``::

        Q_L = A ẏ + (V / 2E) ṗ_L + C_l p_L

    (piston flow, compressibility flow, leakage); the spool opening that
    passes ``Q_L`` against ``p_L`` by the orifice law of eq. 3
    (:func:`~shaketable.hydraulics.signed_sqrt`)::

        x_v = Q_L / (k_v S(p_s − p_t − sign(Q_L) p_L))

    and the current that drives the spool there through its second-order
    dynamics (eq. 2 without friction), ``i = i_max (x_v + 2ξ ẋ_v / w_n +
    ẍ_v / w_n²)``, band-limited to the valve's natural frequency (a zero-phase
    second-order Butterworth): where the flow reverses under load the opening
    has a kink, whose exact inverse is an impulse the spool cannot follow.
    The band is the frequency below which 95 % of the energy of the
    reference's acceleration and of its displacement lie (the larger of the
    two; the reference's, whichever loop plays it, and independent of its
    amplitude however small).
Capacity (:func:`machine_capacity`)
    Half stroke, no-load velocity and flow (:func:`~shaketable.linearize.no_load_flow`),
    the stall force ``A (p_s − p_t)``, the current limit, each controller's
    closed-loop bandwidth designed at the g-level
    (:func:`controller_analyses`), the spool's break-away current and the
    dither against it (:mod:`shaketable.controllers.dither`).
Utilisation (demand / capacity, > 1: the case does not fit)
    ``stroke``, ``velocity``, ``flow``, ``force`` peak against peak;
    ``force_velocity`` the pressure-flow envelope checked at every instant
    (peak of ``|x_v| / x_lim``: the flow asked for at the load pressure of
    that instant against what the fully open valve passes there);
    ``current`` the peak current demand against the current limit;
    ``bandwidth`` the band against the best closed-loop bandwidth of the
    controllers checked. ``feasible`` when all are ≤ 1; ``binding`` the
    most utilised one, an infinite utilisation included (the opening and the
    current are infinite where the load pressure reaches the available drop,
    the bandwidth where no controller can be designed at the g-level): what an
    infinite one means is said in words (:data:`INFINITE_MEANING`).
Highest frequency tracked (:meth:`Capacity.tracking_limit`)
    The best closed-loop bandwidth of the controllers checked (their loops
    hold the valve's and the oil column's dynamics); with no controller
    checked, the lower of the oil-column frequency
    (:func:`~shaketable.linearize.hydraulic_natural_frequency_hz`) and the
    valve's natural frequency; none without a rest state.
Rest state (:attr:`Capacity.holds_static_load`)
    On a radial axis the table holds still only while the static centrifugal
    load is below the stall force; beyond it no controller can be designed and
    the report says so (:meth:`CapacityReport.verdict_lines`).
Largest amplitude scale
    The factor on the reference at which the largest amplitude-dependent
    utilisation (all but ``bandwidth``, which does not depend on amplitude)
    is 1, by bisection within ``[0, half stroke / peak]`` (the stroke is one
    of the limits, so no larger factor fits): a motion of any positive peak,
    however small, gets its factor; 0 when even a vanishing motion does not
    fit (the static load alone beyond the stall force).
Largest g-level (:func:`max_g_level`)
    The largest N ≤ :data:`G_LEVEL_MAX` at which the case is feasible by the
    very check made at the asked g-level: the record played at N g by the
    same scaling rule (``reference_at``; default the reference's own,
    :func:`same_scaling`), the same controllers' bandwidth, the same tracking
    loop. The g-levels 1, 2, 4, ..., the asked ones included, are tried, then
    the step above the highest feasible one is bisected: an asked g-level that
    fits is never above it. The steps are made by the amplitude limits (no
    design), the controllers designed at the answer only, unless the bandwidth
    binds there (then by the whole check, each g-level designed once).
Verdict (:meth:`CapacityReport.verdict_lines`, :func:`verdict_text`)
    One rendering, printed as it is by ``shaketable capacity``, by
    ``shaketable simulate`` (its capacity block) and by the study's report
    (:func:`shaketable.report.capacity_text`); no ``inf`` or ``nan`` in it,
    and in the JSON (:meth:`CapacityReport.as_dict`) null with its reason.
Friction
    A spool at rest breaks free only when the current leaves the one that
    holds it by more than the break-away current ``i_b`` (eq. 2): for a
    quasi-static spool the friction is a play of half-width ``i_b`` between
    current and opening. The current demand is run through that play; the
    fraction of the significant duration (5-95 % Arias) during which the play
    does not move is the stuck fraction; ``friction_limited`` when it is at
    least :data:`STUCK_FRACTION_LIMITED` (0.1: from there on a dither tracks
    better than none, measured on the realistic bench).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ._jit import jit
from .errors import CapacityError, ShaketableError
from .fftfilter import fast_length
from .hydraulics import signed_sqrt
from .linearize import hydraulic_natural_frequency_hz, no_load_flow
from .motion import Motion, Reference, prepare_reference
from .motion.measures import significant_duration
from .motion.motion import acceleration_from_displacement
from .motion.spectra import spectral_band
from .params import ShakerParameters
from .plants import build_plant
from .plants.base import C_DP, C_DT, C_KV
from .similitude import centrifugal_acceleration

if TYPE_CHECKING:  # the controllers (scipy.linalg) are imported where a check designs or analyses one: a report read
    from .controllers import DiscreteController  # from the design cache needs none of them


def registered_controllers() -> dict[str, Callable[[ShakerParameters], DiscreteController]]:
    """Every registered controller (:data:`~shaketable.controllers.CONTROLLERS`): name -> design with its defaults."""
    from .controllers import CONTROLLERS, design_controller

    return {name: functools.partial(design_controller, name) for name in CONTROLLERS}


#: Fraction of the energy of the acceleration and of the displacement below the band's upper edge.
BAND_ENERGY_FRACTION = 0.95

#: Highest g-level the largest g-level search looks at.
G_LEVEL_MAX = 80.0

#: Frequencies of the sine performance curve (:func:`sine_capacity_m_s2`) the figures and the report draw, Hz.
CURVE_FREQUENCIES_HZ = np.logspace(-1, math.log10(300.0), 60)

#: Stuck fraction of the significant duration from which a case is friction-limited: where the dither sized
#: against the break-away current (:func:`~shaketable.controllers.friction_dither`) starts to track better than none.
#: Measured on the realistic bench (three-variable, one run, displacement NRMSE undithered against dithered): on
#: ramped sines 0.0446 against 0.0446 at a stuck fraction of 0.044 (1 g), 0.047 against 0.044 and 0.030 against
#: 0.026 at 0.09 (1 and 2 g), 0.055 against 0.026 at 0.145, 0.08-0.16 against 0.025-0.11 at 0.19-0.21; on the
#: records (Mexico City, Mammoth Lakes, Bagnoli Irpino, Gilroy, Lake Hughes, the synthetic motion at 1-30 g, on the
#: paper's, ifsttar-class and zju400-class machines, the presets then with the paper valve's unscaled friction) the
#: dither won every case, from 0.22 (Mexico City at 3 g, 0.077 against 0.0062) to 1.0, by 8 to 100 times: 0.35
#: against 0.043 for Mexico City at 10 g (0.373), whose iteration by files did not converge undithered (NRMSE
#: 0.28-0.40) under the former 0.5. Below 0.05 a dither changes nothing; from 0.1 on it wins.
STUCK_FRACTION_LIMITED = 0.1

#: Limits whose utilisation depends on the amplitude of the motion, in report order.
AMPLITUDE_LIMITS = ("stroke", "velocity", "flow", "force", "force_velocity", "current")

_NO_OPENING = "no valve opening passes the flow asked for: the load pressure reaches the available drop"

#: What an infinite utilisation of a limit means (the only limits whose utilisation can be infinite).
INFINITE_MEANING = {
    "force_velocity": _NO_OPENING,
    "current": _NO_OPENING,
    "bandwidth": "no controller can be designed at this g-level",
}


def limit_text(name: str, utilisation: float | None) -> str:
    """``"force 1.13"``: a limit and its utilisation; an infinite one (or None, its JSON) in words."""
    if utilisation is not None and math.isfinite(utilisation):
        return f"{name} {utilisation:.2f}"
    return f"{name} ({INFINITE_MEANING.get(name, 'not computable')})"


def verdict_text(feasible: bool, binding: str, utilisation: float | None, friction_limited: bool = False) -> str:
    """The one-line capacity verdict: ``"fits: force 0.24"``, ``"OUTSIDE: force 1.13, friction-limited"``.

    The same text from a :class:`CapacityReport` (:meth:`CapacityReport.verdict_lines`) and from the
    numbers a study row keeps of it (:func:`shaketable.report.capacity_text`).
    """
    return (f"{'fits' if feasible else 'OUTSIDE'}: {limit_text(binding, utilisation)}"
            + (", friction-limited" if friction_limited else ""))


def _finite(x: float) -> float | None:
    """``x``, or None where it is not finite (JSON's null)."""
    return float(x) if math.isfinite(x) else None



@dataclass(frozen=True)
class Demand:
    """Peaks of what a reference asks of the shaker, model scale, SI (module docstring)."""

    stroke_m: float
    velocity_m_s: float
    acceleration_m_s2: float
    flow_m3_s: float
    force_n: float
    band_hz: float
    acceleration_band_hz: float
    displacement_band_hz: float
    spool: float
    current_a: float


@dataclass(frozen=True)
class Capacity:
    """What the shaker has at a g-level, SI (module docstring).

    ``rated_flow_m3_s`` is the valve's catalogue rating (at its rated drop);
    ``no_load_flow_m3_s`` what it passes fully open at the available drop.
    """

    g_level: float
    half_stroke_m: float
    no_load_velocity_m_s: float
    no_load_flow_m3_s: float
    rated_flow_m3_s: float
    stall_force_n: float
    static_load_n: float
    current_limit_a: float
    spool_limit: float
    closed_loop_bandwidth_hz: dict[str, float]
    breakaway_current_a: float
    dither_amplitude_a: float
    dither_frequency_hz: float
    oil_column_hz: float
    valve_natural_frequency_hz: float
    plant_model: str = "rigid"

    @property
    def holds_static_load(self) -> bool:
        """Whether the table has a rest state: the static centrifugal load below the stall force."""
        return self.static_load_n < self.stall_force_n

    def rest_state_text(self) -> str:
        """Why there is no rest state ("" when there is one)."""
        if self.holds_static_load:
            return ""
        return (f"no rest state at {self.g_level:g} g: the static centrifugal load {self.static_load_n / 1e3:.4g} kN "
                f"is beyond the stall force {self.stall_force_n / 1e3:.4g} kN, the table cannot be held still")

    def tracking_limit(self) -> tuple[float | None, str]:
        """Highest frequency (Hz) the machine tracks at its g-level, and what sets it (module docstring).

        None, and the reason, without a rest state or when no controller checked can be designed.
        """
        if not self.holds_static_load:
            return None, "no rest state"
        designed = {k: b for k, b in self.closed_loop_bandwidth_hz.items() if math.isfinite(b) and b > 0.0}
        if designed:
            name = max(designed, key=designed.__getitem__)
            return designed[name], f"the closed-loop bandwidth of {name}"
        if self.closed_loop_bandwidth_hz:
            return None, "no controller checked can be designed at this g-level"
        if self.oil_column_hz <= self.valve_natural_frequency_hz:
            return self.oil_column_hz, "the oil-column frequency (no controller checked)"
        return self.valve_natural_frequency_hz, "the valve's natural frequency (no controller checked)"

    def tracking_text(self) -> str:
        """The highest frequency tracked at the g-level and what sets it, in words (:meth:`tracking_limit`)."""
        hz, what = self.tracking_limit()
        head = f"highest frequency tracked at {self.g_level:g} g: "
        return (head + (f"none ({what})" if hz is None else f"{hz:.4g} Hz, set by {what}")
                + f"; oil column {self.oil_column_hz:.4g} Hz, valve {self.valve_natural_frequency_hz:.4g} Hz")


@dataclass(frozen=True)
class CapacityReport:
    """The answer of :func:`check_capacity`; :meth:`as_dict` gives its JSON."""

    g_level: float
    time_scale: float
    length_scale: float
    amplitude_scale: float
    demand: Demand
    capacity: Capacity
    utilisation: dict[str, float]
    binding: str
    feasible: bool
    max_amplitude_scale: float | None
    max_g_level: float | None
    friction_limited: bool
    stuck_fraction: float
    current_swing_a: float
    bandwidth_utilisation: dict[str, float] = field(default_factory=dict)
    g_level_searched: bool = False

    @property
    def text(self) -> str:
        """The one-line verdict (:func:`verdict_text`), e.g. ``"OUTSIDE: force 1.13"``."""
        return verdict_text(self.feasible, self.binding, self.utilisation[self.binding], self.friction_limited)

    def verdict_lines(self) -> list[str]:
        """The verdict as printed by ``shaketable capacity``, ``simulate`` and the study (one rendering).

        The verdict (:func:`verdict_text`) at the g-level and scales, the rest
        state when there is none, what every infinite utilisation means, the
        highest frequency tracked and what sets it, the largest amplitude scale
        and g-level (when searched) and the friction. No ``inf`` or ``nan``.
        """
        c = self.capacity
        lines = [f"{self.g_level:g} g (time scale {self.time_scale:g}, length scale {self.length_scale:g}, amplitude "
                 f"x{self.amplitude_scale:.4g}): {self.text}"]
        if not c.holds_static_load:
            lines.append(c.rest_state_text())
        lines += [limit_text(name, u) for name, u in self.utilisation.items()
                  if not math.isfinite(u) and name != self.binding]
        lines.append(c.tracking_text() + f"; the motion's band {self.demand.band_hz:.4g} Hz "
                     f"({BAND_ENERGY_FRACTION:.0%} of its energy)")
        if self.max_amplitude_scale is not None:
            lines.append(f"largest amplitude scale {self.max_amplitude_scale:.4g}")
        if self.g_level_searched:
            lines.append("largest g-level " + ("none" if self.max_g_level is None else f"{self.max_g_level:.3g} g")
                         + " (the same check at each g-level, the same scaling rule)")
        lines.append(self.friction_text())
        return lines

    def friction_text(self) -> str:
        """The friction line of :meth:`verdict_lines`."""
        c = self.capacity
        head = f"friction: break-away {c.breakaway_current_a * 1e3:.3g} mA"
        if not math.isfinite(self.stuck_fraction):
            return head + f", not assessed ({_NO_OPENING})"
        return (head + f", current swing {self.current_swing_a * 1e3:.3g} mA, stuck {self.stuck_fraction:.0%} of the "
                "strong motion" + (f" -> friction-limited: dither {c.dither_amplitude_a * 1e3:.3g} mA at "
                                   f"{c.dither_frequency_hz:g} Hz" if self.friction_limited else ""))

    def against(self, name: str) -> CapacityReport:
        """This check against the bandwidth of controller ``name`` alone (a key of :attr:`bandwidth_utilisation`).

        What :func:`check_capacity` finds with that controller only: the
        amplitude limits, the friction and the demand are the reference's, so a
        check against several controllers is made once for the cells that share
        a reference (the study's). Not for a report whose g-level was searched
        (the search depends on every controller checked).
        """
        if self.g_level_searched:
            raise CapacityError("a report whose g-level was searched holds no single controller's answer")
        util = {**self.utilisation, "bandwidth": self.bandwidth_utilisation[name]}
        capacity = replace(self.capacity, closed_loop_bandwidth_hz={name: self.capacity.closed_loop_bandwidth_hz[name]})
        return replace(self, capacity=capacity, utilisation=util, binding=_binding(util), feasible=_fits(util),
                       bandwidth_utilisation={name: util["bandwidth"]})

    def verdict(self) -> dict:
        """The verdict as JSON (``as_dict()["verdict"]``): the numbers of :meth:`verdict_lines`, null where not finite,
        each with its reason, and the lines themselves."""
        hz, what = self.capacity.tracking_limit()
        u = self.utilisation[self.binding]
        return {
            "text": self.text,
            "feasible": self.feasible, "binding": self.binding, "utilisation": _finite(u),
            "utilisation_reason": None if math.isfinite(u) else self._null_reason(("utilisation", self.binding)),
            "rest_state": self.capacity.holds_static_load, "rest_state_reason": self.capacity.rest_state_text() or None,
            "tracking_limit_hz": hz, "tracking_limit": what, "lines": self.verdict_lines(),
        }

    def as_dict(self) -> dict:
        """JSON-ready dict: ``verdict`` (:meth:`verdict`), ``demand``, ``capacity``, ``utilisation``, ``binding``,
        ``feasible``, ``max_amplitude_scale``, ``max_g_level``, ``friction_limited``, ``friction`` and the scales.

        A value that is not finite (an infinite utilisation, a controller that
        cannot be designed) is left to JSON's null
        (:func:`shaketable.serialization.plain`) and its reason is in
        ``null_reasons``, keyed by its dotted path (``"utilisation.current"``).
        """
        out = {
            "g_level": self.g_level, "time_scale": self.time_scale, "length_scale": self.length_scale,
            "amplitude_scale": self.amplitude_scale, "verdict": self.verdict(),
            "demand": asdict(self.demand), "capacity": asdict(self.capacity), "utilisation": dict(self.utilisation),
            "bandwidth_utilisation": dict(self.bandwidth_utilisation),
            "binding": self.binding, "feasible": self.feasible,
            "max_amplitude_scale": self.max_amplitude_scale, "max_g_level": self.max_g_level,
            "friction_limited": self.friction_limited,
            "friction": {"breakaway_current_a": self.capacity.breakaway_current_a,
                         "current_swing_a": self.current_swing_a, "stuck_fraction": self.stuck_fraction,
                         "dither_amplitude_a": self.capacity.dither_amplitude_a,
                         "dither_frequency_hz": self.capacity.dither_frequency_hz},
        }
        out["null_reasons"] = {".".join(path): self._null_reason(path) for path in _non_finite_paths(out)}
        return out

    def _null_reason(self, path: tuple[str, ...]) -> str:
        """Why the value at ``path`` of :meth:`as_dict` is not finite."""
        section, key = path[0], path[-1]
        if section == "utilisation":
            return INFINITE_MEANING.get(key, "not computable")
        if section in ("capacity", "bandwidth_utilisation") or key == "bandwidth":
            what = "no controller checked" if key == "bandwidth" else key
            return (f"{what} cannot be designed at {self.g_level:g} g"
                    + ("" if self.capacity.holds_static_load else f" ({self.capacity.rest_state_text()})"))
        if key in ("spool", "current_a", "force_velocity", "current", "current_swing_a", "stuck_fraction"):
            return _NO_OPENING
        return "not computable"


def _non_finite_paths(tree, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """The paths (key tuples) of every float of a nested dict that is not finite."""
    if isinstance(tree, dict):
        return [p for k, v in tree.items() for p in _non_finite_paths(v, path + (str(k),))]
    return [path] if isinstance(tree, float) and not math.isfinite(tree) else []


Controllers = Mapping[str, Callable[[ShakerParameters], "DiscreteController"]]


def controller_designs(params: ShakerParameters, controllers: Controllers | None = None
                       ) -> dict[str, DiscreteController | None]:
    """Each controller designed at the parameter set's g-level (None if it cannot be designed, e.g. beyond the
    g-level whose static load the actuator can hold); default every registered one."""
    out: dict[str, DiscreteController | None] = {}
    for name, design in (registered_controllers() if controllers is None else controllers).items():
        try:
            out[name] = design(params)
        except ShaketableError:
            out[name] = None
    return out


def controller_analyses(params: ShakerParameters, controllers: Controllers | None = None) -> dict[str, dict]:
    """Each controller designed at the parameter set's g-level: its analysis dict (``{}`` if it cannot be designed).

    The one place that turns the controllers into their closed-loop
    bandwidth and margins (``design["analysis"]``).
    """
    return _analyses(controller_designs(params, controllers))


def _analyses(designs: Mapping[str, DiscreteController | None]) -> dict[str, dict]:
    """:func:`controller_analyses` of controllers already designed (None: could not be)."""
    return {name: {} if d is None else dict(d.design["analysis"]) for name, d in designs.items()}


def closed_loop_bandwidths(params: ShakerParameters, controllers: Controllers | None = None) -> dict[str, float]:
    """Closed-loop bandwidth (Hz) of each controller at the parameter set's g-level (nan: no design)."""
    return _bandwidths(controller_analyses(params, controllers))


def _bandwidths(analyses: Mapping[str, dict]) -> dict[str, float]:
    """The closed-loop bandwidth (Hz) of each analysis (nan where there is none)."""
    return {name: float(a.get("closed_loop_bandwidth_hz", math.nan)) for name, a in analyses.items()}


def reference_bands_hz(motion: Motion) -> tuple[float, float]:
    """Frequencies (Hz) below which :data:`BAND_ENERGY_FRACTION` of the energy of the motion's acceleration
    and of its displacement lie."""
    central = 2.0 * BAND_ENERGY_FRACTION - 1.0  # spectral_band's upper edge holds (1 + central) / 2
    # each history over its peak: the band does not depend on the amplitude, and the energy of a tiny motion
    # (a 1e-300 m peak) would underflow to 0, whose "band" is the Nyquist frequency
    acceleration_hz, displacement_hz = (
        spectral_band(x / peak if (peak := float(np.max(np.abs(x)))) > 0.0 else x, motion.dt_s, central)[1]
        for x in (np.asarray(motion.acceleration_m_s2, dtype=float), np.asarray(motion.displacement_m, dtype=float)))
    return acceleration_hz, displacement_hz


def machine_capacity(params: ShakerParameters, sample_time_s: float, controllers: Controllers | None = None,
                     model: str = "rigid") -> Capacity:
    """The shaker's limits at the parameter set's g-level (module docstring).

    The quantities of :func:`~shaketable.linearize.derived_quantities` that do
    not need a rest state, so that a g-level whose static load the actuator
    cannot hold still gets its (failing) capacity.

    ``sample_time_s`` is the grid the dither would be evaluated at
    (:func:`~shaketable.controllers.friction_dither`); ``model`` the plant
    model (:data:`~shaketable.plants.PLANT_MODELS`) whose inverse dynamics
    turn a motion into the force it takes.
    """
    return _machine(params, sample_time_s, controller_designs(params, controllers), model)


def _machine(params: ShakerParameters, sample_time_s: float, designs: Mapping[str, DiscreteController | None],
             model: str = "rigid") -> Capacity:
    """:func:`machine_capacity` with the controllers already designed at the g-level."""
    from .controllers import breakaway_current_a, friction_dither

    a, s, cf = params.actuator, params.supply, params.centrifuge
    q_max = no_load_flow(params)
    dither = friction_dither(params, sample_time_s)
    return Capacity(
        g_level=cf.g_level, half_stroke_m=a.stroke / 2.0,
        no_load_velocity_m_s=q_max / a.piston_area, no_load_flow_m3_s=q_max, rated_flow_m3_s=params.valve.rated_flow,
        stall_force_n=a.piston_area * (s.supply_pressure - s.tank_pressure),
        static_load_n=params.moving_mass * centrifugal_acceleration(cf.g_level) * (1.0 if cf.axis == "radial" else 0.0),
        current_limit_a=params.valve.current_limit, spool_limit=params.valve.spool_limit,
        closed_loop_bandwidth_hz=_bandwidths(_analyses(designs)),
        breakaway_current_a=breakaway_current_a(params),
        dither_amplitude_a=dither.amplitude_a, dither_frequency_hz=dither.frequency_hz,
        oil_column_hz=hydraulic_natural_frequency_hz(params), valve_natural_frequency_hz=params.valve.natural_frequency,
        plant_model=model,
    )


@jit
def _spool_opening(q, p_l, k_v, dp, d_t, out):
    """x_v = Q_L / (k_v S(dp − sign(Q_L) p_L)) at every sample; inf where no opening passes Q_L (eq. 3)."""
    for k in range(q.size):
        if q[k] == 0.0:
            out[k] = 0.0
            continue
        s = signed_sqrt(dp - p_l[k] if q[k] > 0.0 else dp + p_l[k], d_t)
        out[k] = q[k] / (k_v * s) if s > 0.0 else (math.inf if q[k] > 0.0 else -math.inf)


@jit
def _play(u, half_width, out):
    """Output of a play (backlash) of ``half_width`` driven by u, starting centred on u[0]."""
    y = u[0]
    for k in range(u.size):
        if u[k] > y + half_width:
            y = u[k] - half_width
        elif u[k] < y - half_width:
            y = u[k] + half_width
        out[k] = y


def warm_kernels(models: Sequence[str] = ()) -> None:
    """Compile (or load from numba's cache) the check's two loops (:func:`_spool_opening`, :func:`_play`) on one
    sample and, where a plant model of ``models`` is the laminar box's, its inverse dynamics' loop
    (:func:`shaketable.plants.laminar.warm_inverse_dynamics`; a user's model is not called): a study's warm-ups
    (:mod:`shaketable.study.paper`), so that its workers do not each compile them."""
    from .plants import PLANT_MODELS, laminar

    one = np.zeros(1)
    _spool_opening(one, one, 1.0, 1.0, 1.0, np.empty(1))
    _play(one, 1.0, np.empty(1))
    if any(PLANT_MODELS[m].actuator_force is laminar.actuator_force for m in models):
        laminar.warm_inverse_dynamics()


@dataclass(frozen=True)
class _Histories:
    force_n: np.ndarray
    flow_m3_s: np.ndarray
    spool: np.ndarray
    current_a: np.ndarray


def _force(params: ShakerParameters, motion: Motion, model: str) -> np.ndarray:
    """The piston force (N) the motion takes, by the plant model's inverse dynamics
    (:meth:`~shaketable.plants.base.PlantModel.actuator_force`)."""
    plant = build_plant(params, model)
    return plant.actuator_force(motion.displacement_m, motion.velocity_m_s, motion.acceleration_m_s2, motion.dt_s)


def _histories(params: ShakerParameters, motion: Motion, model: str = "rigid", force_n: np.ndarray | None = None
               ) -> _Histories:
    """Force, flow, spool opening and current the motion needs at every sample (module docstring); the force by
    :func:`_force` unless given (``force_n``, N)."""
    a, v = params.actuator, params.valve
    c = build_plant(params, model).coeffs
    dt_s = motion.dt_s
    force = _force(params, motion, model) if force_n is None else force_n
    p_l = force / a.piston_area
    flow = (a.piston_area * motion.velocity_m_s + a.chamber_volume / (2.0 * a.bulk_modulus) * np.gradient(p_l, dt_s)
            + a.leakage_coefficient * p_l)
    spool = np.empty(flow.size)
    _spool_opening(np.ascontiguousarray(flow), np.ascontiguousarray(p_l), c[C_KV], c[C_DP], c[C_DT], spool)
    if np.all(np.isfinite(spool)):
        wn = 2.0 * math.pi * v.natural_frequency
        rate = np.gradient(spool, dt_s)
        current = v.rated_current * (spool + 2.0 * v.damping_ratio / wn * rate + np.gradient(rate, dt_s) / wn**2)
        nyquist = 0.5 / dt_s
        if v.natural_frequency < nyquist and current.size > 15:
            from scipy import signal

            # a copy of the kept design: scipy's filters take writable sections only
            current = signal.sosfiltfilt(_valve_filter(v.natural_frequency / nyquist).copy(), current)
    else:
        current = np.full(flow.size, math.inf)
    return _Histories(force, flow, spool, current)


@functools.lru_cache(maxsize=16)
def _valve_filter(natural_frequency_over_nyquist: float) -> np.ndarray:
    """The second-order Butterworth low-pass at the valve's natural frequency, second-order sections (kept: a
    bisection of :func:`max_amplitude_scale` asks for the same at every step, and designing it took as long as
    filtering with it)."""
    from scipy import signal
    sos = signal.butter(2, natural_frequency_over_nyquist, output="sos")
    sos.flags.writeable = False  # kept: nobody may change it
    return sos


def _peak(x: np.ndarray) -> float:
    """The largest absolute value of a history, in its unit."""
    return float(np.max(np.abs(x)))


def _amplitude_utilisation(params: ShakerParameters, cap: Capacity, motion: Motion,
                           force_n: np.ndarray | None = None) -> tuple[dict[str, float], _Histories]:
    """Utilisation of each amplitude-dependent limit by ``motion``, and the histories behind it (the force
    ``force_n`` when known)."""
    h = _histories(params, motion, cap.plant_model, force_n)
    util = {
        "stroke": motion.peak_displacement_m / cap.half_stroke_m,
        "velocity": motion.peak_velocity_m_s / cap.no_load_velocity_m_s,
        "flow": _peak(h.flow_m3_s) / cap.no_load_flow_m3_s,
        "force": _peak(h.force_n) / cap.stall_force_n,
        "force_velocity": _peak(h.spool) / cap.spool_limit,
        "current": _peak(h.current_a) / cap.current_limit_a,
    }
    return util, h


def utilisation(params: ShakerParameters, motion: Motion, *, bandwidths_hz: Mapping[str, float] | None = None,
                model: str = "rigid") -> dict[str, float]:
    """Utilisation of every limit by a motion at the parameter set's g-level: the cheap check, no design inside.

    Parameters
    ----------
    params : ShakerParameters
        The machine, at the g-level the motion is played.
    motion : Motion
        The motion played (a :class:`~shaketable.motion.Reference`, a drive
        played as a motion: :meth:`~shaketable.motion.Motion.from_displacement`).
    bandwidths_hz : mapping, optional
        Controller name -> closed-loop bandwidth (Hz), computed once per design
        by the caller (e.g. :func:`closed_loop_bandwidths`); given, ``bandwidth``
        is the motion's band (:func:`reference_bands_hz`) against the best of them.
    model : str
        The plant model whose inverse dynamics give the force (default ``"rigid"``).

    Returns
    -------
    dict
        :data:`AMPLITUDE_LIMITS` (and ``bandwidth``) -> demand / capacity (> 1: beyond the limit).
    """
    cap = _machine(params, motion.dt_s, {}, model)
    util, _ = _amplitude_utilisation(params, cap, motion)
    if bandwidths_hz:
        util["bandwidth"] = min(_bandwidth_utilisation(max(reference_bands_hz(motion)), bandwidths_hz).values())
    return util


def _bandwidth_utilisation(band_hz: float, bandwidths_hz: Mapping[str, float]) -> dict[str, float]:
    """The motion's band against each controller's closed-loop bandwidth (inf where there is none)."""
    return {name: band_hz / bw if bw > 0 else math.inf for name, bw in bandwidths_hz.items()}


def stuck_fraction(params: ShakerParameters, motion: Motion, model: str = "rigid") -> float:
    """Fraction of ``motion``'s significant duration during which the valve's friction holds the spool without
    dither (module docstring, Friction; a drive played as a motion: :meth:`~shaketable.motion.Motion.from_displacement`);
    friction-limited from :data:`STUCK_FRACTION_LIMITED`, nan where the current demand is infinite."""
    cap = _machine(params, motion.dt_s, {}, model)
    h = _histories(params, motion, cap.plant_model)
    return _stuck_fraction(h.current_a, cap.breakaway_current_a, motion.acceleration_m_s2, motion.dt_s)


def _stuck_fraction(current_a: np.ndarray, breakaway_a: float, acceleration_m_s2: np.ndarray, dt_s: float) -> float:
    """Fraction of the significant duration during which the play of the spool's friction does not move
    (nan where the current demand is infinite)."""
    if not np.all(np.isfinite(current_a)):
        return math.nan  # no opening passes the flow somewhere: the friction question does not arise
    if breakaway_a <= 0.0:
        return 0.0
    out = np.empty(current_a.size)
    _play(np.ascontiguousarray(current_a), breakaway_a, out)
    _, t1, t2 = significant_duration(acceleration_m_s2, dt_s)
    k1, k2 = int(t1 / dt_s), max(int(math.ceil(t2 / dt_s)), int(t1 / dt_s) + 2)
    moved = np.diff(out[k1:k2]) != 0.0
    return float(1.0 - np.mean(moved)) if moved.size else 1.0


#: Relative agreement of the force at the top of the amplitude bracket with its affine prediction from the forces
#: at 0 and 1 (:func:`max_amplitude_scale`): round-off of the inverse dynamics is ~1e-15.
AFFINE_RTOL = 1e-9


def round_down(x: float, digits: int = 3) -> float:
    """``x`` rounded down to ``digits`` significant digits (a scale that fits stays one that fits)."""
    if x <= 0.0:
        return 0.0
    unit = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.floor(x / unit) * unit


def max_amplitude_scale(params: ShakerParameters, cap: Capacity, motion: Motion, rtol: float = 1e-4,
                        force_n: np.ndarray | None = None) -> float:
    """Largest factor on ``motion`` at which every amplitude-dependent utilisation is ≤ 1 (bisection).

    Bisected within ``[0, half stroke / peak displacement]``: no larger factor
    keeps the stroke. 0 when even a vanishing motion does not fit (the static
    load alone beyond the stall force). The inverse dynamics of the registered
    models are affine in the motion (the static load plus a linear response):
    the force at each step is then ``F(0) + s (F(1) − F(0))``, checked against
    the force computed at the bracket's top (:data:`AFFINE_RTOL`); a model
    whose force is not so is computed at every step. ``force_n`` is the force
    (N) ``motion`` itself takes when the caller has it (:func:`_force`, as
    :func:`check_capacity`'s verdict computed it): not computed again.

    Raises
    ------
    CapacityError
        For a motion without any displacement.
    """
    def worst(scale: float, force_n: np.ndarray | None = None) -> float:
        if force_n is None and affine is not None:
            force_n = affine[0] + scale * affine[1]
        util, _ = _amplitude_utilisation(params, cap, motion.scaled(scale), force_n)
        return max(util.values())

    peak = motion.peak_displacement_m
    if not peak > 0.0:
        raise CapacityError("the reference has no displacement: nothing to check")
    model = cap.plant_model
    f0 = _force(params, motion.scaled(0.0), model)
    f1 = _force(params, motion, model) if force_n is None else force_n
    affine: tuple[np.ndarray, np.ndarray] | None = None
    if worst(0.0, f0) >= 1.0:
        return 0.0
    lo, hi = 0.0, cap.half_stroke_m / peak
    top = _force(params, motion.scaled(hi), model)
    slope = f1 - f0
    if np.allclose(f0 + hi * slope, top, rtol=AFFINE_RTOL, atol=AFFINE_RTOL * _peak(top)):
        affine = (f0, slope)
    if worst(hi, top) <= 1.0:
        return hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid) <= 1.0 else (lo, mid)
    return lo


def tracked_motion(params: ShakerParameters, controller: DiscreteController, reference: Motion) -> Motion:
    """The motion (displacement, velocity, acceleration) the closed loop makes of the reference.

    The reference through the loop's tracking response ``T_ry`` and its time
    derivatives (``jω T_ry``, ``−ω² T_ry``) on the Fourier bins of the
    zero-padded reference (:func:`~shaketable.controllers.analysis.tracking_response`,
    linear model at the parameter set's g-level, nothing above the
    controller's Nyquist frequency; :func:`~shaketable.fftfilter.fft_filter`).
    A loop whose ``|T_ry|`` peaks above 1 asks for more than the reference itself.
    """
    from .controllers.analysis import tracking_response
    from .fftfilter import fft_filter

    def with_derivatives(f_hz: np.ndarray) -> np.ndarray:
        jw = 2j * math.pi * f_hz
        return tracking_response(controller, params, f_hz) * np.stack([np.ones_like(jw), jw, jw * jw])

    dt = reference.dt_s
    return Motion(dt, *fft_filter(reference.displacement_m, dt, with_derivatives))


#: A g-level -> the reference the record is played as there (the scaling rule of a case).
ReferenceAt = Callable[[float], Reference]


def same_scaling(reference: Reference) -> ReferenceAt:
    """The reference's motion at any g-level by the reference's own scaling rule, as
    :func:`~shaketable.motion.prepare_reference` makes it: a time scale equal to the g-level (its default,
    Table 1) follows the g-level, any other stays; a length scale equal to the time scale (its default) follows
    the time scale, any other stays; the amplitude factor and the sample time stay."""
    follows_g = reference.time_scale == (reference.g_level if reference.g_level >= 1.0 else 1.0)
    time_scale = None if follows_g else reference.time_scale
    length_scale = None if reference.length_scale == reference.time_scale else reference.length_scale
    return lambda g: prepare_reference(reference.processed, g_level=g, time_scale=time_scale, length_scale=length_scale,
                                       amplitude_scale=reference.amplitude_scale, sample_time_s=reference.dt_s)


def check_capacity(
    params: ShakerParameters,
    reference: Reference,
    *,
    controllers: Controllers | None = None,
    search_g_level: bool = True,
    search_amplitude: bool = True,
    tracking: DiscreteController | str | None = None,
    reference_at: ReferenceAt | None = None,
    model: str = "rigid",
) -> CapacityReport:
    """Can the shaker play ``reference``? Demand, capacity, utilisation and limits (module docstring).

    Parameters
    ----------
    params : ShakerParameters
        The shaker; it is checked at the reference's g-level.
    reference : Reference
        The model-scale reference (:func:`shaketable.motion.prepare_reference`).
    controllers : mapping, optional
        Name -> design function of the controllers whose closed-loop
        bandwidth is checked (default every registered one); empty: no
        bandwidth check.
    search_g_level : bool
        Search the largest g-level (:func:`max_g_level`, default True; it
        re-prepares the reference and designs the controllers at each g-level
        tried). False leaves ``max_g_level`` None.
    search_amplitude : bool
        Search the largest amplitude scale that fits (default True; a
        bisection over the utilisation). False leaves ``max_amplitude_scale`` None.
    tracking : DiscreteController or str, optional
        Check the motion this controller's loop makes of the reference
        (:func:`tracked_motion`) instead of the reference itself: what the
        table does, overshoot included. A name of ``controllers``: its design
        at the g-level checked (then the g-level search tracks with it too; a
        g-level where it cannot be designed checks the reference itself).
    reference_at : callable, optional
        g-level -> the reference played there: the case's scaling rule, for
        the g-level search (default :func:`same_scaling`). Its reference at
        the asked g-level is taken to be ``reference`` (whose verdict the
        search reuses, so that a g-level found to fit is never above the answer).
    model : str
        The plant model (:data:`~shaketable.plants.PLANT_MODELS`) whose
        inverse dynamics give the force the motion takes (default ``"rigid"``).

    Returns
    -------
    CapacityReport

    Raises
    ------
    CapacityError
        For a motion without any displacement.
    """
    p = params.at_g(reference.g_level)
    designs = controller_designs(p, controllers)
    a = _assess(p, reference, designs, tracking, model)
    demand = Demand(
        stroke_m=a.motion.peak_displacement_m, velocity_m_s=a.motion.peak_velocity_m_s,
        acceleration_m_s2=a.motion.peak_acceleration_m_s2, flow_m3_s=float(np.max(np.abs(a.histories.flow_m3_s))),
        force_n=float(np.max(np.abs(a.histories.force_n))), band_hz=max(a.bands_hz), acceleration_band_hz=a.bands_hz[0],
        displacement_band_hz=a.bands_hz[1], spool=float(np.max(np.abs(a.histories.spool))),
        current_a=float(np.max(np.abs(a.histories.current_a))),
    )
    stuck = _stuck_fraction(a.histories.current_a, a.capacity.breakaway_current_a, a.motion.acceleration_m_s2,
                            reference.dt_s)
    util = a.utilisation
    g_max = None
    if search_g_level:
        g_max = max_g_level(params, reference_at or same_scaling(reference), controllers,
                            tracking=tracking if isinstance(tracking, str) else None,
                            known={reference.g_level: a.feasible}, model=model)
    return CapacityReport(
        g_level=reference.g_level, time_scale=reference.time_scale, length_scale=reference.length_scale,
        amplitude_scale=reference.amplitude_scale, demand=demand, capacity=a.capacity, utilisation=util,
        binding=_binding(util), feasible=a.feasible,
        max_amplitude_scale=(max_amplitude_scale(p, a.capacity, a.motion, force_n=a.histories.force_n)
                             if search_amplitude else None),
        max_g_level=g_max, friction_limited=bool(stuck >= STUCK_FRACTION_LIMITED),
        stuck_fraction=stuck,
        current_swing_a=float(0.5 * np.ptp(a.histories.current_a)) if demand.current_a < math.inf else math.inf,
        bandwidth_utilisation=a.bandwidth_utilisation, g_level_searched=search_g_level,
    )


def run_capacity(machine: ShakerParameters, reference: Reference, name: str, controller: DiscreteController,
                 delay_samples: int, *, tracking: bool, model: str) -> CapacityReport:
    """The capacity block of one run (``simulate``'s), computed once.

    :func:`check_capacity` of ``reference`` on ``machine`` against the
    closed-loop bandwidth of ``controller`` (registered as ``name``) analysed
    on the machine at ``delay_samples`` of delay
    (:func:`~shaketable.controllers.saved.analysed`: the loop as run), checked
    on the motion its loop makes of the reference when ``tracking`` (else the
    reference itself), the force by ``model``'s inverse dynamics, no g-level
    search. The report is kept in the design cache
    (:func:`~shaketable.design_cache.cached_json`) under every value of the
    machine, the reference's scales and samples (their
    :func:`~shaketable.design_cache.digest`), the controller's JSON export and
    the rest of the arguments: a run that repeats another reads its verdict
    (``--no-cache`` checks afresh).
    """
    from . import design_cache
    from .controllers.saved import analysed

    def compute() -> CapacityReport:
        return check_capacity(machine, reference, search_g_level=False, model=model,
                              tracking=controller if tracking else None,
                              controllers={name: lambda p: analysed(controller, p, delay_samples)})

    key = design_cache.entry_key(
        kind="run capacity", machine=machine, name=name, controller=controller.to_json(None),
        delay_samples=delay_samples, tracking=tracking, model=model,
        reference={"dt_s": reference.dt_s, "g_level": reference.g_level, "time_scale": reference.time_scale,
                   "length_scale": reference.length_scale, "amplitude_scale": reference.amplitude_scale,
                   "motion": design_cache.digest(reference.displacement_m, reference.velocity_m_s,
                                                 reference.acceleration_m_s2)})
    return kept_report(key, compute)


def kept_report(key: str, compute: Callable[[], CapacityReport]) -> CapacityReport:
    """The report ``compute()`` makes, kept in the design cache under ``key``
    (:func:`~shaketable.design_cache.entry_key` of everything it depends on;
    :func:`~shaketable.design_cache.cached_json` of its fields, ``--no-cache``:
    computed afresh), read back as JSON keeps it: a report read from the cache
    is the fresh one, field for field."""
    from . import design_cache

    fields = design_cache.cached_json(key, lambda: asdict(compute()), "capacity check")
    return CapacityReport(**{**fields, "demand": Demand(**fields["demand"]), "capacity": Capacity(**fields["capacity"])})


@dataclass(frozen=True)
class _Assessment:
    """What :func:`_assess` finds: the check of one reference at one g-level."""

    capacity: Capacity
    motion: Motion
    histories: _Histories
    utilisation: dict[str, float]
    bandwidth_utilisation: dict[str, float]
    bands_hz: tuple[float, float]

    @property
    def feasible(self) -> bool:
        return _fits(self.utilisation)


def _fits(utilisation: Mapping[str, float]) -> bool:
    """Every limit's utilisation at most 1 (a nan fails)."""
    return bool(all(u <= 1.0 for u in utilisation.values()))


def _binding(utilisation: Mapping[str, float]) -> str:
    """The limit of the largest utilisation (a nan counted as infinite), the first of equal ones."""
    return max(utilisation, key=lambda k: math.inf if math.isnan(utilisation[k]) else utilisation[k])


def _assess(p: ShakerParameters, reference: Reference, designs: Mapping[str, DiscreteController | None],
            tracking: DiscreteController | str | None, model: str) -> _Assessment:
    """The utilisation of every limit by ``reference`` at ``p``'s g-level: the one check behind the verdict at the
    asked g-level and at each g-level :func:`max_g_level` tries."""
    loop = designs.get(tracking) if isinstance(tracking, str) else tracking
    motion = reference if loop is None else tracked_motion(p, loop, reference)
    if not np.any(np.asarray(motion.displacement_m) != 0.0):
        raise CapacityError("the reference has no displacement: nothing to check")
    cap = _machine(p, reference.dt_s, designs, model)
    util, h = _amplitude_utilisation(p, cap, motion)
    # the band asked for is the reference's, whichever loop plays it (a loop's own motion is band-limited by it)
    bands = reference_bands_hz(reference)
    bw_util = _bandwidth_utilisation(max(bands), cap.closed_loop_bandwidth_hz)
    if bw_util:
        util["bandwidth"] = min(bw_util.values())
    return _Assessment(cap, motion, h, util, bw_util, bands)


def _amplitude_fits(params: ShakerParameters, reference_at: ReferenceAt, g_level: float, model: str) -> bool:
    """Whether the case played at ``g_level`` (``reference_at``) is within every amplitude limit there: the part of
    :func:`_assess`'s verdict that needs no design."""
    return max(utilisation(params.at_g(g_level), reference_at(g_level), model=model).values()) <= 1.0


def _fits_at(params: ShakerParameters, reference_at: ReferenceAt, g_level: float, controllers: Controllers | None,
             tracking: str | None, model: str) -> bool:
    """Whether the case played at ``g_level`` (``reference_at``) is feasible there, by :func:`_assess` (the
    controllers designed at ``g_level``)."""
    p = params.at_g(g_level)
    return _assess(p, reference_at(g_level), controller_designs(p, controllers), tracking, model).feasible


def max_g_level(params: ShakerParameters, reference_at: ReferenceAt, controllers: Controllers | None = None,
                g_max: float = G_LEVEL_MAX, rtol: float = 0.01, *, tracking: str | None = None,
                known: Mapping[float, bool] | None = None, model: str = "rigid",
                progress: Callable[[float], None] | None = None) -> float | None:
    """Largest g-level N ≤ ``g_max`` (or a known one beyond it) at which the case is feasible by the check of
    :func:`check_capacity`.

    The case at N g is ``reference_at(N)`` (its scaling rule, e.g.
    :func:`same_scaling`) checked against ``controllers``' bandwidth,
    tracked by ``tracking`` (a name of ``controllers``) when given. The
    g-levels 0 (when known), 1, 2, 4, ... up to ``g_max`` and those of
    ``known`` (g-level -> feasible, already checked) are tried (the force by
    the inverse dynamics of ``model``), then the step
    from the highest feasible one to the next is bisected to ``rtol``: no
    g-level known to fit is above the answer. None if none fits. ``progress(g)``, when given, is called before
    each g-level is first checked (the command line's progress).

    Without ``tracking``, the search designs the controllers at one g-level only, unless the bandwidth binds: it
    searches by the amplitude limits alone (no design), then checks the bandwidth at that answer; the bandwidth
    fitting there, it fits at every g-level below (the case's band grows with N faster than a design's bandwidth
    falls, as the search already takes feasibility to do), so the search by the whole check would have made the
    same steps to the same answer. Where it does not fit, the search by the whole check is made, each g-level
    designed at most once. A tracking loop changes the motion checked, so each of its steps designs it.
    """
    known = dict(known or {})
    seen = set(known)

    def checked(check: Callable[[float], bool]) -> Callable[[float], bool]:
        """``check`` made once per g-level, the known ones taken as known, ``progress`` before each new one."""
        check = functools.cache(check)

        def fits(g: float) -> bool:
            if g in known:
                return known[g]
            if progress is not None and g not in seen:
                progress(g)
            seen.add(g)
            return check(g)
        return fits

    whole = checked(lambda g: _fits_at(params, reference_at, g, controllers, tracking, model))
    if tracking is not None:
        return _grid_search(whole, g_max, known, rtol)
    amplitude = checked(lambda g: _amplitude_fits(params, reference_at, g, model))
    by_amplitude = _grid_search(amplitude, g_max, known, rtol)
    if by_amplitude is None or whole(by_amplitude):
        return by_amplitude
    return _grid_search(lambda g: amplitude(g) and whole(g), g_max, known, rtol)


def _grid_search(fits: Callable[[float], bool], g_max: float, known: Mapping[float, bool], rtol: float
                 ) -> float | None:
    """:func:`max_g_level`'s steps by ``fits``: the g-levels 1, 2, 4, ... up to ``g_max`` and the known ones, then
    the step above the highest feasible one bisected to ``rtol`` (None if none fits)."""
    grid = [1.0]
    while grid[-1] < g_max:
        grid.append(min(2.0 * grid[-1], g_max))
    grid = sorted(set(grid) | set(known))  # an asked g-level beyond g_max included
    fitting = [fits(g) for g in grid]
    if not any(fitting):
        return None
    k = max(i for i, ok in enumerate(fitting) if ok)
    if k == len(grid) - 1 or grid[k] < 1.0:  # no g-level between 0 (no centrifuge) and 1
        return grid[k]
    lo, hi = grid[k], grid[k + 1]
    while hi - lo > rtol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo


def sine_capacity_m_s2(params: ShakerParameters, frequencies_hz: np.ndarray, cycles: int = 4,
                       steps_per_cycle: int = 400) -> np.ndarray:
    """The machine's sine performance curve: largest peak acceleration (m/s²) of a steady sine at each frequency.

    A sine of ``cycles`` whole cycles about mid-stroke, ``steps_per_cycle``
    samples a cycle, scaled by :func:`max_amplitude_scale`: bounded by
    stroke, velocity, flow, force, the pressure-flow envelope and the current
    (the curve vendors publish; the bandwidth is drawn apart).
    """
    out = []
    for f in np.asarray(frequencies_hz, dtype=float):
        w = 2.0 * math.pi * f
        dt = 1.0 / (f * steps_per_cycle)
        t = dt * np.arange(cycles * steps_per_cycle + 1)
        disp = np.sin(w * t)
        cap = machine_capacity(params, dt, {})
        scale = max_amplitude_scale(params, cap, Motion(dt, disp, w * np.cos(w * t), -w * w * disp))
        out.append(scale * w * w)
    return np.array(out)


def displacement_demand_m_s2(displacement_m: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`equivalent_sine_m_s2` of a displacement history's acceleration (second differences,
    :func:`~shaketable.motion.motion.acceleration_from_displacement`), zeros after its end to a fast FFT length: the
    same demand, 20-30 times sooner on a long record."""
    acc = acceleration_from_displacement(displacement_m, dt_s)
    return equivalent_sine_m_s2(np.pad(acc, (0, fast_length(acc.size) - acc.size)), dt_s)


def equivalent_sine_m_s2(acceleration_m_s2: np.ndarray, dt_s: float, octave_fraction: float = 1.0 / 3.0
                         ) -> tuple[np.ndarray, np.ndarray]:
    """A motion's demand as equivalent sines: band centres (Hz) and sine amplitudes (m/s²).

    For each band of ``octave_fraction`` octave, the peak of the motion's
    content in that band (an ideal band-pass: the Fourier transform masked to
    the band and transformed back): the amplitude of the sine the band asks
    for at its strongest cycle, to be read against the sine envelope
    (:func:`sine_capacity_m_s2`).
    """
    acc = np.asarray(acceleration_m_s2, dtype=float)
    spectrum = np.fft.rfft(acc)
    f = np.fft.rfftfreq(acc.size, dt_s)
    ratio = 2.0 ** octave_fraction
    edges = f[1] * ratio ** np.arange(int(math.log(f[-1] / f[1], ratio)) + 2)
    peaks = np.array([np.max(np.abs(np.fft.irfft(np.where((f >= lo) & (f < hi), spectrum, 0.0), acc.size)))
                      for lo, hi in zip(edges[:-1], edges[1:])])
    return np.sqrt(edges[:-1] * edges[1:]), peaks
