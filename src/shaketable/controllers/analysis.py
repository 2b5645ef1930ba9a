"""Analysis of a controller on the linear model: poles, margins, bandwidth, S and T.

The loop is the sampled-data loop at the sample instants: the plant of eq. 9-10
(u_2 = 0) discretised with a zero-order hold at the controller's sample time
(exact for the piecewise-constant valve current of a real-time target), in
series with the discrete controller. With ``K_r`` and ``K_y`` the controller's
transfer functions from ``r`` and ``y`` to ``u``::

    L   = −K_y G         loop gain, broken at the plant input (SISO: same at the output)
    S   = 1 / (1 + L)    sensitivity
    T   = L / (1 + L)    complementary sensitivity
    T_ry = G K_r / (1 + L)   displacement tracking, reference to table displacement

Margins are read from the frequency response of ``L(e^{jωT_s})`` between
``ω = 10⁻² rad/s`` and the Nyquist frequency, without unwrapping: a *gain
crossover* is a zero of ``log|L|`` and its phase margin is ``∠(−L)``; a *phase
crossover* is a zero of ``Im L`` with ``Re L < 0`` and its gain margin is
``1/|L|``. Each crossing is refined by Brent's method. The reported phase
margin is the smallest over all gain crossovers, the gain margin the smallest
over phase crossovers with ``|L| < 1`` (how much the loop gain can grow);
crossovers with ``|L| > 1`` (how much it can shrink, for a conditionally
stable loop) give ``gain_reduction_margin_db``. The closed-loop bandwidth is
the first frequency where ``|T_ry|`` falls 3 dB below its value at DC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import brentq

from ..errors import DesignError
from ..params import ShakerParameters
from ..serialization import plain
from .base import DiscreteController
from .model import design_plant

#: Lowest frequency of every margin/bandwidth search, rad/s.
W_LOW_RAD_S = 1e-2
#: Points of the logarithmic frequency grid.
N_GRID = 4000


def frequency_response(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """Complex frequency response of a SISO state-space system at ``w`` (rad/s).

    Evaluates ``C (zI − A)⁻¹ B + D`` at ``z = e^{jωT_s}`` (discrete) or
    ``z = jω`` (continuous) by one batched linear solve: the computation of
    python-control's ``StateSpace.__call__``, vectorised over frequency
    (python-control solves point by point, ~40 times slower here).
    """
    w = np.atleast_1d(np.asarray(w, dtype=float))
    z = np.exp(1j * w * sys.dt) if sys.isdtime(strict=True) else 1j * w
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    if n == 0:
        return np.full(w.shape, d[0, 0], dtype=complex)
    m = z[:, None, None] * np.eye(n)[None, :, :] - a[None, :, :]
    x = np.linalg.solve(m, np.broadcast_to(b[:, :1], (w.size, n, 1)))
    return (c[:1, :] @ x)[:, 0, 0] + d[0, 0]


def frequency_grid(sample_time_s: float | None, w_high: float = 1e5, n: int = N_GRID) -> np.ndarray:
    """Log grid from :data:`W_LOW_RAD_S` to just below Nyquist (or ``w_high`` for continuous time)."""
    top = 0.9999 * math.pi / sample_time_s if sample_time_s else w_high
    return np.logspace(math.log10(W_LOW_RAD_S), math.log10(top), n)


@dataclass(frozen=True)
class Margins:
    """Crossings of a loop gain: frequencies in rad/s, margins in dB and degrees."""

    gain_crossovers_rad_s: tuple[float, ...]
    phase_margins_deg: tuple[float, ...]
    phase_crossovers_rad_s: tuple[float, ...]
    gain_margins_db: tuple[float, ...]

    @property
    def phase_margin_deg(self) -> float:
        """Smallest phase margin (inf when |L| never crosses 1)."""
        return min(self.phase_margins_deg, default=math.inf)

    @property
    def gain_margin_db(self) -> float:
        """Smallest upward gain margin, dB (inf when no phase crossover has |L| < 1)."""
        return min((g for g in self.gain_margins_db if g > 0.0), default=math.inf)

    @property
    def gain_reduction_margin_db(self) -> float:
        """Largest downward gain margin, dB (≤ 0; −inf when none)."""
        return max((g for g in self.gain_margins_db if g <= 0.0), default=-math.inf)

    @property
    def crossover_rad_s(self) -> float:
        """Highest gain-crossover frequency (nan when none)."""
        return max(self.gain_crossovers_rad_s, default=math.nan)


def loop_margins(loop, w: np.ndarray) -> Margins:
    """Gain and phase margins of a loop gain given as a function ``loop(w) -> L(jω)``.

    Parameters
    ----------
    loop : callable
        Frequency response of the loop gain, vectorised over ``w`` (rad/s).
    w : ndarray
        Increasing grid to search on (see :func:`frequency_grid`).
    """
    h = loop(w)
    logmag = np.log(np.abs(h))
    wc, pm = [], []
    for i in np.flatnonzero(np.signbit(logmag[:-1]) != np.signbit(logmag[1:])):
        x = brentq(lambda v: float(np.log(np.abs(loop(np.array([v]))[0]))), w[i], w[i + 1], xtol=1e-12 * w[i])
        wc.append(x)
        pm.append(math.degrees(np.angle(-loop(np.array([x]))[0])))
    wp, gm = [], []
    im = h.imag
    for i in np.flatnonzero(np.signbit(im[:-1]) != np.signbit(im[1:])):
        if h.real[i] >= 0.0 and h.real[i + 1] >= 0.0:
            continue
        x = brentq(lambda v: float(loop(np.array([v]))[0].imag), w[i], w[i + 1], xtol=1e-12 * w[i])
        hx = loop(np.array([x]))[0]
        if hx.real < 0.0:
            wp.append(x)
            gm.append(-20.0 * math.log10(abs(hx)))
    return Margins(tuple(wc), tuple(pm), tuple(wp), tuple(gm))


def bandwidth_rad_s(response, w: np.ndarray) -> float:
    """First frequency (rad/s) where ``|response(w)|`` falls 3 dB below its DC value.

    The DC value is the response at ω = 0 when finite, else at the grid's first point.

    Returns the top of the grid when it never does.
    """
    h = np.abs(response(w))
    try:
        with np.errstate(all="ignore"):
            dc = float(np.abs(response(np.array([0.0]))[0]))
    except np.linalg.LinAlgError:  # a factor with a pole at DC (the plant's integrator)
        dc = math.nan
    level = (dc if math.isfinite(dc) and dc > 0.0 else h[0]) / math.sqrt(2.0)
    below = np.flatnonzero(h < level)
    if below.size == 0:
        return float(w[-1])
    j = below[0]
    if j == 0:
        return float(w[0])
    return brentq(lambda v: float(np.abs(response(np.array([v]))[0]) - level), w[j - 1], w[j])


@dataclass(frozen=True)
class LoopSystems:
    """The discrete systems of the sampled-data loop (see the module docstring)."""

    plant: control.StateSpace
    k_r: control.StateSpace
    k_y: control.StateSpace

    def L(self, w: np.ndarray) -> np.ndarray:
        """Loop gain ``−K_y G`` at ``w`` (rad/s)."""
        return -frequency_response(self.k_y, w) * frequency_response(self.plant, w)

    def S(self, w: np.ndarray) -> np.ndarray:
        """Sensitivity ``1/(1+L)``."""
        return 1.0 / (1.0 + self.L(w))

    def T(self, w: np.ndarray) -> np.ndarray:
        """Complementary sensitivity ``L/(1+L)``."""
        h = self.L(w)
        return h / (1.0 + h)

    def T_ry(self, w: np.ndarray) -> np.ndarray:
        """Tracking response, reference to table displacement."""
        return frequency_response(self.plant, w) * frequency_response(self.k_r, w) * self.S(w)

    def KS(self, w: np.ndarray) -> np.ndarray:
        """Current per measurement noise, ``K_y S`` (A/m): the controller's noise gain."""
        return frequency_response(self.k_y, w) * self.S(w)


def loop_systems(controller: DiscreteController, params: ShakerParameters) -> LoopSystems:
    """The ZOH plant at the controller's sample time and the controller's two channels."""
    plant = design_plant(params).discrete(controller.Ts_s)
    c = controller
    k_r = control.ss(c.A, c.B[:, [0]], c.C, c.D[:, [0]], c.Ts_s)
    k_y = control.ss(c.A, c.B[:, [1]], c.C, c.D[:, [1]], c.Ts_s)
    return LoopSystems(plant, k_r, k_y)


def closed_loop(controller: DiscreteController, params: ShakerParameters) -> control.StateSpace:
    """Discrete closed loop on the linear model (no current limit).

    Inputs ``[r (m), d (A)]``, ``d`` a current added at the plant input (a
    valve offset or dead-band-like disturbance); outputs ``[y (m), u (A)]``,
    ``u`` the controller's current (without ``d``). States: plant (scaled)
    then controller.
    """
    plant = design_plant(params).discrete(controller.Ts_s)
    ap, bp, cp = plant.A, plant.B, plant.C
    c = controller
    dr, dy = c.D[0, 0], c.D[0, 1]
    # u = C xc + dr r + dy (cp xp);   xp+ = ap xp + bp (u + d);   xc+ = A xc + B[:,0] r + B[:,1] cp xp
    n_p, n_c = ap.shape[0], c.n_states
    a = np.block([
        [ap + dy * bp @ cp, bp @ c.C],
        [c.B[:, [1]] @ cp, c.A],
    ])
    b = np.block([
        [dr * bp, bp],
        [c.B[:, [0]], np.zeros((n_c, 1))],
    ])
    cc = np.block([
        [cp, np.zeros((1, n_c))],
        [dy * cp, c.C],
    ])
    d = np.array([[0.0, 0.0], [dr, 0.0]])
    assert a.shape == (n_p + n_c, n_p + n_c)
    return control.ss(a, b, cc, d, c.Ts_s)


@dataclass(frozen=True)
class Analysis:
    """Result of :func:`analyze` (frequencies in Hz unless the name says otherwise).

    Attributes
    ----------
    stable : bool
        All closed-loop poles strictly inside the unit circle.
    gain_margin_db, phase_margin_deg : float
        Smallest upward gain margin and smallest phase margin of ``L``.
    gain_reduction_margin_db : float
        Downward gain margin (−inf when the loop is not conditionally stable).
    crossover_hz, phase_crossover_hz : float
        Highest gain crossover; phase crossover of the reported gain margin.
    closed_loop_bandwidth_hz : float
        −3 dB frequency of ``T_ry``.
    sensitivity_peak, complementary_sensitivity_peak : float
        ``max|S|`` (Ms) and ``max|T|`` (Mt) up to Nyquist.
    noise_gain_peak_a_per_m : float
        ``max|K_y S|``: valve current per metre of displacement-sensor noise.
    max_pole_radius : float
        Largest closed-loop pole magnitude.
    poles : ndarray
        Closed-loop poles (z-plane).
    dc_tracking_gain : float
        ``T_ry(1)``: 1 for zero steady-state error to a step.
    """

    stable: bool
    gain_margin_db: float
    phase_margin_deg: float
    gain_reduction_margin_db: float
    crossover_hz: float
    phase_crossover_hz: float
    closed_loop_bandwidth_hz: float
    sensitivity_peak: float
    complementary_sensitivity_peak: float
    noise_gain_peak_a_per_m: float
    max_pole_radius: float
    dc_tracking_gain: float
    g_level: float
    poles: np.ndarray = field(repr=False)

    def as_dict(self) -> dict:
        """JSON-ready dict (infinite margins become ``None`` in JSON)."""
        return plain(self)

    @property
    def has_margins(self) -> bool:
        """Stable with positive gain and phase margins."""
        return bool(self.stable and self.gain_margin_db > 0.0 and self.phase_margin_deg > 0.0)


def analyze(controller: DiscreteController, params: ShakerParameters) -> Analysis:
    """Closed-loop analysis of a controller on the linear model of ``params`` (its g-level).

    The plant may differ from the one the controller was designed on (e.g. a
    10 g design analysed at 40 g): that is how robustness to the g-level is
    checked.
    """
    loops = loop_systems(controller, params)
    w = frequency_grid(controller.Ts_s)
    m = loop_margins(loops.L, w)
    cl = closed_loop(controller, params)
    poles = np.linalg.eigvals(cl.A)
    radius = float(np.max(np.abs(poles)))
    gm = m.gain_margin_db
    wp = [x for x, g in zip(m.phase_crossovers_rad_s, m.gain_margins_db) if g == gm]
    dc = cl.C[0] @ np.linalg.solve(np.eye(cl.nstates) - cl.A, cl.B[:, 0]) + cl.D[0, 0] if radius < 1 else math.nan
    return Analysis(
        stable=radius < 1.0,
        gain_margin_db=gm,
        phase_margin_deg=m.phase_margin_deg,
        gain_reduction_margin_db=m.gain_reduction_margin_db,
        crossover_hz=m.crossover_rad_s / (2 * math.pi),
        phase_crossover_hz=(wp[0] / (2 * math.pi)) if wp else math.nan,
        closed_loop_bandwidth_hz=bandwidth_rad_s(loops.T_ry, w) / (2 * math.pi),
        sensitivity_peak=float(np.max(np.abs(loops.S(w)))),
        complementary_sensitivity_peak=float(np.max(np.abs(loops.T(w)))),
        noise_gain_peak_a_per_m=float(np.max(np.abs(loops.KS(w)))),
        max_pole_radius=radius,
        dc_tracking_gain=float(dc),
        g_level=params.centrifuge.g_level,
        poles=poles,
    )


def require_margins(analysis: Analysis, what: str, advice: str) -> None:
    """Raise :class:`DesignError` unless the design is stable with positive margins.

    Parameters
    ----------
    analysis : Analysis
        The design's analysis.
    what : str
        The design, e.g. ``"lqg-ltr at 40 g"``.
    advice : str
        Which parameter to change, e.g. ``"lower target_bandwidth_hz (now 30)"``.
    """
    if not analysis.stable:
        raise DesignError(f"{what}: closed loop unstable (largest pole |z| = {analysis.max_pole_radius:.6g}); {advice}")
    if not (analysis.gain_margin_db > 0.0 and analysis.phase_margin_deg > 0.0):
        raise DesignError(
            f"{what}: no stability margin (gain margin {analysis.gain_margin_db:.3g} dB, "
            f"phase margin {analysis.phase_margin_deg:.3g} deg); {advice}"
        )
