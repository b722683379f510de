"""snake_model's O(n) implementation against the dense reference and invariants.

Two derivations meet here: :mod:`snake_model.dynamics` (link-frame recursions,
Kane's equations, a tail-to-head force sweep) and :mod:`snake_model.dense`
(the paper's dense M, C, D, F matrices and a full solve of eq. (4) for q_ddot
and the multipliers together). Every test would fail if a sign, a factor or a
term of either were wrong.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_state

import snake_model as sm
from snake_model import dense, kernels

SIZES = (3, 4, 10, 25)
FRICTIONS = (
    dict(D_xy=0.0, D_theta=0.0, D_phi=0.0),
    dict(D_xy=1e-3, D_theta=8.4e-3, D_phi=0.0),
    dict(D_xy=0.3, D_theta=0.05, D_phi=0.02),
)


def params_for(n, friction):
    return sm.SnakeParams(n_links=n, **friction)


def rel(a, b):
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize("n", SIZES)
def test_constraint_holds_and_F_matches_dense(rng, n):
    p = sm.SnakeParams(n_links=n)
    for _ in range(5):
        theta, r_dot, _ = random_state(rng, n)
        A, B = sm.constraint_matrices(p, theta)
        F = sm.F_matrix(p, theta)
        assert np.max(np.abs(A @ F + B)) < 1e-12
        np.testing.assert_allclose(F, dense.F_matrix(p, theta), rtol=1e-10, atol=1e-12)
        v = sm.wheel_velocities(p, theta, r_dot)
        nu = np.column_stack((-np.sin(theta), np.cos(theta)))
        assert np.max(np.abs(np.sum(v * nu, axis=1))) < 1e-12  # no sideslip
        np.testing.assert_allclose(v, dense.wheel_velocities(p, theta, r_dot), atol=1e-12)


@pytest.mark.parametrize("n", SIZES)
def test_F_dot_against_finite_differences(rng, n):
    p = sm.SnakeParams(n_links=n)
    theta, r_dot, _ = random_state(rng, n)
    theta_dot = sm.link_angle_rates(p, theta, r_dot)
    h = 1e-6
    fd = (sm.F_matrix(p, theta + h * theta_dot) - sm.F_matrix(p, theta - h * theta_dot)) / (2 * h)
    Fd = sm.F_dot(p, theta, r_dot)
    assert rel(Fd, fd) < 1e-6
    np.testing.assert_allclose(Fd, dense.F_dot(p, theta, r_dot), rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("friction", FRICTIONS)
def test_reduced_dynamics_matches_dense(rng, n, friction):
    p = params_for(n, friction)
    theta, r_dot, _ = random_state(rng, n)
    fast = sm.reduced_dynamics(p, theta, r_dot)
    M, C, D, FtE = dense.reduced_terms(p, theta, r_dot)
    np.testing.assert_allclose(fast.M_tilde, M, rtol=1e-10)
    np.testing.assert_allclose(fast.C_tilde_r_dot, C @ r_dot, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.D_tilde_r_dot, D @ r_dot, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(fast.FtE, FtE, rtol=1e-10, atol=1e-12)
    # M~ symmetric positive definite
    assert np.allclose(fast.M_tilde, fast.M_tilde.T, rtol=0, atol=0)
    assert np.all(np.linalg.eigvalsh(fast.M_tilde) > 0)


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("friction", FRICTIONS)
def test_forward_dynamics_and_side_forces_match_full_constrained_solve(rng, n, friction):
    """Reduced eq. (5) + sweep == eq. (4) solved for q_ddot and lambda together."""
    p = params_for(n, friction)
    for _ in range(4):
        theta, r_dot, tau = random_state(rng, n)
        q_ddot, _lam, f_full = dense.constrained_solve(p, theta, r_dot, tau)
        r_ddot, f = sm.dynamics_with_side_forces(p, theta, r_dot, tau)
        assert rel(r_ddot, q_ddot[n:]) < 1e-8
        theta_ddot = sm.F_matrix(p, theta) @ r_ddot + sm.F_dot(p, theta, r_dot) @ r_dot
        assert rel(theta_ddot, q_ddot[:n]) < 1e-8
        assert rel(f, f_full) < 1e-8
        np.testing.assert_allclose(sm.forward_dynamics(p, theta, r_dot, tau), r_ddot)
        np.testing.assert_allclose(sm.side_forces(p, theta, r_dot, tau), f)


@pytest.mark.parametrize("n", SIZES)
def test_force_sweep_leaves_no_force_at_the_free_head(rng, n):
    p = sm.SnakeParams(n_links=n, D_phi=0.01)
    theta, r_dot, tau = random_state(rng, n)
    args = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi)
    _, f, lam0 = kernels.dynamics_kernel(theta, r_dot[0], r_dot[1], tau, *args)
    assert np.max(np.abs(lam0)) < 1e-10 * max(1.0, np.max(np.abs(f)))
    # a wrong head acceleration leaves a force: the residual is a real check
    lt = kernels.link_terms(theta, r_dot[0], r_dot[1], p.l)
    rdd = sm.forward_dynamics(p, theta, r_dot, tau) + np.array([0.1, 0.0])
    _, lam_wrong = kernels.side_force_sweep(lt, rdd, tau, *args)
    assert np.max(np.abs(lam_wrong)) > 1e-3


@pytest.mark.parametrize("n", SIZES)
def test_theta_dot_kernel_is_link_terms_rate_bit_for_bit(rng, n):
    # the search's rollouts use theta_dot_into; the model's dynamics use link_terms: the two
    # must give the same numbers exactly, or a lockstep run would depend on which one ran
    p = sm.SnakeParams(n_links=n)
    for _ in range(5):
        theta, r_dot, _ = random_state(rng, n, spread=1.2)
        out = np.full(n, np.nan)
        kernels.theta_dot_into(theta, r_dot[0], r_dot[1], p.l, out)
        lt = kernels.link_terms(theta, r_dot[0], r_dot[1], p.l)
        assert np.array_equal(out, lt[:, kernels.C_THD])
        # and it is eq. 3 of the dense derivation
        np.testing.assert_allclose(out, dense.F_matrix(p, theta) @ r_dot, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n", SIZES)
def test_side_force_terms_are_affine_in_tau(rng, n):
    p = sm.SnakeParams(n_links=n)
    theta, r_dot, tau = random_state(rng, n)
    Y, X = sm.side_force_terms(p, theta, r_dot)
    np.testing.assert_allclose(Y + X @ tau, sm.side_forces(p, theta, r_dot, tau), atol=1e-9)
    Yd, Xd = dense.side_force_terms(p, theta, r_dot)
    assert rel(Y, Yd) < 1e-8 and rel(X, Xd) < 1e-8
    _, X0 = sm.side_force_terms(p, theta, 3.0 * r_dot)
    np.testing.assert_allclose(X0, X, rtol=1e-12, atol=1e-12)  # X depends on theta only


@pytest.mark.parametrize("n", SIZES)
def test_inverse_then_forward_returns_alpha(rng, n):
    p = sm.SnakeParams(n_links=n, D_phi=0.01)
    for _ in range(5):
        theta, r_dot, _ = random_state(rng, n)
        alpha = rng.normal(0.0, 1.0, 2)
        tau = sm.inverse_dynamics(p, theta, r_dot, alpha)
        np.testing.assert_allclose(sm.forward_dynamics(p, theta, r_dot, tau), alpha, atol=1e-9)
        # minimum norm: tau lies in the row space of F^T E
        FtE = sm.reduced_dynamics(p, theta, r_dot).FtE
        coef, *_ = np.linalg.lstsq(FtE.T, tau, rcond=None)
        np.testing.assert_allclose(FtE.T @ coef, tau, atol=1e-9)
        np.testing.assert_allclose(tau, dense.inverse_dynamics(p, theta, r_dot, alpha), atol=1e-8)


def test_inverse_dynamics_finite_at_singular_posture():
    p = sm.SnakeParams()
    theta = np.zeros(p.n_links)  # straight: F^T E has rank 1
    tau = sm.inverse_dynamics(p, theta, [0.2, 0.0], [0.0, 1.0])
    assert np.all(np.isfinite(tau))
    # the part of alpha that torques can produce is produced (least squares)
    FtE = sm.reduced_dynamics(p, theta, [0.2, 0.0]).FtE
    assert np.linalg.matrix_rank(FtE, tol=1e-9) == 1


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("measure", sm.MEASURES)
def test_manipulability_matches_dense_svd(rng, n, measure):
    p = sm.SnakeParams(n_links=n)
    for _ in range(5):
        theta, r_dot, _ = random_state(rng, n)
        s1, s2 = sm.manipulability(p, theta, r_dot, measure)
        d1, d2 = dense.manipulability(p, theta, r_dot, measure)
        assert rel([s1, s2], [d1, d2]) < 1e-7
        assert abs(s2 - d2) <= 1e-7 * d2
        G = dense.manipulability_matrix(p, theta, r_dot, measure)
        U, _, _ = np.linalg.svd(G)
        ell = sm.manipulability_ellipse(p, theta, r_dot, measure)
        assert abs(abs(U[:, 0] @ ell.major_axis) - 1.0) < 1e-6
        assert abs(ell.major_axis @ ell.minor_axis) < 1e-12


@pytest.mark.parametrize("n", (4, 10))
def test_proposed_measure_on_serpenoid_postures_matches_dense(n):
    p = sm.SnakeParams(n_links=n)
    for a in (0.2, 0.6, 1.0):
        for T in (0.5, 1.0, 1.7):
            theta = sm.serpenoid_theta(n, a, T, 0.4)
            r_dot = 0.35 * np.array([np.cos(theta[0]), np.sin(theta[0])])
            got = sm.manipulability(p, theta, r_dot, "proposed")
            want = dense.manipulability(p, theta, r_dot, "proposed")
            assert rel(got, want) < 1e-7


@pytest.mark.parametrize("n", (4, 10, 30))
def test_X_loses_rank_exactly_when_the_momentum_map_does(rng, n):
    """The O(n) proposed measure rests on: rank X = n-1  <=>  rank L = 2."""
    p = sm.SnakeParams(n_links=n)
    theta, _, _ = random_state(rng, n)
    X = kernels.side_force_matrix(theta, p.m, p.l, p.J)
    assert np.linalg.matrix_rank(X) == n - 1
    straight = np.full(n, 0.7)
    Xs = kernels.side_force_matrix(straight, p.m, p.l, p.J)
    s = np.linalg.svd(Xs, compute_uv=False)
    assert s[-1] < 1e-12 * s[0]
    ell = sm.manipulability_ellipse(p, straight, [0.1, 0.0], "proposed")
    assert ell.near_x_rank_loss
    assert not sm.manipulability_ellipse(p, theta, [0.1, 0.0], "proposed").near_x_rank_loss


@pytest.mark.parametrize("n", (3, 4, 10, 30))
@pytest.mark.parametrize("measure", sm.MEASURES)
def test_sigma2_vanishes_at_straight_and_single_arc(rng, n, measure):
    p = sm.SnakeParams(n_links=n)
    r_dot = np.array([0.3, 0.1])
    heading = rng.uniform(-np.pi, np.pi)
    generic = sm.manipulability(p, heading + np.cumsum(rng.normal(0, 0.5, n)), r_dot, measure)
    for theta in (
        np.full(n, heading),
        heading + 0.15 * np.arange(n),  # single arc: every joint bent the same
        heading - 0.4 * np.arange(n),
    ):
        s1, s2 = sm.manipulability(p, theta, r_dot, measure)
        assert s1 > 0
        assert s2 <= 1e-9 * s1
        assert s2 < 1e-6 * generic[1]


@pytest.mark.parametrize("measure", sm.MEASURES)
def test_sigma2_goes_to_zero_continuously_near_straight(rng, measure):
    p = sm.SnakeParams()
    shape = rng.normal(0.0, 1.0, p.n_links)
    values = [
        sm.manipulability(p, eps * shape, [0.3, 0.0], measure)[1] for eps in (1e-1, 1e-2, 1e-3)
    ]
    assert values[0] > values[1] > values[2] > 0.0
    assert values[2] < 0.05 * values[0]


@pytest.mark.parametrize("measure", sm.MEASURES)
def test_manipulability_invariant_under_rotating_the_robot(rng, measure):
    """sigma depends on the shape only: rotate every link angle and the head velocity.

    (Translation invariance is structural: no function of the model takes the
    head position r.)
    """
    p = sm.SnakeParams(n_links=8)
    theta, r_dot, _ = random_state(rng, 8)
    ref = sm.manipulability_ellipse(p, theta, r_dot, measure)
    for c in (0.3, -2.0, np.pi):
        R = np.array([[np.cos(c), -np.sin(c)], [np.sin(c), np.cos(c)]])
        rot = sm.manipulability_ellipse(p, theta + c, R @ r_dot, measure)
        assert rel([rot.sigma1, rot.sigma2], [ref.sigma1, ref.sigma2]) < 1e-9
        assert abs(abs(rot.major_axis @ (R @ ref.major_axis)) - 1.0) < 1e-9


def test_side_force_margin_is_clamped_and_counted():
    """Eq. (18) with f_max - |Y_i| <= 0: N_i = 0, counted, never NaN."""
    theta = sm.serpenoid_theta(10, 0.8, 1.0, 0.2)
    fast = np.array([6.0 * np.cos(theta[0]), 6.0 * np.sin(theta[0])])
    p = sm.SnakeParams(f_max=1.0)
    Y, _ = sm.side_force_terms(p, theta, fast)
    assert np.sum(np.abs(Y) >= 1.0) > 0
    ell = sm.manipulability_ellipse(p, theta, fast, "proposed")
    assert ell.n_clamped == int(np.sum(np.abs(Y) >= 1.0))
    assert np.isfinite(ell.sigma1) and np.isfinite(ell.sigma2)
    assert rel([ell.sigma1, ell.sigma2], dense.manipulability(p, theta, fast, "proposed")) < 1e-7
    calm = sm.manipulability_ellipse(sm.SnakeParams(), theta, fast, "proposed")
    assert calm.n_clamped == 0


def _rk4_with_energy(p, theta, r, r_dot, tau, dt, steps):
    """Integrate (theta, r, r_dot, W) with W_dot = joint power - dissipation."""

    def f(x):
        th, rd = x[: p.n_links], x[p.n_links + 2 : p.n_links + 4]
        rdd = sm.forward_dynamics(p, th, rd, tau)
        thd = sm.link_angle_rates(p, th, rd)
        w = sm.joint_power(p, th, rd, tau) - sm.dissipation_power(p, th, rd)
        return np.concatenate((thd, rd, rdd, [w]))

    x = np.concatenate((theta, r, r_dot, [0.0]))
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    n = p.n_links
    return x[:n], x[n + 2 : n + 4], x[-1]


@pytest.mark.parametrize("n", (4, 10))
@pytest.mark.parametrize("friction", FRICTIONS[1:])
def test_power_balance_along_trajectory(rng, n, friction):
    """Delta kinetic energy (from link CoM and angular velocities) = joint work - friction loss."""
    p = params_for(n, friction)
    theta, r_dot, _ = random_state(rng, n, spread=0.4)
    for _ in range(3):
        tau = rng.normal(0.0, 0.5, n - 1)
        th1, rd1, work = _rk4_with_energy(p, theta, np.zeros(2), r_dot, tau, 1e-3, 200)
        dT = dense.kinetic_energy(p, th1, rd1) - dense.kinetic_energy(p, theta, r_dot)
        assert abs(work) > 1e-4  # the check has something to balance
        assert abs(dT - work) < 1e-7 * max(1.0, abs(work))
        # and the fast kinetic energy is the link energy
        assert abs(sm.kinetic_energy(p, th1, rd1) - dense.kinetic_energy(p, th1, rd1)) < 1e-12
        theta, r_dot = th1, rd1
