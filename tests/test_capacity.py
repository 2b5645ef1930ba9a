"""Capacity check (issue 9): hand computation on sines, and the closed loop on both sides of the limit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shaketable.capacity import (AMPLITUDE_LIMITS, G_LEVEL_MAX, STUCK_FRACTION_LIMITED, check_capacity,
                                 equivalent_sine_m_s2, sine_capacity_m_s2)
from designs_helper import fast_gpc_rst, fast_lqg_ltr
from shaketable.controllers import breakaway_current_a, friction_dither
from shaketable.errors import ShaketableError, SimulationError
from shaketable.motion import ProcessingSettings, Record, prepare_reference
from shaketable.plants import build_plant
from shaketable.params import default_parameters
from shaketable.simulate import simulate
from shaketable.units import STANDARD_GRAVITY

DT = 2e-4


def reference(acceleration_m_s2, g_level: float, amplitude_scale: float = 1.0):
    """A model-scale reference that is the given acceleration (no processing, scales 1), at g_level."""
    rec = Record(DT, acceleration_m_s2, source="test motion")
    return prepare_reference(rec, g_level=g_level, time_scale=1.0, length_scale=1.0, amplitude_scale=amplitude_scale,
                             sample_time_s=DT, processing=ProcessingSettings.none())


def offset_sine(amplitude_m: float, frequency_hz: float, cycles: int):
    """Acceleration of ``y = A (1 - cos ωt)``: starts and ends at rest after whole cycles."""
    w = 2.0 * math.pi * frequency_hz
    t = DT * np.arange(int(round(cycles / frequency_hz / DT)) + 1)
    return amplitude_m * w * w * np.cos(w * t)


def ramped_sine(amplitude_m: float, frequency_hz: float, cycles: int = 12, ramp_cycles: int = 4):
    """Acceleration of ``y = A e(t) sin ωt`` with Hann ramps of ``ramp_cycles`` at both ends of e."""
    w = 2.0 * math.pi * frequency_hz
    t = DT * np.arange(int(round(cycles / frequency_hz / DT)) + 1)
    tr, end = ramp_cycles / frequency_hz, t[-1]
    env = np.ones_like(t)
    env[t < tr] = 0.5 * (1.0 - np.cos(np.pi * t[t < tr] / tr))
    env[t > end - tr] = 0.5 * (1.0 - np.cos(np.pi * (end - t[t > end - tr]) / tr))
    return np.gradient(np.gradient(amplitude_m * env * np.sin(w * t), DT), DT)


def test_pure_sine_against_hand_computation(default):
    g, a_m, f = 10.0, 0.01, 2.0
    p = default.at_g(g)
    rep = check_capacity(p, reference(offset_sine(a_m, f, 6), g), controllers={}, search_g_level=False)
    w = 2.0 * math.pi * f
    m, act, u2, r = p.moving_mass, p.actuator, g * STANDARD_GRAVITY, p.centrifuge.radius
    # F = M y'' + C_v y' - M u2 (1 + y/R) = -M u2 (1 + A/R) + (M A w^2 + M u2 A/R) cos + C_v A w sin
    c_cos, c_sin = m * a_m * w**2 + m * u2 * a_m / r, act.viscous_friction * a_m * w
    force = m * u2 * (1.0 + a_m / r) + math.hypot(c_cos, c_sin)
    # Q = A y' + V/(2E) p_L'  with  p_L = F/A
    k = act.chamber_volume / (2.0 * act.bulk_modulus * act.piston_area)
    flow = math.hypot(act.piston_area * a_m * w - k * c_cos * w, k * c_sin * w)
    d = rep.demand
    assert d.stroke_m == pytest.approx(2 * a_m, rel=1e-4)
    assert d.velocity_m_s == pytest.approx(a_m * w, rel=1e-4)
    assert d.acceleration_m_s2 == pytest.approx(a_m * w**2, rel=1e-4)
    assert d.force_n == pytest.approx(force, rel=1e-4)
    assert d.flow_m3_s == pytest.approx(flow, rel=1e-3)
    assert abs(d.acceleration_band_hz - f) <= 2.0 / 3.0  # within a few bins of the 3 s record
    dp = p.supply.supply_pressure - p.supply.tank_pressure
    q_max = p.valve.rated_flow * math.sqrt(dp / p.valve.rated_pressure_drop) * p.valve.spool_limit
    u = rep.utilisation
    assert u["stroke"] == pytest.approx(2 * a_m / (act.stroke / 2), rel=1e-4)
    assert u["velocity"] == pytest.approx(a_m * w / (q_max / act.piston_area), rel=1e-4)
    assert u["force"] == pytest.approx(force / (act.piston_area * dp), rel=1e-4)
    # Pressure-flow envelope at every instant, from the analytic histories (turbulent orifice, fine grid).
    t = np.linspace(0.0, 1.0 / f, 20001)
    f_t = -m * u2 * (1.0 + a_m / r) + c_cos * np.cos(w * t) + c_sin * np.sin(w * t)
    q_t = act.piston_area * a_m * w * np.sin(w * t) + k * (-c_cos * w * np.sin(w * t) + c_sin * w * np.cos(w * t))
    k_v = p.valve.rated_flow / math.sqrt(p.valve.rated_pressure_drop)
    opening = np.abs(q_t) / (k_v * np.sqrt(dp - np.sign(q_t) * f_t / act.piston_area))
    assert u["force_velocity"] == pytest.approx(opening.max() / p.valve.spool_limit, rel=2e-3)
    assert rep.binding == max(u, key=u.get) and rep.feasible == (max(u.values()) <= 1.0)
    as_json = rep.as_dict()
    for key in ("stroke_m", "velocity_m_s", "acceleration_m_s2", "flow_m3_s", "force_n", "band_hz"):
        assert key in as_json["demand"]
    for key in ("half_stroke_m", "no_load_velocity_m_s", "stall_force_n", "rated_flow_m3_s",
                "closed_loop_bandwidth_hz", "breakaway_current_a"):
        assert key in as_json["capacity"]
    for key in ("utilisation", "binding", "feasible", "max_amplitude_scale", "max_g_level", "friction_limited"):
        assert key in as_json


def test_tracked_motion_is_the_reference_through_a_flat_loop(gpc_10g):
    p, ctrl = gpc_10g
    ref = reference(ramped_sine(0.005, 2.0, cycles=8, ramp_cycles=2), 10.0)
    plain = check_capacity(p, ref, controllers={}, search_g_level=False).demand
    tracked = check_capacity(p, ref, controllers={}, search_g_level=False, tracking=ctrl).demand
    # |T_ry(2 Hz)| = 1.000 for GPC: the loop's motion is the reference's.
    for key in ("stroke_m", "velocity_m_s", "acceleration_m_s2", "force_n"):
        assert getattr(tracked, key) == pytest.approx(getattr(plain, key), rel=0.01)


def test_bisection_scale_reproduces_utilisation_one(default):
    g = 10.0
    acc = ramped_sine(0.005, 5.0)
    s = check_capacity(default, reference(acc, g), controllers={}, search_g_level=False).max_amplitude_scale
    at = check_capacity(default, reference(acc, g, s), controllers={}, search_g_level=False)
    assert max(at.utilisation[k] for k in AMPLITUDE_LIMITS) == pytest.approx(1.0, rel=0.01)
    assert at.max_amplitude_scale == pytest.approx(1.0, rel=0.01)


@pytest.fixture(scope="module")
def gpc_10g(default):
    """GPC at 10 g: its tracking response is flat (|T| within 0.3 %) up to 5 Hz, so the loop plays the reference."""
    p = default.at_g(10.0)
    return p, fast_gpc_rst(p)


@pytest.fixture(scope="module", params=["gpc-rst", "lqg-ltr"])
def loop_10g(request, default):
    """Each controller at 10 g (LQG-LTR's |T_ry| peaks 13 % above 1 at 5 Hz: the table overshoots the reference)."""
    p = default.at_g(10.0)
    return p, {"gpc-rst": fast_gpc_rst, "lqg-ltr": fast_lqg_ltr}[request.param](p)


def test_current_limit_on_both_sides_of_the_boundary(loop_10g):
    p, ctrl = loop_10g
    acc = ramped_sine(0.005, 5.0)
    check = lambda ref: check_capacity(p, ref, controllers={}, search_g_level=False, tracking=ctrl)  # noqa: E731
    s = check(reference(acc, 10.0)).max_amplitude_scale
    plant = build_plant(p, friction=False)
    for factor in (0.85, 1.15):
        ref = reference(acc, 10.0, factor * s)
        rep = check(ref)
        res = simulate(plant, ctrl, np.asarray(ref.displacement_m), sample_time_s=DT)
        assert rep.binding in ("current", "force_velocity")
        assert (max(rep.utilisation.values()) > 1.0) == (res.saturated_fraction > 0.0) == (factor > 1.0)


def test_stroke_limit_on_both_sides_of_the_boundary(gpc_10g):
    p, ctrl = gpc_10g
    acc = ramped_sine(0.01, 1.0, cycles=6, ramp_cycles=2)
    s = check_capacity(p, reference(acc, 10.0), controllers={}, search_g_level=False).max_amplitude_scale
    plant = build_plant(p, friction=False)
    below = reference(acc, 10.0, 0.85 * s)
    rep = check_capacity(p, below, controllers={}, search_g_level=False)
    res = simulate(plant, ctrl, np.asarray(below.displacement_m), sample_time_s=DT)
    assert rep.feasible and res.saturated_fraction == 0.0 and not res.stroke_exceeded
    above = reference(acc, 10.0, 1.15 * s)
    rep = check_capacity(p, above, controllers={}, search_g_level=False)
    assert rep.binding == "stroke" and not rep.feasible
    with pytest.raises(SimulationError, match="half stroke"):
        simulate(plant, ctrl, np.asarray(above.displacement_m), sample_time_s=DT)


def test_predicted_peaks_match_a_capacity_limited_simulation(loop_10g):
    p, ctrl = loop_10g
    acc = ramped_sine(0.005, 5.0)
    check = lambda ref: check_capacity(p, ref, controllers={}, search_g_level=False, tracking=ctrl)  # noqa: E731
    s = check(reference(acc, 10.0)).max_amplitude_scale
    ref = reference(acc, 10.0, s)
    d = check(ref).demand
    res = simulate(build_plant(p, friction=False), ctrl, np.asarray(ref.displacement_m), sample_time_s=DT)
    assert np.max(np.abs(res.displacement_m)) == pytest.approx(d.stroke_m, rel=0.05)
    assert np.max(np.abs(res.velocity_m_s)) == pytest.approx(d.velocity_m_s, rel=0.05)
    force = np.max(np.abs(res.load_pressure_pa)) * p.actuator.piston_area
    assert force == pytest.approx(d.force_n, rel=0.05)


def test_friction_play_stuck_fraction(default, modified):
    # Circumferential axis: friction grows with g, no static load to skew the current.
    circumferential = modified(default, "centrifuge", axis="circumferential")
    # stuck fractions 0.064 (under STUCK_FRACTION_LIMITED), 0.30 and 1
    for g, a_m, limited in ((1.0, 2e-2, False), (20.0, 2e-2, True), (20.0, 2e-4, True)):
        p = circumferential.at_g(g)
        i_b = breakaway_current_a(p)
        rep = check_capacity(p, reference(offset_sine(a_m, 4.0, 16), g), controllers={}, search_g_level=False)
        swing = rep.current_swing_a
        # A play of half-width i_b on a sine of amplitude I sticks for arccos(1 - 2 i_b / I) / pi of each cycle.
        expected = 1.0 if swing <= i_b else math.acos(1.0 - 2.0 * i_b / swing) / math.pi
        assert rep.stuck_fraction == pytest.approx(expected, abs=0.03)
        assert rep.friction_limited == limited
        assert rep.capacity.breakaway_current_a == pytest.approx(i_b)


def test_friction_limited_where_the_sized_dither_tracks_better(default):
    # STUCK_FRACTION_LIMITED: from a stuck fraction of 0.1 on the dither tracks better than none
    p = default.at_g(20.0)
    ctrl, plant = fast_lqg_ltr(p), build_plant(p, friction=True)
    dither = friction_dither(p, DT)
    for a_m, stuck in ((2e-4, True), (2e-2, False)):  # stuck fractions 1 and 0.30
        ref = reference(ramped_sine(a_m, 4.0, cycles=16, ramp_cycles=2), 20.0)
        rep = check_capacity(p, ref, controllers={}, search_g_level=False)
        assert rep.friction_limited and rep.stuck_fraction >= STUCK_FRACTION_LIMITED
        assert dither.amplitude_a == pytest.approx(rep.capacity.dither_amplitude_a)
        nrmse = simulate(plant, ctrl, np.asarray(ref.displacement_m), sample_time_s=DT).metrics()["nrmse"]
        assert (nrmse > 0.9) == stuck  # stuck: the table hardly moves; held a third of the time: it tracks, ...
        res = simulate(plant, ctrl, np.asarray(ref.displacement_m), sample_time_s=DT, dither=dither)
        assert res.metrics()["nrmse"] < (0.5 if stuck else 0.9 * nrmse)  # ... and the dither tracks better (0.18, 0.21)


def test_static_load_beyond_stall_fits_at_no_scale(default):
    rep = check_capacity(default, reference(offset_sine(1e-3, 2.0, 4), 50.0), search_g_level=False)
    # 45 kg x 50 g = 22.1 kN static against 20.4 kN of stall: no opening passes any flow, the most utilised limit
    assert rep.max_amplitude_scale == 0.0 and not rep.feasible and rep.binding == "force_velocity"
    assert 1.0 < rep.utilisation["force"] < math.inf
    assert all(math.isnan(bw) for bw in rep.capacity.closed_loop_bandwidth_hz.values())  # no rest state to design at


def assert_no_bare_non_finite(lines):
    """No ``inf``, ``nan`` (``nan %`` included) in a text output: what they mean is said in words."""
    import re

    text = "\n".join(lines)
    assert not re.search(r"\b(inf|nan)\b", text, re.IGNORECASE), text


def strict_json(data):
    """The CLI's JSON of ``data``, read back refusing Infinity and NaN."""
    import json

    from shaketable.serialization import dumps

    def refuse(name):
        raise AssertionError(f"{name} in the JSON")

    return json.loads(dumps(data), parse_constant=refuse)


def test_a_machine_without_a_rest_state_says_so(default):
    # Radial axis at 50 g: the static centrifugal load is beyond the stall force, nothing holds the table still.
    rep = check_capacity(default, reference(offset_sine(1e-3, 2.0, 4), 50.0), search_g_level=False)
    lines = rep.verdict_lines()
    assert_no_bare_non_finite(lines)
    assert any(ln.startswith("no rest state at 50 g") and "22.06 kN" in ln and "20.38 kN" in ln for ln in lines)
    assert "highest frequency tracked at 50 g: none (no rest state)" in "\n".join(lines)
    assert "friction: break-away" in lines[-1] and "not assessed" in lines[-1]
    out = strict_json(rep.as_dict())
    v = out["verdict"]
    assert v["rest_state"] is False and v["rest_state_reason"].startswith("no rest state at 50 g")
    assert v["tracking_limit_hz"] is None and v["utilisation"] is None and "no valve opening" in v["utilisation_reason"]
    # every null of the JSON has its reason
    nulls = [f"{section}.{k}" for section in ("utilisation", "demand", "capacity", "friction", "bandwidth_utilisation")
             for k, x in out[section].items() if x is None]
    nulls += [f"capacity.closed_loop_bandwidth_hz.{k}" for k, x in out["capacity"]["closed_loop_bandwidth_hz"].items()
              if x is None]
    assert nulls and set(out["null_reasons"]) == set(nulls)
    assert "no rest state" in out["null_reasons"]["utilisation.bandwidth"] or \
        "no controller" in out["null_reasons"]["utilisation.bandwidth"]
    assert "no rest state" in out["null_reasons"]["capacity.closed_loop_bandwidth_hz.gpc-rst"]


def test_binding_is_the_most_utilised_limit_an_infinite_one_included(default):
    # 40 g: 17.7 kN static (a rest state) plus the inertia of an 8 mm 20 Hz sine: force above 1, and where the load
    # pressure reaches the drop no opening passes the flow: force_velocity and current are infinite.
    rep = check_capacity(default, reference(offset_sine(8e-3, 20.0, 4), 40.0), controllers={"gpc-rst": fast_gpc_rst},
                         search_g_level=False, search_amplitude=False)
    u = rep.utilisation
    assert rep.capacity.holds_static_load and 1.0 < u["force"] < math.inf and u["force_velocity"] == math.inf
    assert rep.binding == "force_velocity" and u[rep.binding] == max(u.values())
    lines = rep.verdict_lines()
    assert_no_bare_non_finite(lines)
    assert lines[0].endswith("OUTSIDE: force_velocity (no valve opening passes the flow asked for: the load pressure "
                             "reaches the available drop)")
    assert any(ln.startswith("current (no valve opening") for ln in lines)  # the other infinite one, in words
    out = strict_json(rep.as_dict())
    assert out["utilisation"]["force_velocity"] is None and out["utilisation"]["force"] == pytest.approx(u["force"])
    assert "no valve opening" in out["null_reasons"]["utilisation.force_velocity"]
    assert out["verdict"]["binding"] == "force_velocity" and out["verdict"]["text"] == rep.text


def test_a_tiny_peak_gets_the_numbers_of_any_peak(default):
    # The check is linear in the motion's amplitude but for the static load: a 1e-300 m motion has the band and the
    # largest scale (times its peak) of a 1 mm one, not the Nyquist frequency or an endless bracket.
    g = 10.0
    mm = check_capacity(default, reference(offset_sine(1e-3, 2.0, 4), g), controllers={}, search_g_level=False)
    tiny = check_capacity(default, reference(offset_sine(1e-300, 2.0, 4), g), controllers={}, search_g_level=False)
    assert tiny.demand.band_hz == pytest.approx(mm.demand.band_hz, abs=0.5)  # within a bin of the 2 s record
    assert tiny.max_amplitude_scale * tiny.demand.stroke_m == pytest.approx(
        mm.max_amplitude_scale * mm.demand.stroke_m, rel=1e-3)
    assert all(math.isfinite(x) for x in tiny.utilisation.values()) and tiny.feasible
    assert_no_bare_non_finite(tiny.verdict_lines())


def test_the_highest_frequency_tracked_and_what_sets_it(default):
    from shaketable.linearize import hydraulic_natural_frequency_hz

    p = default.at_g(10.0)
    ref = reference(offset_sine(1e-3, 2.0, 4), 10.0)
    rep = check_capacity(p, ref, controllers={"gpc-rst": fast_gpc_rst}, search_g_level=False, search_amplitude=False)
    bw = rep.capacity.closed_loop_bandwidth_hz["gpc-rst"]
    v = strict_json(rep.as_dict())["verdict"]
    assert v["tracking_limit_hz"] == pytest.approx(bw) and v["tracking_limit"] == "the closed-loop bandwidth of gpc-rst"
    assert any(ln.startswith(f"highest frequency tracked at 10 g: {bw:.4g} Hz, set by the closed-loop bandwidth of "
                             "gpc-rst") for ln in rep.verdict_lines())
    # no controller checked: the lower of the oil column (62 Hz here) and the valve (80 Hz)
    bare = check_capacity(p, ref, controllers={}, search_g_level=False, search_amplitude=False)
    oil = hydraulic_natural_frequency_hz(p)
    assert oil < p.valve.natural_frequency
    assert bare.capacity.tracking_limit() == (pytest.approx(oil), "the oil-column frequency (no controller checked)")
    slow_valve = dataclasses.replace(p, valve=dataclasses.replace(p.valve, natural_frequency=0.5 * oil))
    hz, what = check_capacity(slow_valve, ref, controllers={}, search_g_level=False,
                              search_amplitude=False).capacity.tracking_limit()
    assert hz == pytest.approx(0.5 * oil) and what == "the valve's natural frequency (no controller checked)"


def test_bandwidth_per_controller_and_max_g_level(default):
    acc = ramped_sine(0.002, 2.0, cycles=8, ramp_cycles=2)
    ref = reference(acc, 10.0)
    table1 = lambda g: prepare_reference(ref.processed, g_level=g, amplitude_scale=ref.amplitude_scale,  # noqa: E731
                                         sample_time_s=ref.dt_s)
    rep = check_capacity(default, ref, controllers={"gpc-rst": fast_gpc_rst}, reference_at=table1)
    bw = rep.capacity.closed_loop_bandwidth_hz["gpc-rst"]
    assert 5.0 < bw < 100.0
    assert rep.utilisation["bandwidth"] == pytest.approx(rep.demand.band_hz / bw)
    # Table 1 at N: the 2 Hz sine becomes 2N Hz, 2/N mm: the band outgrows the bandwidth at about bw / 2 Hz.
    assert rep.max_g_level is not None and rep.max_g_level <= bw / 2.0 * 1.1


def test_the_largest_g_level_is_that_of_the_same_check(default):
    # The 2 Hz sine played as it is (time and length scales 1) fits at 10 g; Table 1's search found a largest
    # g-level below it (the sine at 2N Hz), beside "10 g fits". The search plays it by its own scaling rule.
    acc = ramped_sine(0.002, 2.0, cycles=8, ramp_cycles=2)
    rep = check_capacity(default, reference(acc, 10.0), controllers={"gpc-rst": fast_gpc_rst}, search_amplitude=False)
    assert rep.feasible and rep.max_g_level >= rep.g_level
    at = check_capacity(default, reference(acc, rep.max_g_level), controllers={"gpc-rst": fast_gpc_rst},
                        search_g_level=False, search_amplitude=False)
    assert at.feasible  # the answer fits by the very check
    if rep.max_g_level < G_LEVEL_MAX:  # and a g-level 2 % above it does not (the bisection's 1 %)
        above = check_capacity(default, reference(acc, 1.02 * rep.max_g_level), controllers={"gpc-rst": fast_gpc_rst},
                               search_g_level=False, search_amplitude=False)
        assert not above.feasible
    assert "largest g-level " in "\n".join(rep.verdict_lines())


def test_sine_envelope_follows_stroke_velocity_and_force(default):
    p = default.at_g(10.0)
    f = np.array([0.2, 100.0])
    envelope = sine_capacity_m_s2(p, f)
    assert envelope[0] == pytest.approx(p.actuator.stroke / 2 * (2 * math.pi * 0.2) ** 2, rel=1e-3)  # stroke
    dp = p.supply.supply_pressure - p.supply.tank_pressure
    force_bound = (p.actuator.piston_area * dp - p.moving_mass * 10 * STANDARD_GRAVITY) / p.moving_mass
    assert envelope[1] < force_bound


def test_equivalent_sine_of_a_sine_is_its_amplitude():
    f0, amp = 10.0, 3.0
    t = DT * np.arange(int(20 / f0 / DT))
    fc, peaks = equivalent_sine_m_s2(amp * np.sin(2 * math.pi * f0 * t), DT)
    k = int(np.argmax(peaks))
    assert fc[k] == pytest.approx(f0, rel=0.13) and peaks[k] == pytest.approx(amp, rel=0.02)


def test_bad_inputs_give_one_line_errors(default):
    with pytest.raises(ShaketableError, match="g_level") as exc:
        default.at_g(-1.0)
    assert "\n" not in str(exc.value)
    with pytest.raises(ShaketableError, match="no signal"):  # refused as a record, before any capacity
        check_capacity(default, reference(np.zeros(100), 10.0), controllers={}, search_g_level=False)


def test_the_searches_can_be_left_out_without_changing_the_verdict(default):
    p = default.at_g(10.0)
    ref = reference(0.004 * np.sin(2 * np.pi * 2.0 * np.arange(0, 2.0, 0.005)), 10.0)
    full = check_capacity(p, ref, controllers={}, search_g_level=False)
    quick = check_capacity(p, ref, controllers={}, search_g_level=False, search_amplitude=False)
    assert quick.max_amplitude_scale is None and full.max_amplitude_scale > 0
    assert (quick.binding, quick.feasible, quick.utilisation) == (full.binding, full.feasible, full.utilisation)


def test_the_g_level_search_reports_each_g_level_it_checks(monkeypatch):
    """Issue 27: ``progress(g)`` before each check (the command line's progress bar), the known ones not again."""
    from shaketable import capacity

    monkeypatch.setattr(capacity, "_amplitude_fits", lambda params, reference_at, g, model: g <= 13.0)  # the search
    monkeypatch.setattr(capacity, "_fits_at", lambda params, reference_at, g, *rest: g <= 13.0)  # alone
    tried: list[float] = []
    g_max = capacity.max_g_level(None, None, known={10.0: True}, progress=tried.append)
    assert 13.0 * 0.99 <= g_max <= 13.0
    assert tried[:7] == [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0] and 10.0 not in tried
    assert all(10.0 < g < 16.0 for g in tried[8:]) and len(tried) == len(set(tried))


@pytest.mark.parametrize("amplitude_g, bandwidth_g", [(13.0, 40.0), (13.0, 9.0), (13.0, 13.0), (0.5, 40.0)])
def test_the_g_level_search_designs_once_where_the_amplitude_binds(monkeypatch, amplitude_g, bandwidth_g):
    """Issue 27: the largest g-level is searched by the amplitude limits (no design), the controllers designed at
    its answer only; where the bandwidth binds, the search by the whole check, each g-level designed once. The
    answer is the one of designing at every step (the search before), for a monotone feasibility."""
    from shaketable import capacity

    designed: list[float] = []
    monkeypatch.setattr(capacity, "_amplitude_fits", lambda params, reference_at, g, model: g <= amplitude_g)
    monkeypatch.setattr(capacity, "_fits_at",
                        lambda params, reference_at, g, *rest: designed.append(g) or g <= min(amplitude_g, bandwidth_g))
    known = {10.0: 10.0 <= min(amplitude_g, bandwidth_g)}
    g_max = capacity.max_g_level(None, None, known=known)
    every_step = capacity._grid_search(lambda g: known.get(g, g <= min(amplitude_g, bandwidth_g)), G_LEVEL_MAX,
                                       known, 0.01)
    assert g_max == every_step
    assert len(designed) == len(set(designed))
    if bandwidth_g >= amplitude_g:  # the amplitude binds: one g-level designed, none when nothing fits
        assert len(designed) == (1 if amplitude_g >= 1.0 else 0)
    else:  # the bandwidth binds: the whole check's bisection, still no g-level above the amplitude's answer designed
        assert all(g <= amplitude_g for g in designed) and len(designed) <= 10


@pytest.mark.parametrize("model", ["rigid", "laminar"])
def test_the_amplitude_search_reuses_the_affine_force_with_the_direct_searchs_answer(model, monkeypatch):
    """Issue 27: the force of the registered models is affine in the amplitude, so the bisection computes it three
    times, not at every step; its answer is the one of computing it at every step (to the search's own 1e-4)."""
    from shaketable import capacity

    ref = reference(ramped_sine(2e-3, 30.0), 40.0)
    calls = []
    force = capacity._force
    monkeypatch.setattr(capacity, "_force", lambda *args: calls.append(1) or force(*args))
    fast = check_capacity(default_parameters(), ref, controllers={}, search_g_level=False, model=model)
    reused = len(calls)
    monkeypatch.setattr(capacity, "AFFINE_RTOL", -1.0)  # no force is ever close enough: computed at every step
    direct = check_capacity(default_parameters(), ref, controllers={}, search_g_level=False, model=model)
    assert 0.0 < fast.max_amplitude_scale == pytest.approx(direct.max_amplitude_scale, rel=1e-4)
    assert len(calls) - reused > reused + 10  # the direct search computed it at every step


def test_the_amplitude_search_takes_the_verdicts_force_of_the_motion(monkeypatch):
    """Issue 27: the check's verdict has computed the force the motion takes; the amplitude search computes only
    those at 0 and at the bracket's top (3 forces in all, not 4), with the answer of computing it again."""
    from shaketable import capacity

    p, ref = default_parameters().at_g(40.0), reference(ramped_sine(2e-3, 30.0), 40.0)
    calls = []
    force = capacity._force
    monkeypatch.setattr(capacity, "_force", lambda *args: calls.append(1) or force(*args))
    report = check_capacity(p, ref, controllers={}, search_g_level=False, model="laminar")
    assert len(calls) == 3
    again = capacity.max_amplitude_scale(p, report.capacity, ref)  # the motion's force computed again
    assert len(calls) == 6 and report.max_amplitude_scale == again


def test_the_laminar_forces_of_one_check_design_the_plates_filters_once(monkeypatch):
    """Issue 27: designing the Tustin filters of the plates' modes took as long as filtering with them, and a check
    takes the force of three motions of one machine: the filters are designed once, each force the one of filters
    designed afresh."""
    import scipy.signal

    from shaketable import capacity
    from shaketable.plants import laminar

    p, ref = default_parameters().at_g(40.0), reference(ramped_sine(2e-3, 30.0), 40.0)
    laminar._chain_filters.cache_clear()
    designed = []
    bilinear = scipy.signal.bilinear
    monkeypatch.setattr(scipy.signal, "bilinear", lambda *a, **k: designed.append(1) or bilinear(*a, **k))
    check_capacity(p, ref, controllers={}, search_g_level=False, model="laminar")
    modes = int(build_plant(p, "laminar").coeffs[laminar.C_NB]) - 1  # the chain of the bodies above the table
    assert len(designed) == 2 * modes  # a displacement and a velocity response a mode, for the three forces
    kept = capacity._force(p, ref, "laminar")
    laminar._chain_filters.cache_clear()
    assert np.array_equal(kept, capacity._force(p, ref, "laminar")) and len(designed) == 4 * modes


def test_warming_compiles_the_loops_every_check_uses(default):
    """Issue 27: the study's warm-ups compile the check's two loops and the laminar box's inverse dynamics once
    (:func:`shaketable.capacity.warm_kernels`, :mod:`shaketable.study.paper`); a real check with friction, of either
    model, then compiles nothing more (each of the study's workers compiled both loops, 0.6 s each, before its first
    verdict)."""
    from shaketable._jit import INTERPRETED
    from shaketable.capacity import _play, _spool_opening, warm_kernels
    from shaketable.plants.laminar import _chain_response

    if INTERPRETED:
        pytest.skip("the kernels run interpreted: nothing is compiled")
    warm_kernels(["laminar", "rigid"])
    p = default_parameters().at_g(10)
    compiled = {k: set(k.signatures) for k in (_spool_opening, _play, _chain_response)}
    assert all(compiled.values())
    for model in ("rigid", "laminar"):
        check_capacity(p, reference(offset_sine(1e-3, 20.0, 6), 10), controllers={}, search_g_level=False,
                       model=model)
    assert {k: set(k.signatures) for k in compiled} == compiled
