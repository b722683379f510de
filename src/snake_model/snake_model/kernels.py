"""O(n) kernels of the wheeled-snake model (numba-compiled loops).

Everything here works on plain float64 arrays and scalars so that the
simulator and the controller can call the kernels from their own compiled
loops: this module is the public low-level API they share (no input checks,
no allocation beyond the results). The validated API for notebooks is in
:mod:`snake_model.dynamics` and :mod:`snake_model.manipulability`; the
derivation is in ``docs/model.md``.

Recursions (head to tail), with conventions of ``docs/model.md``:

Let ``V`` be the world velocity of the front end of link i (``V = r_dot`` for
link 1). The wheel at the middle of the link cannot slip sideways, so in the
link frame (e_i along the link toward the head, nu_i its left normal)

    s_i = e_i . V          wheel speed along the link        [m/s]
    u_i = nu_i . V = l theta_dot_i                            [m/s]

and the rear end moves with ``s_i e_i - u_i nu_i`` (the mirror image of ``V``
about the link axis), which is the front-end velocity of link i+1. The same
recursion applied to the basis vectors of r_dot gives the rows F_i of F
(theta_dot = F r_dot) and w_i (s_i = w_i . r_dot). Differentiating once, with
``A`` the front-end acceleration,

    s_dot_i = e_i . A + theta_dot_i u_i
    u_dot_i = nu_i . A - theta_dot_i s_i,     theta_ddot_i = u_dot_i / l
    A_rear  = (s_dot_i + u_i theta_dot_i) e_i + (s_i theta_dot_i - u_dot_i) nu_i

and the wheel acceleration is ``p_ddot_i = s_dot_i e_i + s_i theta_dot_i nu_i``.
The accelerations are affine in r_ddot: ``theta_ddot = F r_ddot + b_theta``,
``s_dot = w r_ddot + b_s`` where the bias terms ``b`` come from running the
recursion with ``A = 0`` at the head.

Reduced dynamics (eq. 5, Kane's form of ``[F^T I2] (eq. 4)``), with the
partial velocities d p_dot_i / d r_dot = e_i w_i^T and d theta_dot_i / d r_dot = F_i:

    M~      = sum_i m w_i w_i^T + J F_i F_i^T
    C~ r_dot = sum_i m w_i b_s,i + J F_i b_theta,i
    D~ r_dot = sum_i D_xy w_i s_i + D_theta F_i theta_dot_i + D_phi (F^T E)(E^T theta_dot)
    F^T E tau = sum_j tau_j (F_{j+1} - F_j)

Side forces (tail to head). Lambda_i is the force on link i from link i+1
(Lambda_n = 0), tau_e,j = tau_j - D_phi phi_dot_j the net joint torque:

    f_i = m nu_i . p_ddot_i - 2 nu_i . Lambda_i
          - (J theta_ddot_i + D_theta theta_dot_i - tau_e,{i-1} + tau_e,i) / l
    Lambda_{i-1} = Lambda_i + f_i nu_i - D_xy s_i e_i - m p_ddot_i

and Lambda_0 (the force on the head from nothing) must come out zero: it is
returned as a residual of the whole computation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "C_BS",
    "C_BTH",
    "C_COS",
    "C_F0",
    "C_F1",
    "C_S",
    "C_SIN",
    "C_THD",
    "C_W0",
    "C_W1",
    "N_COLS",
    "F_dot_kernel",
    "dynamics_kernel",
    "forward_dynamics_kernel",
    "inverse_dynamics_kernel",
    "link_terms",
    "ordinary_matrix",
    "proposed_matrix",
    "reduced_terms",
    "side_force_matrix",
    "side_force_sweep",
    "sigma_kernel",
    "solve2",
    "state_derivative_kernel",
    "sv2",
    "sym2_eig",
    "theta_dot_into",
]

# Layout of the per-link work array returned by ``link_terms`` (columns).
C_COS, C_SIN, C_F0, C_F1, C_W0, C_W1, C_S, C_THD, C_BS, C_BTH = range(10)

N_COLS = 10


@njit(cache=True)
def link_terms(theta, rdx, rdy, l):
    """Per-link kinematic terms at (theta, r_dot).

    Returns an (n, 10) array with columns cos(theta_i), sin(theta_i), F_i (2),
    w_i (2), wheel speed s_i [m/s], theta_dot_i [rad/s], bias wheel
    acceleration b_s,i [m/s^2] and bias angular acceleration b_theta,i
    [rad/s^2] (both at r_ddot = 0).
    """
    n = theta.shape[0]
    out = np.empty((n, N_COLS))
    # front-end velocities: basis x, basis y, actual; front-end bias accel
    ax = 0.0
    ay = 0.0
    v0x, v0y = 1.0, 0.0
    v1x, v1y = 0.0, 1.0
    vx, vy = rdx, rdy
    inv_l = 1.0 / l
    for i in range(n):
        c = math.cos(theta[i])
        s = math.sin(theta[i])
        # basis columns of F and w
        s0 = c * v0x + s * v0y
        u0 = -s * v0x + c * v0y
        s1 = c * v1x + s * v1y
        u1 = -s * v1x + c * v1y
        v0x, v0y = s0 * c + u0 * s, s0 * s - u0 * c
        v1x, v1y = s1 * c + u1 * s, s1 * s - u1 * c
        # actual velocity
        sp = c * vx + s * vy
        u = -s * vx + c * vy
        thd = u * inv_l
        vx, vy = sp * c + u * s, sp * s - u * c
        # bias acceleration
        sdb = c * ax + s * ay + thd * u
        udb = -s * ax + c * ay - thd * sp
        ae = sdb + u * thd
        an = sp * thd - udb
        ax, ay = ae * c - an * s, ae * s + an * c
        out[i, C_COS] = c
        out[i, C_SIN] = s
        out[i, C_F0] = u0 * inv_l
        out[i, C_F1] = u1 * inv_l
        out[i, C_W0] = s0
        out[i, C_W1] = s1
        out[i, C_S] = sp
        out[i, C_THD] = thd
        out[i, C_BS] = sdb
        out[i, C_BTH] = udb * inv_l
    return out


@njit(cache=True)
def theta_dot_into(theta, rdx, rdy, l, out):
    """``out[:] = theta_dot = F(theta) r_dot`` [rad/s] (eq. 3), allocating nothing.

    The actual-velocity part of :func:`link_terms` alone, with the same operations in the
    same order, so ``out`` equals ``link_terms(theta, rdx, rdy, l)[:, C_THD]`` bit for bit
    at a fraction of the cost: the alpha_m search's rollouts need nothing else.
    """
    vx, vy = rdx, rdy
    inv_l = 1.0 / l
    for i in range(theta.shape[0]):
        c = math.cos(theta[i])
        s = math.sin(theta[i])
        sp = c * vx + s * vy
        u = -s * vx + c * vy
        out[i] = u * inv_l
        vx, vy = sp * c + u * s, sp * s - u * c


@njit(cache=True)
def reduced_terms(lt, tau, m, J, D_xy, D_theta, D_phi):
    """Reduced head dynamics of eq. (5) from ``link_terms`` output.

    Returns ``(M~ (2,2), h (2,), b (2,))`` with ``h = (C~ + D~) r_dot`` and
    ``b = F^T E tau``, so that ``M~ r_ddot + h = b``. ``tau`` may have length 0
    (then ``b = 0``).
    """
    n = lt.shape[0]
    M = np.zeros((2, 2))
    h = np.zeros(2)
    b = np.zeros(2)
    have_tau = tau.shape[0] > 0
    for i in range(n):
        F0 = lt[i, C_F0]
        F1 = lt[i, C_F1]
        w0 = lt[i, C_W0]
        w1 = lt[i, C_W1]
        M[0, 0] += m * w0 * w0 + J * F0 * F0
        M[0, 1] += m * w0 * w1 + J * F0 * F1
        M[1, 1] += m * w1 * w1 + J * F1 * F1
        gs = m * lt[i, C_BS] + D_xy * lt[i, C_S]
        gt = J * lt[i, C_BTH] + D_theta * lt[i, C_THD]
        h[0] += w0 * gs + F0 * gt
        h[1] += w1 * gs + F1 * gt
        if i < n - 1:
            dF0 = lt[i + 1, C_F0] - F0
            dF1 = lt[i + 1, C_F1] - F1
            fj = D_phi * (lt[i + 1, C_THD] - lt[i, C_THD])  # joint friction torque
            h[0] += dF0 * fj
            h[1] += dF1 * fj
            if have_tau:
                b[0] += dF0 * tau[i]
                b[1] += dF1 * tau[i]
    M[1, 0] = M[0, 1]
    return M, h, b


@njit(cache=True)
def solve2(M, rhs):
    """Solve the 2x2 SPD system ``M x = rhs`` (Cramer's rule)."""
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    x = np.empty(2)
    x[0] = (M[1, 1] * rhs[0] - M[0, 1] * rhs[1]) / det
    x[1] = (M[0, 0] * rhs[1] - M[1, 0] * rhs[0]) / det
    return x


@njit(cache=True)
def forward_dynamics_kernel(theta, rdx, rdy, tau, m, l, J, D_xy, D_theta, D_phi):
    """Head acceleration r_ddot = M~^-1 (F^T E tau - (C~ + D~) r_dot), eq. (5)."""
    lt = link_terms(theta, rdx, rdy, l)
    M, h, b = reduced_terms(lt, tau, m, J, D_xy, D_theta, D_phi)
    return solve2(M, b - h)


@njit(cache=True)
def side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi):
    """Side forces f (n,) [N] at the head acceleration ``rdd`` (tail-to-head).

    Returns ``(f, Lambda_0)``; ``Lambda_0`` (2,) is the force the sweep leaves
    at the free head, zero when ``rdd`` is the true acceleration.
    """
    n = lt.shape[0]
    f = np.empty(n)
    Lx = 0.0
    Ly = 0.0
    have_tau = tau.shape[0] > 0
    inv_l = 1.0 / l
    te_rear = 0.0  # net torque of joint i (rear joint of link i); zero at the tail
    for i in range(n - 1, -1, -1):
        c = lt[i, C_COS]
        s = lt[i, C_SIN]
        sp = lt[i, C_S]
        thd = lt[i, C_THD]
        thdd = lt[i, C_F0] * rdd[0] + lt[i, C_F1] * rdd[1] + lt[i, C_BTH]
        sd = lt[i, C_W0] * rdd[0] + lt[i, C_W1] * rdd[1] + lt[i, C_BS]
        if i > 0:
            te_front = -D_phi * (thd - lt[i - 1, C_THD])
            if have_tau:
                te_front += tau[i - 1]
        else:
            te_front = 0.0
        an = sp * thd  # nu . p_ddot
        nuL = -s * Lx + c * Ly
        fi = m * an - 2.0 * nuL - (J * thdd + D_theta * thd - te_front + te_rear) * inv_l
        f[i] = fi
        # p_ddot = sd e + an nu ; Lambda_{i-1} = Lambda_i + f nu - D_xy s e - m p_ddot
        ge = -D_xy * sp - m * sd
        gn = fi - m * an
        Lx += ge * c - gn * s
        Ly += ge * s + gn * c
        te_rear = te_front
    L0 = np.empty(2)
    L0[0] = Lx
    L0[1] = Ly
    return f, L0


@njit(cache=True)
def dynamics_kernel(theta, rdx, rdy, tau, m, l, J, D_xy, D_theta, D_phi):
    """Forward dynamics and side forces in one pass: ``(r_ddot, f, Lambda_0)``."""
    lt = link_terms(theta, rdx, rdy, l)
    M, h, b = reduced_terms(lt, tau, m, J, D_xy, D_theta, D_phi)
    rdd = solve2(M, b - h)
    f, L0 = side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi)
    return rdd, f, L0


@njit(cache=True)
def sym2_eig(a, b, d):
    """Eigenvalues (large, small) and unit eigenvector of the large one of [[a,b],[b,d]]."""
    mean = 0.5 * (a + d)
    half = 0.5 * (a - d)
    rad = math.sqrt(half * half + b * b)
    lam1 = mean + rad
    lam2 = mean - rad
    # eigenvector of lam1
    if rad == 0.0:
        vx, vy = 1.0, 0.0
    elif half >= 0.0:
        vx, vy = half + rad, b
    else:
        vx, vy = b, rad - half
    nv = math.sqrt(vx * vx + vy * vy)
    return lam1, lam2, vx / nv, vy / nv


@njit(cache=True)
def sv2(G):
    """Singular values (s1 >= s2) and major left singular vector of a 2 x k matrix.

    s1 from the 2x2 Gram matrix, s1*s2 = |g0| |g1 - proj_g0 g1| from one
    Gram-Schmidt step on the rows (re-orthogonalised once), so s2 keeps an
    absolute accuracy of about eps*s1 even when s1/s2 > 1e8, where the Gram
    eigenvalues alone would lose it.
    """
    k = G.shape[1]
    a = 0.0
    b = 0.0
    d = 0.0
    for j in range(k):
        a += G[0, j] * G[0, j]
        b += G[0, j] * G[1, j]
        d += G[1, j] * G[1, j]
    lam1, lam2, vx, vy = sym2_eig(a, b, d)
    if lam1 <= 0.0:
        return 0.0, 0.0, 1.0, 0.0
    s1 = math.sqrt(lam1)
    # area of the parallelogram of the rows, from the larger row p
    ip = 0 if a >= d else 1
    iq = 1 - ip
    pp = a if a >= d else d
    r = G[iq].copy()
    for _ in range(2):
        pr = 0.0
        for j in range(k):
            pr += G[ip, j] * r[j]
        pr /= pp
        for j in range(k):
            r[j] -= pr * G[ip, j]
    rr = 0.0
    for j in range(k):
        rr += r[j] * r[j]
    area = math.sqrt(pp) * math.sqrt(rr)
    s2 = area / s1
    if s2 > s1:
        s2 = s1
    return s1, s2, vx, vy


@njit(cache=True)
def ordinary_matrix(lt, m, J):
    """G = M~^-1 F^T E (2, n-1), the ordinary measure's matrix (eq. 13, erratum 6)."""
    n = lt.shape[0]
    M = np.zeros((2, 2))
    FtE = np.empty((2, n - 1))
    for i in range(n):
        F0 = lt[i, C_F0]
        F1 = lt[i, C_F1]
        w0 = lt[i, C_W0]
        w1 = lt[i, C_W1]
        M[0, 0] += m * w0 * w0 + J * F0 * F0
        M[0, 1] += m * w0 * w1 + J * F0 * F1
        M[1, 1] += m * w1 * w1 + J * F1 * F1
        if i < n - 1:
            FtE[0, i] = lt[i + 1, C_F0] - F0
            FtE[1, i] = lt[i + 1, C_F1] - F1
    M[1, 0] = M[0, 1]
    G = np.empty((2, n - 1))
    for j in range(n - 1):
        G[:, j] = solve2(M, FtE[:, j])
    return G


@njit(cache=True)
def side_force_matrix(theta, m, l, J):
    """X (n, n-1) of eq. (16): side forces per unit joint torque (O(n^2))."""
    n = theta.shape[0]
    lt0 = link_terms(theta, 0.0, 0.0, l)
    X = np.empty((n, n - 1))
    tau = np.zeros(n - 1)
    for j in range(n - 1):
        tau[j] = 1.0
        M, h, b = reduced_terms(lt0, tau, m, J, 0.0, 0.0, 0.0)
        rdd = solve2(M, b - h)
        f, _ = side_force_sweep(lt0, rdd, tau, m, l, J, 0.0, 0.0, 0.0)
        X[:, j] = f
        tau[j] = 0.0
    return X


@njit(cache=True)
def proposed_matrix(theta, lt, Y, m, l, J, f_max, rcond, fast_tol):
    """G = M~^-1 F^T E X^+ N (2, n), the proposed measure's matrix (eq. 20).

    Computed in O(n) without forming X. For the torque-driven part of the
    motion (r_dot = 0) the side forces f and the head acceleration a satisfy
    the momentum balance of the whole robot,

        L a = H f,    L = [m sum e_i w_i^T ; sum (-m (d_i . nu_i) w_i^T + J F_i^T)],
                      H = [nu_i ; d_i . e_i]   (columns i),   d_i = p_i - r,

    and every f with H f in range(L) is produced by exactly one tau when L has
    rank 2. So range(X) = {f : k^T H f = 0} with k spanning the left null space
    of L, ``X^+ b`` is the tau whose side forces are the projection P b of b on
    that hyperplane, and G = L^+ H P N with P = I - q q^T, q = H^T k / |H^T k|.

    X has full column rank exactly when L has rank 2. When L is close to rank
    loss (|k| <= fast_tol |L|_F^2, |k| = s1 s2 of L) the O(n) form loses
    accuracy, and G is computed from the definition with the O(n^2) X and
    ``np.linalg.pinv(X, rcond)``.

    Returns ``(G, n_clamped, used_pinv)``.
    """
    n = theta.shape[0]
    L = np.zeros((3, 2))
    Hn = np.empty((3, n))  # H columns
    Nd = np.empty(n)
    n_clamped = 0
    dx = 0.0
    dy = 0.0
    for i in range(n):
        c = lt[i, C_COS]
        s = lt[i, C_SIN]
        if i == 0:
            dx = -l * c
            dy = -l * s
        else:
            dx -= l * (lt[i - 1, C_COS] + c)
            dy -= l * (lt[i - 1, C_SIN] + s)
        w0 = lt[i, C_W0]
        w1 = lt[i, C_W1]
        L[0, 0] += m * c * w0
        L[0, 1] += m * c * w1
        L[1, 0] += m * s * w0
        L[1, 1] += m * s * w1
        dnu = -dx * s + dy * c
        L[2, 0] += -m * dnu * w0 + J * lt[i, C_F0]
        L[2, 1] += -m * dnu * w1 + J * lt[i, C_F1]
        Hn[0, i] = -s
        Hn[1, i] = c
        Hn[2, i] = dx * c + dy * s
        Ni = f_max - abs(Y[i])
        if Ni <= 0.0:
            Ni = 0.0
            n_clamped += 1
        Nd[i] = Ni
    a0 = L[:, 0]
    a1 = L[:, 1]
    k = np.empty(3)
    k[0] = a0[1] * a1[2] - a0[2] * a1[1]
    k[1] = a0[2] * a1[0] - a0[0] * a1[2]
    k[2] = a0[0] * a1[1] - a0[1] * a1[0]
    LtL = np.empty((2, 2))
    LtL[0, 0] = L[0, 0] * L[0, 0] + L[1, 0] * L[1, 0] + L[2, 0] * L[2, 0]
    LtL[0, 1] = L[0, 0] * L[0, 1] + L[1, 0] * L[1, 1] + L[2, 0] * L[2, 1]
    LtL[1, 1] = L[0, 1] * L[0, 1] + L[1, 1] * L[1, 1] + L[2, 1] * L[2, 1]
    LtL[1, 0] = LtL[0, 1]
    fro2 = LtL[0, 0] + LtL[1, 1]
    knorm = math.sqrt(k @ k)
    q = k[0] * Hn[0] + k[1] * Hn[1] + k[2] * Hn[2]
    nq = math.sqrt(q @ q)
    if knorm <= fast_tol * fro2 or nq == 0.0:
        X = side_force_matrix(theta, m, l, J)
        Gt = ordinary_matrix(lt, m, J)
        G = (Gt @ np.linalg.pinv(X, rcond)) * Nd
        return G, n_clamped, True
    q = q / nq
    # L^+ = (L^T L)^-1 L^T (2, 3) in closed form: det(L^T L) = |a0 x a1|^2 = |k|^2, taken
    # from the cross product (accurate where a d - b^2 would cancel)
    inv_det = 1.0 / (knorm * knorm)
    g00 = LtL[1, 1] * inv_det
    g01 = -LtL[0, 1] * inv_det
    g11 = LtL[0, 0] * inv_det
    p00 = g00 * L[0, 0] + g01 * L[0, 1]
    p01 = g00 * L[1, 0] + g01 * L[1, 1]
    p02 = g00 * L[2, 0] + g01 * L[2, 1]
    p10 = g01 * L[0, 0] + g11 * L[0, 1]
    p11 = g01 * L[1, 0] + g11 * L[1, 1]
    p12 = g01 * L[2, 0] + g11 * L[2, 1]
    G = np.empty((2, n))
    h0q = 0.0
    h1q = 0.0
    for i in range(n):  # G = L^+ H (I - q q^T) N
        G[0, i] = p00 * Hn[0, i] + p01 * Hn[1, i] + p02 * Hn[2, i]
        G[1, i] = p10 * Hn[0, i] + p11 * Hn[1, i] + p12 * Hn[2, i]
        h0q += G[0, i] * q[i]
        h1q += G[1, i] * q[i]
    for i in range(n):
        G[0, i] = (G[0, i] - h0q * q[i]) * Nd[i]
        G[1, i] = (G[1, i] - h1q * q[i]) * Nd[i]
    return G, n_clamped, False


@njit(cache=True)
def sigma_kernel(theta, rdx, rdy, m, l, J, D_xy, D_theta, D_phi, f_max, rcond, fast_tol,
                 proposed):
    """(sigma1, sigma2, axis_x, axis_y, n_clamped, used_pinv) of one measure.

    ``axis`` is the unit direction of the major axis of the ellipse.
    """
    lt = link_terms(theta, rdx, rdy, l)
    if proposed:
        empty = np.empty(0)
        M, h, b = reduced_terms(lt, empty, m, J, D_xy, D_theta, D_phi)
        rdd = solve2(M, b - h)
        Y, _ = side_force_sweep(lt, rdd, empty, m, l, J, D_xy, D_theta, D_phi)
        G, n_clamped, used_pinv = proposed_matrix(theta, lt, Y, m, l, J, f_max, rcond, fast_tol)
    else:
        G = ordinary_matrix(lt, m, J)
        n_clamped = 0
        used_pinv = False
    s1, s2, vx, vy = sv2(G)
    return s1, s2, vx, vy, n_clamped, used_pinv


@njit(cache=True)
def F_dot_kernel(theta, rdx, rdy, l):
    """F_dot (n, 2) = dF/dt along theta_dot = F r_dot.

    Column c is the time derivative of the recursion started from the basis
    vector y = e_c at the head (held constant), with theta_dot from r_dot.
    """
    n = theta.shape[0]
    out = np.empty((n, 2))
    for col in range(2):
        vyx = 1.0 if col == 0 else 0.0
        vyy = 1.0 - vyx
        ayx = 0.0
        ayy = 0.0
        vx, vy = rdx, rdy
        for i in range(n):
            c = math.cos(theta[i])
            s = math.sin(theta[i])
            sp = c * vx + s * vy
            u = -s * vx + c * vy
            thd = u / l
            vx, vy = sp * c + u * s, sp * s - u * c
            sy = c * vyx + s * vyy
            uy = -s * vyx + c * vyy
            sdy = c * ayx + s * ayy + thd * uy
            udy = -s * ayx + c * ayy - thd * sy
            out[i, col] = udy / l
            vyx, vyy = sy * c + uy * s, sy * s - uy * c
            ae = sdy + uy * thd
            an = sy * thd - udy
            ayx, ayy = ae * c - an * s, ae * s + an * c
    return out


@njit(cache=True)
def inverse_dynamics_kernel(theta, rdx, rdy, ax, ay, m, l, J, D_xy, D_theta, D_phi, rcond):
    """Minimum-norm torques of eq. (24): tau = (F^T E)^+ [M~ alpha + (C~ + D~) r_dot].

    ``(F^T E)^+ = K^T (K K^T)^+`` with the 2x2 ``K K^T`` inverted on its
    eigenvalues above ``rcond * lambda_max`` (the rest are dropped: that head
    acceleration cannot be produced by any torque at this posture).
    Returns ``(tau (n-1,), rank)`` with rank in {0, 1, 2}.
    """
    n = theta.shape[0]
    lt = link_terms(theta, rdx, rdy, l)
    empty = np.empty(0)
    M, h, b = reduced_terms(lt, empty, m, J, D_xy, D_theta, D_phi)
    g0 = M[0, 0] * ax + M[0, 1] * ay + h[0]
    g1 = M[1, 0] * ax + M[1, 1] * ay + h[1]
    Kt = np.empty((n - 1, 2))
    k00 = 0.0
    k01 = 0.0
    k11 = 0.0
    for j in range(n - 1):
        d0 = lt[j + 1, C_F0] - lt[j, C_F0]
        d1 = lt[j + 1, C_F1] - lt[j, C_F1]
        Kt[j, 0] = d0
        Kt[j, 1] = d1
        k00 += d0 * d0
        k01 += d0 * d1
        k11 += d1 * d1
    lam1, lam2, vx, vy = sym2_eig(k00, k01, k11)
    # (K K^T)^+ g with eigen-decomposition; minor eigenvector is (-vy, vx)
    y0 = 0.0
    y1 = 0.0
    rank = 0
    if lam1 > 0.0:
        rank = 1
        p = (vx * g0 + vy * g1) / lam1
        y0 += p * vx
        y1 += p * vy
        if lam2 > rcond * lam1:
            rank = 2
            q = (-vy * g0 + vx * g1) / lam2
            y0 += -q * vy
            y1 += q * vx
    tau = Kt[:, 0] * y0 + Kt[:, 1] * y1
    return tau, rank


@njit(cache=True)
def state_derivative_kernel(x, tau, m, l, J, D_xy, D_theta, D_phi):
    """x_dot for the state layout x = [theta (n), r (2), r_dot (2)] (see state.py)."""
    n = x.shape[0] - 4
    theta = x[:n]
    rdx = x[n + 2]
    rdy = x[n + 3]
    lt = link_terms(theta, rdx, rdy, l)
    M, h, b = reduced_terms(lt, tau, m, J, D_xy, D_theta, D_phi)
    rdd = solve2(M, b - h)
    xd = np.empty(n + 4)
    for i in range(n):
        xd[i] = lt[i, C_THD]
    xd[n] = rdx
    xd[n + 1] = rdy
    xd[n + 2] = rdd[0]
    xd[n + 3] = rdd[1]
    return xd
