"""Tests of the dense reference model (snake_model.dense).

Every check compares the model with something computed another way: finite
differences of the geometry or of the Lagrangian written out here, Newton-Euler
balances of the whole body and of every tail sub-chain, the independent full
solve of eq. (4), and energy balance.  Run with
``PYTHONPATH=src/snake_model python -m pytest test/test_dense.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from snake_model import dense
from snake_model.params import SnakeParams

N_VALUES = (3, 4, 10)


@pytest.fixture
def rng():
    return np.random.default_rng(20240531)


def make_params(n, friction=True):
    """Non-default values so that swapped or dropped parameters show."""
    if friction:
        return SnakeParams(n_links=n, m=0.9, l=0.3, J=0.02, D_xy=0.4, D_theta=0.05, D_phi=0.03,
                           f_max=500.0)
    return SnakeParams(n_links=n, m=0.9, l=0.3, J=0.02, D_xy=0.0, D_theta=0.0, D_phi=0.0,
                       f_max=500.0)


def random_state(rng, n):
    """A winding (non-singular) posture, a head velocity and joint torques."""
    phi = rng.uniform(-0.9, 0.9, n - 1)
    theta = rng.uniform(-np.pi, np.pi) + np.concatenate([[0.0], np.cumsum(phi)])
    r = rng.normal(size=2)
    r_dot = rng.normal(size=2)
    tau = rng.normal(scale=2.0, size=n - 1)
    return theta, r, r_dot, tau


def rot(c):
    return np.array([[np.cos(c), -np.sin(c)], [np.sin(c), np.cos(c)]])


# --- independent geometry written out here -------------------------------------------


def positions_indep(p, theta, r):
    """Wheel positions p_i = r - 2l sum_{k<i} e_k - l e_i, written with explicit sums."""
    n, l = p.n_links, p.l
    out = np.zeros((n, 2))
    for i in range(n):
        x = r[0] - l * np.cos(theta[i]) - 2 * l * sum(np.cos(theta[k]) for k in range(i))
        y = r[1] - l * np.sin(theta[i]) - 2 * l * sum(np.sin(theta[k]) for k in range(i))
        out[i] = (x, y)
    return out


def velocities_indep(p, theta, theta_dot, r_dot):
    """Wheel velocities for an arbitrary (not necessarily constrained) q_dot."""
    n, l = p.n_links, p.l
    out = np.zeros((n, 2))
    for i in range(n):
        vx = r_dot[0] + l * np.sin(theta[i]) * theta_dot[i] + 2 * l * sum(
            np.sin(theta[k]) * theta_dot[k] for k in range(i))
        vy = r_dot[1] - l * np.cos(theta[i]) * theta_dot[i] - 2 * l * sum(
            np.cos(theta[k]) * theta_dot[k] for k in range(i))
        out[i] = (vx, vy)
    return out


def T_general(p, q, qd):
    """Kinetic energy T(q, q_dot) of the unconstrained chain."""
    n = p.n_links
    v = velocities_indep(p, q[:n], qd[:n], qd[n:])
    return 0.5 * p.m * np.sum(v * v) + 0.5 * p.J * np.sum(qd[:n] ** 2)


def R_general(p, q, qd):
    """Rayleigh dissipation function (half the friction power) for arbitrary q_dot."""
    n = p.n_links
    v = velocities_indep(p, q[:n], qd[:n], qd[n:])
    return 0.5 * (p.D_xy * np.sum(v * v) + p.D_theta * np.sum(qd[:n] ** 2)
                  + p.D_phi * np.sum(np.diff(qd[:n]) ** 2))


def grad_fd(fun, x, h):
    g = np.zeros_like(x)
    for k in range(x.size):
        dx = np.zeros_like(x)
        dx[k] = h
        g[k] = (fun(x + dx) - fun(x - dx)) / (2 * h)
    return g


# --- kinematics ---------------------------------------------------------------------


@pytest.mark.parametrize("n", N_VALUES)
def test_E_matrix(n, rng):
    E = dense.E_matrix(n)
    assert E.shape == (n, n - 1)
    theta = rng.normal(size=n)
    np.testing.assert_allclose(E.T @ theta, theta[1:] - theta[:-1], atol=1e-15)
    assert E[0, 0] == -1.0 and E[1, 0] == 1.0


@pytest.mark.parametrize("n", N_VALUES)
def test_wheel_positions(n, rng):
    p = make_params(n)
    theta, r, _, _ = random_state(rng, n)
    pos = dense.wheel_positions(p, theta, r)
    assert pos.shape == (n, 2)
    np.testing.assert_allclose(pos, positions_indep(p, theta, r), atol=1e-13)
    e = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    # wheel 1 is l behind the front tip, consecutive wheels are l + l apart via the joint
    np.testing.assert_allclose(pos[0], r - p.l * e[0], atol=1e-13)
    np.testing.assert_allclose(pos[:-1] - pos[1:], p.l * (e[:-1] + e[1:]), atol=1e-13)


@pytest.mark.parametrize("n", N_VALUES)
def test_link_jacobians_against_fd(n, rng):
    p = make_params(n)
    theta, r, _, _ = random_state(rng, n)
    qd = rng.normal(size=n + 2)  # arbitrary, not constrained
    q = np.concatenate([theta, r])
    jac = dense.link_jacobians(p, theta)
    assert jac.shape == (n, 2, n + 2)
    h = 1e-6
    pos = lambda qq: dense.wheel_positions(p, qq[:n], qq[n:])  # noqa: E731
    fd = (pos(q + h * qd) - pos(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(np.einsum("iak,k->ia", jac, qd), fd, atol=1e-8)
    # Jdot against the finite difference of J along theta_dot
    jd = dense.link_jacobians_dot(p, theta, qd[:n])
    fd_j = (dense.link_jacobians(p, theta + h * qd[:n])
            - dense.link_jacobians(p, theta - h * qd[:n])) / (2 * h)
    np.testing.assert_allclose(jd, fd_j, atol=1e-8)


@pytest.mark.parametrize("n", N_VALUES)
def test_F_no_sideslip(n, rng):
    p = make_params(n)
    theta, r, r_dot, _ = random_state(rng, n)
    A, B, F = dense.A_theta(p, theta), dense.B_theta(p, theta), dense.F_matrix(p, theta)
    assert A.shape == (n, n) and B.shape == (n, 2) and F.shape == (n, 2)
    np.testing.assert_allclose(A @ F + B, 0.0, atol=1e-12)
    assert np.allclose(A, np.tril(A)) and np.allclose(np.diag(A), -p.l)
    # the wheels move along their links only: lateral component zero
    v = dense.wheel_velocities(p, theta, r_dot)
    nu = np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    np.testing.assert_allclose(np.sum(v * nu, axis=1), 0.0, atol=1e-12)
    # and the velocities are those of the geometry, moved along theta_dot = F r_dot
    theta_dot = F @ r_dot
    h = 1e-6
    fd = (positions_indep(p, theta + h * theta_dot, r + h * r_dot)
          - positions_indep(p, theta - h * theta_dot, r - h * r_dot)) / (2 * h)
    np.testing.assert_allclose(v, fd, atol=1e-8)
    jac = dense.link_jacobians(p, theta)
    np.testing.assert_allclose(np.einsum("iak,k->ia", jac, np.concatenate([theta_dot, r_dot])), v,
                               atol=1e-12)
    # link 1 turns about its wheel: a sideways head velocity nu_1 turns it at
    # +1/l (counter-clockwise), a velocity along e_1 does not turn it
    np.testing.assert_allclose(F[0], nu[0] / p.l, atol=1e-12)


@pytest.mark.parametrize("n", N_VALUES)
def test_F_dot_against_fd(n, rng):
    p = make_params(n)
    theta, _, r_dot, _ = random_state(rng, n)
    theta_dot = dense.F_matrix(p, theta) @ r_dot
    h = 1e-6
    fd = (dense.F_matrix(p, theta + h * theta_dot)
          - dense.F_matrix(p, theta - h * theta_dot)) / (2 * h)
    Fd = dense.F_dot(p, theta, r_dot)
    assert Fd.shape == (n, 2)
    np.testing.assert_allclose(Fd, fd, rtol=1e-6, atol=1e-7 * np.abs(fd).max())


# --- Lagrangian terms -------------------------------------------------------------


@pytest.mark.parametrize("n", N_VALUES)
def test_mass_matrix(n, rng):
    p = make_params(n)
    theta, r, r_dot, _ = random_state(rng, n)
    M = dense.mass_matrix(p, theta)
    assert M.shape == (n + 2, n + 2)
    np.testing.assert_allclose(M, M.T, atol=1e-13)
    assert np.linalg.eigvalsh(M).min() > 0.0
    qd = dense._q_dot(p, theta, r_dot)
    T = dense.kinetic_energy(p, theta, r_dot)
    np.testing.assert_allclose(0.5 * qd @ M @ qd, T, rtol=1e-12)
    q = np.concatenate([theta, r])
    np.testing.assert_allclose(T, T_general(p, q, qd), rtol=1e-12)
    # M is the Hessian of T in q_dot for an arbitrary q_dot (T is quadratic: FD is exact)
    hess = np.zeros((n + 2, n + 2))
    x0 = rng.normal(size=n + 2)
    for k in range(n + 2):
        dk = np.zeros(n + 2)
        dk[k] = 1.0
        hess[:, k] = (grad_fd(lambda x: T_general(p, q, x), x0 + dk, 1.0)
                      - grad_fd(lambda x: T_general(p, q, x), x0 - dk, 1.0)) / 2.0
    np.testing.assert_allclose(M, hess, atol=1e-10)


@pytest.mark.parametrize("n", N_VALUES)
def test_coriolis_against_fd_lagrangian(n, rng):
    """C theta_dot = d/dt dT/dq_dot - dT/dq - M q_ddot for arbitrary q, q_dot, q_ddot."""
    p = make_params(n)
    theta, r, _, _ = random_state(rng, n)
    q = np.concatenate([theta, r])
    qd = rng.normal(size=n + 2)
    qdd = rng.normal(size=n + 2)

    def dT_dqd(qq, vv):  # exact for a quadratic form
        return grad_fd(lambda x: T_general(p, qq, x), vv, 1.0)

    h = 1e-5
    ddt = (dT_dqd(q + h * qd + 0.5 * h * h * qdd, qd + h * qdd)
           - dT_dqd(q - h * qd + 0.5 * h * h * qdd, qd - h * qdd)) / (2 * h)
    dT_dq = grad_fd(lambda x: T_general(p, x, qd), q, 1e-6)
    h_vec = ddt - dT_dq - dense.mass_matrix(p, theta) @ qdd
    C = dense.coriolis_matrix(p, theta, qd[:n])
    assert C.shape == (n + 2, n)
    np.testing.assert_allclose(C @ qd[:n], h_vec, atol=1e-6 * max(1.0, np.abs(h_vec).max()))
    # energy identity of the Lagrangian: q_dot . C theta_dot = (1/2) q_dot^T Mdot q_dot
    Md = (dense.mass_matrix(p, theta + 1e-6 * qd[:n])
          - dense.mass_matrix(p, theta - 1e-6 * qd[:n])) / 2e-6
    np.testing.assert_allclose(qd @ (C @ qd[:n]), 0.5 * qd @ Md @ qd, atol=1e-6)


@pytest.mark.parametrize("n", N_VALUES)
def test_damping_matrix(n, rng):
    p = make_params(n)
    theta, r, r_dot, _ = random_state(rng, n)
    D = dense.damping_matrix(p, theta)
    assert D.shape == (n + 2, n + 2)
    np.testing.assert_allclose(D, D.T, atol=1e-13)
    assert np.linalg.eigvalsh(D).min() > -1e-12
    q = np.concatenate([theta, r])
    qd_any = rng.normal(size=n + 2)
    np.testing.assert_allclose(D @ qd_any, grad_fd(lambda x: R_general(p, q, x), qd_any, 1.0),
                               atol=1e-10)
    qd = dense._q_dot(p, theta, r_dot)
    P = dense.dissipation_power(p, theta, r_dot)
    assert P >= 0.0
    np.testing.assert_allclose(qd @ D @ qd, P, rtol=1e-12)
    np.testing.assert_allclose(P, 2 * R_general(p, q, qd), rtol=1e-12)


@pytest.mark.parametrize("n", N_VALUES)
def test_reduced_mass_spd(n, rng):
    p = make_params(n)
    theta, _, r_dot, _ = random_state(rng, n)
    Mt, Ct, Dt, FtE = dense.reduced_terms(p, theta, r_dot)
    assert Mt.shape == Ct.shape == Dt.shape == (2, 2) and FtE.shape == (2, n - 1)
    np.testing.assert_allclose(Mt, Mt.T, atol=1e-13)
    assert np.linalg.eigvalsh(Mt).min() > 0.0
    np.testing.assert_allclose(0.5 * r_dot @ Mt @ r_dot, dense.kinetic_energy(p, theta, r_dot),
                               rtol=1e-12)
    np.testing.assert_allclose(r_dot @ Dt @ r_dot, dense.dissipation_power(p, theta, r_dot),
                               rtol=1e-12)


# --- dynamics: reduced equation (5) against the full solve of (4) ----------------


@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("n", N_VALUES)
def test_forward_matches_constrained(n, friction, rng):
    p = make_params(n, friction)
    for _ in range(3):
        theta, _, r_dot, tau = random_state(rng, n)
        rdd = dense.forward_dynamics(p, theta, r_dot, tau)
        qdd, lam, f = dense.constrained_solve(p, theta, r_dot, tau)
        assert qdd.shape == (n + 2,) and lam.shape == (n,) and f.shape == (n,)
        scale = max(1.0, np.abs(qdd).max())
        np.testing.assert_allclose(qdd[n:], rdd, atol=1e-9 * scale)
        F, Fd = dense.F_matrix(p, theta), dense.F_dot(p, theta, r_dot)
        np.testing.assert_allclose(qdd[:n], F @ rdd + Fd @ r_dot, atol=1e-9 * scale)
        # the geometric constraint bias of constrained_solve is -Fdot r_dot
        np.testing.assert_allclose(qdd[:n] - F @ qdd[n:], Fd @ r_dot, atol=1e-9 * scale)


@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("n", N_VALUES)
def test_side_forces_match_constrained(n, friction, rng):
    p = make_params(n, friction)
    for _ in range(3):
        theta, _, r_dot, tau = random_state(rng, n)
        f = dense.side_forces(p, theta, r_dot, tau)
        _, lam, f_full = dense.constrained_solve(p, theta, r_dot, tau)
        np.testing.assert_allclose(f, f_full, atol=1e-9 * max(1.0, np.abs(f_full).max()))
        np.testing.assert_allclose(f_full, -np.linalg.solve(dense.A_theta(p, theta).T, lam),
                                   atol=1e-12 * max(1.0, np.abs(f_full).max()))
        Y, X = dense.side_force_terms(p, theta, r_dot)
        assert Y.shape == (n,) and X.shape == (n, n - 1)
        # the zero-torque part is the velocity part
        np.testing.assert_allclose(Y, dense.constrained_solve(p, theta, r_dot, np.zeros(n - 1))[2],
                                   atol=1e-9 * max(1.0, np.abs(Y).max()))
        # X tau at rest is the side force of a torque alone
        np.testing.assert_allclose(X @ tau, dense.constrained_solve(p, theta, 0 * r_dot, tau)[2],
                                   atol=1e-9 * max(1.0, np.abs(f_full).max()))


def _wheel_accelerations(p, theta, r_dot, qdd):
    """p_ddot_i by finite differences in time of the independent velocity formula."""
    n = p.n_links
    theta_dot = dense.F_matrix(p, theta) @ r_dot
    h = 1e-5

    def vel(t):
        return velocities_indep(p, theta + t * theta_dot + 0.5 * t * t * qdd[:n],
                                theta_dot + t * qdd[:n], r_dot + t * qdd[n:])

    return (vel(h) - vel(-h)) / (2 * h), theta_dot


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("n", N_VALUES)
def test_newton_euler_of_every_tail_chain(n, friction, rng):
    """Physical check of f (sign and size), tau and friction with Newton-Euler.

    Also checks that the solved accelerations keep the wheels from side-slipping.

    Whole robot: sum m p_ddot_i = sum (f_i nu_i - D_xy p_dot_i).
    Chain of links i..n about the (momentarily fixed) front joint c of link i:
    sum (p_k - c) x m p_ddot_k + J theta_ddot_k
      = sum (p_k - c) x (f_k nu_k - D_xy p_dot_k) - D_theta theta_dot_k
        + tau_{i-1} - D_phi phi_dot_{i-1}       (no joint term for the whole robot).
    """
    p = make_params(n, friction)
    theta, r, r_dot, tau = random_state(rng, n)
    qdd, _, f = dense.constrained_solve(p, theta, r_dot, tau)
    acc, theta_dot = _wheel_accelerations(p, theta, r_dot, qdd)
    pos = positions_indep(p, theta, r)
    vel = velocities_indep(p, theta, theta_dot, r_dot)
    nu = np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    e = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    ext = f[:, None] * nu - p.D_xy * vel
    scale = max(1.0, np.abs(f).max(), np.abs(tau).max())
    np.testing.assert_allclose(p.m * acc.sum(axis=0), ext.sum(axis=0), atol=1e-6 * scale)
    # the solved motion keeps the constraint: d/dt (nu_i . p_dot_i) = 0
    np.testing.assert_allclose(np.sum(nu * acc, axis=1) - theta_dot * np.sum(e * vel, axis=1), 0.0,
                               atol=1e-6 * max(1.0, np.abs(acc).max()))
    phi_dot = np.diff(theta_dot)
    for i in range(n):
        c = pos[i] + p.l * e[i]  # front end of link i (r for i = 0)
        lhs = np.sum(_cross(pos[i:] - c, p.m * acc[i:])) + p.J * np.sum(qdd[i:n])
        rhs = np.sum(_cross(pos[i:] - c, ext[i:])) - p.D_theta * np.sum(theta_dot[i:])
        if i > 0:
            rhs += tau[i - 1] - p.D_phi * phi_dot[i - 1]
        np.testing.assert_allclose(lhs, rhs, atol=1e-6 * scale)


@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("n", N_VALUES)
def test_inverse_then_forward(n, friction, rng):
    p = make_params(n, friction)
    for _ in range(3):
        theta, _, r_dot, _ = random_state(rng, n)
        alpha = rng.normal(size=2)
        tau = dense.inverse_dynamics(p, theta, r_dot, alpha)
        assert tau.shape == (n - 1,)
        np.testing.assert_allclose(dense.forward_dynamics(p, theta, r_dot, tau), alpha, atol=1e-9)
        # minimum norm: tau is orthogonal to the null space of F^T E
        FtE = dense.reduced_terms(p, theta, r_dot)[3]
        _, _, vt = np.linalg.svd(FtE)
        np.testing.assert_allclose(vt[2:] @ tau, 0.0, atol=1e-9 * max(1.0, np.abs(tau).max()))


# --- energy ---------------------------------------------------------------------------


@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("n", N_VALUES)
def test_power_balance_exact(n, friction, rng):
    """dT/dt = r_dot^T Mt r_ddot + 1/2 r_dot^T (dMt/dt) r_dot = tau.phi_dot - P_diss."""
    p = make_params(n, friction)
    theta, _, r_dot, tau = random_state(rng, n)
    rdd = dense.forward_dynamics(p, theta, r_dot, tau)
    theta_dot = dense.F_matrix(p, theta) @ r_dot
    Mt = dense.reduced_terms(p, theta, r_dot)[0]
    h = 1e-6
    dMt = (dense.reduced_terms(p, theta + h * theta_dot, r_dot)[0]
           - dense.reduced_terms(p, theta - h * theta_dot, r_dot)[0]) / (2 * h)
    dT = r_dot @ Mt @ rdd + 0.5 * r_dot @ dMt @ r_dot
    rhs = dense.joint_power(p, theta, r_dot, tau) - dense.dissipation_power(p, theta, r_dot)
    np.testing.assert_allclose(dT, rhs, atol=1e-6 * max(1.0, abs(rhs)))


def _rk4_step(p, theta, r_dot, tau, dt):
    def rhs(th, rd):
        return dense.F_matrix(p, th) @ rd, dense.forward_dynamics(p, th, rd, tau)

    k1 = rhs(theta, r_dot)
    k2 = rhs(theta + 0.5 * dt * k1[0], r_dot + 0.5 * dt * k1[1])
    k3 = rhs(theta + 0.5 * dt * k2[0], r_dot + 0.5 * dt * k2[1])
    k4 = rhs(theta + dt * k3[0], r_dot + dt * k3[1])
    return (theta + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            r_dot + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


@pytest.mark.parametrize("n", (4, 10))
def test_power_balance_along_trajectory(n, rng):
    """Kinetic energy integrated with RK4: its change equals the integrated power."""
    p = make_params(n, friction=True)
    theta, _, r_dot, tau = random_state(rng, n)
    dt, steps = 2e-4, 20
    T = [dense.kinetic_energy(p, theta, r_dot)]
    P = [dense.joint_power(p, theta, r_dot, tau) - dense.dissipation_power(p, theta, r_dot)]
    for _ in range(steps):
        theta, r_dot = _rk4_step(p, theta, r_dot, tau, dt)
        T.append(dense.kinetic_energy(p, theta, r_dot))
        P.append(dense.joint_power(p, theta, r_dot, tau) - dense.dissipation_power(p, theta, r_dot))
    T, P = np.array(T), np.array(P)
    dT = (T[2:] - T[:-2]) / (2 * dt)
    np.testing.assert_allclose(dT, P[1:-1], atol=2e-5 * max(1.0, np.abs(P).max()))
    # and the integral (Simpson over the whole window)
    integral = dt / 3 * (P[0] + P[-1] + 4 * P[1:-1:2].sum() + 2 * P[2:-1:2].sum())
    np.testing.assert_allclose(T[-1] - T[0], integral, atol=1e-8 * max(1.0, np.abs(P).max()))


@pytest.mark.parametrize("n", N_VALUES)
def test_friction_only_dissipates(n, rng):
    p = make_params(n, friction=True)
    theta, _, r_dot, _ = random_state(rng, n)
    rdd = dense.forward_dynamics(p, theta, r_dot, np.zeros(n - 1))
    theta_dot = dense.F_matrix(p, theta) @ r_dot
    Mt = dense.reduced_terms(p, theta, r_dot)[0]
    h = 1e-6
    dMt = (dense.reduced_terms(p, theta + h * theta_dot, r_dot)[0]
           - dense.reduced_terms(p, theta - h * theta_dot, r_dot)[0]) / (2 * h)
    assert r_dot @ Mt @ rdd + 0.5 * r_dot @ dMt @ r_dot < 0.0


# --- manipulability ------------------------------------------------------------------


@pytest.mark.parametrize("n", N_VALUES)
def test_manipulability_matrices(n, rng):
    p = make_params(n)
    theta, _, r_dot, tau = random_state(rng, n)
    Mo = dense.manipulability_matrix(p, theta, r_dot, "ordinary")
    assert Mo.shape == (2, n - 1)
    # the tau part of the head acceleration (eq. 13 corrected)
    rdd0 = dense.forward_dynamics(p, theta, r_dot, 0 * tau)
    np.testing.assert_allclose(Mo @ tau, dense.forward_dynamics(p, theta, r_dot, tau) - rdd0,
                               atol=1e-10)
    Mp = dense.manipulability_matrix(p, theta, r_dot, "proposed")
    assert Mp.shape == (2, n)
    Y, X = dense.side_force_terms(p, theta, r_dot)
    N = np.diag(p.f_max - np.abs(Y))
    np.testing.assert_allclose(Mp, Mo @ np.linalg.pinv(X) @ N, rtol=1e-10,
                               atol=1e-12 * np.abs(Mp).max())
    for measure in ("ordinary", "proposed"):
        s1, s2 = dense.manipulability(p, theta, r_dot, measure)
        assert s1 >= s2 >= 0.0
    # side-force meaning: fhat = e_k -> torque X^+ N e_k whose side force lies within the limits
    # on the range of X (X X^+ projects); the head acceleration it gives is Mp e_k
    that = np.linalg.pinv(X) @ N
    np.testing.assert_allclose(dense.forward_dynamics(p, theta, r_dot, that[:, 0]) - rdd0,
                               Mp[:, 0], atol=1e-9 * max(1.0, np.abs(Mp).max()))
    with pytest.raises(ValueError):
        dense.manipulability_matrix(p, theta, r_dot, "bogus")


@pytest.mark.parametrize("n", N_VALUES)
def test_manipulability_N_clamped(n, rng):
    p = make_params(n).replace(f_max=1e-9)
    theta, _, r_dot, _ = random_state(rng, n)
    r_dot = 5.0 * r_dot  # |Y_i| > f_max everywhere
    Mp = dense.manipulability_matrix(p, theta, r_dot, "proposed")
    assert np.all(np.isfinite(Mp))
    s1, s2 = dense.manipulability(p, theta, r_dot, "proposed")
    assert np.isfinite(s1) and np.isfinite(s2) and s1 < 1e-6


@pytest.mark.parametrize("n", N_VALUES)
def test_rotation_and_translation_invariance(n, rng):
    p = make_params(n)
    theta, r, r_dot, tau = random_state(rng, n)
    c = rng.uniform(-np.pi, np.pi)
    R = rot(c)
    for measure in ("ordinary", "proposed"):
        np.testing.assert_allclose(dense.manipulability(p, theta + c, R @ r_dot, measure),
                                   dense.manipulability(p, theta, r_dot, measure), rtol=1e-9)
    np.testing.assert_allclose(dense.side_forces(p, theta + c, R @ r_dot, tau),
                               dense.side_forces(p, theta, r_dot, tau), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(dense.forward_dynamics(p, theta + c, R @ r_dot, tau),
                               R @ dense.forward_dynamics(p, theta, r_dot, tau), atol=1e-9)
    np.testing.assert_allclose(dense.inverse_dynamics(p, theta + c, R @ r_dot, R @ r_dot),
                               dense.inverse_dynamics(p, theta, r_dot, r_dot), atol=1e-9)
    np.testing.assert_allclose(dense.kinetic_energy(p, theta + c, R @ r_dot),
                               dense.kinetic_energy(p, theta, r_dot), rtol=1e-12)
    # translation: positions shift, nothing else takes r
    d = rng.normal(size=2)
    np.testing.assert_allclose(dense.wheel_positions(p, theta, r + d),
                               dense.wheel_positions(p, theta, r) + d, atol=1e-13)
    np.testing.assert_allclose(dense.wheel_positions(p, theta + c, R @ r),
                               dense.wheel_positions(p, theta, r) @ R.T, atol=1e-12)


def test_straight_posture_is_singular():
    """Straight body: F^T E loses rank (the paper's singular posture), sigma2 ~ 0."""
    p = make_params(6)
    theta = np.full(6, 0.3)
    FtE = dense.reduced_terms(p, theta, np.array([0.2, 0.1]))[3]
    assert np.linalg.svd(FtE, compute_uv=False)[1] < 1e-12
    assert dense.manipulability(p, theta, np.zeros(2), "ordinary")[1] < 1e-10
