"""LQG-LTR design (eqs. 11-14): Riccati gains, q tuning, LTR, discretisation, closed loop, figures."""

from __future__ import annotations

import csv
import dataclasses
import json

import control
import numpy as np
import pytest
import scipy.linalg

from shaketable.controllers import DiscreteController, LqgLtrSettings, analyze, closed_loop, design_lqg_ltr
from shaketable.figures.lqg_ltr import figure3, figure4
from shaketable.controllers.lqg_ltr import continuous_design
from shaketable.errors import DesignError, SettingsError
from shaketable.linearize import linearize

G_LEVELS = (1.0, 10.0, 20.0, 40.0)


@pytest.fixture(scope="module")
def designs(default):
    return {g: design_lqg_ltr(default.at_g(g)) for g in G_LEVELS}


def _paper_model(params, placement="input", eps=1e-3, g6=1.0):
    """Eq. 11-12 built here from the lead's linearisation, independently of the package."""
    lin = linearize(params, "rigid")
    ap, bp, cp = lin.A, lin.B[:, [0]], lin.C
    aa = np.zeros((6, 6))
    aa[:5, :5] = ap
    aa[5, 5] = -eps
    if placement == "input":
        aa[:5, [5]] = bp
    else:
        aa[[5], :5] = -cp
    return aa, np.vstack([bp, [[0.0]]]), np.hstack([cp, [[0.0]]]), np.vstack([cp.T, [[g6]]])


def _balanced(aa):
    """A different diagonal scaling than the package's: scipy's matrix balancing of A_a."""
    _, (scale, _) = scipy.linalg.matrix_balance(aa, permute=False, separate=True)
    return scale


@pytest.mark.parametrize("g", [1.0, 40.0])
@pytest.mark.parametrize("placement", ["input", "paper"])
def test_gains_equal_independent_riccati_solutions(default, g, placement):
    params = default.at_g(g)
    d = continuous_design(params, LqgLtrSettings(integrator=placement))
    aa, ba, ca, gg = _paper_model(params, placement)
    np.testing.assert_allclose(d.Aa, aa, rtol=1e-12, atol=0)
    np.testing.assert_allclose(d.G, gg, rtol=0, atol=0)
    t = _balanced(aa)
    ti = 1.0 / t
    a_s, c_s, g_s = ti[:, None] * aa * t[None, :], ca * t[None, :], ti[:, None] * gg
    # Kalman filter through python-control, with G passed explicitly (lqe(sys, ...) would take G = B).
    l_s, _, _ = control.lqe(a_s, g_s, c_s, np.array([[d.q]]), np.array([[1.0]]))
    kf_scaled, ref_scaled = d.Kf / d.scale[:, None], t[:, None] * l_s / d.scale[:, None]
    np.testing.assert_allclose(kf_scaled, ref_scaled, rtol=1e-5, atol=1e-9 * np.max(np.abs(ref_scaled)))
    # LQ through python-control on the plant block (Q = Cp' Cp, R = rho), independently balanced.
    tp = _balanced(aa[:5, :5])
    ap_s, bp_s, cp_s = aa[:5, :5] * tp[None, :] / tp[:, None], ba[:5] / tp[:, None], ca[:, :5] * tp[None, :]
    kp_s, _, _ = control.lqr(ap_s, bp_s, cp_s.T @ cp_s, np.array([[d.settings.rho]]))
    # (python-control's Schur solution is accurate to ~1e-6 here; the package refines its own.)
    np.testing.assert_allclose(d.Kc[0, :5], kp_s[0] / tp, rtol=1e-5)
    # The integrator entry, from the full 6-state CARE solved by python-control in the package's
    # scaling (any scaling that keeps x6 O(1) will do): 0 for the printed eq. 11 (x6 is unobservable
    # in Q), ~1 for the input integrator (it cancels a current offset).
    t6 = d.scale
    a6, b6, c6 = aa * t6[None, :] / t6[:, None], ba / t6[:, None], ca * t6[None, :]
    k6, _, _ = control.lqr(a6, b6, c6.T @ c6, np.array([[d.settings.rho]]))
    k6 = k6[0] / t6
    assert abs(d.Kc[0, 5] - k6[5]) < 1e-4  # the 6-state CARE is ill-conditioned (eigenvalues ±eps)
    if placement == "paper":
        assert d.Kc[0, 5] == 0.0 and abs(k6[5]) < 1e-6
    else:
        assert k6[5] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("g", [1.0, 40.0])
def test_riccati_residuals_small_in_scaled_units(default, g):
    """Both solutions, mapped back to SI, satisfy their Riccati equations (eqs. 13-14) to ~1e-12."""
    from shaketable.controllers.lqg_ltr import kalman_gain

    d = continuous_design(default.at_g(g), LqgLtrSettings())
    kf, p = kalman_gain(d.Aa, d.G, d.Ca, d.q, d.scale, d.plant.output_scale)
    np.testing.assert_allclose(kf, d.Kf, rtol=1e-12)
    ti = 1.0 / d.scale

    def relative(terms, left, right):
        scaled = [left[:, None] * m * right[None, :] for m in terms]
        return np.linalg.norm(sum(scaled)) / max(np.linalg.norm(m) for m in scaled)

    filt = [d.Aa @ p, p @ d.Aa.T, -p @ d.Ca.T @ d.Ca @ p, d.q * d.G @ d.G.T]
    assert relative(filt, ti, ti) < 1e-11
    # LQ on the plant block: X from K = B'X/rho is not returned, so check the closed-loop
    # identity of the LQ optimum instead: with K = Kc[:5], X solves the Lyapunov equation
    # (A - BK)'X + X(A - BK) + C'C + rho K'K = 0 and K = B'X/rho must hold.
    a, b, c, k = d.Aa[:5, :5], d.Ba[:5], d.Ca[:, :5], d.Kc[:, :5]
    t5 = d.scale[:5]
    a_s, b_s, c_s, k_s = a * t5[None, :] / t5[:, None], b / t5[:, None], c * t5[None, :], k * t5[None, :]
    x = scipy.linalg.solve_continuous_lyapunov((a_s - b_s @ k_s).T, -(c_s.T @ c_s + d.settings.rho * k_s.T @ k_s))
    np.testing.assert_allclose(b_s.T @ x / d.settings.rho, k_s, rtol=1e-9)


@pytest.mark.parametrize("target_hz", [16.0, 30.0])
def test_q_tuned_to_target_bandwidth(default, target_hz):
    d = continuous_design(default, LqgLtrSettings(target_bandwidth_hz=target_hz))
    tf = control.ss(d.Aa - d.Kf @ d.Ca, d.Kf, d.Ca, 0.0)
    w = np.linspace(0.5, 1.5, 4001) * 2 * np.pi * target_hz
    mag = np.abs(np.asarray(tf(1j * w)).ravel())
    dc = abs(complex(np.asarray(tf(1e-4j)).ravel()[0]))
    crossing = w[np.argmax(mag < dc / np.sqrt(2))] / (2 * np.pi)
    assert crossing == pytest.approx(target_hz, rel=1e-3)


def test_loop_transfer_recovery_converges_across_target_band(default):
    """As rho -> 0, G K approaches G Kf over the target band (0.1 ... 1 x target)."""
    s = LqgLtrSettings()
    w = 2 * np.pi * s.target_bandwidth_hz * np.logspace(-1, 0, 50)
    errors = []
    for rho in (1e-6, 1e-8, 1e-10, 1e-12):
        d = continuous_design(default, dataclasses.replace(s, rho=rho))
        kf_loop = np.asarray(d.kalman_loop()(1j * w)).ravel()
        lqg = np.asarray(d.loop()(1j * w)).ravel()
        errors.append(np.max(np.abs(lqg - kf_loop) / np.abs(kf_loop)))
    # Relative degree 5: the LQ poles grow as rho^(-1/10), so each factor 100 in rho gains ~0.65.
    assert all(b < 0.8 * a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.2, errors


def test_integral_action_rejects_current_offset(default):
    """A constant current offset at the valve leaves ~no steady error with the input integrator."""
    errs = {}
    for placement in ("input", "paper"):
        ctrl = design_lqg_ltr(default, LqgLtrSettings(integrator=placement))
        cl = closed_loop(ctrl, default)
        dc = cl.C @ np.linalg.solve(np.eye(cl.nstates) - cl.A, cl.B) + cl.D
        errs[placement] = abs(dc[0, 1])  # metres of displacement per ampere of offset
    assert errs["paper"] > 1e-5  # finite stiffness: 1 mA offset -> > 10 nm ... (~mm/A)
    assert errs["input"] < 1e-3 * errs["paper"]


def test_discretisation_preserves_low_frequency_response(default, designs):
    ctrl = designs[10.0]
    d = continuous_design(default, LqgLtrSettings())
    kc = d.controller()  # y -> u
    kd = control.ss(ctrl.A, ctrl.B[:, [1]], ctrl.C, ctrl.D[:, [1]], ctrl.Ts_s)
    w = 2 * np.pi * np.logspace(-1, np.log10(30.0), 60)
    hc = np.asarray(kc(1j * w)).ravel()
    hd = np.asarray(kd(np.exp(1j * w * ctrl.Ts_s))).ravel()
    assert np.max(np.abs(hd - hc) / np.abs(hc)) < 2e-3
    # The reference channel is the negative of the measurement channel (u acts on y - r).
    np.testing.assert_allclose(ctrl.B[:, 0], -ctrl.B[:, 1])
    np.testing.assert_allclose(ctrl.D[0, 0], -ctrl.D[0, 1])


@pytest.mark.parametrize("g", G_LEVELS)
def test_stable_with_margins_and_zero_step_error(default, designs, g):
    ctrl = designs[g]
    a = analyze(ctrl, default.at_g(g), 1)  # one sample of computation delay
    assert a.stable and a.gain_margin_db > 20.0 and a.phase_margin_deg > 60.0
    assert a.closed_loop_bandwidth_hz > 4.5
    assert a.noise_gain_peak_a_per_m < 100.0
    # Step response of the sampled loop, computed by iterating the closed loop.
    cl = closed_loop(ctrl, default.at_g(g))
    n = int(3.0 / ctrl.Ts_s)
    _, y = control.forced_response(cl[0, 0], T=np.arange(n) * ctrl.Ts_s, U=np.ones(n))
    assert abs(y[-1] - 1.0) < 1e-4
    assert np.max(y) < 1.3


def test_design_error_names_the_parameter(default):
    with pytest.raises(DesignError, match="sample_rate_hz"):
        design_lqg_ltr(default, LqgLtrSettings(discretization="zoh", sample_rate_hz=1000.0, rho=1e-10))
    with pytest.raises(DesignError, match="sample_rate_hz"):
        design_lqg_ltr(default, LqgLtrSettings(sample_rate_hz=40.0))
    with pytest.raises(SettingsError, match="LqgLtrSettings.rho: must be > 0, got 0.0"):
        LqgLtrSettings(rho=0.0)
    with pytest.raises(SettingsError, match="integrator"):
        LqgLtrSettings(integrator="output")


def test_json_export_round_trip(designs):
    ctrl = designs[10.0]
    data = json.loads(ctrl.to_json())
    for key in ("Aa", "Ba", "Ca", "G", "Kf", "Kc", "q", "rho", "Ts_s", "controller", "analysis"):
        assert key in data
    assert np.array(data["Aa"]).shape == (6, 6) and np.array(data["Kf"]).shape == (6, 1)
    back = DiscreteController.from_json(ctrl.to_json())
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(back, m), getattr(ctrl, m))
    assert back.Ts_s == ctrl.Ts_s and back.current_limit_a == ctrl.current_limit_a
    r = np.sin(np.arange(50) * 0.1) * 1e-3
    y = np.cos(np.arange(50) * 0.1) * 1e-3
    u_back = control.forced_response(back.to_control(), U=np.vstack([r, y])).outputs
    u = control.forced_response(ctrl.to_control(), U=np.vstack([r, y])).outputs
    np.testing.assert_allclose(u_back, u, rtol=1e-12)
    assert back.references == ctrl.references and back.measurements == ctrl.measurements


def test_figures_write_png_and_consistent_csv(default, tmp_path):
    paths3 = figure3(tmp_path, default)
    paths4 = figure4(tmp_path, default, rhos=(1e-6, 1e-10))
    for p in paths3 + paths4:
        assert p.exists() and p.stat().st_size > 0
    assert paths3[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(paths3[1]) as f:
        rows = list(csv.DictReader(f))
    w = np.array([float(r["omega_rad_s"]) for r in rows])
    t_db = np.array([float(r["T_db"]) for r in rows])
    s = np.array([float(r["abs_S"]) for r in rows])
    assert abs(t_db[0]) < 0.05 and s[0] < 0.01
    first = w[np.argmax(t_db < -3.0)]
    assert first / (2 * np.pi) == pytest.approx(LqgLtrSettings().target_bandwidth_hz, rel=0.02)
    with open(paths4[1]) as f:
        header = f.readline().strip().split(",")
    assert header[:3] == ["omega_rad_s", "frequency_hz", "abs_G_Kf"] and len(header) == 5


@pytest.mark.parametrize("section, key, value", [
    ("valve", "rated_current", 1e300),  # far beyond its range: overflow in the Riccati data
    ("valve", "rated_current", 1e-300),
])
def test_numerical_failure_of_the_design_is_a_design_error(default, modified, section, key, value):
    from shaketable.errors import DesignError

    p = modified(default, section, **{key: value})
    with pytest.raises(DesignError, match="lqg-ltr at 10 g: cannot be computed for these parameters"):
        design_lqg_ltr(p)
