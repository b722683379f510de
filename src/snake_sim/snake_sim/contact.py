"""Friction-limited wheel contact: the ``coulomb`` contact mode (numba, no validation).

Model (``docs/model.md``, "Wheels that can slip"). Each wheel carries the weight of its link,
N = m g. Wheel i exerts a lateral ground force f_i along nu_i:

* stick: nu_i . p_dot_i = 0 holds while the force it needs obeys |f_i| <= mu m g;
* slide: otherwise the wheel moves sideways with lateral velocity u_i = nu_i . p_dot_i and
  f_i = -mu_k m g sign(u_i) (kinetic Coulomb friction) plus the viscous -D_xy p_dot_i that
  acts on every wheel in every mode;
* stick again: a sliding wheel sticks when u_i reaches zero and the force it then needs is
  within mu m g.

Coordinates. With some wheels sliding the no-sideslip reduction theta_dot = F r_dot no longer
holds, so the slide phase uses all n + 2 coordinates q = (theta (n), r (2)), v = q_dot:

    p_dot_i = J_i v = r_dot - l sum_k c_ik theta_dot_k nu_k,   c_ik = 2 (k < i), 1 (k = i), 0
    M = sum_i m J_i^T J_i + J diag(I_n, 0),      c(q, v) = sum_i m J_i^T Jdot_i v
    D = sum_i D_xy J_i^T J_i + diag(D_theta I_n + D_phi E E^T, 0)
    u = G v,   G_i = nu_i^T J_i = (row i of [A_theta  B_theta])    (lateral wheel velocities)

In closed form, with S_jk = sum_i c_ij c_ik = 1 + 4 (n - k) (j = k), 2 + 4 (n - max(j, k))
(j != k), and a_k = 1 + 2 (n - k) the number of half links at or behind wheel k (1-based):

    M_theta_j,theta_k = m l^2 S_jk cos(theta_j - theta_k) + J delta_jk
    M_theta_k,r       = -m l a_k nu_k^T,           M_r,r = n m I_2
    c_theta_j = -m l^2 sum_k S_jk theta_dot_k^2 sin(theta_k - theta_j)
    c_r       =  m l   sum_k a_k theta_dot_k^2 e_k

Numerical method: hybrid of the exact RK4 and velocity-level time stepping.

* All wheels stuck and the exact model's side forces within mu m g (checked at the start of
  every physics step, at the current state with the held torque): the step is the exact
  mode's RK4 step, the same arithmetic as :func:`snake_sim.integrator.rk4_hold` - while no
  wheel slides the coulomb mode IS the exact mode, to fourth order.
* Otherwise: one step of Moreau's velocity-level time stepping (semi-implicit Euler) with
  the lateral impulses Lambda_i (= f_i h) as unknowns, a box-constrained LCP of n unknowns:

      (M + h D) v+ = M v + h (E tau - c) + G^T Lambda,       q+ = q + h v+
      u+ = G v+ = u_free + W Lambda,   W = G (M + h D)^-1 G^T   (n x n, SPD)
      |Lambda_i| <= b_i = h mu_i m g,  u+_i = 0 if |Lambda_i| < b_i,
      Lambda_i = -b_i sign(u+_i) if u+_i != 0,

  with mu_i = mu_k for a wheel that slid in the previous step and mu for one that stuck;
  a stuck wheel that comes out at its static bound and moving breaks loose in this step, so
  its bound is lowered to h mu_k m g and the LCP solved again (a sliding wheel never carries
  more than mu_k m g, a sticking one never more than mu m g); a sliding wheel whose lateral
  velocity comes out reversed passed through zero, so its bound is raised to the static
  h mu m g and the LCP solved again (it sticks if that holds it, else slides on at mu_k).
  It is the KKT system of min 1/2 Lambda^T W Lambda + u_free^T Lambda over the box; it is
  solved by block principal pivoting on the active set of the warm start (the previous
  impulses: a linear solve on the free wheels, repeated while some bound or sign is
  violated), with projected Gauss-Seidel and pivoting again as the fallback. Friction
  opposes the END velocity (implicit), so a wheel that stops within a step sticks instead
  of chattering.
  When no wheel slides at the end of such a step the velocities are put back on the
  constraint at the new posture by the M-orthogonal projection (:func:`project_on_constraint`:
  theta_dot = F(theta) r_dot with the r_dot that keeps the generalized momentum [F^T I2] M v;
  it removes the O(h) constraint drift of the step and never adds kinetic energy) and the
  next step checks the exact forces again.

Energy bookkeeping in the slide steps: joint work h tau . E^T theta_dot+, viscous loss
h v+^T D v+, Coulomb loss -sum_i Lambda_i u+_i >= 0; the balance T - T(0) = W - Q_visc - Q_fric
then holds to O(h) (the scheme is first order; the residual is its numerical dissipation).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_model import kernels as K

from .integrator import derivative_into, force_peak, rk4_step

__all__ = [
    "LCP_MAX_SWEEPS",
    "N_STATS",
    "coulomb_hold",
    "full_terms",
    "lateral_velocities",
    "project_on_constraint",
    "solve_box_lcp",
    "wheel_kinetic_energy",
]

#: Projected Gauss-Seidel sweeps at most per step (before the exact active-set polish).
LCP_MAX_SWEEPS = 200
#: Relative change of the impulses below which projected Gauss-Seidel stops.
LCP_TOL = 1e-13
#: Block-pivoting rounds of the polish at most.
LCP_MAX_PIVOTS = 20
#: Length of the statistics vector returned by :func:`coulomb_hold`.
N_STATS = 7


@njit(cache=True)
def full_terms(theta, thd, m, l, J, D_xy, D_theta, D_phi, h, A, M, cvec, G):
    """Full-coordinate terms at (theta, theta_dot) (formulas in the module docstring).

    Writes M (N, N), A = M + h D (N, N), the velocity-product force c (N,) and G (n, N),
    N = n + 2 (columns: theta_1..theta_n, x, y). r_dot does not enter any of them.
    """
    n = theta.shape[0]
    cs = np.empty(n)
    sn = np.empty(n)
    for k in range(n):
        cs[k] = math.cos(theta[k])
        sn[k] = math.sin(theta[k])
    l2 = l * l
    for j in range(n):
        for k in range(j, n):
            # S_jk with 0-based indices: behind = n - 1 - max(j, k)
            behind = n - 1 - k
            if j == k:
                S = 1.0 + 4.0 * behind
            else:
                S = 2.0 + 4.0 * behind
            cjk = cs[j] * cs[k] + sn[j] * sn[k]  # cos(theta_j - theta_k)
            mm = m * l2 * S * cjk
            dd = D_xy * l2 * S * cjk
            if j == k:
                mm += J
                dd += D_theta
                nj = 0.0
                if j > 0:
                    nj += 1.0
                if j < n - 1:
                    nj += 1.0
                dd += D_phi * nj
            elif k == j + 1:
                dd -= D_phi
            M[j, k] = mm
            M[k, j] = mm
            A[j, k] = mm + h * dd
            A[k, j] = mm + h * dd
        a = 1.0 + 2.0 * (n - 1 - j)
        # M_theta_j,r = -m l a_j nu_j^T, nu_j = (-sin, cos)
        mx = m * l * a * sn[j]
        my = -m * l * a * cs[j]
        dx = D_xy * l * a * sn[j]
        dy = -D_xy * l * a * cs[j]
        M[j, n] = mx
        M[n, j] = mx
        M[j, n + 1] = my
        M[n + 1, j] = my
        A[j, n] = mx + h * dx
        A[n, j] = mx + h * dx
        A[j, n + 1] = my + h * dy
        A[n + 1, j] = my + h * dy
    M[n, n] = n * m
    M[n + 1, n + 1] = n * m
    M[n, n + 1] = 0.0
    M[n + 1, n] = 0.0
    A[n, n] = n * m + h * n * D_xy
    A[n + 1, n + 1] = n * m + h * n * D_xy
    A[n, n + 1] = 0.0
    A[n + 1, n] = 0.0
    # velocity-product force
    cx = 0.0
    cy = 0.0
    for k in range(n):
        w2 = thd[k] * thd[k]
        a = 1.0 + 2.0 * (n - 1 - k)
        cx += a * w2 * cs[k]
        cy += a * w2 * sn[k]
    cvec[n] = m * l * cx
    cvec[n + 1] = m * l * cy
    for j in range(n):
        acc = 0.0
        for k in range(n):
            if k == j:
                continue
            behind = n - 1 - (k if k > j else j)
            S = 2.0 + 4.0 * behind
            skj = sn[k] * cs[j] - cs[k] * sn[j]  # sin(theta_k - theta_j)
            acc += S * thd[k] * thd[k] * skj
        cvec[j] = -m * l2 * acc
    # G: row i = [A_theta row i, nu_i]
    for i in range(n):
        for k in range(n):
            if k < i:
                G[i, k] = -2.0 * l * (cs[i] * cs[k] + sn[i] * sn[k])
            elif k == i:
                G[i, k] = -l
            else:
                G[i, k] = 0.0
        G[i, n] = -sn[i]
        G[i, n + 1] = cs[i]


@njit(cache=True)
def lateral_velocities(theta, thd, rdx, rdy, l, u_out):
    """u_i = nu_i . p_dot_i [m/s] (n,), the lateral wheel velocities, by one head-to-tail pass."""
    n = theta.shape[0]
    # p_dot_i = r_dot - l sum_k c_ik thd_k nu_k; running sum s = sum_{k<i} thd_k nu_k
    sx = 0.0
    sy = 0.0
    for i in range(n):
        c = math.cos(theta[i])
        s = math.sin(theta[i])
        px = rdx - l * (2.0 * sx + thd[i] * (-s))
        py = rdy - l * (2.0 * sy + thd[i] * c)
        u_out[i] = -s * px + c * py
        sx += thd[i] * (-s)
        sy += thd[i] * c


@njit(cache=True)
def wheel_kinetic_energy(theta, thd, rdx, rdy, m, l, J):
    """T = 1/2 sum_i (m |p_dot_i|^2 + J theta_dot_i^2) [J] for any (theta_dot, r_dot)."""
    n = theta.shape[0]
    sx = 0.0
    sy = 0.0
    T = 0.0
    for i in range(n):
        c = math.cos(theta[i])
        s = math.sin(theta[i])
        px = rdx - l * (2.0 * sx - thd[i] * s)
        py = rdy - l * (2.0 * sy + thd[i] * c)
        T += m * (px * px + py * py) + J * thd[i] * thd[i]
        sx -= thd[i] * s
        sy += thd[i] * c
    return 0.5 * T


@njit(cache=True)
def project_on_constraint(z, thd, m, l, J):
    """Put (theta_dot, r_dot) back on the no-sideslip constraint, M-orthogonally (in place).

    The closest constrained velocity in the kinetic-energy metric is [F r_dot'; r_dot'] with

        M~ r_dot' = [F^T I2] M v = sum_i m w_i (e_i . p_dot_i) + J F_i^T theta_dot_i,

    so the kinetic energy never grows (T' = T - 1/2 |v - v'|_M^2). O(n).
    """
    n = thd.shape[0]
    lt = K.link_terms(z[:n], 0.0, 0.0, l)
    M, _, _ = K.reduced_terms(lt, np.empty(0), m, J, 0.0, 0.0, 0.0)
    rhs = np.zeros(2)
    rdx = z[n + 2]
    rdy = z[n + 3]
    sx = 0.0
    sy = 0.0
    for i in range(n):
        c = lt[i, K.C_COS]
        s = lt[i, K.C_SIN]
        px = rdx - l * (2.0 * sx - thd[i] * s)
        py = rdy - l * (2.0 * sy + thd[i] * c)
        along = c * px + s * py
        rhs[0] += m * lt[i, K.C_W0] * along + J * lt[i, K.C_F0] * thd[i]
        rhs[1] += m * lt[i, K.C_W1] * along + J * lt[i, K.C_F1] * thd[i]
        sx -= thd[i] * s
        sy += thd[i] * c
    rd = K.solve2(M, rhs)
    z[n + 2] = rd[0]
    z[n + 3] = rd[1]


@njit(cache=True)
def _cholesky(A, L):
    """L L^T = A (lower triangular L), A SPD (N, N)."""
    N = A.shape[0]
    for j in range(N):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        d = math.sqrt(d)
        L[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, N):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * inv
        for i in range(j):
            L[i, j] = 0.0


@njit(cache=True)
def _forward(L, b):
    """Solve L y = b in place (b overwritten)."""
    N = L.shape[0]
    for i in range(N):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True)
def _backward(L, b):
    """Solve L^T x = b in place."""
    N = L.shape[0]
    for i in range(N - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, N):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True)
def _dense_solve(Asub, rhs):
    """Solve the small SPD system Asub x = rhs (Cholesky, allocating)."""
    N = Asub.shape[0]
    L = np.empty((N, N))
    _cholesky(Asub, L)
    x = rhs.copy()
    _forward(L, x)
    _backward(L, x)
    return x


@njit(cache=True)
def _pivot(W, u_free, b, lam):
    """Block principal pivoting from the active set of ``lam``; True (and lam set) on success.

    Wheels at a bound stay there, the others are solved for (W_FF lam_F = -(u_free_F +
    W_FC lam_C)); a free wheel beyond its bound is clamped, a clamped wheel whose velocity
    has the wrong sign is freed, until nothing changes (at most LCP_MAX_PIVOTS rounds).
    """
    n = W.shape[0]
    state = np.zeros(n, np.int64)  # 0 free, +1 at +b, -1 at -b
    for i in range(n):
        if lam[i] >= b[i]:
            state[i] = 1
        elif lam[i] <= -b[i]:
            state[i] = -1
    trial = np.empty(n)
    u = np.empty(n)
    for _ in range(LCP_MAX_PIVOTS):
        nf = 0
        for i in range(n):
            if state[i] == 0:
                nf += 1
        idx = np.empty(nf, np.int64)
        k = 0
        for i in range(n):
            if state[i] == 0:
                idx[k] = i
                k += 1
            else:
                trial[i] = state[i] * b[i]
        if nf > 0:
            Wf = np.empty((nf, nf))
            rf = np.empty(nf)
            for a in range(nf):
                ia = idx[a]
                s = -u_free[ia]
                for j in range(n):
                    if state[j] != 0:
                        s -= W[ia, j] * trial[j]
                rf[a] = s
                for c in range(nf):
                    Wf[a, c] = W[ia, idx[c]]
            xf = _dense_solve(Wf, rf)
            for a in range(nf):
                trial[idx[a]] = xf[a]
        for i in range(n):
            s = u_free[i]
            for j in range(n):
                s += W[i, j] * trial[j]
            u[i] = s
        ok = True
        for i in range(n):
            if state[i] == 0:
                if trial[i] > b[i]:
                    state[i] = 1
                    ok = False
                elif trial[i] < -b[i]:
                    state[i] = -1
                    ok = False
            elif state[i] == 1 and u[i] > 0.0:
                state[i] = 0
                ok = False
            elif state[i] == -1 and u[i] < 0.0:
                state[i] = 0
                ok = False
        if ok:
            for i in range(n):
                lam[i] = trial[i]
            return True
    return False


@njit(cache=True)
def solve_box_lcp(W, u_free, b, lam):
    """Box LCP: find lam with |lam_i| <= b_i and u = u_free + W lam complementary.

    u_i = 0 where |lam_i| < b_i, u_i <= 0 where lam_i = b_i, u_i >= 0 where lam_i = -b_i
    (W SPD: the unique minimiser of 1/2 lam^T W lam + u_free^T lam over the box).
    ``lam`` holds the warm start on entry and the solution on return.

    Block principal pivoting (:func:`_pivot`) from the warm start's active set first - in a
    time-stepping run the previous step's set is nearly always right, one linear solve -;
    when it does not settle, projected Gauss-Seidel from the warm start, then pivoting again
    from the PGS iterate's set.
    Returns ``(sweeps, exact)``: PGS sweeps done (0 when the first pivoting settled) and
    whether a solution satisfying every condition to round-off was found (else the PGS
    iterate is kept).
    """
    n = W.shape[0]
    for i in range(n):
        if lam[i] > b[i]:
            lam[i] = b[i]
        elif lam[i] < -b[i]:
            lam[i] = -b[i]
    start = lam.copy()
    if _pivot(W, u_free, b, lam):
        return 0, True
    for i in range(n):
        lam[i] = start[i]
    bmax = 0.0
    for i in range(n):
        if b[i] > bmax:
            bmax = b[i]
    sweeps = 0
    for _ in range(LCP_MAX_SWEEPS):
        sweeps += 1
        change = 0.0
        for i in range(n):
            r = u_free[i]
            for j in range(n):
                r += W[i, j] * lam[j]
            new = lam[i] - r / W[i, i]
            if new > b[i]:
                new = b[i]
            elif new < -b[i]:
                new = -b[i]
            d = abs(new - lam[i])
            if d > change:
                change = d
            lam[i] = new
        if change <= LCP_TOL * bmax:
            break
    return sweeps, _pivot(W, u_free, b, lam)


# Over 100 lines, kept whole (a numba kernel, the whole slide step of one physics step): split
# into three @njit kernels (the impulse system, the static/kinetic rounds, the update) it was
# 0-4 % slower per step (bench_slip's slide workload, n = 4..30, 2 s; noise about 4 %), and the
# parts would pass the step's arrays (v, rhs, Z, W, u_free, the workspaces) between calls.
@njit(cache=True)
def _slide_step(z, thd, tau, h, m, l, J, D_xy, D_theta, D_phi, mu_s, mu_k, g, sliding, lam,
                f_out, u_out, ws_A, ws_M, ws_c, ws_G, ws_L):
    """One velocity-level time step (module docstring); returns (Coulomb loss [J], exact)."""
    n = thd.shape[0]
    N = n + 2
    full_terms(z[:n], thd, m, l, J, D_xy, D_theta, D_phi, h, ws_A, ws_M, ws_c, ws_G)
    v = np.empty(N)
    for k in range(n):
        v[k] = thd[k]
    v[n] = z[n + 2]
    v[n + 1] = z[n + 3]
    rhs = np.empty(N)
    for i in range(N):
        s = 0.0
        for k in range(N):
            s += ws_M[i, k] * v[k]
        rhs[i] = s - h * ws_c[i]
    for j in range(n - 1):  # E tau: -tau_j on link j, +tau_j on link j+1
        rhs[j] -= h * tau[j]
        rhs[j + 1] += h * tau[j]
    _cholesky(ws_A, ws_L)
    _forward(ws_L, rhs)  # y = L^-1 rhs
    # Z = L^-1 G^T (N, n)
    Z = np.empty((N, n))
    col = np.empty(N)
    for i in range(n):
        for k in range(N):
            col[k] = ws_G[i, k]
        _forward(ws_L, col)
        for k in range(N):
            Z[k, i] = col[k]
    W = np.empty((n, n))
    u_free = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(N):
            s += Z[k, i] * rhs[k]
        u_free[i] = s
        for j in range(i, n):
            s = 0.0
            for k in range(N):
                s += Z[k, i] * Z[k, j]
            W[i, j] = s
            W[j, i] = s
    b = np.empty(n)
    for i in range(n):
        b[i] = h * (mu_k if sliding[i] else mu_s) * m * g
    _, exact = solve_box_lcp(W, u_free, b, lam)
    if mu_k < mu_s:
        # Static vs kinetic within the step, solved again until nothing changes:
        # * a stuck wheel that comes out at its static bound and moving breaks loose in this
        #   step: it slides at the kinetic force (bound lowered);
        # * a sliding wheel whose lateral velocity comes out reversed passed through zero in
        #   this step: the static limit decides whether it holds (bound raised to mu m g);
        #   if it still moves it slides on at the kinetic force (bound lowered for good).
        b_s = h * mu_s * m * g
        b_k = h * mu_k * m * g
        final = np.zeros(n, np.bool_)
        for _ in range(2 * n + 1):
            changed = False
            for i in range(n):
                if final[i]:
                    continue
                s = u_free[i]
                for j in range(n):
                    s += W[i, j] * lam[j]
                if b[i] == b_s and abs(lam[i]) >= b[i] and s != 0.0:
                    b[i] = b_k
                    final[i] = True
                    changed = True
                elif sliding[i] and b[i] == b_k and s * u_out[i] < 0.0:
                    b[i] = b_s
                    changed = True
            if not changed:
                break
            _, exact = solve_box_lcp(W, u_free, b, lam)
    # v+ = L^-T (y + Z lam)
    for k in range(N):
        s = rhs[k]
        for i in range(n):
            s += Z[k, i] * lam[i]
        v[k] = s
    _backward(ws_L, v)
    # lateral velocities u+ = G v+ ; who slides
    q_fric = 0.0
    for i in range(n):
        s = 0.0
        for k in range(N):
            s += ws_G[i, k] * v[k]
        at_bound = abs(lam[i]) >= b[i]
        sliding[i] = at_bound and s != 0.0
        u_out[i] = s if sliding[i] else 0.0
        q_fric -= lam[i] * u_out[i]
        f_out[i] = lam[i] / h
    # energy: joint work, viscous loss with v+, then positions
    p_joint = 0.0
    for j in range(n - 1):
        p_joint += tau[j] * (v[j + 1] - v[j])
    p_visc = 0.0
    for i in range(N):
        s = 0.0
        for k in range(N):
            s += (ws_A[i, k] - ws_M[i, k]) * v[k]  # h D v
        p_visc += v[i] * s
    z[n + 4] += h * p_joint
    z[n + 5] += p_visc  # (h D v) . v = h v^T D v
    for k in range(n):
        z[k] += h * v[k]
        thd[k] = v[k]
    z[n] += h * v[n]
    z[n + 1] += h * v[n + 1]
    z[n + 2] = v[n]
    z[n + 3] = v[n + 1]
    return q_fric, exact


# Over 100 lines, kept whole (a numba kernel, the per-step loop of the coulomb mode): the
# stick/slide choice reads and writes a dozen locals of the loop (forces, counters, k1, the
# slide flag) that a split would pass to and return from each call; splitting off the
# after-slide branch as its own @njit kernel measured no difference (slide workload, n = 4..30).
@njit(cache=True)
def coulomb_hold(z, thd, tau, n_steps, dt_s, m, l, J, D_xy, D_theta, D_phi, f_max, mu_s, mu_k,
                 g, force_slide_steps, sliding, lam, f_out, u_out, zd_out, stats):
    """Advance the coulomb mode by ``n_steps`` steps of ``dt_s`` with ``tau`` held.

    Args:
        z: (n + 6,) augmented state of :mod:`snake_sim.integrator` [theta, r, r_dot, W, Q]
            (Q here is the viscous loss only), updated in place.
        thd: (n,) link rates theta_dot [rad/s] (= F r_dot while every wheel sticks), in place.
        tau: (n - 1,) joint torques [N m].
        mu_s, mu_k: static and kinetic lateral friction coefficients; g [m/s^2].
        force_slide_steps: take every step with the time-stepping branch (for tests).
        sliding: (n,) bool, the per-wheel slide state, in place.
        lam: (n,) lateral impulses of the last slide step [N s] (warm start), in place.
        f_out: (n,) lateral force of the ground on each wheel at the end [N]: the exact-model
            f_i while every wheel sticks, Lambda_i / h after a slide step; clamped at mu m g
            (a wheel that needs more breaks loose in the next step, which starts from the
            unclamped need: f_out is also the input of the next call when a wheel slides).
        u_out: (n,) lateral wheel velocity at the end [m/s].
        zd_out: (n + 6,) as in :func:`rk4_hold` (theta_dot, r_dot, r_ddot - in a slide step
            the step's mean head acceleration -, joint power, viscous power).
        stats: (N_STATS,) out: [steps with |f_i| > f_max, max |f_i| [N], kinetic energy [J],
            steps with a wheel sliding at the end, Coulomb loss of these steps [J],
            slide steps whose LCP polish did not converge, steps taken with the
            time-stepping branch].
    """
    nz = z.shape[0]
    n = nz - 6
    N = n + 2
    k1 = np.empty(nz)
    k2 = np.empty(nz)
    k3 = np.empty(nz)
    k4 = np.empty(nz)
    zt = np.empty(nz)
    ws_A = np.empty((N, N))
    ws_M = np.empty((N, N))
    ws_c = np.empty(N)
    ws_G = np.empty((n, N))
    ws_L = np.empty((N, N))
    limit = mu_s * m * g
    any_sliding = False
    for i in range(n):
        if sliding[i]:
            any_sliding = True
    f = np.empty(n)
    if not any_sliding:
        lt, rdd = derivative_into(z, tau, m, l, J, D_xy, D_theta, D_phi, k1)
        f, _ = K.side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi)
        for i in range(n):
            thd[i] = k1[i]
            u_out[i] = 0.0
    else:
        for i in range(n):
            f[i] = f_out[i]
    slip_steps = 0
    slide_steps = 0
    inexact = 0
    q_fric = 0.0
    max_abs_f = 0.0
    if n_steps <= 0:
        max_abs_f, _ = force_peak(f, limit, f_max, max_abs_f)
    rdx0 = 0.0
    rdy0 = 0.0
    lcp_steps = 0
    prev_stick = not any_sliding
    for _ in range(n_steps):
        stick_ok = not any_sliding and not force_slide_steps
        if stick_ok:
            for i in range(n):
                if abs(f[i]) > limit:
                    stick_ok = False
        if stick_ok:
            lt, rdd = rk4_step(z, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, k1, k2, k3, k4,
                               zt)
            f, _ = K.side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi)
            for i in range(n):
                thd[i] = k1[i]
                u_out[i] = 0.0
        else:
            lcp_steps += 1
            if prev_stick:  # warm start: the impulses the exact model would need
                for i in range(n):
                    lam[i] = f[i] * dt_s
            rdx0 = z[n + 2]
            rdy0 = z[n + 3]
            qf, exact = _slide_step(z, thd, tau, dt_s, m, l, J, D_xy, D_theta, D_phi, mu_s,
                                    mu_k, g, sliding, lam, f, u_out, ws_A, ws_M, ws_c, ws_G,
                                    ws_L)
            q_fric += qf
            if not exact:
                inexact += 1
            any_sliding = False
            for i in range(n):
                if sliding[i]:
                    any_sliding = True
            if any_sliding:
                slide_steps += 1
                for i in range(n):
                    k1[i] = thd[i]
                k1[n] = z[n + 2]
                k1[n + 1] = z[n + 3]
                k1[n + 2] = (z[n + 2] - rdx0) / dt_s
                k1[n + 3] = (z[n + 3] - rdy0) / dt_s
                k1[n + 4] = 0.0
                k1[n + 5] = 0.0
                for j in range(n - 1):
                    k1[n + 4] += tau[j] * (thd[j + 1] - thd[j])
            else:
                # every wheel sticks: back on the constraint, exact-model forces for the check
                project_on_constraint(z, thd, m, l, J)
                lt, rdd = derivative_into(z, tau, m, l, J, D_xy, D_theta, D_phi, k1)
                for i in range(n):
                    thd[i] = k1[i]
                    u_out[i] = 0.0
                if not force_slide_steps:
                    # the exact-model forces decide the next step; they are reported when
                    # within the limit (else the next step slides and Lambda / h is kept)
                    fe, _ = K.side_force_sweep(lt, rdd, tau, m, l, J, D_xy, D_theta, D_phi)
                    within = True
                    for i in range(n):
                        if abs(fe[i]) > limit:
                            within = False
                    if within:
                        f = fe
                    else:
                        any_sliding = True  # not a wheel state: forces the next slide step
        prev_stick = stick_ok
        # the peak of what the ground carries (see f_out)
        max_abs_f, slipped = force_peak(f, limit, f_max, max_abs_f)
        if slipped:
            slip_steps += 1
    for i in range(n):
        # a stuck wheel that needs more than mu m g breaks loose in the next step: it carries
        # the limit now (the needed force itself is internal to the stick/slide decision)
        f_out[i] = max(-limit, min(limit, f[i]))
    for i in range(nz):
        zd_out[i] = k1[i]
    stats[0] = slip_steps
    stats[1] = max_abs_f
    stats[2] = wheel_kinetic_energy(z[:n], thd, z[n + 2], z[n + 3], m, l, J)
    stats[3] = slide_steps
    stats[4] = q_fric
    stats[5] = inexact
    stats[6] = lcp_steps
