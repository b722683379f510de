"""Dense reference implementation of the wheeled snake model.

This module is the *reference*: every quantity of Date, Hoshi and Sampei,
"Dynamic Manipulability of a Snake-Like Robot with Consideration of Side Force
and its Application to Locomotion Control", is built here as plain dense numpy
matrices, directly from the Lagrangian, with no attempt at speed.  It serves

* as the cross-check of the fast O(n) implementation in the tests, and
* as the benchmark baseline ("matrix products of M, D, F as printed").

Conventions (those of ``docs/model.md``; equation numbers are the
paper's):

* ``n`` links, link 1 carries the head.  ``l`` is the **half** link length.
* ``theta[i]`` is the absolute angle of link ``i``; ``e_i = (cos, sin)``
  points toward the head, ``nu_i = (-sin, cos)`` is its left normal.
* ``r = (x_F, y_F)`` is the front tip of link 1.  The wheel (= centre of mass)
  of link ``i`` (1-based) is ``p_i = r - 2 l sum_{k<i} e_k - l e_i``.
* ``q = [theta_1 .. theta_n, x_F, y_F]``, ``q_dot = [F r_dot; r_dot]``.
* Joint ``j`` joins links ``j`` and ``j+1``, ``phi_j = theta_{j+1} - theta_j``,
  ``phi = E^T theta``; the joint torques give the generalized force ``E tau``
  on ``theta`` and the joint power ``tau . phi_dot``.
* No-sideslip constraint: ``A_theta theta_dot + B_theta r_dot = 0``, i.e.
  ``theta_dot = F r_dot`` with ``F = -A_theta^{-1} B_theta`` (docs/model.md, erratum 2).
* Friction: ``-D_xy p_dot_i`` at each wheel, ``-D_theta theta_dot_i`` on each
  link, ``-D_phi phi_dot_j`` in each joint.
* Side force ``f_i``: the physical lateral ground force on wheel ``i`` along
  ``nu_i`` [N].  Eq. (4) is written
  ``M q_ddot + C theta_dot + D q_dot + [I_n; -F^T] lam = [E tau; 0]``; then
  ``f = -A_theta^{-T} lam`` (the paper's ``f`` has the opposite sign).

The state of the constrained robot is ``(theta, r, r_dot)``; nothing depends
on ``r`` except the wheel positions.  Arrays: ``theta`` (n,), ``r`` (2,),
``r_dot`` (2,), ``tau`` (n-1,), ``alpha`` (2,).
"""

from __future__ import annotations

import numpy as np

from .params import SnakeParams

__all__ = [
    "link_jacobians",
    "link_jacobians_dot",
    "wheel_positions",
    "wheel_velocities",
    "A_theta",
    "B_theta",
    "F_matrix",
    "F_dot",
    "E_matrix",
    "mass_matrix",
    "coriolis_matrix",
    "damping_matrix",
    "reduced_terms",
    "forward_dynamics",
    "inverse_dynamics",
    "side_force_terms",
    "side_forces",
    "manipulability_matrix",
    "manipulability",
    "constrained_solve",
    "kinetic_energy",
    "dissipation_power",
    "joint_power",
]


# ---------------------------------------------------------------------------
# small helpers
# ---------------------------------------------------------------------------


def _unit_vectors(theta):
    """Return ``(e, nu)``, each (n, 2): link directions and left normals."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    e = np.stack([c, s], axis=1)
    nu = np.stack([-s, c], axis=1)
    return e, nu


def _q_dot(params: SnakeParams, theta, r_dot):
    """Generalized velocity ``q_dot = [F r_dot; r_dot]`` (n+2,) on the constraint."""
    r_dot = np.asarray(r_dot, dtype=float)
    return np.concatenate([F_matrix(params, theta) @ r_dot, r_dot])


def _split(params: SnakeParams, mat):
    """Split an (n+2)-row matrix into its theta rows and its r rows."""
    n = params.n_links
    return mat[:n], mat[n:]


# ---------------------------------------------------------------------------
# kinematics
# ---------------------------------------------------------------------------


def link_jacobians(params: SnakeParams, theta) -> np.ndarray:
    """Wheel Jacobians ``J_i`` with ``p_dot_i = J_i q_dot``; shape (n, 2, n+2).

    From ``p_i = r - 2 l sum_{k<i} e_k - l e_i`` and ``de_k/dtheta_k = nu_k``:

        J_i[:, k] = -2 l nu_k   (k < i),
        J_i[:, i] = -l nu_i,
        J_i[:, k] = 0           (i < k < n),
        J_i[:, n:n+2] = I_2     (the r columns).

    Row ``nu_i^T J_i`` is row ``i`` of ``[A_theta  B_theta]`` (the lateral
    velocity of wheel ``i``, constraint (2)).
    """
    n, l = params.n_links, params.l
    _, nu = _unit_vectors(theta)
    jac = np.zeros((n, 2, n + 2))
    for i in range(n):
        for k in range(i):
            jac[i, :, k] = -2.0 * l * nu[k]
        jac[i, :, i] = -l * nu[i]
        jac[i, :, n:] = np.eye(2)
    return jac


def link_jacobians_dot(params: SnakeParams, theta, theta_dot) -> np.ndarray:
    """Time derivatives ``dJ_i/dt`` for a given ``theta_dot``; shape (n, 2, n+2).

    With ``d nu_k/dt = -e_k theta_dot_k``:

        Jdot_i[:, k] = 2 l e_k theta_dot_k  (k < i),
        Jdot_i[:, i] = l e_i theta_dot_i,

    all other columns (including the r columns) zero.  ``Jdot_i q_dot`` is the
    velocity-product (centripetal) acceleration of wheel ``i``:
    ``p_ddot_i = J_i q_ddot + Jdot_i q_dot``.
    """
    n, l = params.n_links, params.l
    e, _ = _unit_vectors(theta)
    theta_dot = np.asarray(theta_dot, dtype=float)
    jd = np.zeros((n, 2, n + 2))
    for i in range(n):
        for k in range(i):
            jd[i, :, k] = 2.0 * l * e[k] * theta_dot[k]
        jd[i, :, i] = l * e[i] * theta_dot[i]
    return jd


def wheel_positions(params: SnakeParams, theta, r) -> np.ndarray:
    """Wheel (= link centre of mass) positions ``p_i = r - 2l sum_{k<i} e_k - l e_i``; (n, 2)."""
    n, l = params.n_links, params.l
    e, _ = _unit_vectors(theta)
    r = np.asarray(r, dtype=float)
    p = np.zeros((n, 2))
    joint = r.copy()  # front end of link i (the front tip for i = 1)
    for i in range(n):
        p[i] = joint - l * e[i]
        joint = joint - 2.0 * l * e[i]
    return p


def wheel_velocities(params: SnakeParams, theta, r_dot) -> np.ndarray:
    """Wheel velocities on the constraint, shape (n, 2).

    ``p_dot_i = r_dot - 2 l sum_{k<i} nu_k theta_dot_k - l nu_i theta_dot_i``
    with ``theta_dot = F r_dot`` (eq. (2)/(3)).  Written out link by link (not
    through :func:`link_jacobians`) so the two can be compared.
    """
    n, l = params.n_links, params.l
    _, nu = _unit_vectors(theta)
    r_dot = np.asarray(r_dot, dtype=float)
    theta_dot = F_matrix(params, theta) @ r_dot
    v = np.zeros((n, 2))
    joint_v = r_dot.copy()
    for i in range(n):
        v[i] = joint_v - l * nu[i] * theta_dot[i]
        joint_v = joint_v - 2.0 * l * nu[i] * theta_dot[i]
    return v


def A_theta(params: SnakeParams, theta) -> np.ndarray:
    """``A_theta`` of eq. (2), (n, n), lower triangular.

    ``A[i, i] = -l``, ``A[i, k] = -2 l cos(theta_i - theta_k)`` for ``k < i``.
    ``(A_theta theta_dot + B_theta r_dot)_i = nu_i . p_dot_i``.
    """
    n, l = params.n_links, params.l
    theta = np.asarray(theta, dtype=float)
    a = np.zeros((n, n))
    for i in range(n):
        for k in range(i):
            a[i, k] = -2.0 * l * np.cos(theta[i] - theta[k])
        a[i, i] = -l
    return a


def B_theta(params: SnakeParams, theta) -> np.ndarray:
    """``B_theta`` of eq. (2), (n, 2): row ``i`` is ``nu_i^T = (-sin theta_i, cos theta_i)``."""
    _, nu = _unit_vectors(theta)
    return nu.copy()


def F_matrix(params: SnakeParams, theta) -> np.ndarray:
    """``F = -A_theta^{-1} B_theta``, (n, 2): ``theta_dot = F r_dot`` (eq. (3), erratum 2)."""
    return -np.linalg.solve(A_theta(params, theta), B_theta(params, theta))


def _A_theta_dot(params: SnakeParams, theta, theta_dot) -> np.ndarray:
    """``dA_theta/dt``, (n, n).

    Below the diagonal ``2 l sin(theta_i - theta_k) (theta_dot_i - theta_dot_k)``, else 0.
    """
    n, l = params.n_links, params.l
    theta = np.asarray(theta, dtype=float)
    ad = np.zeros((n, n))
    for i in range(n):
        for k in range(i):
            dth = theta_dot[i] - theta_dot[k]
            ad[i, k] = 2.0 * l * np.sin(theta[i] - theta[k]) * dth
    return ad


def _B_theta_dot(params: SnakeParams, theta, theta_dot) -> np.ndarray:
    """``dB_theta/dt``: row ``i`` is ``(-cos theta_i, -sin theta_i) theta_dot_i``."""
    e, _ = _unit_vectors(theta)
    return -e * np.asarray(theta_dot, dtype=float)[:, None]


def F_dot(params: SnakeParams, theta, r_dot) -> np.ndarray:
    """``dF/dt`` along ``theta_dot = F r_dot``, (n, 2), analytic.

    From ``A_theta F + B_theta = 0``:
    ``Fdot = -A_theta^{-1} (Adot_theta F + Bdot_theta)``.
    """
    F = F_matrix(params, theta)
    theta_dot = F @ np.asarray(r_dot, dtype=float)
    ad = _A_theta_dot(params, theta, theta_dot)
    bd = _B_theta_dot(params, theta, theta_dot)
    return -np.linalg.solve(A_theta(params, theta), ad @ F + bd)


def E_matrix(n: int) -> np.ndarray:
    """``E``, (n, n-1): ``phi = E^T theta``, generalized joint force ``E tau`` (erratum 1).

    ``E[j, j] = -1``, ``E[j+1, j] = +1`` (0-based), i.e. ``phi_j = theta_{j+1} - theta_j``.
    """
    E = np.zeros((n, n - 1))
    for j in range(n - 1):
        E[j, j] = -1.0
        E[j + 1, j] = 1.0
    return E


# ---------------------------------------------------------------------------
# unconstrained Lagrange equation (1)
# ---------------------------------------------------------------------------


def mass_matrix(params: SnakeParams, theta) -> np.ndarray:
    """Inertia matrix ``M`` of eq. (1), (n+2, n+2), symmetric positive definite.

    ``T = sum_i (1/2) m |p_dot_i|^2 + (1/2) J theta_dot_i^2 = (1/2) q_dot^T M q_dot``
    with ``M = sum_i m J_i^T J_i + diag(J I_n, 0_2)``.
    """
    n = params.n_links
    jac = link_jacobians(params, theta)
    M = np.zeros((n + 2, n + 2))
    for i in range(n):
        M += params.m * jac[i].T @ jac[i]
    M[:n, :n] += params.J * np.eye(n)
    return M


def coriolis_matrix(params: SnakeParams, theta, theta_dot) -> np.ndarray:
    """Centrifugal matrix ``C`` of eq. (1), (n+2, n): ``C theta_dot`` is the velocity-product term.

    Derivation: with ``T = sum (1/2) m |J_i q_dot|^2 + ...``,
    ``d/dt dT/dq_dot - dT/dq = M q_ddot + sum m (Jdot_i^T J_i + J_i^T Jdot_i) q_dot
    - sum m Jdot_i^T J_i q_dot`` (because ``d p_dot_i / d q_k = (Jdot_i)[:, k]``),
    so the velocity-product vector is ``sum_i m J_i^T Jdot_i q_dot``.  ``Jdot_i``
    has zero r columns, hence the choice

        C = sum_i m J_i^T Jdot_i[:, :n]      (so C theta_dot = sum_i m J_i^T Jdot_i q_dot)

    ``C`` is not unique; only ``C theta_dot`` is.  This choice is linear in
    ``theta_dot`` (every column k carries ``theta_dot_k``).
    """
    n = params.n_links
    jac = link_jacobians(params, theta)
    jd = link_jacobians_dot(params, theta, theta_dot)
    C = np.zeros((n + 2, n))
    for i in range(n):
        C += params.m * jac[i].T @ jd[i][:, :n]
    return C


def damping_matrix(params: SnakeParams, theta) -> np.ndarray:
    """Friction matrix ``D`` of eq. (1), (n+2, n+2), symmetric positive semidefinite.

    Generalized friction force ``-D q_dot`` with
    ``D = D_xy sum_i J_i^T J_i + diag(D_theta I_n + D_phi E E^T, 0_2)``
    (wheel force ``-D_xy p_dot_i``, link torque ``-D_theta theta_dot_i``, joint
    torque ``-D_phi phi_dot`` acting through ``E``).
    """
    n = params.n_links
    jac = link_jacobians(params, theta)
    E = E_matrix(n)
    D = np.zeros((n + 2, n + 2))
    for i in range(n):
        D += params.D_xy * jac[i].T @ jac[i]
    D[:n, :n] += params.D_theta * np.eye(n) + params.D_phi * E @ E.T
    return D


# ---------------------------------------------------------------------------
# reduced (head) equation (5)
# ---------------------------------------------------------------------------


def _matrices(params: SnakeParams, theta, r_dot):
    """``(r_dot, F, Fdot, M, C, D, E)`` of eq. (4) at the state, with ``theta_dot = F r_dot``."""
    r_dot = np.asarray(r_dot, dtype=float)
    F = F_matrix(params, theta)
    theta_dot = F @ r_dot
    return (r_dot, F, F_dot(params, theta, r_dot), mass_matrix(params, theta),
            coriolis_matrix(params, theta, theta_dot), damping_matrix(params, theta),
            E_matrix(params.n_links))


def reduced_terms(params: SnakeParams, theta, r_dot):
    """Terms of eq. (5), ``Mt r_ddot + (Ct + Dt) r_dot = F^T E tau``.

    Obtained by substituting ``q_dot = [F; I_2] r_dot``,
    ``q_ddot = [F r_ddot + Fdot r_dot; r_ddot]`` into eq. (4) and multiplying by
    ``[F^T  I_2]`` (docs/model.md, erratum 4), which removes ``[I_n; -F^T] lam``:

        Mt = [F^T I_2] M [F; I_2]                               (2, 2)
        Ct = [F^T I_2] M [Fdot; 0] + [F^T I_2] C(theta_dot) F    (2, 2)  (erratum 5)
        Dt = [F^T I_2] D [F; I_2]                               (2, 2)
        FtE = F^T E                                             (2, n-1)

    with ``theta_dot = F r_dot`` and ``Fdot`` along it; ``Ct`` depends on
    ``r_dot`` (and on the choice of ``C``; ``Ct r_dot`` does not).
    Returns ``(Mt, Ct, Dt, FtE)``.
    """
    r_dot, F, Fd, M, C, D, E = _matrices(params, theta, r_dot)
    P = np.vstack([F, np.eye(2)])          # [F; I_2], (n+2, 2)
    Pd = np.vstack([Fd, np.zeros((2, 2))])  # [Fdot; 0], (n+2, 2)
    Mt = P.T @ M @ P
    Ct = P.T @ M @ Pd + P.T @ C @ F
    Dt = P.T @ D @ P
    FtE = F.T @ E
    return Mt, Ct, Dt, FtE


def forward_dynamics(params: SnakeParams, theta, r_dot, tau) -> np.ndarray:
    """Head acceleration from eq. (5): ``r_ddot = Mt^{-1} (F^T E tau - (Ct + Dt) r_dot)``; (2,)."""
    r_dot = np.asarray(r_dot, dtype=float)
    Mt, Ct, Dt, FtE = reduced_terms(params, theta, r_dot)
    rhs = FtE @ np.asarray(tau, dtype=float) - (Ct + Dt) @ r_dot
    return np.linalg.solve(Mt, rhs)


def inverse_dynamics(params: SnakeParams, theta, r_dot, alpha, *,
                     rcond: float = 1e-10) -> np.ndarray:
    """Minimum-norm joint torques of eq. (24), (n-1,).

    ``tau = (F^T E)^+ [Mt alpha + Ct r_dot + Dt r_dot]`` with
    ``np.linalg.pinv(F^T E, rcond)``.
    """
    r_dot = np.asarray(r_dot, dtype=float)
    Mt, Ct, Dt, FtE = reduced_terms(params, theta, r_dot)
    rhs = Mt @ np.asarray(alpha, dtype=float) + (Ct + Dt) @ r_dot
    return np.linalg.pinv(FtE, rcond=rcond) @ rhs


# ---------------------------------------------------------------------------
# side forces, eq. (14)-(16)
# ---------------------------------------------------------------------------


def side_force_terms(params: SnakeParams, theta, r_dot):
    """``(Y, X)`` of eq. (16), ``f = Y + X tau``, physical sign; Y (n,), X (n, n-1).

    The theta rows of eq. (4), with ``theta_ddot = F r_ddot + Fdot r_dot`` and
    ``r_ddot`` from eq. (5), give

        lam = [I_n - (M11 F + M12) Mt^{-1} F^T] E tau
              + (M11 F + M12) Mt^{-1} (Ct + Dt) r_dot
              - M11 Fdot r_dot - (C1 F + D11 F + D12) r_dot     (docs/model.md, erratum 7)

    and ``f = -A_theta^{-T} lam`` (physical lateral force along ``nu_i``):

        Y = -A_theta^{-T} { (M11 F + M12) Mt^{-1} (Ct + Dt) r_dot
                            - M11 Fdot r_dot - (C1 F + D11 F + D12) r_dot }
        X = -A_theta^{-T} { I_n - (M11 F + M12) Mt^{-1} F^T } E

    (the paper's ``Y``, ``X`` with the global sign of ``f`` flipped).
    ``M11 = M[:n, :n]``, ``M12 = M[:n, n:]``, likewise ``D``; ``C1 = C[:n]``.
    """
    n = params.n_links
    r_dot, F, Fd, M, C, D, E = _matrices(params, theta, r_dot)
    Mt, Ct, Dt, _ = reduced_terms(params, theta, r_dot)
    M11, M12 = M[:n, :n], M[:n, n:]
    D11, D12 = D[:n, :n], D[:n, n:]
    C1 = C[:n]
    AtT = A_theta(params, theta).T
    G = M11 @ F + M12                     # (n, 2)
    Mt_inv = np.linalg.inv(Mt)
    lam_vel = G @ Mt_inv @ (Ct + Dt) @ r_dot - M11 @ Fd @ r_dot - (C1 @ F + D11 @ F + D12) @ r_dot
    lam_tau = (np.eye(n) - G @ Mt_inv @ F.T) @ E
    Y = -np.linalg.solve(AtT, lam_vel)
    X = -np.linalg.solve(AtT, lam_tau)
    return Y, X


def side_forces(params: SnakeParams, theta, r_dot, tau) -> np.ndarray:
    """Physical side forces ``f = Y + X tau`` of eq. (16), (n,) [N]."""
    Y, X = side_force_terms(params, theta, r_dot)
    return Y + X @ np.asarray(tau, dtype=float)


# ---------------------------------------------------------------------------
# manipulability, eq. (13), (18)-(20)
# ---------------------------------------------------------------------------


def manipulability_matrix(params: SnakeParams, theta, r_dot, measure: str = "proposed",
                          rcond: float = 1e-10) -> np.ndarray:
    """Manipulability matrix.

    * ``"ordinary"``: ``Mt^{-1} F^T E``, (2, n-1) — eq. (13) corrected (docs/model.md, erratum 6).
    * ``"proposed"``: ``Mt^{-1} F^T E X^+ N``, (2, n) — eq. (20), with
      ``N = diag(max(f_max - |Y_i|, 0))`` (eq. (18), clamped at 0) and
      ``X^+ = np.linalg.pinv(X, rcond)``.

    The physical sign of ``X`` flips the sign of the proposed matrix relative to
    the paper's, leaving its singular values unchanged.
    """
    Mt, _, _, FtE = reduced_terms(params, theta, r_dot)
    ordinary = np.linalg.solve(Mt, FtE)
    if measure == "ordinary":
        return ordinary
    if measure == "proposed":
        Y, X = side_force_terms(params, theta, r_dot)
        N = np.diag(np.maximum(params.f_max - np.abs(Y), 0.0))
        return ordinary @ np.linalg.pinv(X, rcond=rcond) @ N
    raise ValueError(f"measure must be 'ordinary' or 'proposed', got {measure!r}")


def manipulability(params: SnakeParams, theta, r_dot, measure: str = "proposed",
                   rcond: float = 1e-10):
    """Singular values ``(sigma1, sigma2)``, ``sigma1 >= sigma2``, of :func:`manipulability_matrix`.

    ``sigma2`` is the paper's measure.
    """
    s = np.linalg.svd(manipulability_matrix(params, theta, r_dot, measure, rcond=rcond),
                      compute_uv=False)
    return float(s[0]), float(s[1])


# ---------------------------------------------------------------------------
# independent full solve of eq. (4)
# ---------------------------------------------------------------------------


def _constraint_bias(params: SnakeParams, theta, theta_dot, r_dot) -> np.ndarray:
    """``d/dt (nu_i . p_dot_i) - nu_i . p_ddot_i`` for each wheel, (n,), from the geometry.

    The lateral velocity ``w_i = nu_i . p_dot_i`` (zero on the constraint) has
    ``w_dot_i = nu_i . p_ddot_i + nu_dot_i . p_dot_i``, with
    ``p_ddot_i = J_i q_ddot + Jdot_i q_dot`` and ``nu_dot_i = -e_i theta_dot_i``:

        w_dot_i = nu_i^T J_i q_ddot + s_i,
        s_i = nu_i . (Jdot_i q_dot) - theta_dot_i e_i . p_dot_i.
    """
    n = params.n_links
    e, nu = _unit_vectors(theta)
    q_dot = np.concatenate([theta_dot, r_dot])
    jac = link_jacobians(params, theta)
    jd = link_jacobians_dot(params, theta, theta_dot)
    s = np.zeros(n)
    for i in range(n):
        p_dot_i = jac[i] @ q_dot
        s[i] = nu[i] @ (jd[i] @ q_dot) - theta_dot[i] * (e[i] @ p_dot_i)
    return s


def constrained_solve(params: SnakeParams, theta, r_dot, tau):
    """Solve eq. (4) and the differentiated constraint for ``(q_ddot, lam, f)`` at once.

    Unknowns ``q_ddot`` (n+2) and ``lam`` (n) in one dense (2n+2)x(2n+2) system

        [ M   A^T ] [q_ddot]   [ [E tau; 0] - C theta_dot - D q_dot ]
        [ A   0   ] [ lam  ] = [ -Adot q_dot                        ]

    with ``A = [I_n  -F]`` (eq. (3)), ``theta_dot = F r_dot``,
    ``q_dot = [theta_dot; r_dot]``.  This does not use eq. (5) nor ``F_dot``:
    ``Adot q_dot`` is taken from the geometry of the wheels.  Because
    ``[A_theta B_theta] = A_theta A`` and ``A q_dot = 0``,
    ``d/dt(A_theta A q_dot) = A_theta (A q_ddot + Adot q_dot)``, so
    ``Adot q_dot = A_theta^{-1} s`` with ``s`` the velocity-product part of the
    time derivative of the wheels' lateral velocities (:func:`_constraint_bias`).

    Returns ``q_ddot`` (n+2,), ``lam`` (n,) and the physical side forces
    ``f = -A_theta^{-T} lam`` (n,).
    """
    n = params.n_links
    r_dot = np.asarray(r_dot, dtype=float)
    tau = np.asarray(tau, dtype=float)
    F = F_matrix(params, theta)
    theta_dot = F @ r_dot
    q_dot = np.concatenate([theta_dot, r_dot])
    M = mass_matrix(params, theta)
    C = coriolis_matrix(params, theta, theta_dot)
    D = damping_matrix(params, theta)
    E = E_matrix(n)
    A = np.hstack([np.eye(n), -F])                      # (n, n+2)
    At = A_theta(params, theta)
    Adot_qdot = np.linalg.solve(At, _constraint_bias(params, theta, theta_dot, r_dot))

    K = np.zeros((2 * n + 2, 2 * n + 2))
    K[: n + 2, : n + 2] = M
    K[: n + 2, n + 2:] = A.T
    K[n + 2:, : n + 2] = A
    rhs = np.zeros(2 * n + 2)
    rhs[:n] = E @ tau
    rhs[: n + 2] -= C @ theta_dot + D @ q_dot
    rhs[n + 2:] = -Adot_qdot
    sol = np.linalg.solve(K, rhs)
    q_ddot, lam = sol[: n + 2], sol[n + 2:]
    f = -np.linalg.solve(At.T, lam)
    return q_ddot, lam, f


# ---------------------------------------------------------------------------
# energy
# ---------------------------------------------------------------------------


def kinetic_energy(params: SnakeParams, theta, r_dot) -> float:
    """``T = sum_i (1/2) m |p_dot_i|^2 + (1/2) J theta_dot_i^2`` on the constraint [J].

    Computed from :func:`wheel_velocities` and ``theta_dot = F r_dot`` (not from ``M``).
    """
    v = wheel_velocities(params, theta, r_dot)
    theta_dot = F_matrix(params, theta) @ np.asarray(r_dot, dtype=float)
    return float(0.5 * params.m * np.sum(v * v) + 0.5 * params.J * np.sum(theta_dot ** 2))


def dissipation_power(params: SnakeParams, theta, r_dot) -> float:
    """Total friction power (>= 0) [W].

    ``P = D_xy sum_i |p_dot_i|^2 + D_theta sum_i theta_dot_i^2 + D_phi sum_j phi_dot_j^2``
    (equals ``q_dot^T D q_dot``).
    """
    v = wheel_velocities(params, theta, r_dot)
    theta_dot = F_matrix(params, theta) @ np.asarray(r_dot, dtype=float)
    phi_dot = np.diff(theta_dot)
    return float(params.D_xy * np.sum(v * v) + params.D_theta * np.sum(theta_dot ** 2)
                 + params.D_phi * np.sum(phi_dot ** 2))


def joint_power(params: SnakeParams, theta, r_dot, tau) -> float:
    """Power of the joint torques, ``tau . phi_dot`` with ``phi_dot = E^T F r_dot`` [W]."""
    theta_dot = F_matrix(params, theta) @ np.asarray(r_dot, dtype=float)
    phi_dot = E_matrix(params.n_links).T @ theta_dot
    return float(np.asarray(tau, dtype=float) @ phi_dot)
