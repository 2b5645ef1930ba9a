"""The compiled closed loop, written once and compiled per plant model.

:func:`closed_loop_template` is inlined (numba ``inline="always"``) into a
three-line kernel of each plant module, with that model's right-hand side
and output map as compile-time constants: one compiled loop per plant
model, no runtime branch on the model (see :mod:`shaketable.simulate` for the
loop it runs and the arguments it takes).

Per output sample ``k`` of the grid ``dt``:

1. the plant's derivative at ``x_k`` gives the named outputs
   (:data:`~shaketable.plants.base.OUTPUTS`), recorded in ``hist``;
2. every ``ratio`` samples the controller reads its reference channels
   (channel j: ``r_held[r_column[j], k + r_shift[j]]``) and its measured channels (the outputs ``meas_idx`` plus their
   sensor error ``noise[k]``: noise, less the transducer's tare), ``u = C x + D [r, m]``, ``x ← A x + B [r, m]``,
   times the flow-linearising factor at the measured load pressure if ``flow`` is not empty
   (:mod:`~shaketable.controllers.flow_linearisation`), with the feedforward's terms scaled by the
   adapted gain θ if ``adapt`` is not empty (:mod:`~shaketable.controllers.adaptation`); its command reaches the valve ``delay`` controller samples later and is
   held in between (ZOH);
3. the valve amplifier adds the extra current (operating point, dither) and
   limits the current to ±``i_limit``;
4. ``nsub`` substeps integrate the plant to ``t_{k+1}``: each is RK4 on the
   smooth right-hand side wrapped by Strang splitting in half-steps of the
   valve friction applied exactly (:func:`~shaketable.hydraulics.friction_velocity_step`);
   with friction, the spool is sub-cycled ``nf`` times within each substep
   (:func:`rk4_subcycled_spool_step`). A model may pass its own substeps with
   the same friction treatment: the laminar box runs on its modes by ETDRK4
   (:mod:`shaketable.plants.exponential`).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit_inline
from ..hydraulics import flow_linearising_gain, friction_level, friction_velocity_step
from .base import C_2ZWN, C_INV_IMAX, C_STRIB, C_VS, C_WN2

#: Columns of the history array written by the kernel: the named outputs, then these.
HISTORY_EXTRA = ("current_a", "saturated", "command_a", "feedforward_gain")


@jit_inline
def freeze_spool(stuck, k):
    """Zero the spool's rows of a derivative while the spool sticks."""
    if stuck:
        k[3] = 0.0
        k[4] = 0.0


@jit_inline
def rk4_friction_step(rhs, x, u, c, h, f0, k1, k2, k3, k4, xt):
    """One substep: friction (h/2) - RK4 of the smooth rhs (h) - friction (h/2).

    A spool at rest whose applied force (the smooth rhs's spool acceleration
    at zero velocity) is within the static friction level stays stuck for the
    whole substep: its rows are frozen rather than left to drift by h²/2
    times the applied acceleration and be stopped again by friction.
    """
    n = x.size
    x[4] = friction_velocity_step(x[4], f0, c[C_STRIB], c[C_VS], 0.5 * h)
    rhs(x, u, c, k1)
    stuck = x[4] == 0.0 and abs(k1[4]) <= friction_level(0.0, f0, c[C_STRIB], c[C_VS])
    freeze_spool(stuck, k1)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k1[i]
    rhs(xt, u, c, k2)
    freeze_spool(stuck, k2)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k2[i]
    rhs(xt, u, c, k3)
    freeze_spool(stuck, k3)
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    rhs(xt, u, c, k4)
    freeze_spool(stuck, k4)
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    x[4] = friction_velocity_step(x[4], f0, c[C_STRIB], c[C_VS], 0.5 * h)


@jit_inline
def _spool_acceleration(xv, vv, u, c):
    """ẍ_v of eq. 2 without friction (the spool's row of every plant: it depends on the spool and the current only)."""
    return -c[C_WN2] * xv - c[C_2ZWN] * vv + c[C_WN2] * c[C_INV_IMAX] * u[0]


@jit_inline
def spool_step(xv, vv, u, c, h, f0):
    """The spool alone over h: friction (h/2) - RK4 of the smooth spool rows (h) - friction (h/2).

    The same splitting and stiction rule as :func:`rk4_friction_step`, on
    the two spool states only (eq. 2 does not depend on the table or the oil).
    """
    vv = friction_velocity_step(vv, f0, c[C_STRIB], c[C_VS], 0.5 * h)
    a1 = _spool_acceleration(xv, vv, u, c)
    if not (vv == 0.0 and abs(a1) <= friction_level(0.0, f0, c[C_STRIB], c[C_VS])):
        x2, v2 = xv + 0.5 * h * vv, vv + 0.5 * h * a1
        a2 = _spool_acceleration(x2, v2, u, c)
        x3, v3 = xv + 0.5 * h * v2, vv + 0.5 * h * a2
        a3 = _spool_acceleration(x3, v3, u, c)
        x4, v4 = xv + h * v3, vv + h * a3
        a4 = _spool_acceleration(x4, v4, u, c)
        xv += h / 6.0 * (vv + 2.0 * v2 + 2.0 * v3 + v4)
        vv += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return xv, friction_velocity_step(vv, f0, c[C_STRIB], c[C_VS], 0.5 * h)


@jit_inline
def spool_subcycle(xv, vv, u, c, h, f0, nf):
    """The spool over h in ``nf`` (even) :func:`spool_step` of h/nf: its state at h/2 and at h."""
    hf = h / nf
    for _ in range(nf // 2):
        xv, vv = spool_step(xv, vv, u, c, hf, f0)
    xm, vm = xv, vv
    for _ in range(nf // 2):
        xv, vv = spool_step(xv, vv, u, c, hf, f0)
    return xm, vm, xv, vv


@jit_inline
def rk4_subcycled_spool_step(rhs, x, u, c, h, f0, nf, k1, k2, k3, k4, xt, reuse):
    """One substep with the spool sub-cycled: ``nf`` (even) :func:`spool_step` of h/nf, then RK4 of the rest.

    The spool (eq. 2) is driven by the current alone, so its stick-slip can be
    integrated finely on its own; the table and oil rows then take RK4 with
    the spool opening of that fine solution at the stage times (t, t + h/2,
    t + h), like a known input. Stick-slip events converge at first order in
    the spool's step, the rest keeps RK4's order in h. ``reuse``: ``k1``
    already holds the rhs at ``x`` (its spool rows are not used here).
    """
    n = x.size
    xm, vm, xv, vv = spool_subcycle(x[3], x[4], u, c, h, f0, nf)
    if not reuse:
        rhs(x, u, c, k1)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k1[i]
    xt[3], xt[4] = xm, vm
    rhs(xt, u, c, k2)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k2[i]
    xt[3], xt[4] = xm, vm
    rhs(xt, u, c, k3)
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    xt[3], xt[4] = xv, vv
    rhs(xt, u, c, k4)
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    x[3], x[4] = xv, vv


@jit_inline
def closed_loop_template(rhs, outputs, args, subcycled_step=rk4_subcycled_spool_step, split_step=rk4_friction_step):
    """The loop of the module docstring; ``args`` is the tuple packed by :func:`shaketable.simulate.simulate`.

    ``subcycled_step`` and ``split_step`` integrate a substep with and without
    the spool sub-cycled (default the RK4 steps of this module; a model that
    integrates part of itself exactly passes its own, e.g.
    :mod:`shaketable.plants.exponential`).

    ``args = (c, x0, u2, ac, bc, cc, dc, flow, adapt, r_held, r_column, r_shift, meas_idx, noise, delay, extra,
    i_limit, ratio, nsub, nf, f0, dt, hist)`` (the reference channels: :class:`shaketable.simulate.ReferenceSources`);
    ``flow`` is empty or :meth:`FlowLinearisation.as_array
    <shaketable.controllers.flow_linearisation.FlowLinearisation.as_array>`, ``adapt`` empty or
    :meth:`FeedforwardAdaptation.as_array <shaketable.controllers.adaptation.FeedforwardAdaptation.as_array>`;
    ``nf`` > 1 sub-cycles the spool (:func:`rk4_subcycled_spool_step`) when there is friction.
    ``hist`` (N × (n_outputs + 4)) receives the outputs, the valve current,
    a saturation flag, the controller's command (before the delay) and θ per sample.
    """
    (c, x0, u2, ac, bc, cc, dc, flow, adapt, r_held, r_column, r_shift, meas_idx, noise, delay, extra, i_limit,
     ratio, nsub, nf, f0, dt, hist) = args
    subcycle = f0 > 0.0 and nf > 1
    n = x0.size
    n_out = hist.shape[1] - 4
    n_ref = r_column.size
    n_meas = meas_idx.size
    x = x0.copy()
    xc = np.zeros(ac.shape[0])
    xc_new = np.zeros(ac.shape[0])
    v = np.zeros(n_ref + n_meas)
    u = np.zeros(2)
    u[1] = u2
    y = np.zeros(n_out)
    line = np.zeros(delay + 1)  # commands waiting for the valve, oldest first
    k1, k2, k3, k4, xt = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    h = dt / nsub
    cmd = 0.0
    applied = 0.0
    theta = 1.0
    power = adapt[8] if adapt.size else 0.0
    s1 = 0.0  # the regressor biquad's states (transposed direct form II)
    s2 = 0.0
    for k in range(hist.shape[0]):
        rhs(x, u, c, k1)
        outputs(x, k1, c, y)
        if k % ratio == 0:
            for j in range(n_ref):
                v[j] = r_held[r_column[j], k + r_shift[j]]
            for j in range(n_meas):
                v[n_ref + j] = y[meas_idx[j]] + noise[k, j]
            cmd = 0.0
            for j in range(v.size):
                cmd += dc[0, j] * v[j]
            for j in range(xc.size):
                cmd += cc[0, j] * xc[j]
            for i in range(xc.size):
                acc = 0.0
                for j in range(v.size):
                    acc += bc[i, j] * v[j]
                for j in range(xc.size):
                    acc += ac[i, j] * xc[j]
                xc_new[i] = acc
            xc[:] = xc_new
            if adapt.size:
                ff = 0.0
                for j in range(int(adapt[0]), int(adapt[1])):
                    ff += dc[0, j] * v[j]
                cmd += (theta - 1.0) * ff
                ref = v[int(adapt[2])]
                phi = adapt[9] * ref + s1
                s1 = adapt[10] * ref - adapt[12] * phi + s2
                s2 = adapt[11] * ref - adapt[13] * phi
                power += adapt[4] * (phi * phi - power)
                theta += adapt[4] * (ref - v[int(adapt[3])]) * phi / (power + adapt[5])
                theta = min(max(theta, adapt[6]), adapt[7])
            if flow.size:
                cmd *= flow_linearising_gain(cmd, v[n_ref + int(flow[0])] + flow[1], flow[2], flow[3], flow[4], flow[5])
            for j in range(delay):
                line[j] = line[j + 1]
            line[delay] = cmd
            applied = line[0]
        current = applied + extra[k]
        sat = 0.0
        if current > i_limit:
            current, sat = i_limit, 1.0
        elif current < -i_limit:
            current, sat = -i_limit, 1.0
        u[0] = current
        for j in range(n_out):
            hist[k, j] = y[j]
        hist[k, n_out] = current
        hist[k, n_out + 1] = sat
        hist[k, n_out + 2] = cmd
        hist[k, n_out + 3] = theta
        for j in range(nsub):
            if subcycle:
                # The first substep starts from the derivative the outputs were read from: it
                # differs only in the spool's rows, which the sub-cycled step does not use.
                subcycled_step(rhs, x, u, c, h, f0, nf, k1, k2, k3, k4, xt, j == 0)
            else:
                split_step(rhs, x, u, c, h, f0, k1, k2, k3, k4, xt)
