"""Nonlinear plant models (shaketable.plant): analytic steady states, resonance, limits, invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from shaketable.errors import ParameterError, SimulationError
from shaketable.plants import build_plant
from shaketable.plants.base import C_CV, C_M1
from shaketable.plants.ode import default_atol, integrate_constant_input

G = 9.80665


def s_ref(d, d_t):
    return d / (d * d + d_t * d_t) ** 0.25


def orifice(p, x_v, p_l):
    """Load flow of the resolved eq. 3, written from the parameters (independent of the package)."""
    v, s = p.valve, p.supply
    k_v = v.rated_flow / s_ref(v.rated_pressure_drop, v.laminar_transition_pressure)
    x_e = min(max(x_v, -v.spool_limit), v.spool_limit)
    d = s.supply_pressure - s.tank_pressure - math.copysign(1.0, x_v) * p_l
    return k_v * x_e * s_ref(d, v.laminar_transition_pressure)


def body_masses(p):
    box = p.laminar_box
    return np.array([p.table.table_mass + box.layer_mass] + [box.layer_mass] * (box.n_plates - 1))


def positions(model, x):
    """Positions and velocities of the bodies of a laminar-model state (body 1 first)."""
    n = model.params.laminar_box.n_plates
    return np.r_[x[0], x[5::2]][:n], np.r_[x[1], x[6::2]][:n]


def zero_crossings(t, v):
    k = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    return t[k] - v[k] * (t[k + 1] - t[k]) / (v[k + 1] - v[k])


# --- structure -----------------------------------------------------------------------------------

def test_state_layout(default):
    rigid, lam = build_plant(default, "rigid"), build_plant(default, "laminar")
    n = default.laminar_box.n_plates
    assert rigid.n_states == 5 and rigid.state_names == ("y", "y_dot", "p_L", "x_v", "x_v_dot")
    assert lam.n_states == 2 * n + 3
    assert lam.state_names[:5] == rigid.state_names
    assert lam.state_names[5:9] == ("y_2", "y_dot_2", "y_3", "y_dot_3")
    assert lam.state_names[-1] == f"y_dot_{n}"
    assert default_atol(lam).shape == (lam.n_states,)
    assert np.all(default_atol(lam) > 0)
    with pytest.raises(ParameterError, match="plant model"):
        build_plant(default, "flexible")


def test_inputs_carry_the_centrifugal_acceleration(default):
    m = build_plant(default.at_g(25))
    assert m.u2 == pytest.approx(25 * G)
    assert list(m.inputs(0.01)) == pytest.approx([0.01, 25 * G])


def test_rhs_is_finite_for_extreme_states(default):
    for kind in ("rigid", "laminar"):
        m = build_plant(default.at_g(40), kind)
        for p_l in (-3 * default.supply.supply_pressure, -default.supply.supply_pressure, 0.0,
                    default.supply.supply_pressure, 5 * default.supply.supply_pressure):
            for x_v in (-3.0, -1.0, 0.0, 1e-12, 1.0, 3.0):
                x = np.zeros(m.n_states)
                x[1], x[2], x[3], x[4] = 2.0, p_l, x_v, 0.4
                assert np.all(np.isfinite(m.rhs(0.0, x, m.inputs(0.05))))


# --- steady velocity under a constant valve opening (orifice formula) ---------------------------

@pytest.mark.parametrize("opening, c_v, leak", [(1.0, 15000.0, 0.0), (0.4, 15000.0, 0.0), (-0.7, 15000.0, 0.0),
                                                (0.8, 8000.0, 2e-12), (1.0, 2000.0, 0.0)])
def test_steady_velocity_matches_the_orifice_formula(default, modified, opening, c_v, leak):
    p = modified(default.at_g(0), "actuator", viscous_friction=c_v, leakage_coefficient=leak)
    a = p.actuator.piston_area
    # steady state: C_v v = A p_L (force balance), Q(x_v, p_L) = A v + C_l p_L (continuity)
    balance = lambda v: orifice(p, opening, c_v * v / a) - a * v - leak * c_v * v / a  # noqa: E731
    v_max = 1.5 * abs(orifice(p, opening, 0.0)) / a
    v_ss = brentq(balance, 0.0, v_max, xtol=1e-15) if opening > 0 else brentq(balance, -v_max, 0.0, xtol=1e-15)
    model = build_plant(p, "rigid")
    t_end = 0.3 if c_v > 5000 else 1.6
    sol = integrate_constant_input(model, np.zeros(5), opening * p.valve.rated_current, (0.0, t_end),
                                   t_eval=np.array([t_end]), rtol=1e-10)
    assert sol.y[1, -1] == pytest.approx(v_ss, rel=1e-7)
    assert sol.y[2, -1] == pytest.approx(c_v * v_ss / a, rel=1e-7)
    assert sol.y[3, -1] == pytest.approx(opening, rel=1e-9)
    if c_v == 15000.0 and opening == 1.0:
        # a load pressure well into the nonlinear range of the orifice law
        assert sol.y[2, -1] > 0.5 * (p.supply.supply_pressure - p.supply.tank_pressure)


# --- hydraulic resonance -------------------------------------------------------------------------

@pytest.mark.parametrize("g_level", [0.0, 40.0])
def test_free_response_rings_at_the_hydraulic_natural_frequency(default, modified, g_level):
    p = modified(default.at_g(g_level), "actuator", viscous_friction=0.0)
    a, act = p.actuator.piston_area, p.actuator
    w_h2 = 2 * a**2 * act.bulk_modulus / (act.chamber_volume * p.moving_mass)
    w2 = g_level * G / p.centrifuge.radius  # ω²: negative stiffness of the centrifugal field
    model = build_plant(p, "rigid")
    x0, i0 = model.equilibrium()  # valve closed, p_L holding the centrifugal load
    assert i0 == 0.0 and x0[3] == 0.0
    x0 = x0.copy()
    x0[1] = 0.01  # a 1 cm/s knock
    t = np.linspace(0.0, 0.1, 40001)
    sol = integrate_constant_input(model, x0, i0, (0.0, 0.1), t_eval=t, rtol=1e-11)
    crossings = zero_crossings(t, sol.y[1])
    assert crossings.size >= 10
    f_measured = (crossings.size - 1) / (2 * (crossings[-1] - crossings[0]))
    assert f_measured == pytest.approx(math.sqrt(w_h2 - w2) / (2 * math.pi), rel=2e-6)
    if g_level:
        # the field softens the oil spring: the +ω² of eqs. 7-9, not eq. 6's -ω²
        assert abs(f_measured / (math.sqrt(w_h2 + w2) / (2 * math.pi)) - 1) > 5e-4


# --- equilibrium -------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["rigid", "laminar"])
@pytest.mark.parametrize("g_level", [0.0, 10.0, 40.0])
@pytest.mark.parametrize("axis, y0", [("radial", 0.0), ("radial", 0.02), ("circumferential", 0.0),
                                      ("circumferential", -0.03)])
def test_equilibrium(default, modified, kind, g_level, axis, y0):
    p = modified(modified(default.at_g(g_level), "centrifuge", axis=axis), "actuator", leakage_coefficient=1e-12)
    model = build_plant(p, kind)
    x, i = model.equilibrium(y0)
    u = model.inputs(i)
    u2, radius, area = g_level * G, p.centrifuge.radius, p.actuator.piston_area
    a_ax = 1.0 if axis == "radial" else 0.0
    f = model.rhs(0.0, x, u)
    assert x[0] == y0
    # rhs = 0: velocities and accelerations (scale u2), and dp_L/dt (terms of ~1e8 Pa/s with the leak)
    assert np.abs(np.delete(f, 2)).max() <= 1e-10 * (u2 + 1.0)
    assert abs(f[2]) <= 1e-3
    # at rest the spool sits where its current holds it and passes just the leakage
    # (the opening is normalised: 1 is the rated opening, the scale a zero opening is compared with; a spool
    # that is closed to round-off is ~1e-44 and differs from machine to machine)
    assert x[4] == 0.0 and x[3] == pytest.approx(i / p.valve.rated_current, rel=1e-12, abs=1e-12)
    # the leakage flow, compared at the scale of the valve's rated flow where it is zero
    assert orifice(p, x[3], x[2]) == pytest.approx(1e-12 * x[2], rel=1e-9, abs=1e-12 * p.valve.rated_flow)
    if kind == "rigid":
        assert x[2] == pytest.approx(-p.moving_mass * u2 * (a_ax + y0 / radius) / area, rel=1e-12, abs=1e-6)
    else:
        ys, vs = positions(model, x)
        m = body_masses(p)
        assert np.all(vs == 0.0)
        load = m * u2 * (a_ax + ys / radius)  # centrifugal force on each body
        assert area * x[2] == pytest.approx(-load.sum(), rel=1e-10, abs=1e-6)
        # the sand layer above body j carries the centrifugal load of everything above it
        k = p.laminar_box.shear_stiffness
        above = np.cumsum(load[::-1])[::-1][1:]
        assert k * np.diff(ys) == pytest.approx(above, rel=1e-8, abs=1e-9)
        if axis == "radial" and g_level:
            # the plates' static shear hardly moves them in the field: p_L ≈ -M u2 (1 + y0/R) / A
            assert x[2] == pytest.approx(-p.moving_mass * u2 * (1 + y0 / radius) / area, rel=1e-4)
    if axis == "circumferential" and y0 == 0.0:
        assert x[2] == 0.0 and i == 0.0


@pytest.mark.parametrize("kind", ["rigid", "laminar"])
def test_no_rest_state_beyond_the_stall_force(default, kind):
    # 46 g: 20.3 kN of centrifugal load against the 20.38 kN stall force; 47 g is beyond it.
    # The closed spool's flow does not depend on p_L, so Newton alone would "converge" there.
    x, _ = build_plant(default.at_g(46), kind).equilibrium()
    assert abs(x[2]) < default.supply.supply_pressure - default.supply.tank_pressure
    with pytest.raises(SimulationError, match="stall force"):
        build_plant(default.at_g(47), kind).equilibrium()


# --- the laminar box -----------------------------------------------------------------------------

def test_internal_forces_of_the_box_cancel(default):
    p = default.at_g(20)
    model = build_plant(p, "laminar", friction=False)
    rng = np.random.default_rng(7)
    m = body_masses(p)
    u2, a_ax = 20 * G, 1.0
    for _ in range(5):
        x = rng.normal(size=model.n_states) * 1e-3
        x[2], x[3] = rng.uniform(-1e7, 1e7), rng.uniform(-1, 1)
        f = model.rhs(0.0, x, model.inputs(0.0))
        ys, vs = positions(model, x)
        acc = np.r_[f[1], f[6::2]]
        # momentum: springs and dashpots between plates are internal forces
        external = (p.actuator.piston_area * x[2] - p.actuator.viscous_friction * vs[0]
                    + np.sum(m * u2 * (a_ax + ys / p.centrifuge.radius)))
        assert np.sum(m * acc) == pytest.approx(external, rel=1e-9, abs=1e-9 * np.sum(np.abs(m * acc)))
        assert np.r_[f[0], f[5::2]] == pytest.approx(vs)


def test_the_inverse_dynamics_chain_is_scipys_filtering_of_each_mode(default):
    """The plates' response in the laminar box's inverse dynamics (compiled, all modes in one loop, issue 27) is what
    ``scipy.signal.lfilter`` gives filtering each mode of the chain (its Laplacian diagonalised here, each mode's
    displacement and velocity responses discretised by Tustin) from its steady state, summed over the modes: to 1e-9
    of the force's swing, on a motion with noise at three g-levels, and a motion of one sample."""
    from scipy import signal

    from shaketable.plants.base import C_AXIS, C_INV_R
    from shaketable.plants.laminar import C_CS, C_K, C_MP, C_NB

    rng = np.random.default_rng(3)
    dt = 2e-4
    for g, n in ((1, 20_000), (10, 20_000), (40, 1)):
        model = build_plant(default.at_g(g), "laminar", friction=False)
        c = model.coeffs
        t = np.arange(n) * dt
        y = 0.02 * np.sin(2 * np.pi * 3 * t) * np.exp(-((t - 2) / 1) ** 2) + 1e-5 * rng.standard_normal(n)
        v, a = np.gradient(y, dt) if n > 1 else np.zeros(1), np.zeros(n)
        force = model.actuator_force(y, v, a, dt)
        field, w2 = c[C_AXIS] * model.u2, c[C_INV_R] * model.u2
        k, cs, mp, bodies = c[C_K], c[C_CS], c[C_MP], int(c[C_NB])
        # the bodies above the table, held at it: their chain's Laplacian (the top one has a neighbour below only)
        lam, vec = np.linalg.eigh(2 * np.eye(bodies - 1) - np.eye(bodies - 1, k=1) - np.eye(bodies - 1, k=-1)
                                  - np.diag(np.r_[np.zeros(bodies - 2), 1.0]))
        y2, v2 = np.zeros(n), np.zeros(n)
        for j in range(bodies - 1):
            den = [1.0, cs * lam[j] / mp, k * lam[j] / mp - w2]
            u = vec[0, j] * (k * y + cs * v) / mp + field * vec[:, j].sum()
            for num, out in (([1.0], y2), ([1.0, 0.0], v2)):
                b, a_ = signal.bilinear(num, den, fs=1 / dt)
                out += vec[0, j] * signal.lfilter(b, a_, u, zi=signal.lfilter_zi(b, a_) * u[0])[0]
        expected = c[C_M1] * (a - field - w2 * y) + c[C_CV] * v - k * (y2 - y) - cs * (v2 - v)
        scale = max(np.ptp(expected), abs(expected[0]))
        assert np.max(np.abs(force - expected)) <= 1e-9 * scale, g


def test_box_moving_as_one_body_is_the_rigid_model(default):
    # with every plate at the table's position and velocity, body 1 carries the rigid model's
    # forces on its own mass and the others only the field
    p = default.at_g(10)
    lam, rigid = build_plant(p, "laminar", friction=False), build_plant(p, "rigid", friction=False)
    xr = np.array([0.01, 0.3, 2e6, 0.2, 1.5])
    xl = np.r_[xr, np.tile([0.01, 0.3], p.laminar_box.n_plates - 1)]
    fr, fl = rigid.rhs(0.0, xr, rigid.inputs(0.01)), lam.rhs(0.0, xl, lam.inputs(0.01))
    assert fl[[0, 2, 3, 4]] == pytest.approx(fr[[0, 2, 3, 4]], rel=1e-14)
    field = 10 * G * (1 + 0.01 / p.centrifuge.radius)
    m1 = body_masses(p)[0]
    assert fl[1] == pytest.approx((p.actuator.piston_area * 2e6 - p.actuator.viscous_friction * 0.3) / m1 + field)
    assert fl[6::2] == pytest.approx(np.full(p.laminar_box.n_plates - 1, field), rel=1e-12)
    # mass-weighted mean acceleration of the box is the rigid acceleration
    m = body_masses(p)
    assert np.sum(m * np.r_[fl[1], fl[6::2]]) / m.sum() == pytest.approx(fr[1], rel=1e-12)


def test_laminar_model_tends_to_the_rigid_model_as_k_grows(default, modified):
    p = default.at_g(0)
    t = np.linspace(0.0, 0.03, 301)
    rigid = build_plant(p, "rigid")
    v_rigid = integrate_constant_input(rigid, np.zeros(5), p.valve.rated_current, (0.0, 0.03), t_eval=t, rtol=1e-8).y[1]
    errors, ks = [], []
    for scale in (1, 2, 4, 8, 16):
        q = modified(p, "laminar_box", shear_wave_velocity=p.laminar_box.shear_wave_velocity * scale)
        model = build_plant(q, "laminar")
        sol = integrate_constant_input(model, np.zeros(model.n_states), q.valve.rated_current, (0.0, 0.03),
                                       t_eval=t, rtol=1e-8)
        errors.append(np.max(np.abs(sol.y[1] - v_rigid)))
        ks.append(q.laminar_box.shear_stiffness)
    assert all(b < a for a, b in zip(errors, errors[1:]))
    # the difference is a first-order effect of the compliance 1/k
    for (e1, k1), (e2, k2) in zip(zip(errors, ks), zip(errors[1:], ks[1:])):
        assert 0.7 < (e1 / e2) / (k2 / k1) < 1.3
    assert errors[-1] < 1e-3 * np.max(np.abs(v_rigid))


def test_paper_fig2_claim_rigid_and_laminar_responses_are_close(default):
    # "the response time and the DC value of the model are very similar"
    p = default.at_g(0)
    t = np.linspace(0.0, 0.06, 601)
    v = {}
    for kind in ("rigid", "laminar"):
        m = build_plant(p, kind)
        v[kind] = integrate_constant_input(m, np.zeros(m.n_states), p.valve.rated_current, (0.0, 0.06),
                                           t_eval=t, rtol=1e-7).y[1]
    assert v["laminar"][-1] == pytest.approx(v["rigid"][-1], rel=0.02)
    assert t[np.argmax(v["laminar"])] == pytest.approx(t[np.argmax(v["rigid"])], rel=0.1)


# --- spool friction in the ODE right-hand side ---------------------------------------------------

def test_friction_grows_with_the_g_level_and_opposes_the_spool(default):
    x = np.array([0.0, 0.1, 1e6, 0.3, 0.0])
    for g_level in (0.0, 10.0, 40.0):
        p = default.at_g(g_level)
        on, off = build_plant(p, "rigid", friction=True), build_plant(p, "rigid", friction=False)
        wn = 2 * math.pi * p.valve.natural_frequency
        beta = 0.0005 * g_level * G  # eq. 2, normalised spool units
        for v in (-0.2, -1e-3, 2e-4, 0.05):
            x[4] = v
            u = on.inputs(0.02)
            diff = on.rhs(0.0, x, u)[4] - off.rhs(0.0, x, u)[4]
            expected = -beta * wn**2 * (1 + 0.05 * math.exp(-200 * abs(v))) * math.tanh(v / 1e-3)
            assert diff == pytest.approx(expected, rel=1e-12, abs=1e-12)
            assert np.all(on.rhs(0.0, x, u)[:4] == off.rhs(0.0, x, u)[:4])


@pytest.mark.parametrize("kind", ["rigid", "laminar"])
@pytest.mark.parametrize("v", [-0.02, 4e-4, 0.003])
def test_jacobian_with_regularised_friction_vs_finite_difference(default, kind, v):
    model = build_plant(default.at_g(30), kind)
    rng = np.random.default_rng(3)
    x = rng.normal(size=model.n_states) * 1e-4
    x[1], x[2], x[3], x[4] = 0.2, -6e6, 0.35, v
    u = model.inputs(0.014)
    jac, jac_u = model.jacobian(x, u)
    # the friction terms: spool-velocity slope and the growth of β with u2
    assert abs(jac[4, 4] + 2 * default.valve.damping_ratio * 2 * math.pi * default.valve.natural_frequency) > 1.0
    assert jac_u[4, 1] != 0.0
    row_scale = np.abs(np.hstack([jac, jac_u])).max(axis=1)
    scale = np.array([1e-2, 1.0, 1e6, 1.0, 1.0] + [1e-2, 1.0] * ((model.n_states - 5) // 2))
    for k in range(model.n_states):
        # steps small against the friction's velocity scales (v_reg = 1e-3, v_s = 5e-3)
        h = (1e-8 if k == 4 else 1e-5) * scale[k]
        e = np.zeros(model.n_states)
        e[k] = h
        fd = (model.rhs(0, x + e, u) - model.rhs(0, x - e, u)) / (2 * h)
        assert np.all(np.abs(jac[:, k] - fd) <= 1e-6 * row_scale), k
    for k, h in ((0, 1e-7), (1, 1e-2)):
        e = np.zeros(2)
        e[k] = h
        fd = (model.rhs(0, x, u + e) - model.rhs(0, x, u - e)) / (2 * h)
        assert np.all(np.abs(jac_u[:, k] - fd) <= 1e-6 * row_scale), k


def test_plates_on_a_held_table_have_the_modes_of_a_shear_chain(default):
    """Plates 2..n over a fixed body 1: n-1 masses m on springs k, free top (0 g).

    Closed form: ω_r = 2 √(k/m) sin((2r-1) π / (2 (2N+1))), N = n-1; the stiffness-proportional
    dashpots c = 2 ξ k / ω_1 (ω_1 = 2π V_s / (4H), the continuous column) give ζ_r = ξ ω_r / ω_1.
    """
    p = default.at_g(0)
    box = p.laminar_box
    model = build_plant(p, "laminar")
    jac, _ = model.jacobian(np.zeros(model.n_states), model.inputs(0.0), v_reg=None)
    plates = np.arange(5, model.n_states)
    lam = np.linalg.eigvals(jac[np.ix_(plates, plates)])
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    n_chain = box.n_plates - 1
    r = np.arange(1, n_chain + 1)
    omega = 2 * np.sqrt(box.shear_stiffness / box.layer_mass) * np.sin((2 * r - 1) * np.pi / (2 * (2 * n_chain + 1)))
    omega_1 = 2 * np.pi * box.shear_wave_velocity / (4 * box.height)
    zeta = box.damping_ratio * omega / omega_1
    assert lam.size == n_chain
    assert np.abs(lam) == pytest.approx(omega, rel=1e-9)  # undamped natural frequencies
    assert -lam.real / np.abs(lam) == pytest.approx(zeta, rel=1e-7)
    # the discrete column's first mode lies close to the continuous one, V_s / (4 H)
    assert omega[0] == pytest.approx(omega_1, rel=0.1)


# --- what runs compiled ----------------------------------------------------------------------------

#: A fresh process builds each model's plant with friction, takes its rest state, its Jacobian with the regularised
#: friction, its substeps and the outputs a run is tared at, and says whether numba was loaded.
PYTHON_LEVEL = ("import sys\nfrom shaketable.params import default_parameters\nfrom shaketable.plants import build_plant\n"
                "from shaketable.simulate import substeps_for\n"
                "for kind in ('rigid', 'laminar'):\n"
                "    plant = build_plant(default_parameters().at_g(10), kind)\n"
                "    x0, i0 = plant.equilibrium()\n"
                "    plant.jacobian(x0, plant.inputs(i0))\n"
                "    plant.outputs(x0, plant.inputs(i0))\n"
                "    substeps_for(plant, 2e-4)\n"
                "print('numba' in sys.modules)\n")


def test_a_plant_s_python_level_calls_compile_nothing():
    """Issue 27: the rest state, a design's linearisation and a run's tare are a few calls each, run as plain Python
    (:func:`shaketable._jit.plain`): a fresh process compiles only its closed loop, not the right-hand sides,
    Jacobians and output maps beside it (1.2-3.4 s of a closed loop's first run: rigid 1.2-1.6 s, laminar 1.5-3.4 s)."""
    import os
    import subprocess
    import sys

    env = os.environ | {"SHAKETABLE_INTERPRETED": "0"}
    run = subprocess.run([sys.executable, "-c", PYTHON_LEVEL], env=env, capture_output=True, text=True, check=True)
    assert run.stdout.split() == ["False"]


@pytest.mark.parametrize("kind", ["rigid", "laminar"])
def test_plain_python_computes_the_compiled_numbers(default, kind):
    """The plain Python of the plant's functions (:meth:`~shaketable.plants.base.PlantModel.jacobian`,
    :meth:`~shaketable.plants.base.PlantModel.outputs`, the rest state's right-hand side) gives the numbers of their
    compiled versions, the closed loop's, bit for bit: numba without fast-math computes as Python does."""
    from shaketable._jit import INTERPRETED, plain
    from shaketable.hydraulics import friction_regularized, friction_regularized_slope
    from shaketable.plants.base import C_FRIC, C_STRIB, C_VS, C_WN2, friction_magnitude_scale

    if INTERPRETED:
        pytest.skip("the kernels run interpreted: nothing is compiled")
    model = build_plant(default.at_g(30), kind)
    d, c = model.definition, model.coeffs
    rng = np.random.default_rng(7)
    for v in (-0.02, 0.0, 4e-4):
        x = rng.normal(size=model.n_states) * 1e-4
        x[1], x[2], x[3], x[4] = 0.2, -6e6 * rng.uniform(), rng.uniform(-1.2, 1.2), v
        u = model.inputs(rng.normal() * 0.01)
        fast, slow = np.empty(model.n_states), np.empty(model.n_states)
        d.rhs(x, u, c, fast)
        plain(d.rhs)(x, u, c, slow)
        assert np.array_equal(fast, slow)
        assert np.array_equal(model.rhs(0.0, x, u), model._rhs(plain(d.rhs), plain(friction_regularized), x, u, 1e-3))
        jac, jac_u = np.zeros((model.n_states, model.n_states)), np.zeros((model.n_states, 2))
        d.jacobian(x, u, c, jac, jac_u)
        f0 = friction_magnitude_scale(u, c)
        jac[4, 4] -= friction_regularized_slope(x[4], f0, c[C_STRIB], c[C_VS], 1e-3)
        jac_u[4, 1] -= c[C_FRIC] * c[C_WN2] * friction_regularized(x[4], 1.0, c[C_STRIB], c[C_VS], 1e-3)
        got, got_u = model.jacobian(x, u)
        assert np.array_equal(jac, got) and np.array_equal(jac_u, got_u)
        y, y_plain = np.empty(5), np.empty(5)
        d.outputs(x, fast, c, y)
        plain(d.outputs)(x, fast, c, y_plain)
        assert np.array_equal(y, y_plain)
