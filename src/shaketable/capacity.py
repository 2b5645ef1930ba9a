"""Capacity: can this shaker play this reference at this g-level, before any simulation?

From a model-scale reference (:func:`shaketable.motion.prepare_reference`) and
a parameter set at its g-level, :func:`check_capacity` computes what the
motion asks of the machine and what the machine has, without running the
closed loop.

Demand (at every sample of the reference, then its peak)
    Of the reference itself, or, given a controller (``tracking``), of the
    motion its loop makes of it (:func:`tracked_motion`: a loop whose
    tracking response peaks above 1 overshoots the reference). The actuator force the rigid payload needs (eq. 7 solved for ``A p_L``)::

        F = M ÿ + C_v ẏ − M u_2 (a_ax + y / R)

    (inertia of the moving mass, viscous force, the static centrifugal load on
    a radial axis and the −M ω² y of the rotating frame); the load pressure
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
    acceleration and of the displacement lie (the larger of the two).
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
    largest finite one (the opening and current are infinite only where the
    load pressure reaches the available drop, i.e. where ``force`` > 1).
Largest amplitude scale
    The factor on the reference at which the largest amplitude-dependent
    utilisation (all but ``bandwidth``, which does not depend on amplitude)
    is 1, by bisection; 0 when even a vanishing motion does not fit (the
    static load alone beyond the stall force).
Largest g-level
    The largest N ≤ :data:`G_LEVEL_MAX` at which the reference's prototype
    motion, played under Table 1 similitude (time and length scales N,
    the reference's amplitude factor), is feasible at N g.
Friction
    A spool at rest breaks free only when the current leaves the one that
    holds it by more than the break-away current ``i_b`` (eq. 2): for a
    quasi-static spool the friction is a play of half-width ``i_b`` between
    current and opening. The current demand is run through that play; the
    fraction of the significant duration (5-95 % Arias) during which the play
    does not move is the stuck fraction; ``friction_limited`` when it is at
    least one half (the table sticks for most of the strong motion without
    dither).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import signal

from ._jit import jit
from .controllers import CONTROLLERS, DiscreteController, breakaway_current_a, design_controller, friction_dither
from .errors import ShaketableError
from .hydraulics import signed_sqrt
from .linearize import no_load_flow
from .motion import Reference, prepare_reference
from .motion.measures import significant_duration
from .motion.spectra import spectral_band
from .params import ShakerParameters
from .plants import build_plant
from .plants.base import C_DP, C_DT, C_KV
from .similitude import centrifugal_acceleration



def registered_controllers() -> dict[str, Callable[[ShakerParameters], DiscreteController]]:
    """Every registered controller (:data:`~shaketable.controllers.CONTROLLERS`): name -> design with its defaults."""
    return {name: functools.partial(design_controller, name) for name in CONTROLLERS}


#: Fraction of the energy of the acceleration and of the displacement below the band's upper edge.
BAND_ENERGY_FRACTION = 0.95

#: Highest g-level the largest g-level search looks at.
G_LEVEL_MAX = 80.0

#: Stuck fraction of the significant duration from which a case is friction-limited.
STUCK_FRACTION_LIMITED = 0.5

#: Limits whose utilisation depends on the amplitude of the motion, in report order.
AMPLITUDE_LIMITS = ("stroke", "velocity", "flow", "force", "force_velocity", "current")


class CapacityError(ShaketableError):
    """A capacity check that cannot be made as asked (a motion without displacement, a peak beyond the
    stroke at every scale, a g-level that is not a number)."""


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

    def as_dict(self) -> dict:
        """JSON-ready dict: ``demand``, ``capacity``, ``utilisation``, ``binding``, ``feasible``,
        ``max_amplitude_scale``, ``max_g_level``, ``friction_limited``, ``friction`` and the scales."""
        capacity = asdict(self.capacity)
        return {
            "g_level": self.g_level, "time_scale": self.time_scale, "length_scale": self.length_scale,
            "amplitude_scale": self.amplitude_scale,
            "demand": asdict(self.demand), "capacity": capacity, "utilisation": dict(self.utilisation),
            "bandwidth_utilisation": dict(self.bandwidth_utilisation),
            "binding": self.binding, "feasible": self.feasible,
            "max_amplitude_scale": self.max_amplitude_scale, "max_g_level": self.max_g_level,
            "friction_limited": self.friction_limited,
            "friction": {"breakaway_current_a": self.capacity.breakaway_current_a,
                         "current_swing_a": self.current_swing_a, "stuck_fraction": self.stuck_fraction,
                         "dither_amplitude_a": self.capacity.dither_amplitude_a,
                         "dither_frequency_hz": self.capacity.dither_frequency_hz},
        }


def controller_analyses(params: ShakerParameters,
                        controllers: Mapping[str, Callable[[ShakerParameters], DiscreteController]] | None = None
                        ) -> dict[str, dict]:
    """Each controller designed at the parameter set's g-level: its analysis dict (``{}`` if it cannot be designed).

    The one place that turns the controllers into their closed-loop
    bandwidth and margins (``design["analysis"]``); a design that fails (e.g.
    beyond the g-level whose static load the actuator can hold) has none.
    """
    out = {}
    for name, design in (registered_controllers() if controllers is None else controllers).items():
        try:
            out[name] = dict(design(params).design["analysis"])
        except ShaketableError:
            out[name] = {}
    return out


def closed_loop_bandwidths(params: ShakerParameters,
                           controllers: Mapping[str, Callable[[ShakerParameters], DiscreteController]] | None = None
                           ) -> dict[str, float]:
    """Closed-loop bandwidth (Hz) of each controller at the parameter set's g-level (nan: no design)."""
    return {name: float(a.get("closed_loop_bandwidth_hz", math.nan))
            for name, a in controller_analyses(params, controllers).items()}


def reference_bands_hz(acceleration_m_s2: np.ndarray, displacement_m: np.ndarray, dt_s: float) -> tuple[float, float]:
    """Frequencies (Hz) below which :data:`BAND_ENERGY_FRACTION` of the energy of the acceleration
    and of the displacement lie."""
    central = 2.0 * BAND_ENERGY_FRACTION - 1.0  # spectral_band's upper edge holds (1 + central) / 2
    return spectral_band(acceleration_m_s2, dt_s, central)[1], spectral_band(displacement_m, dt_s, central)[1]


def machine_capacity(params: ShakerParameters, sample_time_s: float,
                     controllers: Mapping[str, Callable[[ShakerParameters], DiscreteController]] | None = None,
                     ) -> Capacity:
    """The shaker's limits at the parameter set's g-level (module docstring).

    The quantities of :func:`~shaketable.linearize.derived_quantities` that do
    not need a rest state, so that a g-level whose static load the actuator
    cannot hold still gets its (failing) capacity.

    ``sample_time_s`` is the grid the dither would be evaluated at
    (:func:`~shaketable.controllers.friction_dither`).
    """
    a, s, cf = params.actuator, params.supply, params.centrifuge
    q_max = no_load_flow(params)
    dither = friction_dither(params, sample_time_s)
    return Capacity(
        g_level=cf.g_level, half_stroke_m=a.stroke / 2.0,
        no_load_velocity_m_s=q_max / a.piston_area, no_load_flow_m3_s=q_max, rated_flow_m3_s=params.valve.rated_flow,
        stall_force_n=a.piston_area * (s.supply_pressure - s.tank_pressure),
        static_load_n=params.moving_mass * centrifugal_acceleration(cf.g_level) * (1.0 if cf.axis == "radial" else 0.0),
        current_limit_a=params.valve.current_limit, spool_limit=params.valve.spool_limit,
        closed_loop_bandwidth_hz=closed_loop_bandwidths(params, controllers),
        breakaway_current_a=breakaway_current_a(params),
        dither_amplitude_a=dither.amplitude_a, dither_frequency_hz=dither.frequency_hz,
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


@dataclass(frozen=True)
class _Histories:
    force_n: np.ndarray
    flow_m3_s: np.ndarray
    spool: np.ndarray
    current_a: np.ndarray


def _histories(params: ShakerParameters, displacement_m, velocity_m_s, acceleration_m_s2, dt_s: float) -> _Histories:
    """Force, flow, spool opening and current the motion needs at every sample (module docstring)."""
    a, v, cf = params.actuator, params.valve, params.centrifuge
    plant = build_plant(params)
    c = plant.coeffs
    m = params.moving_mass
    axis = 1.0 if cf.axis == "radial" else 0.0
    force = m * acceleration_m_s2 + a.viscous_friction * velocity_m_s - m * plant.u2 * (axis + displacement_m / cf.radius)
    p_l = force / a.piston_area
    flow = (a.piston_area * velocity_m_s + a.chamber_volume / (2.0 * a.bulk_modulus) * np.gradient(p_l, dt_s)
            + a.leakage_coefficient * p_l)
    spool = np.empty(flow.size)
    _spool_opening(np.ascontiguousarray(flow), np.ascontiguousarray(p_l), c[C_KV], c[C_DP], c[C_DT], spool)
    if np.all(np.isfinite(spool)):
        wn = 2.0 * math.pi * v.natural_frequency
        rate = np.gradient(spool, dt_s)
        current = v.rated_current * (spool + 2.0 * v.damping_ratio / wn * rate + np.gradient(rate, dt_s) / wn**2)
        nyquist = 0.5 / dt_s
        if v.natural_frequency < nyquist and current.size > 15:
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
    sos = signal.butter(2, natural_frequency_over_nyquist, output="sos")
    sos.flags.writeable = False  # kept: nobody may change it
    return sos


def _amplitude_utilisation(params: ShakerParameters, cap: Capacity, displacement_m, velocity_m_s, acceleration_m_s2, dt_s: float):
    """Utilisation of each amplitude-dependent limit, and the histories behind it."""
    h = _histories(params, displacement_m, velocity_m_s, acceleration_m_s2, dt_s)
    peak = lambda x: float(np.max(np.abs(x)))  # noqa: E731
    util = {
        "stroke": peak(displacement_m) / cap.half_stroke_m,
        "velocity": peak(velocity_m_s) / cap.no_load_velocity_m_s,
        "flow": peak(h.flow_m3_s) / cap.no_load_flow_m3_s,
        "force": peak(h.force_n) / cap.stall_force_n,
        "force_velocity": peak(h.spool) / cap.spool_limit,
        "current": peak(h.current_a) / cap.current_limit_a,
    }
    return util, h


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


def max_amplitude_scale(params: ShakerParameters, cap: Capacity, displacement_m, velocity_m_s, acceleration_m_s2, dt_s: float,
                        rtol: float = 1e-4) -> float:
    """Largest factor on the motion at which every amplitude-dependent utilisation is ≤ 1 (bisection).

    0 when even a vanishing motion does not fit (the static load alone beyond
    the stall force).
    """
    def worst(scale: float) -> float:
        util, _ = _amplitude_utilisation(params, cap, scale * displacement_m, scale * velocity_m_s, scale * acceleration_m_s2, dt_s)
        return max(util.values())

    if worst(0.0) >= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while worst(hi) <= 1.0:
        lo, hi = hi, 2.0 * hi
        if hi > 1e12:
            raise CapacityError("the motion fits at every amplitude scale: is it all zeros?")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid) <= 1.0 else (lo, mid)
    return lo


def tracked_motion(params: ShakerParameters, controller: DiscreteController, reference: Reference
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacement (m), velocity (m/s) and acceleration (m/s²) the closed loop makes of the reference.

    The reference through the loop's tracking response ``T_ry``
    (:meth:`~shaketable.controllers.analysis.LoopSystems.T_ry`, linear model
    at the parameter set's g-level), evaluated on the controller's frequency
    grid and interpolated (magnitude and unwrapped phase) to the Fourier
    bins of the zero-padded reference; nothing above the controller's Nyquist
    frequency. A loop whose ``|T_ry|`` peaks above 1 asks for more than the
    reference itself.
    """
    from scipy.fft import irfft, next_fast_len, rfft, rfftfreq

    from .controllers.analysis import frequency_grid, loop_systems

    disp = np.asarray(reference.displacement_m, dtype=float)
    dt = reference.sample_time_s
    n = next_fast_len(2 * disp.size, real=True)
    w = 2.0 * math.pi * rfftfreq(n, dt)
    grid = frequency_grid(controller.Ts_s)
    t_ry = loop_systems(controller, params).T_ry(grid)
    gain = np.interp(w, grid, np.abs(t_ry), right=0.0)
    phase = np.interp(w, grid, np.unwrap(np.angle(t_ry)))
    y = rfft(disp, n) * gain * np.exp(1j * phase)
    return tuple(irfft(y * factor, n)[:disp.size] for factor in (1.0, 1j * w, -w * w))


def check_capacity(
    params: ShakerParameters,
    reference: Reference,
    *,
    controllers: Mapping[str, Callable[[ShakerParameters], DiscreteController]] | None = None,
    search_g_level: bool = True,
    search_amplitude: bool = True,
    tracking: DiscreteController | None = None,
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
        Search the largest g-level under Table 1 similitude (default True;
        it re-prepares the reference and designs the controllers at each
        g-level tried). False leaves ``max_g_level`` None.
    search_amplitude : bool
        Search the largest amplitude scale that fits (default True; a
        bisection over the utilisation). False leaves ``max_amplitude_scale`` None.
    tracking : DiscreteController, optional
        Check the motion this controller's loop makes of the reference
        (:func:`tracked_motion`) instead of the reference itself: what the
        table does, overshoot included. The g-level search always uses the
        reference.

    Returns
    -------
    CapacityReport

    Raises
    ------
    CapacityError
        For a motion without any displacement.
    """
    p = params.at_g(reference.g_level)
    dt = reference.sample_time_s
    if tracking is None:
        disp, vel, acc = (np.asarray(x, dtype=float) for x in (reference.displacement_m, reference.velocity_m_s, reference.acceleration_m_s2))
    else:
        disp, vel, acc = tracked_motion(p, tracking, reference)
    if not np.any(disp != 0.0):
        raise CapacityError("the reference has no displacement: nothing to check")
    cap = machine_capacity(p, dt, controllers)
    util, h = _amplitude_utilisation(p, cap, disp, vel, acc, dt)
    acc_band, disp_band = reference_bands_hz(acc, disp, dt)
    band = max(acc_band, disp_band)
    bw_util = {name: band / bw if bw > 0 else math.inf for name, bw in cap.closed_loop_bandwidth_hz.items()}
    if bw_util:
        util["bandwidth"] = min(bw_util.values())
    finite = {k: u for k, u in util.items() if math.isfinite(u)}
    binding = max(finite or util, key=util.get)
    demand = Demand(
        stroke_m=float(np.max(np.abs(disp))), velocity_m_s=float(np.max(np.abs(vel))),
        acceleration_m_s2=float(np.max(np.abs(acc))), flow_m3_s=float(np.max(np.abs(h.flow_m3_s))),
        force_n=float(np.max(np.abs(h.force_n))), band_hz=band, acceleration_band_hz=acc_band,
        displacement_band_hz=disp_band, spool=float(np.max(np.abs(h.spool))),
        current_a=float(np.max(np.abs(h.current_a))),
    )
    stuck = _stuck_fraction(h.current_a, cap.breakaway_current_a, acc, dt)
    return CapacityReport(
        g_level=reference.g_level, time_scale=reference.time_scale, length_scale=reference.length_scale,
        amplitude_scale=reference.amplitude_scale, demand=demand, capacity=cap, utilisation=util,
        binding=binding, feasible=bool(all(u <= 1.0 for u in util.values())),
        max_amplitude_scale=max_amplitude_scale(p, cap, disp, vel, acc, dt) if search_amplitude else None,
        max_g_level=max_g_level(p, reference, controllers) if search_g_level else None,
        friction_limited=bool(stuck >= STUCK_FRACTION_LIMITED),
        stuck_fraction=stuck, current_swing_a=float(0.5 * np.ptp(h.current_a)) if demand.current_a < math.inf else math.inf,
        bandwidth_utilisation=bw_util,
    )


def _fits_at(params: ShakerParameters, reference: Reference, g_level: float,
             controllers: Mapping[str, Callable[[ShakerParameters], DiscreteController]] | None) -> bool:
    """Whether the reference's prototype motion under Table 1 similitude at ``g_level`` is feasible there."""
    ref = prepare_reference(reference.motion, g_level=g_level, time_scale=g_level, length_scale=g_level,
                            amplitude_scale=reference.amplitude_scale, sample_time_s=reference.sample_time_s)
    p = params.at_g(g_level)
    cap = machine_capacity(p, ref.sample_time_s, {})
    util, _ = _amplitude_utilisation(p, cap, ref.displacement_m, ref.velocity_m_s, ref.acceleration_m_s2, ref.sample_time_s)
    if max(util.values()) > 1.0:
        return False
    if controllers is not None and not controllers:
        return True
    band = max(reference_bands_hz(ref.acceleration_m_s2, ref.displacement_m, ref.sample_time_s))
    bandwidths = [b for b in closed_loop_bandwidths(p, controllers).values() if b > 0.0]
    return bool(bandwidths) and band <= max(bandwidths)


def max_g_level(params: ShakerParameters, reference: Reference,
                controllers: Mapping[str, Callable[[ShakerParameters], DiscreteController]] | None = None,
                g_max: float = G_LEVEL_MAX, rtol: float = 0.01) -> float | None:
    """Largest g-level N ≤ ``g_max`` at which the reference's prototype motion, under Table 1
    similitude (time and length scales N, the reference's amplitude factor), is feasible; None if none.

    The g-levels 1, 2, 4, ... up to ``g_max`` are tried, then the step from the
    highest feasible one to the next is bisected to ``rtol``.
    """
    grid = [1.0]
    while grid[-1] < g_max:
        grid.append(min(2.0 * grid[-1], g_max))
    fits = [_fits_at(params, reference, g, controllers) for g in grid]
    if not any(fits):
        return None
    k = max(i for i, ok in enumerate(fits) if ok)
    if k == len(grid) - 1:
        return grid[-1]
    lo, hi = grid[k], grid[k + 1]
    while hi - lo > rtol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _fits_at(params, reference, mid, controllers) else (lo, mid)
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
        scale = max_amplitude_scale(params, cap, disp, w * np.cos(w * t), -w * w * disp, dt)
        out.append(scale * w * w)
    return np.array(out)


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
