"""Exponential integration of a payload whose mechanics are linear: ETDRK4 on its modes.

A payload of bodies on springs and dashpots (the laminar box of eq. 6) is
linear; only the valve and the oil (eqs. 2-5) are not, and they reach the
payload through one force on body 1 (the table), ``F = A p_L − C_v ẏ_1``.
Written in the payload's modal coordinates, each mode ``j`` is a 2 × 2
linear system ``(q_j, q̇_j)`` forced through its velocity row::

    q̈_j = −a_j q_j − b_j q̇_j + φ_j F(t) + g_j,      ẏ_1 = Σ_j φ_j q̇_j

(``a_j`` stiffness and ``b_j`` damping per modal mass, ``φ_j`` the mode's
share of body 1, ``g_j`` the constant field). Stiffness-proportional
dashpots put the fastest mode near ``n²`` (a 100-plate box: |λ| ≈ 2e6 1/s),
far beyond any explicit step. The exponential time-differencing RK4 of Cox &
Matthews (2002, *J. Comput. Phys.* 176, 430-455, eq. 26) integrates each
mode's linear part exactly, through its matrix exponential and φ-functions
over the substep, and treats only the forcing, the valve and the oil as RK4
does: where the linear part is zero the scheme *is* classical RK4, so the
valve, oil and friction rows keep their RK4 stages (t, t + h/2, t + h) and
the exact friction step of :mod:`shaketable.plants.kernel`, and the substep
is set by the explicit part and the modes coupled to it through the oil
(:func:`shaketable.simulate.substeps_for`).
A mode much faster than the step follows its quasi-static response to the
forcing (the φ-functions weight it), so the modes the step does not resolve
cost no accuracy.

The kernel's state is ``[y_1, ẏ_1, p_L, x_v, ẋ_v, q_1, q̇_1, ..., q_n, q̇_n]``:
the table's position and velocity are kept as the modes' sums, and the
coefficient vector ends with :data:`MODE_SUMS` numbers (:func:`mode_sums`)
and :data:`MODE_WIDTH` numbers per mode (:func:`mode_coefficients`). The
explicit part (:func:`modal_rhs`) writes the valve and oil rows and, in the
row of ``ẏ_1``, the force ``F``; it reads of a stage only the valve and oil
rows and ``ẏ_1``, so the stages form ``ẏ_1`` directly, one weighted sum of the
modes' states (:func:`mode_sums`), and only the step's update advances the
modes themselves.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit, jit_inline
from ..hydraulics import friction_level, friction_velocity_step
from .base import C_AREA, C_CV, C_STRIB, C_VS, valve_and_oil
from .kernel import freeze_spool, spool_subcycle

#: Numbers per mode at the end of the kernel's coefficient vector: φ_j, g_j, a_j, b_j; e^{L h/2} (4,
#: row-major) and (h/2) φ1(L h/2) e_2 (2); e^{L h} (4) and the weights of k1, k2 + k3 and k4 (2 each);
#: φ_j times the second rows of e^{L h/2} and e^{L h} (2 each: how the mode's state reaches ẏ_1 at the stages).
MODE_WIDTH = 24

#: Numbers just before the modes' (:func:`mode_sums`): how the forcing of the stages reaches ẏ_1, summed over the modes.
MODE_SUMS = 4

#: Index of a mode's first state: mode j at ``MODES + 2 j`` (position) and ``MODES + 2 j + 1`` (velocity).
MODES = 5


def mode_coefficients(phi: np.ndarray, g: np.ndarray, a: np.ndarray, b: np.ndarray, h: float) -> np.ndarray:
    """The kernel's coefficients of modes ``q̈ = −a q − b q̇ + φ F + g`` for a substep ``h`` (s), one row per mode.

    With ``L = [[0, 1], [−a, −b]]`` and ``e_2 = [0, 1]``: ``e^{L h/2}``,
    ``(h/2) φ1(L h/2) e_2``, ``e^{L h}`` and ``h (φ1 − 3 φ2 + 4 φ3) e_2``,
    ``2 h (φ2 − 2 φ3) e_2``, ``h (4 φ3 − φ2) e_2`` at ``L h`` (Cox & Matthews
    2002, eq. 26), where ``φ_k(Z) = Σ_m Z^m / (m + k)!``. All come from one
    matrix exponential per mode and step, of ``[[Z, e_2, 0, 0], [0, 0, 1, 0],
    [0, 0, 0, 1], [0, 0, 0, 0]]``, whose top-right block is ``[φ1(Z) e_2,
    φ2(Z) e_2, φ3(Z) e_2]`` (Sidje 1998, *ACM TOMS* 24, Theorem 1): no
    cancellation for modes slow or fast against the step, nor at critical
    damping.
    """
    from scipy.linalg import expm

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    out = np.empty((a.size, MODE_WIDTH))
    out[:, 0], out[:, 1], out[:, 2], out[:, 3] = phi, g, a, b
    for col, tau in ((4, 0.5 * h), (10, h)):
        w = np.zeros((a.size, 5, 5))
        w[:, 0, 1] = tau
        w[:, 1, 0] = -a * tau
        w[:, 1, 1] = -b * tau
        w[:, 1, 2] = 1.0
        w[:, 2, 3] = 1.0
        w[:, 3, 4] = 1.0
        e = expm(w)
        out[:, col: col + 4] = e[:, :2, :2].reshape(a.size, 4)
        phi1, phi2, phi3 = e[:, :2, 2], e[:, :2, 3], e[:, :2, 4]
        if col == 4:
            out[:, 8:10] = tau * phi1
        else:
            out[:, 14:16] = tau * (phi1 - 3.0 * phi2 + 4.0 * phi3)
            out[:, 16:18] = 2.0 * tau * (phi2 - 2.0 * phi3)
            out[:, 18:20] = tau * (4.0 * phi3 - phi2)
    out[:, 20:22] = phi[:, None] * out[:, 6:8]
    out[:, 22:24] = phi[:, None] * out[:, 12:14]
    return out


def mode_sums(rows: np.ndarray) -> np.ndarray:
    """What the kernel's stages need of the modes besides their states, from :func:`mode_coefficients`' rows.

    A stage's modal state enters the explicit part only through
    ``ẏ_1 = Σ_j φ_j q̇_j``, which is linear in the modes' states and forcing
    ``φ_j F + g_j``: the second and third stages give ``ẏ_1 = Σ_j φ_j (e^{L h/2} q_j)_2 + S_1 F + S_0``
    and the fourth (``e^{L h/2} a + (h/2) φ1 (2 k_3 − k_1)``, ``a`` the second stage)
    ``Σ_j φ_j (e^{L h} q_j)_2 + S_3 F_1 + S_2 + S_1 (2 F_3 − F_1) + S_0``.

    Returns
    -------
    numpy.ndarray
        ``(S_1, S_0, S_3, S_2)``: ``Σ φ_j² w_j`` and ``Σ φ_j g_j w_j`` with ``w_j = ((h/2) φ1(L h/2) e_2)_2``,
        then with ``w_j = (e^{L h/2} (h/2) φ1(L h/2) e_2)_2``.
    """
    phi, g = rows[:, 0], rows[:, 1]
    w_half = rows[:, 9]
    w_last = rows[:, 6] * rows[:, 8] + rows[:, 7] * rows[:, 9]
    return np.array([np.sum(phi * phi * w_half), np.sum(phi * g * w_half),
                     np.sum(phi * phi * w_last), np.sum(phi * g * w_last)])


@jit
def modal_rhs(z, u, c, out):
    """The explicit part: valve and oil rows (eqs. 2, 5), and the force on body 1 ``A p_L − C_v ẏ_1`` (N) in row 1."""
    valve_and_oil(z, u, c, out)
    out[1] = c[C_AREA] * z[2] - c[C_CV] * z[1]


@jit
def modal_outputs(z, dz, c, y):
    """The named outputs (:data:`~.base.OUTPUTS`) of a modal state, ``dz`` from :func:`modal_rhs`."""
    n_modes = (z.size - MODES) // 2
    t = c.size - MODE_WIDTH * n_modes
    acc = 0.0
    for j in range(n_modes):
        qy, qv = z[MODES + 2 * j], z[MODES + 2 * j + 1]
        acc += c[t] * (c[t] * dz[1] + c[t + 1] - c[t + 2] * qy - c[t + 3] * qv)
        t += MODE_WIDTH
    y[0] = z[0]
    y[1] = z[1]
    y[2] = acc
    y[3] = z[2]
    y[4] = z[3]


@jit_inline
def _weighted_modes(x, c, col, start):
    """``start + Σ_j (c_j[col] q_j + c_j[col + 1] q̇_j)`` over the modes of ``x``, ``c_j`` mode j's coefficients
    (:func:`mode_coefficients`)."""
    n_modes = (x.size - MODES) // 2
    t = c.size - MODE_WIDTH * n_modes
    total = start
    for j in range(n_modes):
        iy = MODES + 2 * j
        total += c[t + col] * x[iy] + c[t + col + 1] * x[iy + 1]
        t += MODE_WIDTH
    return total


@jit_inline
def _sums(x, c):
    """Where :func:`mode_sums` starts in the coefficient vector ``c`` of a modal state ``x``."""
    return c.size - MODE_WIDTH * ((x.size - MODES) // 2) - MODE_SUMS


@jit_inline
def _stage(x, k, c, h, out):
    """``out = e^{L h/2} x + (h/2) φ1(L h/2) k``, of which the explicit part reads the valve and oil rows and ẏ_1
    only (:func:`mode_sums`): classical RK4's stage where L is zero. The stage's modal states are not written."""
    for r in range(2, 5):
        out[r] = x[r] + 0.5 * h * k[r]
    s = _sums(x, c)
    out[1] = _weighted_modes(x, c, 20, c[s] * k[1] + c[s + 1])


@jit_inline
def _last_stage(x, k1, k3, c, h, out):
    """ETDRK4's fourth stage, ``e^{L h/2} a + (h/2) φ1(L h/2) (2 k3 − k1)``, ``a`` the second stage: its valve and
    oil rows and ẏ_1 (:func:`mode_sums`)."""
    for r in range(2, 5):
        out[r] = (x[r] + 0.5 * h * k1[r]) + 0.5 * h * (2.0 * k3[r] - k1[r])
    s = _sums(x, c)
    out[1] = _weighted_modes(x, c, 22, c[s + 2] * k1[1] + c[s + 3] + c[s] * (2.0 * k3[1] - k1[1]) + c[s + 1])


@jit_inline
def _combine(x, k1, k2, k3, k4, c, h):
    """``x ← e^{L h} x + W1 k1 + W2 (k2 + k3) + W3 k4``, and y_1, ẏ_1 of it: classical RK4's update where L is zero."""
    n_modes = (x.size - MODES) // 2
    t = c.size - MODE_WIDTH * n_modes
    for r in range(2, 5):
        x[r] += h / 6.0 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r])
    y1, v1 = 0.0, 0.0
    for j in range(n_modes):
        iy = MODES + 2 * j
        qy, qv = x[iy], x[iy + 1]
        f1 = c[t] * k1[1] + c[t + 1]
        f23 = c[t] * (k2[1] + k3[1]) + 2.0 * c[t + 1]
        f4 = c[t] * k4[1] + c[t + 1]
        x[iy] = c[t + 10] * qy + c[t + 11] * qv + c[t + 14] * f1 + c[t + 16] * f23 + c[t + 18] * f4
        x[iy + 1] = c[t + 12] * qy + c[t + 13] * qv + c[t + 15] * f1 + c[t + 17] * f23 + c[t + 19] * f4
        y1 += c[t] * x[iy]
        v1 += c[t] * x[iy + 1]
        t += MODE_WIDTH
    x[0], x[1] = y1, v1


@jit_inline
def etd_friction_step(rhs, x, u, c, h, f0, k1, k2, k3, k4, xt):
    """:func:`~shaketable.plants.kernel.rk4_friction_step` with ETDRK4 stages: friction (h/2) - ETDRK4 (h) - friction (h/2)."""
    x[4] = friction_velocity_step(x[4], f0, c[C_STRIB], c[C_VS], 0.5 * h)
    rhs(x, u, c, k1)
    stuck = x[4] == 0.0 and abs(k1[4]) <= friction_level(0.0, f0, c[C_STRIB], c[C_VS])
    freeze_spool(stuck, k1)
    _stage(x, k1, c, h, xt)
    rhs(xt, u, c, k2)
    freeze_spool(stuck, k2)
    _stage(x, k2, c, h, xt)
    rhs(xt, u, c, k3)
    freeze_spool(stuck, k3)
    _last_stage(x, k1, k3, c, h, xt)
    rhs(xt, u, c, k4)
    freeze_spool(stuck, k4)
    _combine(x, k1, k2, k3, k4, c, h)
    x[4] = friction_velocity_step(x[4], f0, c[C_STRIB], c[C_VS], 0.5 * h)


@jit_inline
def etd_subcycled_spool_step(rhs, x, u, c, h, f0, nf, prop, k1, k2, k3, k4, xt, reuse):
    """:func:`~shaketable.plants.kernel.rk4_subcycled_spool_step` with ETDRK4 stages for the rest."""
    xm, vm, xv, vv = spool_subcycle(x[3], x[4], u, c, h, f0, nf, prop)
    if not reuse:
        rhs(x, u, c, k1)
    _stage(x, k1, c, h, xt)
    xt[3], xt[4] = xm, vm
    rhs(xt, u, c, k2)
    _stage(x, k2, c, h, xt)
    xt[3], xt[4] = xm, vm
    rhs(xt, u, c, k3)
    _last_stage(x, k1, k3, c, h, xt)
    xt[3], xt[4] = xv, vv
    rhs(xt, u, c, k4)
    _combine(x, k1, k2, k3, k4, c, h)
    x[3], x[4] = xv, vv
