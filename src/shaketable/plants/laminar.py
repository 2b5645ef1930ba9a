"""The laminar box of eq. 6: n bodies coupled by the shear springs of the sand.

Body 1 is the table carrying the bottom plate, bodies 2..n the upper plates
with their sand; adjacent bodies are coupled by the shear spring ``k`` of one
sand layer (and a stiffness-proportional dashpot for the sand's damping).
2n + 3 states ``[y_1, ẏ_1, p_L, x_v, ẋ_v, y_2, ẏ_2, ..., y_n, ẏ_n]``: the
first five have the meaning they have in the rigid model. Per unit mass of
each body::

    ÿ_j = (forces)/m_j + a_ax u_2 + (u_2 / R) y_j       (eq. 6, eq. 7's field on every body)

The box's mechanics are linear, and so is the oil column but for the
valve's flow, so the closed-loop kernel runs on their modes together: with
``M`` the body masses and ``L`` the chain's Laplacian, the eigenvectors
``Φ`` of ``M^{-½} L M^{-½}`` (eigenvalues ``s_j``) diagonalise both the
springs ``k L`` and the stiffness-proportional dashpots ``c_s L``, and the
centrifugal ``−ω²`` stiffness is ``−(u_2/R) M``; mode ``j`` has stiffness
``a_j = k s_j − u_2/R`` and damping ``b_j = c_s s_j`` per modal mass, and
feels the force on body 1 (``A p_L − C_v ẏ_1``) through ``Φ_1j / √m_1``.
These modes and ``p_L`` form one linear block forced by the valve's flow
(:func:`~.exponential.coupled_block`), integrated exactly
(:mod:`.exponential`): neither the dashpots' fastest mode (|λ| ≈ ``c_s
s_max``, growing as n²) nor the modes the plates share with the oil set the
step.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .._jit import jit, jit_llvm_inline
from .base import (C_AREA, C_AXIS, C_CV, C_EH, C_INV_R, C_LEAK, C_M1, N_SHARED, TABLE_STATES, PlantDefinition, pack_shared,
                   table_outputs, valve_and_oil, valve_and_oil_jacobian)
from .exponential import (MODES, block_coefficients, coupled_block, etd_friction_step, etd_subcycled_spool_step,
                          modal_outputs, modal_rhs, modal_state)
from .kernel import closed_loop_template

C_NB = N_SHARED  # number of bodies n
C_MP = N_SHARED + 1  # mass of bodies 2..n, kg
C_K = N_SHARED + 2  # shear spring between bodies, N/m
C_CS = N_SHARED + 3  # dashpot between bodies, N s/m
N_COEFFS = N_SHARED + 4

#: Spool sub-steps per substep when the valve friction acts: the table body (16.5 kg of the default set's 45)
#: answers the stick-slip events of eq. 2 with larger accelerations than the rigid payload, and at one substep a
#: 5 kHz sample 32 left eq. 17 2.7 % and the PGA ratio 1.3 % from converged on the realistic bench's cells at
#: 10 g, 128 (1.56 µs, as four substeps of 32 gave) 0.43 % at most (docs/model.md, "Laminar box's substeps").
SPOOL_SUBSTEPS = 128


@jit_llvm_inline
def _body(j: int) -> tuple[int, int]:
    """State indices (position, velocity) of body j (0-based)."""
    if j == 0:
        return 0, 1
    return 5 + 2 * (j - 1), 6 + 2 * (j - 1)


@jit
def rhs(x, u, c, out):
    """Smooth right-hand side of the laminar-box model, eq. 6 (friction left out)."""
    valve_and_oil(x, u, c, out)
    n = int(c[C_NB])
    k, cs = c[C_K], c[C_CS]
    field = c[C_AXIS] * u[1]
    w2 = c[C_INV_R] * u[1]
    for j in range(n):
        iy, iv = _body(j)
        f = 0.0
        if j > 0:
            jy, jv = _body(j - 1)
            f += k * (x[jy] - x[iy]) + cs * (x[jv] - x[iv])
        if j < n - 1:
            jy, jv = _body(j + 1)
            f += k * (x[jy] - x[iy]) + cs * (x[jv] - x[iv])
        if j == 0:
            f += c[C_AREA] * x[2] - c[C_CV] * x[1]
            m = c[C_M1]
        else:
            m = c[C_MP]
        out[iy] = x[iv]
        out[iv] = f / m + field + w2 * x[iy]


@jit
def jacobian(x, u, c, jac, jac_u):
    """Analytic ∂f/∂x and ∂f/∂u of :func:`rhs`."""
    jac[:, :] = 0.0
    jac_u[:, :] = 0.0
    valve_and_oil_jacobian(x, u, c, jac, jac_u)
    n = int(c[C_NB])
    k, cs = c[C_K], c[C_CS]
    for j in range(n):
        iy, iv = _body(j)
        m = c[C_M1] if j == 0 else c[C_MP]
        jac[iy, iv] = 1.0
        jac[iv, iy] = c[C_INV_R] * u[1]
        jac_u[iv, 1] = c[C_AXIS] + c[C_INV_R] * x[iy]
        for nb in (j - 1, j + 1):
            if 0 <= nb < n:
                jy, jv = _body(nb)
                jac[iv, iy] -= k / m
                jac[iv, iv] -= cs / m
                jac[iv, jy] += k / m
                jac[iv, jv] += cs / m
        if j == 0:
            jac[iv, 2] = c[C_AREA] / m
            jac[iv, iv] -= c[C_CV] / m


@jit
def closed_loop(args):
    """The closed loop of :mod:`shaketable.plants.kernel` on this model's modes, by ETDRK4 (:mod:`.exponential`)."""
    closed_loop_template(modal_rhs, modal_outputs, args, etd_subcycled_spool_step, etd_friction_step)


def pack(params, friction):
    """Coefficients and state names: the table body carries the bottom plate's sand layer."""
    box = params.laminar_box
    c = pack_shared(params, N_COEFFS, friction)
    n = box.n_plates
    c[C_NB] = n
    c[C_M1] = params.table.table_mass + box.layer_mass
    c[C_MP] = box.layer_mass
    c[C_K] = box.shear_stiffness
    # Stiffness-proportional dashpots: damping ratio ξ_s at the column's first mode.
    w1 = 2.0 * math.pi * box.first_mode_frequency
    c[C_CS] = 2.0 * box.damping_ratio * box.shear_stiffness / w1
    names = TABLE_STATES + tuple(f"{q}_{j}" for j in range(2, n + 1) for q in ("y", "y_dot"))
    return c, names


def _body_states(n):
    """Indices of the bodies' positions and velocities in the state (body 1 first)."""
    return np.r_[0, 5: 2 * n + 3: 2], np.r_[1, 6: 2 * n + 3: 2]


def modes(c):
    """The box's modes from its packed coefficients: ``s`` (ascending), ``Φ`` (columns) and ``√m`` of the bodies.

    ``Φ`` holds the orthonormal eigenvectors of ``M^{-½} L M^{-½}`` (module
    docstring); a body displacement ``y = M^{-½} Φ q``.
    """
    n = int(c[C_NB])
    sq = np.sqrt(np.r_[c[C_M1], np.full(n - 1, c[C_MP])])
    lap = np.diag(np.r_[1.0, np.full(n - 2, 2.0), 1.0]) - np.eye(n, k=1) - np.eye(n, k=-1)
    s, phi = np.linalg.eigh(lap / np.outer(sq, sq))
    return s, phi, sq


def actuator_force(plant, displacement_m, velocity_m_s, acceleration_m_s2, dt_s):
    """Piston force ``A p_L`` (N) that moves the table body so (eq. 6 solved for it): the plates above driven by it.

    Body 1 obeys ``m_1 ÿ_1 = A p_L − C_v ẏ_1 + f_12 + m_1 u_2 (a_ax + y_1/R)``,
    ``f_12 = k (y_2 − y_1) + c_s (ẏ_2 − ẏ_1)`` the pull of the sand layer above;
    bodies 2..n are a chain driven through that layer. With its Laplacian
    ``T`` (body 1 held) diagonalised, ``T = V Λ Vᵀ``, each mode is
    ``q̈ + (c_s λ/m_p) q̇ + (k λ/m_p − u_2/R) q = V_1 (k y_1 + c_s ẏ_1)/m_p + a_ax u_2 (Vᵀ1)``,
    integrated on the motion's samples by its bilinear (Tustin) discretisation
    from rest in the field; ``y_2 = Σ V_1 q``.
    """
    c = plant.coeffs
    n = int(c[C_NB])
    y1, v1, a1 = (np.asarray(x, dtype=float) for x in (displacement_m, velocity_m_s, acceleration_m_s2))
    field, w2 = c[C_AXIS] * plant.u2, c[C_INV_R] * plant.u2
    force = c[C_M1] * (a1 - field - w2 * y1) + c[C_CV] * v1
    if n == 1 or y1.size == 0:
        return force
    k, cs, mp = c[C_K], c[C_CS], c[C_MP]
    vec_1, vec_sums, b, a, zi = _chain_filters(n, k, cs, mp, w2, dt_s)
    chain = np.empty((2, y1.size))
    _chain_response(np.ascontiguousarray((k * y1 + cs * v1) / mp), field * vec_sums, vec_1, b, a, zi, chain)
    y2, v2 = chain
    return force - k * (y2 - y1) - cs * (v2 - v1)


@jit
def _chain_response(pull, field_input, vec_1, b, a, zi, out):
    """The plates' displacement ``y_2`` and velocity ``ẏ_2`` (written to ``out[0]``, ``out[1]``) of
    :func:`actuator_force`: each mode ``j`` driven by ``u = V_1j pull + field_input[j]``, filtered by its two
    Tustin filters (``b[j, r]``, ``a[j, r]``: displacement, velocity) from their steady state at ``u[0]`` (``zi[j, r]
    u[0]``) and summed as ``Σ V_1j q_j``. The filters run as ``scipy.signal.lfilter`` runs one (its direct form II
    transposed, operation by operation: the same numbers), all the modes in one compiled loop (the default box's
    19 modes in 38 calls of lfilter were 0.05-0.1 s of every laminar capacity check, 3 CPU s of a cold study; issue 27).
    Interpreted (``SHAKETABLE_INTERPRETED``) it runs as plain Python, as every kernel then does: seconds a force."""
    m = vec_1.size
    z0, z1 = np.empty((m, 2)), np.empty((m, 2))
    for j in range(m):
        u0 = vec_1[j] * pull[0] + field_input[j]
        for r in range(2):
            z0[j, r], z1[j, r] = zi[j, r, 0] * u0, zi[j, r, 1] * u0
    for i in range(pull.size):  # the modes side by side, each filter's recursion apart from the others'
        out[0, i] = out[1, i] = 0.0  # summed over the modes in their order, as lfilter's outputs were
        for j in range(m):
            x = vec_1[j] * pull[i] + field_input[j]
            for r in range(2):
                y = z0[j, r] + b[j, r, 0] * x
                z0[j, r] = z1[j, r] + x * b[j, r, 1] - y * a[j, r, 1]
                z1[j, r] = x * b[j, r, 2] - y * a[j, r, 2]
                out[r, i] += vec_1[j] * y


def warm_inverse_dynamics() -> None:
    """Compile (or load from numba's cache) :func:`actuator_force`'s loop (:func:`_chain_response`) on one sample of
    one mode, its arguments of the types a force's call passes (the filters read-only, as :func:`_chain_filters`
    keeps them): a study's warm-ups (:func:`shaketable.capacity.warm_kernels`)."""
    coefficients = (np.ones(1), np.ones((1, 2, 3)), np.ones((1, 2, 3)), np.zeros((1, 2, 2)))
    for array in coefficients:
        array.flags.writeable = False
    vec_1, b, a, zi = coefficients
    _chain_response(np.zeros(1), np.zeros(1), vec_1, b, a, zi, np.empty((2, 1)))


@functools.lru_cache(maxsize=8)
def _chain_filters(n: int, k: float, cs: float, mp: float, w2: float, dt_s: float):
    """The plates' chain of :func:`actuator_force`: of its Laplacian's eigenvectors ``V`` (columns), their first
    components ``V_1j`` and their sums ``Σ_i V_ij``, and, for each mode ``j``, the Tustin discretisations of its
    displacement (``r = 0``) and velocity (``r = 1``) responses at ``dt_s`` (s), ``b[j, r]`` and ``a[j, r]`` (three
    coefficients each), with their steady state per unit input ``zi[j, r]`` (``scipy.signal.lfilter_zi``); kept (a
    capacity check takes the force of three motions of one machine, and the designs took as long as the
    filtering), read-only."""
    from scipy import signal

    chain = np.diag(np.r_[np.full(n - 2, 2.0), 1.0]) - np.eye(n - 1, k=1) - np.eye(n - 1, k=-1)
    lam, vec = np.linalg.eigh(chain)
    b, a, zi = np.empty((n - 1, 2, 3)), np.empty((n - 1, 2, 3)), np.empty((n - 1, 2, 2))
    for j in range(n - 1):
        den = [1.0, cs * lam[j] / mp, k * lam[j] / mp - w2]
        for r, num in enumerate(([1.0], [1.0, 0.0])):
            b[j, r], a[j, r] = signal.bilinear(num, den, fs=1.0 / dt_s)
            zi[j, r] = signal.lfilter_zi(b[j, r], a[j, r])
    kept = (vec[0].copy(), np.array([vec[:, j].sum() for j in range(n - 1)]), b, a, zi)
    for array in kept:
        array.flags.writeable = False
    return kept


def exact_part(plant):
    """The part of the Jacobian the kernel integrates exactly: the bodies' and ``p_L``'s rows and columns, but the
    valve's flow (its ``∂Q_L/∂p_L`` in ``p_L``'s row)."""
    c = plant.coeffs
    jac, _ = plant.jacobian(np.zeros(plant.n_states), plant.inputs(0.0), v_reg=None)
    inside = np.concatenate([[2], *_body_states(int(c[C_NB]))])
    part = np.zeros_like(jac)
    part[np.ix_(inside, inside)] = jac[np.ix_(inside, inside)]
    part[2, 2] = -c[C_EH] * c[C_LEAK]
    return part


def kernel_setup(plant, x0, h):
    """The kernel's coefficients (``plant.coeffs``, then :func:`~.exponential.block_coefficients` of the box's modes
    with the oil) and modal state of ``x0``."""
    c = plant.coeffs
    n = int(c[C_NB])
    s, phi, sq = modes(c)
    a = c[C_K] * s - c[C_INV_R] * plant.u2
    g = c[C_AXIS] * plant.u2 * (sq @ phi)
    ell, constant, observe = coupled_block(phi[0] / sq[0], g, a, c[C_CS] * s, c)
    tail, to_modes = block_coefficients(ell, constant, observe, h)
    iy, iv = _body_states(n)
    w = np.empty(2 * n + 1)
    w[0:2 * n:2] = phi.T @ (sq * x0[iy])
    w[1:2 * n:2] = phi.T @ (sq * x0[iv])
    w[-1] = x0[2]
    return np.concatenate([c, tail]), modal_state(x0[:MODES], to_modes @ w)


DEFINITION = PlantDefinition("laminar", "laminar box of n sand plates on the table (eq. 6)", pack, rhs, jacobian,
                             table_outputs, closed_loop, exact_part, kernel_setup, actuator_force, SPOOL_SUBSTEPS)
