"""The batch step in lanes (numba): :func:`step_batch`, the compiled call of
:class:`snake_gym.batched.WheeledSnakeVectorEnv`.

The robots of the batch are stepped LANES at a time with the robot index innermost: each
loop over the lanes holds LANES independent chains of the head-to-tail recursion (one robot's
derivative is one long dependency chain), and the work arrays are flat with the lane count a
compile-time constant, so that the compiler sees every access of a loop as a constant offset
from one base and vectorizes the lanes (AVX2: four at a time). Every lane does the
operations of :func:`snake_gym.batch_kernels.derivative`, ``sweep`` and ``rk4_step``, in the
same order, so a lane's results are bit-equal to those of the one-robot kernels (and so to
``rk4_hold`` / ``coulomb_hold`` with libm's sines). Robots that slide at the start of a
period, robots being reset and a last group of at most LANES / 2 robots are stepped one by
one with the one-robot kernels (a group costs LANES robots whatever its size).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_model import kernels as K
from snake_sim.contact import N_STATS, coulomb_hold

from .batch_kernels import (
    C4,
    C6,
    C8,
    C10,
    C12,
    C14,
    C16,
    C18,
    DIV_NONE,
    N_TERMS,
    PIO2_A,
    PIO2_B,
    PIO2_C,
    POLY_MAX_RAD,
    R_COULOMB,
    R_MU,
    S3,
    S5,
    S7,
    S9,
    S11,
    S13,
    S15,
    S17,
    S_DT,
    S_G,
    S_LOOK,
    TWO_OVER_PI,
    all_finite,
    observe_into,
    reset_robot,
    robot_period,
    score,
)

C_COS, C_SIN, C_F0, C_F1, C_W0, C_W1, C_S, C_THD, C_BS, C_BTH = (
    K.C_COS, K.C_SIN, K.C_F0, K.C_F1, K.C_W0, K.C_W1, K.C_S, K.C_THD, K.C_BS, K.C_BTH)

__all__ = ["LANES", "step_batch"]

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
    refused = not all_finite(Z[b])
    if refused:
        for r in range(nz):
            Z[b, r] = SAVE[b, r]
            ZD[b, r] = SAVE[b, nz + r]
        for i in range(n):
            F[b, i] = SAVE[b, 2 * nz + i]
    steps[b] += 1
    c = score(b, Z, F, tau[b], robot, s_prev, setting, refused, work, terms)
    code[b] = c
    term[b] = c != DIV_NONE
    trunc[b] = (c == DIV_NONE and steps[b] >= max_steps) or steps[b] >= time_limit
    observe_into(Z[b], ZD[b], robot[b], setting[S_LOOK], obs[b])


@njit(cache=True)
def _reset_out(b, Z, ZD, F, THD, SL, LAM, U, z0, robot, steps, s_prev, prm, setting, poly,
               stats, ws, T, fw, zero_tau, obs, terms, term, trunc, code):
    """Robot b reset (:func:`_reset_robot`) and its reset outputs."""
    s_prev[b] = reset_robot(b, z0, Z, ZD, F, THD, SL, LAM, U, robot, prm, setting, poly,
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
            robot_period(b, Z, ZD, F, THD, SL, LAM, U, tau[b], n_steps, robot, prm, setting, poly,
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
            robot_period(b, Z, ZD, F, THD, SL, LAM, U, tau[b], n_steps, robot, prm, setting, poly,
                    stats, ws, T, fw)
    for b in range(B):
        if not reset[b]:
            _finish(b, Z, ZD, F, tau, robot, steps, s_prev, setting, max_steps, time_limit,
                    SAVE, work, obs, terms, term, trunc, code)
