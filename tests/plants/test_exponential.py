"""The laminar box's exponential kernel (plants.exponential): its modes, its coefficients, its loop against references."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from shaketable._jit import jit

from designs_helper import fast_lqg_ltr
from shaketable.params import default_parameters
from shaketable.plants import build_plant, laminar
from shaketable.plants.base import table_outputs
from shaketable._jit import python
from shaketable.plants.exponential import MODE_WIDTH, MODES, _last_stage, _stage, mode_coefficients, mode_sums
from shaketable.plants.kernel import closed_loop_template
from shaketable.simulate import simulate, simulate_ode, substeps_for


def with_plates(params, n):
    return dataclasses.replace(params, laminar_box=dataclasses.replace(params.laminar_box, n_plates=n))


def chirp(ts, duration, amp=2e-3, f0=2.0, f1=40.0):
    t = np.arange(0.0, duration, ts)
    return amp * np.minimum(t / (0.2 * duration), 1.0) ** 2 * np.sin(2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / duration * t**2))


@jit
def _physical_rk4_loop(args):
    closed_loop_template(laminar.rhs, table_outputs, args)


def physical_rk4(plant):
    """The same plant on the generic RK4 kernel in its body coordinates (substeps set by its full Jacobian)."""
    definition = dataclasses.replace(plant.definition, closed_loop=_physical_rk4_loop, exact_part=None, kernel_setup=None)
    return dataclasses.replace(plant, definition=definition)


@pytest.fixture(scope="module")
def params10():
    return default_parameters().at_g(10)


# --- the modes and their coefficients: analytic results ----------------------------------------------------------

@pytest.mark.parametrize("g", [0.0, 10.0])
def test_box_modes_are_the_free_modes_of_the_chain(params10, g):
    """Modal stiffness and damping against scipy.linalg.eigh of (K, M) and (C, M), written from the parameters."""
    p = with_plates(params10.at_g(g), 30)
    box, plant = p.laminar_box, build_plant(p, "laminar")
    n = box.n_plates
    m = np.r_[p.table.table_mass + box.layer_mass, np.full(n - 1, box.layer_mass)]
    lap = np.diag(np.r_[1.0, np.full(n - 2, 2.0), 1.0]) - np.eye(n, k=1) - np.eye(n, k=-1)
    w2 = plant.u2 / p.centrifuge.radius
    k = box.shear_stiffness
    c_s = 2 * box.damping_ratio * k / (2 * np.pi * box.first_mode_frequency)
    stiffness, shapes = scipy.linalg.eigh(k * lap - w2 * np.diag(m), np.diag(m))
    coeffs, _ = laminar.kernel_setup(plant, np.zeros(plant.n_states), 2e-4)
    table = coeffs[-MODE_WIDTH * n:].reshape(n, MODE_WIDTH)
    assert table[:, 2] == pytest.approx(stiffness, rel=1e-9, abs=1e-9 * stiffness.max())
    damping = np.diag(shapes.T @ (c_s * lap) @ shapes)
    assert table[:, 3] == pytest.approx(damping, rel=1e-9, abs=1e-9 * damping.max())
    assert np.abs(table[:, 0]) == pytest.approx(np.abs(shapes[0]), rel=1e-9)  # share of body 1
    # the exactly integrated part of the Jacobian has each mode's roots of λ² + b λ + a
    part = laminar.exact_part(plant)
    bodies = np.flatnonzero(np.any(part != 0.0, axis=1) | np.any(part != 0.0, axis=0))
    lam = np.sort_complex(np.linalg.eigvals(part[np.ix_(bodies, bodies)]))
    roots = np.sort_complex(np.concatenate([np.roots([1.0, b, a]) for a, b in table[:, 2:4]]))
    # compared as λ², on the scale of the largest modal stiffness: at 0 g the rigid-body mode's stiffness is
    # zero to round-off (~1e-17 of the largest), and the roots of λ² + a = 0 are then ±√(round-off), which
    # move by tens of percent from one BLAS kernel to another (1.5e-4 against 2.1e-4 rad/s)
    assert lam**2 == pytest.approx(roots**2, rel=1e-7, abs=1e-9 * np.abs(roots**2).max())


def test_modal_state_holds_the_bodies(params10):
    p = with_plates(params10, 12)
    plant = build_plant(p, "laminar")
    x = np.random.default_rng(1).normal(size=plant.n_states)
    coeffs, z = laminar.kernel_setup(plant, x, 2e-4)
    s, phi, sq = laminar.modes(plant.coeffs)
    bodies = (phi @ np.c_[z[5::2], z[6::2]]) / sq[:, None]
    assert bodies[:, 0] == pytest.approx(np.r_[x[0], x[5::2]], rel=1e-12, abs=1e-12)
    assert bodies[:, 1] == pytest.approx(np.r_[x[1], x[6::2]], rel=1e-12, abs=1e-12)
    assert np.array_equal(z[:5], x[:5])


def phi_functions(z):
    """φ1, φ2, φ3 of an invertible matrix by their recurrence φ_{k+1} = Z⁻¹ (φ_k − I/k!)."""
    i = np.eye(z.shape[0])
    inv = np.linalg.inv(z)
    p1 = inv @ (scipy.linalg.expm(z) - i)
    p2 = inv @ (p1 - i)
    return p1, p2, inv @ (p2 - i / 2)


@pytest.mark.parametrize("a, b", [(4e6, 300.0), (1e6, 2e3), (1e8, 2e4), (-3e3, 0.0), (2e9, 4e6), (0.0, 0.0)])
def test_mode_coefficients_are_exponentials_and_phi_functions(a, b):
    """e^{Lτ} and the φ-weights of Cox & Matthews (eq. 26) against their definitions (underdamped to 2e6 1/s stiff)."""
    h = 2e-4
    got = mode_coefficients(np.array([0.3]), np.array([0.1]), np.array([a]), np.array([b]), h)[0]
    ell = np.array([[0.0, 1.0], [-a, -b]])
    assert got[:4] == pytest.approx([0.3, 0.1, a, b])
    if a == 0.0 and b == 0.0:  # nilpotent: every series ends after two terms
        e2, e, p1h, p1, p2, p3 = (np.eye(2) + ell * h / 2, np.eye(2) + ell * h, np.eye(2) + ell * h / 4,
                                  np.eye(2) + ell * h / 2, np.eye(2) / 2 + ell * h / 6, np.eye(2) / 6 + ell * h / 24)
    else:
        e2, e = scipy.linalg.expm(ell * h / 2), scipy.linalg.expm(ell * h)
        p1h = phi_functions(ell * h / 2)[0]
        p1, p2, p3 = phi_functions(ell * h)
    scale = np.abs(e).max() + 1.0
    assert got[4:8] == pytest.approx(e2.ravel(), abs=1e-10 * scale)
    assert got[10:14] == pytest.approx(e.ravel(), abs=1e-10 * scale)
    tol = 1e-9 * h
    assert got[8:10] == pytest.approx(h / 2 * p1h[:, 1], rel=1e-8, abs=tol)
    assert got[14:16] == pytest.approx(h * (p1 - 3 * p2 + 4 * p3)[:, 1], rel=1e-7, abs=tol)
    assert got[16:18] == pytest.approx(2 * h * (p2 - 2 * p3)[:, 1], rel=1e-7, abs=tol)
    assert got[18:20] == pytest.approx(h * (4 * p3 - p2)[:, 1], rel=1e-7, abs=tol)
    # under a constant force (k1 = k2 = k3 = k4) the weights add up to the exact response h φ1(Lh) e_2
    assert got[14:16] + 2 * got[16:18] + got[18:20] == pytest.approx(h * p1[:, 1], rel=1e-9, abs=tol)
    # the stages' weights of the mode's state towards ẏ_1: φ times the second rows of e^{Lh/2} and e^{Lh}
    assert got[20:22] == pytest.approx(0.3 * e2[1], abs=1e-10 * scale)
    assert got[22:24] == pytest.approx(0.3 * e[1], abs=1e-10 * scale)


def test_stage_velocity_from_the_mode_sums_is_the_stages_own(params10):
    """ẏ_1 of ETDRK4's stages (Cox & Matthews eq. 26) mode by mode, against the kernel's weighted sums."""
    n, h = 20, 2e-4
    plant = build_plant(with_plates(params10, n), "laminar")
    coeffs, _ = laminar.kernel_setup(plant, np.zeros(plant.n_states), h)
    rows = coeffs[-MODE_WIDTH * n:].reshape(n, MODE_WIDTH)
    sums = coeffs[-MODE_WIDTH * n - 4: -MODE_WIDTH * n]
    assert sums == pytest.approx(mode_sums(rows), rel=1e-15)
    rng = np.random.default_rng(1)
    q = rng.normal(size=(n, 2)) * [1e-4, 1e-1]
    f1, f3 = 3e3, -2e3  # forces of the first and third stages, N
    phi, g = rows[:, 0], rows[:, 1]
    e_half, w_half = rows[:, 4:8].reshape(n, 2, 2), rows[:, 8:10]
    second = np.einsum("nij,nj->ni", e_half, q) + w_half * (phi * f1 + g)[:, None]
    last = np.einsum("nij,nj->ni", e_half, second) + w_half * (phi * (2 * f3 - f1) + g)[:, None]
    s1, s0, s3, s2 = mode_sums(rows)
    by_sums = np.sum(rows[:, 20] * q[:, 0] + rows[:, 21] * q[:, 1]) + s1 * f1 + s0
    assert by_sums == pytest.approx(np.sum(phi * second[:, 1]), rel=1e-12)
    by_sums = np.sum(rows[:, 22] * q[:, 0] + rows[:, 23] * q[:, 1]) + s3 * f1 + s2 + s1 * (2 * f3 - f1) + s0
    assert by_sums == pytest.approx(np.sum(phi * last[:, 1]), rel=1e-9)
    # and the kernel's own stages on that state
    x = np.concatenate([rng.normal(size=MODES), q.ravel()])
    k1, k3 = rng.normal(size=x.size), rng.normal(size=x.size)
    k1[1], k3[1] = f1, f3
    out = np.zeros(x.size)
    python(_stage)(x, k1, coeffs, h, out)
    assert out[1] == pytest.approx(np.sum(phi * second[:, 1]), rel=1e-12)
    assert out[2:5] == pytest.approx(x[2:5] + h / 2 * k1[2:5], rel=1e-15)
    python(_last_stage)(x, k1, k3, coeffs, h, out)
    assert out[1] == pytest.approx(np.sum(phi * last[:, 1]), rel=1e-9)
    assert out[2:5] == pytest.approx(x[2:5] + h / 2 * (2 * k3[2:5]), rel=1e-12)


# --- the loop --------------------------------------------------------------------------------------------------

def test_substeps_do_not_grow_with_the_plates(params10):
    """Chosen by the explicit part and the modes coupled to it (up to about 1.3 kHz, whatever the plates): the
    dashpots' fastest mode (about n²) no longer sets the step; the rigid model keeps one substep."""
    ts = 2e-4
    counts = {n: substeps_for(build_plant(with_plates(params10, n), "laminar"), ts) for n in (10, 20, 100)}
    assert set(counts.values()) <= {4, 5}
    assert substeps_for(build_plant(params10, "rigid"), ts) == 1
    assert substeps_for(physical_rk4(build_plant(with_plates(params10, 100), "laminar")), ts) > 20


def test_one_hundred_plates_agree_with_radau(params10):
    """A converged reference: solve_ivp Radau (rtol 1e-8) on the body coordinates, no friction."""
    ctrl = fast_lqg_ltr(params10)
    plant = build_plant(with_plates(params10, 100), "laminar", friction=False)
    r = chirp(ctrl.Ts_s, 0.03)
    fast = simulate(plant, ctrl, r)
    ref = simulate_ode(plant, ctrl, r, method="Radau", rtol=1e-8)
    assert fast.info["substeps"] == 5
    peak = np.max(np.abs(ref.displacement_m))
    assert np.max(np.abs(fast.displacement_m - ref.displacement_m)) < 1e-4 * peak
    assert np.max(np.abs(fast.acceleration_m_s2 - ref.acceleration_m_s2)) < 1e-3 * np.max(np.abs(ref.acceleration_m_s2))


@pytest.mark.parametrize("plates", [20, 100])
@pytest.mark.parametrize("friction", [False, True])
def test_modal_kernel_agrees_with_rk4_on_the_bodies(params10, plates, friction):
    """The exponential kernel against the generic RK4 kernel on the body coordinates, same friction step."""
    ctrl = fast_lqg_ltr(params10)
    plant = build_plant(with_plates(params10, plates), "laminar", friction=friction)
    r = chirp(ctrl.Ts_s, 0.1)
    fast = simulate(plant, ctrl, r)
    ref = simulate(physical_rk4(plant), ctrl, r)
    peak = np.max(np.abs(ref.displacement_m))
    tol = 1e-3 if friction else 1e-4  # stick-slip events converge at first order in the step (measured 2.4e-4, 8e-6)
    assert np.max(np.abs(fast.displacement_m - ref.displacement_m)) < tol * peak
    assert np.max(np.abs(fast.spool - ref.spool)) < 10 * tol * np.max(np.abs(ref.spool))
