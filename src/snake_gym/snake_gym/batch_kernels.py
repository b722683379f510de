"""Compiled kernels of the batched environment (:mod:`snake_gym.batched`; numba, no validation).

One call of :func:`step_batch` advances B robots by one control period each and computes
their observations, rewards and episode ends (:mod:`snake_gym.layout`), so Python is paid
once per batch step, not once per robot.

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
on |r| <= pi/4 to r^17 and r^18 (truncation below 1e-19), within about one ulp of libm; it
holds 100 steps of the batch within 1e-12 of the libm kernels (test/test_gym_batched.py).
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
from snake_sim.contact import N_STATS, coulomb_hold

__all__ = [
    "DIV_JOINT",
    "DIV_NONE",
    "DIV_NONFINITE",
    "DIV_REFUSED",
    "DIV_SPEED",
    "N_ROBOT_PARAMS",
    "N_TERMS",
    "POLY_MAX_RAD",
    "derivative",
    "divergence_code",
    "observe_into",
    "pairwise_sum",
    "reward_terms",
    "rk4_step",
    "sincos",
    "step_batch",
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
def _finite(a):
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@njit(cache=True)
def _progress(z, robot):
    """s(r) = (r - origin) . u [m] of the state ``z``."""
    n = z.shape[0] - 6
    return (z[n] - robot[R_OX]) * robot[R_UX] + (z[n + 1] - robot[R_OY]) * robot[R_UY]


#: Floats of the batch's settings (``setting`` of :func:`step_batch`), in this order.
SETTINGS = ("dt_s", "control_period_s", "lookahead_m", "w_side_force_mps", "w_torque_mps",
            "tau_max_Nm", "divergence_penalty_m", "max_head_speed_mps", "max_joint_angle_rad",
            "g_mps2")
S_DT, S_PERIOD, S_LOOK, S_WF, S_WTAU, S_TAUMAX, S_PEN, S_VMAX, S_PHIMAX, S_G = range(10)


@njit(cache=True)
def _period(b, Z, ZD, F, THD, SL, LAM, U, tau, n_steps, robot, prm, setting, poly, stats, ws,
            T, fw):
    """Advance robot b by ``n_steps`` physics steps with ``tau`` held (its contact mode)."""
    if robot[b, R_COULOMB] != 0.0:
        _coulomb_period(Z[b], THD[b], tau, n_steps, setting[S_DT], prm, robot[b, R_MU],
                        setting[S_G], poly, SL[b], LAM[b], F[b], U[b], ZD[b], stats, ws, T, fw)
    else:
        _exact_period(Z[b], tau, n_steps, setting[S_DT], prm, poly, F[b], ZD[b], ws, T)


@njit(cache=True)
def _reset_robot(b, z0, Z, ZD, F, THD, SL, LAM, U, robot, prm, setting, poly, stats, ws, T,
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
    _period(b, Z, ZD, F, THD, SL, LAM, U, zero_tau, 0, robot, prm, setting, poly, stats, ws,
            T, fw)
    robot[b, R_OX] = Z[b, n]
    robot[b, R_OY] = Z[b, n + 1]
    return _progress(Z[b], robot[b])


@njit(cache=True)
def _score(b, Z, F, tau, robot, s_prev, setting, refused, work, terms):
    """Robot b's episode-end code and reward terms after its period (the env's rules:
    :meth:`snake_gym.env.WheeledSnakeEnv.step`); updates ``s_prev`` while it runs."""
    z = Z[b]
    n = z.shape[0] - 6
    code = DIV_REFUSED if refused else divergence_code(z, setting[S_VMAX], setting[S_PHIMAX])
    period, w_f, w_tau = setting[S_PERIOD], setting[S_WF], setting[S_WTAU]
    tau_max, pen = setting[S_TAUMAX], setting[S_PEN]
    f_ref = robot[b, R_FREF]
    if code == DIV_NONE:
        s = _progress(z, robot[b])
        reward_terms(s - s_prev[b], F[b], tau, f_ref, period, w_f, w_tau, tau_max, pen, False,
                     work, terms[b])
        s_prev[b] = s
        return code
    progress = 0.0
    if not refused and math.isfinite(z[n] + z[n + 1]):
        progress = _progress(z, robot[b]) - s_prev[b]
    reward_terms(progress, F[b], tau, f_ref, period, w_f, w_tau, tau_max, pen, True, work,
                 terms[b])
    return code


# ------------------------------------------------------------------ lanes
# The batch's robots are stepped LANES at a time with the robot index innermost: each loop
# over the lanes holds LANES independent chains of the head-to-tail recursion (one robot's
# derivative is one long dependency chain), and the work arrays are flat with the lane count
# a compile-time constant, so that the compiler sees every access of a loop as a constant
# offset from one base and overlaps or vectorizes the lanes. Every lane does the operations
# of derivative / sweep / rk4_step above, in the same order (bit-equal results).

#: Robots per lane group.
LANES = 16
#: Slots per link in the flat link array G ((n + 1) * _NS * LANES): the 10 columns of
#: link_terms (K.C_COS ...), the recursion state entering the link (8; reused by the sweep
#: for its running force and torque), the side force.
_NS = 20
_REC = 10
_FS = 18
#: Running sums of the reduced terms per lane (ACC, _NACC * LANES).
_NACC = 9


@njit(cache=True)
def _trig_lanes(zs, n, poly, G):
    """cos, sin of theta_i of every lane into G (:func:`sincos`'s arithmetic, branch-free)."""
    LN = LANES
    for i in range(n):
        zi = i * LN
        gi = i * _NS * LN
        if not poly:
            for b in range(LN):
                G[gi + C_COS * LN + b] = math.cos(zs[zi + b])
                G[gi + C_SIN * LN + b] = math.sin(zs[zi + b])
            continue
        for b in range(LN):
            xb = zs[zi + b]
            k = np.floor(xb * TWO_OVER_PI + 0.5)
            r = ((xb - k * PIO2_A) - k * PIO2_B) - k * PIO2_C
            z = r * r
            s = r + r * z * (S3 + z * (S5 + z * (S7 + z * (S9 + z * (S11 + z * (S13 + z * (
                S15 + z * S17)))))))
            hz = 0.5 * z
            w = 1.0 - hz
            c = w + (((1.0 - w) - hz) + z * z * (C4 + z * (C6 + z * (C8 + z * (C10 + z * (
                C12 + z * (C14 + z * (C16 + z * C18))))))))
            q = k - 4.0 * np.floor(0.25 * k)
            odd = q == 1.0 or q == 3.0
            sv = c if odd else s
            cv = s if odd else c
            G[gi + C_SIN * LN + b] = -sv if q >= 2.0 else sv
            G[gi + C_COS * LN + b] = -cv if (q == 1.0 or q == 2.0) else cv
        for b in range(LN):
            if abs(zs[zi + b]) > POLY_MAX_RAD:
                G[gi + C_COS * LN + b] = math.cos(zs[zi + b])
                G[gi + C_SIN * LN + b] = math.sin(zs[zi + b])


@njit(cache=True)
def _links_lanes(zs, n, l, G):
    """link_terms of every lane (state ``zs``, flat (n + 6) * LANES) into G."""
    LN = LANES
    inv_l = 1.0 / l
    R = _REC * LN
    for b in range(LN):
        G[R + b] = 1.0
        G[R + LN + b] = 0.0
        G[R + 2 * LN + b] = 0.0
        G[R + 3 * LN + b] = 1.0
        G[R + 4 * LN + b] = zs[(n + 2) * LN + b]
        G[R + 5 * LN + b] = zs[(n + 3) * LN + b]
        G[R + 6 * LN + b] = 0.0
        G[R + 7 * LN + b] = 0.0
    for i in range(n):
        g = i * _NS * LN
        r = g + R
        q = r + _NS * LN
        for b in range(LN):
            c = G[g + C_COS * LN + b]
            s = G[g + C_SIN * LN + b]
            v0x, v0y = G[r + b], G[r + LN + b]
            v1x, v1y = G[r + 2 * LN + b], G[r + 3 * LN + b]
            vx, vy = G[r + 4 * LN + b], G[r + 5 * LN + b]
            ax, ay = G[r + 6 * LN + b], G[r + 7 * LN + b]
            s0 = c * v0x + s * v0y
            u0 = -s * v0x + c * v0y
            s1 = c * v1x + s * v1y
            u1 = -s * v1x + c * v1y
            G[q + b] = s0 * c + u0 * s
            G[q + LN + b] = s0 * s - u0 * c
            G[q + 2 * LN + b] = s1 * c + u1 * s
            G[q + 3 * LN + b] = s1 * s - u1 * c
            sp = c * vx + s * vy
            u = -s * vx + c * vy
            thd = u * inv_l
            G[q + 4 * LN + b] = sp * c + u * s
            G[q + 5 * LN + b] = sp * s - u * c
            sdb = c * ax + s * ay + thd * u
            udb = -s * ax + c * ay - thd * sp
            ae = sdb + u * thd
            an = sp * thd - udb
            G[q + 6 * LN + b] = ae * c - an * s
            G[q + 7 * LN + b] = ae * s + an * c
            G[g + C_F0 * LN + b] = u0 * inv_l
            G[g + C_F1 * LN + b] = u1 * inv_l
            G[g + C_W0 * LN + b] = s0
            G[g + C_W1 * LN + b] = s1
            G[g + C_S * LN + b] = sp
            G[g + C_THD * LN + b] = thd
            G[g + C_BS * LN + b] = sdb
            G[g + C_BTH * LN + b] = udb * inv_l


@njit(cache=True, inline="always")
def _reduce_link(i, joint, tau_c, m, J, D_xy, D_theta, D_phi, G, ACC):
    """Link i's terms (and joint i-1's when ``joint``) of reduced_terms into the lanes' sums
    (one loop over the lanes; ``joint`` is fixed per call, so the loop has no branch)."""
    LN = LANES
    g = i * _NS * LN
    p = g - _NS * LN
    t = (i - 1) * LN
    for b in range(LN):
        F0 = G[g + C_F0 * LN + b]
        F1 = G[g + C_F1 * LN + b]
        s0 = G[g + C_W0 * LN + b]
        s1 = G[g + C_W1 * LN + b]
        sp = G[g + C_S * LN + b]
        thd = G[g + C_THD * LN + b]
        p_diss = ACC[8 * LN + b] + (D_xy * sp * sp + D_theta * thd * thd)
        h0, h1 = ACC[3 * LN + b], ACC[4 * LN + b]
        if joint:
            thd_prev = G[p + C_THD * LN + b]
            dF0 = F0 - G[p + C_F0 * LN + b]
            dF1 = F1 - G[p + C_F1 * LN + b]
            fj = D_phi * (thd - thd_prev)
            h0 += dF0 * fj
            h1 += dF1 * fj
            ta = tau_c[t + b]
            ACC[5 * LN + b] += dF0 * ta
            ACC[6 * LN + b] += dF1 * ta
            phd = thd - thd_prev
            ACC[7 * LN + b] += ta * phd
            p_diss += D_phi * phd * phd
        ACC[8 * LN + b] = p_diss
        ACC[b] += m * s0 * s0 + J * F0 * F0
        ACC[LN + b] += m * s0 * s1 + J * F0 * F1
        ACC[2 * LN + b] += m * s1 * s1 + J * F1 * F1
        gs = m * G[g + C_BS * LN + b] + D_xy * sp
        gt = J * G[g + C_BTH * LN + b] + D_theta * thd
        ACC[3 * LN + b] = h0 + (s0 * gs + F0 * gt)
        ACC[4 * LN + b] = h1 + (s1 * gs + F1 * gt)


@njit(cache=True)
def _reduce_lanes(zs, tau_c, n, m, J, D_xy, D_theta, D_phi, G, ACC, out):
    """reduced_terms, solve2 and the power terms of every lane: dz/dt into ``out``."""
    LN = LANES
    for k in range(_NACC * LN):
        ACC[k] = 0.0
    _reduce_link(0, False, tau_c, m, J, D_xy, D_theta, D_phi, G, ACC)
    for i in range(1, n):
        _reduce_link(i, True, tau_c, m, J, D_xy, D_theta, D_phi, G, ACC)
    for i in range(n):
        g = (i * _NS + C_THD) * LN
        for b in range(LN):
            out[i * LN + b] = G[g + b]
    for b in range(LN):
        M00, M01, M11 = ACC[b], ACC[LN + b], ACC[2 * LN + b]
        r0 = ACC[5 * LN + b] - ACC[3 * LN + b]
        r1 = ACC[6 * LN + b] - ACC[4 * LN + b]
        det = M00 * M11 - M01 * M01
        out[n * LN + b] = zs[(n + 2) * LN + b]
        out[(n + 1) * LN + b] = zs[(n + 3) * LN + b]
        out[(n + 2) * LN + b] = (M11 * r0 - M01 * r1) / det
        out[(n + 3) * LN + b] = (M00 * r1 - M01 * r0) / det
        out[(n + 4) * LN + b] = ACC[7 * LN + b]
        out[(n + 5) * LN + b] = ACC[8 * LN + b]


@njit(cache=True)
def _derivative_lanes(zs, tau_c, n, prm, poly, G, ACC, out):
    """:func:`derivative` of every lane (flat (n + 6) * LANES in and out)."""
    _trig_lanes(zs, n, poly, G)
    _links_lanes(zs, n, prm[1], G)
    _reduce_lanes(zs, tau_c, n, prm[0], prm[2], prm[3], prm[4], prm[5], G, ACC, out)


@njit(cache=True, inline="always")
def _sweep_link(i, front, kd, tau_c, n, m, inv_l, J, D_xy, D_theta, D_phi, G):
    """Link i of the tail-to-head sweep for every lane (``front``: i > 0, there is a joint
    in front and a link to hand the running force to; fixed per call, no branch in the
    loop)."""
    LN = LANES
    g = i * _NS * LN
    r = g + _REC * LN  # running Lx, Ly, te_rear entering link i (from link i+1)
    q = r - _NS * LN  # ... and for link i-1
    p = g - _NS * LN
    t = (i - 1) * LN
    for b in range(LN):
        rdd0 = kd[(n + 2) * LN + b]
        rdd1 = kd[(n + 3) * LN + b]
        Lx, Ly, te_rear = G[r + b], G[r + LN + b], G[r + 2 * LN + b]
        c = G[g + C_COS * LN + b]
        s = G[g + C_SIN * LN + b]
        sp = G[g + C_S * LN + b]
        thd = G[g + C_THD * LN + b]
        thdd = G[g + C_F0 * LN + b] * rdd0 + G[g + C_F1 * LN + b] * rdd1 + G[g + C_BTH * LN + b]
        sd = G[g + C_W0 * LN + b] * rdd0 + G[g + C_W1 * LN + b] * rdd1 + G[g + C_BS * LN + b]
        te_front = 0.0
        if front:
            te_front = -D_phi * (thd - G[p + C_THD * LN + b])
            te_front += tau_c[t + b]
        an = sp * thd
        nuL = -s * Lx + c * Ly
        fi = m * an - 2.0 * nuL - (J * thdd + D_theta * thd - te_front + te_rear) * inv_l
        G[g + _FS * LN + b] = fi
        if front:
            ge = -D_xy * sp - m * sd
            gn = fi - m * an
            G[q + b] = Lx + (ge * c - gn * s)
            G[q + LN + b] = Ly + (ge * s + gn * c)
            G[q + 2 * LN + b] = te_front


@njit(cache=True)
def _sweep_lanes(G, kd, tau_c, n, prm):
    """:func:`sweep` of every lane at the r_ddot of ``kd``; f into G's force slots."""
    m, l, J, D_xy, D_theta, D_phi = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    inv_l = 1.0 / l
    last = ((n - 1) * _NS + _REC) * LANES
    for k in range(3 * LANES):
        G[last + k] = 0.0
    for i in range(n - 1, 0, -1):
        _sweep_link(i, True, kd, tau_c, n, m, inv_l, J, D_xy, D_theta, D_phi, G)
    _sweep_link(0, False, kd, tau_c, n, m, inv_l, J, D_xy, D_theta, D_phi, G)


@njit(cache=True)
def _rk4_lanes(Q, tau_c, n, dt_s, prm, poly, G, ACC):
    """:func:`rk4_step` of every lane; Q (6, (n + 6) * LANES): the state, k1..k4, the stage."""
    zc, k1, k2, k3, k4, zt = Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]
    size = zc.shape[0]
    half = 0.5 * dt_s
    sixth = dt_s / 6.0
    for j in range(size):
        zt[j] = zc[j] + half * k1[j]
    _derivative_lanes(zt, tau_c, n, prm, poly, G, ACC, k2)
    for j in range(size):
        zt[j] = zc[j] + half * k2[j]
    _derivative_lanes(zt, tau_c, n, prm, poly, G, ACC, k3)
    for j in range(size):
        zt[j] = zc[j] + dt_s * k3[j]
    _derivative_lanes(zt, tau_c, n, prm, poly, G, ACC, k4)
    for j in range(size):
        zc[j] += sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    _derivative_lanes(zc, tau_c, n, prm, poly, G, ACC, k1)


@njit(cache=True)
def _hand_over(lanes, W, live, coul, Q, G, Z, THD, SL, LAM, F, U, ZD, tau, n_left, robot,
               prm, setting, stats):
    """Coulomb lanes whose exact side forces exceed mu m g go to ``coulomb_hold`` for the
    ``n_left`` physics steps left (module docstring); their lanes stop being used."""
    LN = LANES
    nz = Z.shape[1]
    n = nz - 6
    g = setting[S_G]
    zc = Q[0]
    for lane in range(W):
        if not (live[lane] and coul[lane]):
            continue
        b = lanes[lane]
        mu = robot[b, R_MU]
        limit = mu * prm[0] * g
        over = False
        for i in range(n):
            if abs(G[(i * _NS + _FS) * LN + lane]) > limit:
                over = True
        if not over:
            continue
        for r in range(nz):
            Z[b, r] = zc[r * LN + lane]
        coulomb_hold(Z[b], THD[b], tau[b], n_left, setting[S_DT], prm[0], prm[1], prm[2],
                     prm[3], prm[4], prm[5], prm[6], mu, mu, g, False, SL[b], LAM[b], F[b],
                     U[b], ZD[b], stats)
        live[lane] = False


@njit(cache=True)
def _gather(lanes, W, Z, tau, robot, Q, tau_c, live, coul):
    """The W robots ``lanes[:W]`` into the lanes (the unused ones copy lane 0)."""
    LN = LANES
    nz = Z.shape[1]
    any_coul = False
    for lane in range(LN):
        b = lanes[lane if lane < W else 0]
        for r in range(nz):
            Q[0, r * LN + lane] = Z[b, r]
        for j in range(nz - 7):
            tau_c[j * LN + lane] = tau[b, j]
        live[lane] = lane < W
        coul[lane] = robot[b, R_COULOMB] != 0.0
        any_coul = any_coul or (lane < W and coul[lane])
    return any_coul


@njit(cache=True)
def _group_period(lanes, W, Z, ZD, F, THD, SL, LAM, U, tau, n_steps, robot, prm, setting,
                  poly, stats, Q, G, ACC, tau_c, live, coul):
    """One period of the W robots ``lanes[:W]`` (none sliding at its start), in lanes."""
    LN = LANES
    nz = Z.shape[1]
    n = nz - 6
    any_coul = _gather(lanes, W, Z, tau, robot, Q, tau_c, live, coul)
    k1 = Q[1]
    _derivative_lanes(Q[0], tau_c, n, prm, poly, G, ACC, k1)
    if any_coul:
        _sweep_lanes(G, k1, tau_c, n, prm)
    for j in range(n_steps):
        if any_coul:
            _hand_over(lanes, W, live, coul, Q, G, Z, THD, SL, LAM, F, U, ZD, tau,
                       n_steps - j, robot, prm, setting, stats)
        _rk4_lanes(Q, tau_c, n, setting[S_DT], prm, poly, G, ACC)
        if any_coul:
            _sweep_lanes(G, k1, tau_c, n, prm)
    if not any_coul:
        _sweep_lanes(G, k1, tau_c, n, prm)
    zc = Q[0]
    for lane in range(W):
        if not live[lane]:
            continue
        b = lanes[lane]
        for r in range(nz):
            Z[b, r] = zc[r * LN + lane]
            ZD[b, r] = k1[r * LN + lane]
        limit = robot[b, R_MU] * prm[0] * setting[S_G]
        for i in range(n):
            f = G[(i * _NS + _FS) * LN + lane]
            if coul[lane]:
                THD[b, i] = k1[i * LN + lane]
                U[b, i] = 0.0
                F[b, i] = max(-limit, min(limit, f))
            else:
                F[b, i] = f


@njit(cache=True)
def _finish(b, Z, ZD, F, tau, robot, steps, s_prev, setting, max_steps, time_limit, SAVE,
            work, obs, terms, term, trunc, code):
    """After robot b's period: the env's non-finite rule (the state before is put back), the
    episode's end, the reward terms and the observation."""
    nz = Z.shape[1]
    n = F.shape[1]
    refused = not _finite(Z[b])
    if refused:
        for r in range(nz):
            Z[b, r] = SAVE[b, r]
            ZD[b, r] = SAVE[b, nz + r]
        for i in range(n):
            F[b, i] = SAVE[b, 2 * nz + i]
    steps[b] += 1
    c = _score(b, Z, F, tau[b], robot, s_prev, setting, refused, work, terms)
    code[b] = c
    term[b] = c != DIV_NONE
    trunc[b] = (c == DIV_NONE and steps[b] >= max_steps) or steps[b] >= time_limit
    observe_into(Z[b], ZD[b], robot[b], setting[S_LOOK], obs[b])


@njit(cache=True)
def _reset_out(b, Z, ZD, F, THD, SL, LAM, U, z0, robot, steps, s_prev, prm, setting, poly,
               stats, ws, T, fw, zero_tau, obs, terms, term, trunc, code):
    """Robot b reset (:func:`_reset_robot`) and its reset outputs."""
    s_prev[b] = _reset_robot(b, z0, Z, ZD, F, THD, SL, LAM, U, robot, prm, setting, poly,
                             stats, ws, T, fw, zero_tau)
    steps[b] = 0
    for i in range(N_TERMS):
        terms[b, i] = 0.0
    term[b] = False
    trunc[b] = False
    code[b] = DIV_NONE
    observe_into(Z[b], ZD[b], robot[b], setting[S_LOOK], obs[b])


@njit(cache=True)
def step_batch(Z, ZD, F, THD, SL, LAM, U, SAVE, tau, reset, z0, robot, steps, s_prev, prm,
               setting, n_steps, max_steps, time_limit, poly, obs, terms, term, trunc, code):
    """One env step of B robots (module docstring); all arrays are updated in place.

    Args:
        Z, ZD: (B, n + 6) augmented states and their dz/dt; F, THD, LAM, U: (B, n) side
            forces, link rates, impulses, lateral wheel velocities; SL: (B, n) bool sliding;
            SAVE: (B, 2 (n + 6) + n) work (the state before the period).
        tau: (B, n - 1) the (clipped) torques [N m]; ignored for robots being reset.
        reset: (B,) bool, robots put back at ``z0`` (n + 6,) instead of stepped.
        robot: (B, N_ROBOT_PARAMS) per-robot contact flag, mu, f_ref, goal line (the origin
            is written at reset); steps (B,) int periods since reset; s_prev (B,) s(r).
        prm: (7,) m, l, J, D_xy, D_theta, D_phi, f_max; setting: SETTINGS.
        n_steps: physics steps per period; max_steps: the env's episode length in steps;
            time_limit: the TimeLimit wrapper's (truncated at either).
        obs (B, 2(n-1)+4), terms (B, N_TERMS), term, trunc (B,) bool, code (B,) int: out.
    """
    B, nz = Z.shape
    n = nz - 6
    ws = np.empty((5, nz))
    T = np.empty((n, K.N_COLS))
    fw = np.empty(n)
    stats = np.empty(N_STATS)
    zero_tau = np.zeros(n - 1)
    work = np.empty(n)
    Q = np.empty((6, nz * LANES))
    G = np.empty((n + 1) * _NS * LANES)
    ACC = np.empty(_NACC * LANES)
    tau_c = np.empty((n - 1) * LANES)
    live = np.empty(LANES, np.bool_)
    coul = np.empty(LANES, np.bool_)
    lanes = np.empty(LANES, np.int64)
    ng = 0
    for b in range(B):
        if reset[b]:
            _reset_out(b, Z, ZD, F, THD, SL, LAM, U, z0, robot, steps, s_prev, prm, setting,
                       poly, stats, ws, T, fw, zero_tau, obs, terms, term, trunc, code)
            continue
        for r in range(nz):
            SAVE[b, r] = Z[b, r]
            SAVE[b, nz + r] = ZD[b, r]
        sliding = False
        for i in range(n):
            SAVE[b, 2 * nz + i] = F[b, i]
            sliding = sliding or SL[b, i]
        if sliding and robot[b, R_COULOMB] != 0.0:
            _period(b, Z, ZD, F, THD, SL, LAM, U, tau[b], n_steps, robot, prm, setting, poly,
                    stats, ws, T, fw)
            continue
        lanes[ng] = b
        ng += 1
        if ng == LANES:
            _group_period(lanes, ng, Z, ZD, F, THD, SL, LAM, U, tau, n_steps, robot, prm,
                          setting, poly, stats, Q, G, ACC, tau_c, live, coul)
            ng = 0
    if 2 * ng > LANES:
        _group_period(lanes, ng, Z, ZD, F, THD, SL, LAM, U, tau, n_steps, robot, prm,
                      setting, poly, stats, Q, G, ACC, tau_c, live, coul)
    else:  # a group costs LANES robots: a few robots are cheaper one by one
        for lane in range(ng):
            b = lanes[lane]
            _period(b, Z, ZD, F, THD, SL, LAM, U, tau[b], n_steps, robot, prm, setting, poly,
                    stats, ws, T, fw)
    for b in range(B):
        if not reset[b]:
            _finish(b, Z, ZD, F, tau, robot, steps, s_prev, setting, max_steps, time_limit,
                    SAVE, work, obs, terms, term, trunc, code)
