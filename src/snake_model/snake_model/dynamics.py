"""Reduced head dynamics, inverse dynamics and side forces (O(n)).

The robot has n + 2 coordinates q = (theta, r) but, because no wheel can slip
sideways (theta_dot = F(theta) r_dot), only the two head velocities r_dot are
free. Projecting the Lagrange equations (eq. 4) with [F^T I2] (erratum 4)
removes the constraint forces and leaves eq. (5):

    M~(theta) r_ddot + (C~(theta, r_dot) + D~(theta)) r_dot = F^T E tau.

The side forces are linear in tau (eq. 16, erratum 7): f = Y(theta, r_dot) +
X(theta) tau, f_i the lateral ground force on wheel i along nu_i [N].

All functions here are O(n): head-to-tail velocity/acceleration recursions and
one tail-to-head force sweep (see :mod:`snake_model.kernels` and
``docs/model.md``). :mod:`snake_model.dense` implements the same equations
with the dense matrices of the paper, for reference and for the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .errors import ParameterError
from .params import SnakeParams
from .validation import as_vector

__all__ = [
    "ReducedDynamics",
    "reduced_dynamics",
    "F_dot",
    "forward_dynamics",
    "inverse_dynamics",
    "side_forces",
    "side_force_terms",
    "dynamics_with_side_forces",
    "kinetic_energy",
    "dissipation_power",
    "joint_power",
    "DEFAULT_RCOND",
]

#: Default relative cut-off of the pseudo-inverses (eq. 19 and eq. 24).
DEFAULT_RCOND = 1e-10


@dataclass(frozen=True)
class ReducedDynamics:
    """Terms of eq. (5) at one state.

    Attributes:
        M_tilde: (2, 2) reduced inertia, symmetric positive definite [kg].
        C_tilde_r_dot: (2,) Coriolis/centrifugal term C~ r_dot [N].
        D_tilde_r_dot: (2,) friction term D~ r_dot [N] (wheels, links and joints).
        FtE: (2, n-1) map from joint torques to head forces, F^T E [1/m].
    """

    M_tilde: np.ndarray
    C_tilde_r_dot: np.ndarray
    D_tilde_r_dot: np.ndarray
    FtE: np.ndarray


def _args(params: SnakeParams):
    return params.m, params.l, params.J, params.D_xy, params.D_theta, params.D_phi


def _state(params: SnakeParams, theta, r_dot):
    return as_vector("theta", theta, params.n_links), as_vector("r_dot", r_dot, 2)


def reduced_dynamics(params: SnakeParams, theta, r_dot) -> ReducedDynamics:
    """M~, C~ r_dot, D~ r_dot and F^T E of eq. (5) (with errata 4 and 5)."""
    theta, r_dot = _state(params, theta, r_dot)
    lt = K.link_terms(theta, r_dot[0], r_dot[1], params.l)
    m, _, J, D_xy, D_theta, D_phi = _args(params)
    F = lt[:, [K.C_F0, K.C_F1]]
    w = lt[:, [K.C_W0, K.C_W1]]
    M, _, _ = K.reduced_terms(lt, np.empty(0), m, J, D_xy, D_theta, D_phi)
    C = m * w.T @ lt[:, K.C_BS] + J * F.T @ lt[:, K.C_BTH]
    FtE = np.diff(F, axis=0).T
    phi_dot = np.diff(lt[:, K.C_THD])
    D = D_xy * w.T @ lt[:, K.C_S] + D_theta * F.T @ lt[:, K.C_THD] + D_phi * FtE @ phi_dot
    return ReducedDynamics(M_tilde=M, C_tilde_r_dot=C, D_tilde_r_dot=D, FtE=FtE)


def F_dot(params: SnakeParams, theta, r_dot) -> np.ndarray:
    """F_dot (n, 2) = dF/dt along the motion theta_dot = F r_dot [rad/m/s]."""
    theta, r_dot = _state(params, theta, r_dot)
    return K.F_dot_kernel(theta, r_dot[0], r_dot[1], params.l)


def forward_dynamics(params: SnakeParams, theta, r_dot, tau) -> np.ndarray:
    """Head acceleration r_ddot (2,) [m/s^2] from eq. (5).

    Args:
        theta: (n,) absolute link angles [rad].
        r_dot: (2,) head velocity [m/s].
        tau: (n-1,) joint torques [N m].
    """
    theta, r_dot = _state(params, theta, r_dot)
    tau = as_vector("tau", tau, params.n_joints)
    return K.forward_dynamics_kernel(theta, r_dot[0], r_dot[1], tau, *_args(params))


def dynamics_with_side_forces(params: SnakeParams, theta, r_dot, tau):
    """``(r_ddot (2,), f (n,))`` in one O(n) pass (forward dynamics + eq. 16)."""
    theta, r_dot = _state(params, theta, r_dot)
    tau = as_vector("tau", tau, params.n_joints)
    rdd, f, _ = K.dynamics_kernel(theta, r_dot[0], r_dot[1], tau, *_args(params))
    return rdd, f


def side_forces(params: SnakeParams, theta, r_dot, tau) -> np.ndarray:
    """Side forces f = Y + X tau (n,) [N], eq. (16), physical sign.

    f_i is the lateral force of the ground on wheel i along nu_i, the one that
    keeps the wheel from slipping; the paper's f is -f (only |f_i| and |f|
    enter its results).
    """
    return dynamics_with_side_forces(params, theta, r_dot, tau)[1]


def side_force_terms(params: SnakeParams, theta, r_dot) -> tuple[np.ndarray, np.ndarray]:
    """``(Y (n,), X (n, n-1))`` of eq. (16).

    Y is the side force at zero torque (centrifugal and friction part), X the
    side force per unit joint torque, built column by column with the O(n)
    sweep (O(n^2) in all; the manipulability never needs X itself).
    """
    theta, r_dot = _state(params, theta, r_dot)
    args = _args(params)
    zero = np.zeros(params.n_joints)
    _, Y, _ = K.dynamics_kernel(theta, r_dot[0], r_dot[1], zero, *args)
    X = np.empty((params.n_links, params.n_joints))
    # X does not depend on r_dot: at r_dot = 0 there is no Y and no friction
    for j in range(params.n_joints):
        zero[j] = 1.0
        X[:, j] = K.dynamics_kernel(theta, 0.0, 0.0, zero, *args)[1]
        zero[j] = 0.0
    return Y, X


def inverse_dynamics(
    params: SnakeParams, theta, r_dot, alpha, *, rcond: float = DEFAULT_RCOND
) -> np.ndarray:
    """Minimum-norm joint torques (n-1,) [N m] for the head acceleration alpha, eq. (24).

        tau = (F^T E)^+ [M~ alpha + (C~ + D~) r_dot]

    The 2x2 ``(F^T E)(F^T E)^T`` is inverted on its eigenvalues above
    ``rcond * lambda_max``. At a singular posture (straight body, single arc)
    F^T E has rank 1 and the part of alpha that no torque can produce is
    dropped, so the result stays finite; the head then follows the
    least-squares acceleration.
    """
    theta, r_dot = _state(params, theta, r_dot)
    alpha = as_vector("alpha", alpha, 2)
    if not (0.0 <= rcond < 1.0):
        raise ParameterError(f"rcond must be in [0, 1), got {rcond!r}")
    tau, _ = K.inverse_dynamics_kernel(
        theta, r_dot[0], r_dot[1], alpha[0], alpha[1], *_args(params), rcond
    )
    return tau


def kinetic_energy(params: SnakeParams, theta, r_dot) -> float:
    """Kinetic energy T = 1/2 r_dot^T M~ r_dot [J] (= sum of link energies)."""
    rd = reduced_dynamics(params, theta, r_dot)
    r_dot = np.asarray(r_dot, dtype=float)
    return float(0.5 * r_dot @ rd.M_tilde @ r_dot)


def dissipation_power(params: SnakeParams, theta, r_dot) -> float:
    """Power lost to friction [W].

    P = D_xy sum s_i^2 + D_theta sum theta_dot_i^2 + D_phi sum phi_dot_j^2
    """
    theta, r_dot = _state(params, theta, r_dot)
    lt = K.link_terms(theta, r_dot[0], r_dot[1], params.l)
    thd = lt[:, K.C_THD]
    phd = np.diff(thd)
    return float(
        params.D_xy * lt[:, K.C_S] @ lt[:, K.C_S]
        + params.D_theta * thd @ thd
        + params.D_phi * phd @ phd
    )


def joint_power(params: SnakeParams, theta, r_dot, tau) -> float:
    """Power delivered by the joint actuators, tau . phi_dot [W]."""
    theta, r_dot = _state(params, theta, r_dot)
    tau = as_vector("tau", tau, params.n_joints)
    lt = K.link_terms(theta, r_dot[0], r_dot[1], params.l)
    return float(tau @ np.diff(lt[:, K.C_THD]))
