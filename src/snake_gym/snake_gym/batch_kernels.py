"""Compiled kernels of the batched environment (:mod:`snake_gym.batched`; numba, no validation).

The one-robot pieces of :func:`snake_gym.batch_lanes.step_batch`, which advances B robots by
one control period each and computes their observations, rewards and episode ends
(:mod:`snake_gym.layout`) in one call, so Python is paid once per batch step, not once per
robot (:mod:`snake_gym.batch_lanes` steps them in lanes of 16 with the same arithmetic).

Physics, per robot, equal to the single-robot kernels:

* exact mode: :func:`snake_sim.integrator.rk4_hold`. :func:`derivative` is
  ``derivative_into`` (``link_terms``, ``reduced_terms``, ``solve2`` and the power terms of
  :mod:`snake_model.kernels` / :mod:`snake_sim.integrator`) fused into one head-to-tail loop
  that allocates nothing: the joint terms of ``reduced_terms`` at joint j are added at link
  j+1, right after link j's own terms, so every sum is taken in the same order and the
  result is the same to the bit when the sines and cosines are. :func:`sweep` is
  ``side_force_sweep`` into a given array. The side forces are computed once, at the end of
  the period (what the reward needs); ``rk4_hold`` also computes them after every physics
  step for its slip count, which changes nothing in the state.
* coulomb mode: :func:`snake_sim.contact.coulomb_hold`. While no wheel slides and the exact
  model's side forces are within mu m g, its physics step is the exact RK4 step (the same
  arithmetic as above, the forces after every step for the check). At the first step of a
  period where that fails (or from the start when a wheel slides), the rest of the period
  is handed to ``coulomb_hold`` itself: a fresh call from that state recomputes the same
  first stage and forces and warm-starts its impulses from them, exactly as the running
  call does after a sticking step, so the period is the one ``coulomb_hold`` gives.

Sines and cosines (``poly``). ``poly=False`` calls libm (``math.cos``, ``math.sin``, as the
single-robot kernels do): the batch is then bit-equal to them. ``poly=True`` (the default of
the env) uses :func:`sincos`: one Cody-Waite reduction by pi/2 (pi/2 split in three parts of
33, 33 and 53 bits, so k pi/2 is exact for |k| < 2^20) and the Taylor series of sin and cos
on |r| <= pi/4 to r^17 and r^18 (truncation below 1e-19), within one ulp of libm; over 100
steps the batch stays within 1e-12 of the libm kernels in the exact mode, 1e-11 in the
coulomb mode (stick-slip transitions amplify the last bits; test/test_gym_batched.py).
Beyond |theta| > ``POLY_MAX_RAD`` libm is used.

Observation, reward and divergence: :func:`observe_into`, :func:`reward_terms`,
:func:`divergence_code` are :func:`snake_gym.layout.observe`, ``reward`` and ``divergence``
with the same operations in the same order (``np.mean`` is numpy's pairwise sum,
:func:`pairwise_sum`), so they equal them to the bit for the same state.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
from numba import njit

from snake_model import kernels as K
from snake_sim.contact import coulomb_hold

__all__ = [
    "DIV_JOINT",
    "DIV_NONE",
    "DIV_NONFINITE",
    "DIV_REFUSED",
    "DIV_SPEED",
    "N_ROBOT_PARAMS",
    "N_TERMS",
    "SETTINGS",
    "POLY_MAX_RAD",
    "derivative",
    "all_finite",
    "divergence_code",
    "observe_into",
    "pairwise_sum",
    "progress_along",
    "reset_robot",
    "reward_terms",
    "rk4_step",
    "robot_period",
    "score",
    "sincos",
    "sweep",
]

C_COS, C_SIN, C_F0, C_F1, C_W0, C_W1, C_S, C_THD, C_BS, C_BTH = (
    K.C_COS, K.C_SIN, K.C_F0, K.C_F1, K.C_W0, K.C_W1, K.C_S, K.C_THD, K.C_BS, K.C_BTH)


def _split_pio2() -> tuple[float, float, float]:
    """pi/2 = A + B + C with A, B of 33 significant bits (so k A, k B are exact for
    |k| < 2^20) and C the rest rounded to double (from 50 decimal digits of pi)."""
    getcontext().prec = 60
    pio2 = Decimal("3.14159265358979323846264338327950288419716939937510") / 2
    a = Decimal(math.floor(pio2 * 2 ** 32)) / 2 ** 32
    b = Decimal(math.floor((pio2 - a) * 2 ** 66)) / 2 ** 66
    return float(a), float(b), float(pio2 - a - b)


PIO2_A, PIO2_B, PIO2_C = _split_pio2()
TWO_OVER_PI = 2.0 / math.pi
#: Above this |theta| [rad] :func:`sincos` calls libm (k pi/2 stays exact far beyond).
POLY_MAX_RAD = 1.0e5
# Taylor coefficients (-1)^k / (2k+1)! and (-1)^k / (2k)!
S3, S5, S7, S9, S11, S13, S15, S17 = (
    (-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 9))
C4, C6, C8, C10, C12, C14, C16, C18 = (
    (-1.0) ** k / math.factorial(2 * k) for k in range(2, 10))

#: Why an episode ended, as :func:`snake_gym.layout.divergence` says it (and the env's
#: "the physics refused the period": the state became non-finite, restored).
DIV_NONE, DIV_NONFINITE, DIV_SPEED, DIV_JOINT, DIV_REFUSED = range(5)

#: Per-robot parameters (columns of ``robot``): coulomb flag, mu, f_ref [N], goal origin
#: (x, y) [m], goal direction (ux, uy).
R_COULOMB, R_MU, R_FREF, R_OX, R_OY, R_UX, R_UY = range(7)
N_ROBOT_PARAMS = 7
#: Reward terms (columns of ``terms``): total, progress, side-force cost, torque cost,
#: divergence penalty [m].
N_TERMS = 5


@njit(cache=True, inline="always")
def sincos(x, poly):
    """(cos x, sin x): libm when ``poly`` is False (module docstring)."""
    if not poly or abs(x) > POLY_MAX_RAD:
        return math.cos(x), math.sin(x)
    k = math.floor(x * TWO_OVER_PI + 0.5)
    r = ((x - k * PIO2_A) - k * PIO2_B) - k * PIO2_C
    z = r * r
    s = r + r * z * (S3 + z * (S5 + z * (S7 + z * (S9 + z * (S11 + z * (S13 + z * (
        S15 + z * S17)))))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (C4 + z * (C6 + z * (C8 + z * (C10 + z * (
        C12 + z * (C14 + z * (C16 + z * C18))))))))
    q = k & 3
    if q == 0:
        return c, s
    if q == 1:
        return -s, c
    if q == 2:
        return -c, -s
    return s, -c


# Over 100 lines would be a split: kept whole because it is the fused derivative (the loop's
# dozen running sums would be passed between parts at every link of every stage).
@njit(cache=True)
def derivative(z, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, zd):
    """dz/dt of the augmented state into ``zd`` (n + 6,), the link terms into ``T`` (n, 10)
    (the columns of :func:`snake_model.kernels.link_terms`); returns r_ddot (2 floats).

    ``derivative_into`` of :mod:`snake_sim.integrator` fused into one loop (module docstring).
    """
    n = z.shape[0] - 6
    inv_l = 1.0 / l
    ax = 0.0
    ay = 0.0
    v0x, v0y = 1.0, 0.0
    v1x, v1y = 0.0, 1.0
    vx, vy = z[n + 2], z[n + 3]
    M00 = 0.0
    M01 = 0.0
    M11 = 0.0
    h0 = 0.0
    h1 = 0.0
    b0 = 0.0
    b1 = 0.0
    p_joint = 0.0
    p_diss = 0.0
    F0p = 0.0
    F1p = 0.0
    thd_prev = 0.0
    for i in range(n):  # first, so that no call spills the recursion's registers
        c, s = sincos(z[i], poly)
        T[i, C_COS] = c
        T[i, C_SIN] = s
    for i in range(n):
        c = T[i, C_COS]
        s = T[i, C_SIN]
        s0 = c * v0x + s * v0y
        u0 = -s * v0x + c * v0y
        s1 = c * v1x + s * v1y
        u1 = -s * v1x + c * v1y
        v0x, v0y = s0 * c + u0 * s, s0 * s - u0 * c
        v1x, v1y = s1 * c + u1 * s, s1 * s - u1 * c
        sp = c * vx + s * vy
        u = -s * vx + c * vy
        thd = u * inv_l
        vx, vy = sp * c + u * s, sp * s - u * c
        sdb = c * ax + s * ay + thd * u
        udb = -s * ax + c * ay - thd * sp
        ae = sdb + u * thd
        an = sp * thd - udb
        ax, ay = ae * c - an * s, ae * s + an * c
        F0 = u0 * inv_l
        F1 = u1 * inv_l
        bth = udb * inv_l
        T[i, C_F0] = F0
        T[i, C_F1] = F1
        T[i, C_W0] = s0
        T[i, C_W1] = s1
        T[i, C_S] = sp
        T[i, C_THD] = thd
        T[i, C_BS] = sdb
        T[i, C_BTH] = bth
        zd[i] = thd
        # reduced_terms: joint i-1 (after link i-1's terms), then link i
        p_diss += D_xy * sp * sp + D_theta * thd * thd
        if i > 0:
            dF0 = F0 - F0p
            dF1 = F1 - F1p
            fj = D_phi * (thd - thd_prev)
            h0 += dF0 * fj
            h1 += dF1 * fj
            b0 += dF0 * tau[i - 1]
            b1 += dF1 * tau[i - 1]
            phd = thd - thd_prev
            p_joint += tau[i - 1] * phd
            p_diss += D_phi * phd * phd
        M00 += m * s0 * s0 + J * F0 * F0
        M01 += m * s0 * s1 + J * F0 * F1
        M11 += m * s1 * s1 + J * F1 * F1
        gs = m * sdb + D_xy * sp
        gt = J * bth + D_theta * thd
        h0 += s0 * gs + F0 * gt
        h1 += s1 * gs + F1 * gt
        F0p = F0
        F1p = F1
        thd_prev = thd
    r0 = b0 - h0
    r1 = b1 - h1
    det = M00 * M11 - M01 * M01
    rdd0 = (M11 * r0 - M01 * r1) / det
    rdd1 = (M00 * r1 - M01 * r0) / det
    zd[n] = z[n + 2]
    zd[n + 1] = z[n + 3]
    zd[n + 2] = rdd0
    zd[n + 3] = rdd1
    zd[n + 4] = p_joint
    zd[n + 5] = p_diss
    return rdd0, rdd1


@njit(cache=True)
def sweep(T, rdd0, rdd1, tau, m, l, J, D_xy, D_theta, D_phi, f):
    """Side forces f (n,) [N] into ``f``: :func:`snake_model.kernels.side_force_sweep`."""
    n = T.shape[0]
    Lx = 0.0
    Ly = 0.0
    inv_l = 1.0 / l
    te_rear = 0.0
    for i in range(n - 1, -1, -1):
        c = T[i, C_COS]
        s = T[i, C_SIN]
        sp = T[i, C_S]
        thd = T[i, C_THD]
        thdd = T[i, C_F0] * rdd0 + T[i, C_F1] * rdd1 + T[i, C_BTH]
        sd = T[i, C_W0] * rdd0 + T[i, C_W1] * rdd1 + T[i, C_BS]
        if i > 0:
            te_front = -D_phi * (thd - T[i - 1, C_THD])
            te_front += tau[i - 1]
        else:
            te_front = 0.0
        an = sp * thd
        nuL = -s * Lx + c * Ly
        fi = m * an - 2.0 * nuL - (J * thdd + D_theta * thd - te_front + te_rear) * inv_l
        f[i] = fi
        ge = -D_xy * sp - m * sd
        gn = fi - m * an
        Lx += ge * c - gn * s
        Ly += ge * s + gn * c
        te_rear = te_front


@njit(cache=True)
def rk4_step(z, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, poly, T, k1, k2, k3, k4, zt):
    """One RK4 step in place (:func:`snake_sim.integrator.rk4_step`): ``k1`` holds f(z) on
    entry and f(z_new) on return, ``T`` the link terms at z_new; returns r_ddot there."""
    nz = z.shape[0]
    half = 0.5 * dt_s
    sixth = dt_s / 6.0
    for i in range(nz):
        zt[i] = z[i] + half * k1[i]
    derivative(zt, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, k2)
    for i in range(nz):
        zt[i] = z[i] + half * k2[i]
    derivative(zt, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, k3)
    for i in range(nz):
        zt[i] = z[i] + dt_s * k3[i]
    derivative(zt, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, k4)
    for i in range(nz):
        z[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return derivative(z, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, k1)


@njit(cache=True)
def _exact_period(z, tau, n_steps, dt_s, prm, poly, f, zd, ws, T):
    """The exact mode's period (``rk4_hold``): state, dz/dt and side forces at its end."""
    m, l, J, D_xy, D_theta, D_phi = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    k1, k2, k3, k4, zt = ws[0], ws[1], ws[2], ws[3], ws[4]
    rdd0, rdd1 = derivative(z, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, k1)
    for _ in range(n_steps):
        rdd0, rdd1 = rk4_step(z, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, poly, T, k1, k2,
                              k3, k4, zt)
    sweep(T, rdd0, rdd1, tau, m, l, J, D_xy, D_theta, D_phi, f)
    for i in range(z.shape[0]):
        zd[i] = k1[i]


@njit(cache=True)
def _coulomb_period(z, thd, tau, n_steps, dt_s, prm, mu, g, poly, sliding, lam, f, u, zd,
                    stats, ws, T, fw):
    """The coulomb mode's period (``coulomb_hold``; module docstring for the hand-over)."""
    m, l, J, D_xy, D_theta, D_phi, f_max = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], \
        prm[6]
    n = thd.shape[0]
    k1, k2, k3, k4, zt = ws[0], ws[1], ws[2], ws[3], ws[4]
    limit = mu * m * g
    for i in range(n):
        if sliding[i]:
            coulomb_hold(z, thd, tau, n_steps, dt_s, m, l, J, D_xy, D_theta, D_phi, f_max, mu,
                         mu, g, False, sliding, lam, f, u, zd, stats)
            return
    rdd0, rdd1 = derivative(z, tau, m, l, J, D_xy, D_theta, D_phi, poly, T, k1)
    sweep(T, rdd0, rdd1, tau, m, l, J, D_xy, D_theta, D_phi, fw)
    for j in range(n_steps):
        for i in range(n):
            if abs(fw[i]) > limit:
                coulomb_hold(z, thd, tau, n_steps - j, dt_s, m, l, J, D_xy, D_theta, D_phi,
                             f_max, mu, mu, g, False, sliding, lam, f, u, zd, stats)
                return
        rdd0, rdd1 = rk4_step(z, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, poly, T, k1, k2,
                              k3, k4, zt)
        sweep(T, rdd0, rdd1, tau, m, l, J, D_xy, D_theta, D_phi, fw)
    for i in range(n):
        thd[i] = k1[i]
        u[i] = 0.0
        f[i] = max(-limit, min(limit, fw[i]))
    for i in range(z.shape[0]):
        zd[i] = k1[i]


@njit(cache=True)
def _pairwise_leaf(a, start, count):
    """numpy's pairwise sum of a block of at most 128 entries (8 accumulators)."""
    if count < 8:
        res = 0.0
        for i in range(start, start + count):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    while i < count - count % 8:
        j = start + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        res += a[start + i]
        i += 1
    return res


@njit(cache=True)
def pairwise_sum(a, start, count):
    """sum(a[start:start + count]) as numpy's add.reduce takes it: blocks of <= 128 summed
    with 8 accumulators, larger ranges split in two (n/2 rounded down to a multiple of 8) and
    the halves added; the split tree is walked with explicit stacks (numba's cache does not
    keep recursive functions safely)."""
    if count <= 128:
        return _pairwise_leaf(a, start, count)
    depth = 128
    seg = np.empty((depth, 3), np.int64)  # start, count, visited
    vals = np.empty(depth)
    top = 0
    nv = 0
    seg[0, 0], seg[0, 1], seg[0, 2] = start, count, 0
    top = 1
    while top > 0:
        top -= 1
        s0, c0, visited = seg[top, 0], seg[top, 1], seg[top, 2]
        if c0 <= 128:
            vals[nv] = _pairwise_leaf(a, s0, c0)
            nv += 1
        elif visited:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
        else:
            n2 = c0 // 2
            n2 -= n2 % 8
            seg[top, 0], seg[top, 1], seg[top, 2] = s0, c0, 1
            seg[top + 1, 0], seg[top + 1, 1], seg[top + 1, 2] = s0 + n2, c0 - n2, 0
            seg[top + 2, 0], seg[top + 2, 1], seg[top + 2, 2] = s0, n2, 0
            top += 3
    return vals[0]


@njit(cache=True)
def _mean_sq_ratio(x, scale, work):
    """np.mean((x / scale) ** 2), ``work`` (>= len(x),) scratch."""
    n = x.shape[0]
    for i in range(n):
        q = x[i] / scale
        work[i] = q * q
    return pairwise_sum(work, 0, n) / n


@njit(cache=True)
def reward_terms(progress_m, f, tau, f_ref_N, period_s, w_f, w_tau, tau_max, penalty_m,
                 diverged, work, out):
    """:func:`snake_gym.layout.reward` into ``out`` (total, progress, side, torque, penalty)."""
    side = period_s * w_f * _mean_sq_ratio(f, f_ref_N, work)
    torque = period_s * w_tau * _mean_sq_ratio(tau, tau_max, work)
    penalty = penalty_m if diverged else 0.0
    out[0] = progress_m - side - torque - penalty
    out[1] = progress_m
    out[2] = side
    out[3] = torque
    out[4] = penalty


@njit(cache=True)
def observe_into(z, zd, robot, lookahead_m, obs):
    """:func:`snake_gym.layout.observe` of the state ``z`` (phi_dot from ``zd``'s theta_dot)."""
    n = z.shape[0] - 6
    for j in range(n - 1):
        obs[j] = z[j + 1] - z[j]
        obs[n - 1 + j] = zd[j + 1] - zd[j]
    c, s = math.cos(z[0]), math.sin(z[0])
    vx, vy = z[n + 2], z[n + 3]
    ox, oy, ux, uy = robot[R_OX], robot[R_OY], robot[R_UX], robot[R_UY]
    sl = (z[n] - ox) * ux + (z[n + 1] - oy) * uy + lookahead_m
    dx = (ox + sl * ux) - z[n]
    dy = (oy + sl * uy) - z[n + 1]
    k = 2 * (n - 1)
    obs[k] = c * vx + s * vy
    obs[k + 1] = -s * vx + c * vy
    obs[k + 2] = c * dx + s * dy
    obs[k + 3] = -s * dx + c * dy


@njit(cache=True)
def divergence_code(z, max_speed, max_phi):
    """:func:`snake_gym.layout.divergence` as a code (DIV_NONE, DIV_NONFINITE, ...)."""
    n = z.shape[0] - 6
    for i in range(n + 4):
        if not math.isfinite(z[i]):
            return DIV_NONFINITE
    if math.hypot(z[n + 2], z[n + 3]) > max_speed:
        return DIV_SPEED
    phi_max = 0.0
    for j in range(n - 1):
        a = abs(z[j + 1] - z[j])
        if a > phi_max:
            phi_max = a
    if phi_max > max_phi:
        return DIV_JOINT
    return DIV_NONE


@njit(cache=True)
def all_finite(a):
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@njit(cache=True)
def progress_along(z, robot):
    """s(r) = (r - origin) . u [m] of the state ``z``."""
    n = z.shape[0] - 6
    return (z[n] - robot[R_OX]) * robot[R_UX] + (z[n + 1] - robot[R_OY]) * robot[R_UY]


#: Floats of the batch's settings (``setting`` of :func:`step_batch`), in this order.
SETTINGS = ("dt_s", "control_period_s", "lookahead_m", "w_side_force_mps", "w_torque_mps",
            "tau_max_Nm", "divergence_penalty_m", "max_head_speed_mps", "max_joint_angle_rad",
            "g_mps2")
S_DT, S_PERIOD, S_LOOK, S_WF, S_WTAU, S_TAUMAX, S_PEN, S_VMAX, S_PHIMAX, S_G = range(10)


@njit(cache=True)
def robot_period(b, Z, ZD, F, THD, SL, LAM, U, tau, n_steps, robot, prm, setting, poly, stats, ws,
            T, fw):
    """Advance robot b by ``n_steps`` physics steps with ``tau`` held (its contact mode)."""
    if robot[b, R_COULOMB] != 0.0:
        _coulomb_period(Z[b], THD[b], tau, n_steps, setting[S_DT], prm, robot[b, R_MU],
                        setting[S_G], poly, SL[b], LAM[b], F[b], U[b], ZD[b], stats, ws, T, fw)
    else:
        _exact_period(Z[b], tau, n_steps, setting[S_DT], prm, poly, F[b], ZD[b], ws, T)


@njit(cache=True)
def reset_robot(b, z0, Z, ZD, F, THD, SL, LAM, U, robot, prm, setting, poly, stats, ws, T,
                 fw, zero_tau):
    """Robot b at the start state ``z0`` with zero torque (``Simulator.reset``); the goal
    line through its head; returns s(r) there."""
    n = THD.shape[1]
    for i in range(z0.shape[0]):
        Z[b, i] = z0[i]
    for i in range(n):
        SL[b, i] = False
        LAM[b, i] = 0.0
        THD[b, i] = 0.0
        U[b, i] = 0.0
    robot_period(b, Z, ZD, F, THD, SL, LAM, U, zero_tau, 0, robot, prm, setting, poly, stats, ws,
            T, fw)
    robot[b, R_OX] = Z[b, n]
    robot[b, R_OY] = Z[b, n + 1]
    return progress_along(Z[b], robot[b])


@njit(cache=True)
def score(b, Z, F, tau, robot, s_prev, setting, refused, work, terms):
    """Robot b's episode-end code and reward terms after its period (the env's rules:
    :meth:`snake_gym.env.WheeledSnakeEnv.step`); updates ``s_prev`` while it runs."""
    z = Z[b]
    n = z.shape[0] - 6
    code = DIV_REFUSED if refused else divergence_code(z, setting[S_VMAX], setting[S_PHIMAX])
    period, w_f, w_tau = setting[S_PERIOD], setting[S_WF], setting[S_WTAU]
    tau_max, pen = setting[S_TAUMAX], setting[S_PEN]
    f_ref = robot[b, R_FREF]
    if code == DIV_NONE:
        s = progress_along(z, robot[b])
        reward_terms(s - s_prev[b], F[b], tau, f_ref, period, w_f, w_tau, tau_max, pen, False,
                     work, terms[b])
        s_prev[b] = s
        return code
    progress = 0.0
    if not refused and math.isfinite(z[n] + z[n + 1]):
        progress = progress_along(z, robot[b]) - s_prev[b]
    reward_terms(progress, F[b], tau, f_ref, period, w_f, w_tau, tau_max, pen, True, work,
                 terms[b])
    return code
