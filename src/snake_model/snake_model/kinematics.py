"""Kinematics of the wheeled snake and the no-sideslip constraint.

Conventions (``docs/model.md``): theta (n,) absolute link angles [rad] with
e_i = (cos theta_i, sin theta_i) pointing toward the head and
nu_i = (-sin theta_i, cos theta_i); r = (x_F, y_F) is the front tip of link 1;
the wheel (and centre of mass) of link i sits at

    p_i = r - 2 l sum_{k<i} e_k - l e_i                                 [m]

and joint j (between links j and j+1) at r - 2 l sum_{k<=j} e_k.
The wheels cannot slip sideways, nu_i . p_dot_i = 0, which reads (eq. 2, with
the sign of erratum 2)

    A_theta theta_dot + B_theta r_dot = 0,   theta_dot = F(theta) r_dot,
    F = -A_theta^-1 B_theta.
"""

from __future__ import annotations

import numpy as np

from . import kernels as K
from .params import SnakeParams
from .validation import as_vector

__all__ = [
    "theta_from_phi",
    "phi_from_theta",
    "wheel_positions",
    "joint_positions",
    "constraint_matrices",
    "F_matrix",
    "E_matrix",
    "link_angle_rates",
    "wheel_velocities",
]


def theta_from_phi(phi, heading_rad: float = 0.0) -> np.ndarray:
    """Absolute link angles from joint angles: theta_1 = heading, theta_{j+1} = theta_j + phi_j."""
    phi = np.asarray(phi, dtype=np.float64)
    return heading_rad + np.concatenate(([0.0], np.cumsum(phi)))


def phi_from_theta(theta) -> np.ndarray:
    """Joint angles phi_j = theta_{j+1} - theta_j, i.e. phi = E^T theta (erratum 1)."""
    return np.diff(np.asarray(theta, dtype=np.float64))


def wheel_positions(params: SnakeParams, theta, r) -> np.ndarray:
    """Wheel (centre of mass) positions p_i (n, 2) [m]."""
    theta = as_vector("theta", theta, params.n_links)
    r = as_vector("r", r, 2)
    e = np.column_stack((np.cos(theta), np.sin(theta)))
    back = 2.0 * params.l * np.cumsum(e, axis=0) - params.l * e
    return r - back


def joint_positions(params: SnakeParams, theta, r) -> np.ndarray:
    """Positions of the head, the n-1 joints and the tail tip, (n+1, 2) [m]."""
    theta = as_vector("theta", theta, params.n_links)
    r = as_vector("r", r, 2)
    e = np.column_stack((np.cos(theta), np.sin(theta)))
    pts = r - 2.0 * params.l * np.cumsum(e, axis=0)
    return np.vstack((r, pts))


def constraint_matrices(params: SnakeParams, theta) -> tuple[np.ndarray, np.ndarray]:
    """A_theta (n, n) and B_theta (n, 2) of eq. (2), in the sign of erratum 2.

    A_theta[i, i] = -l, A_theta[i, k] = -2 l cos(theta_i - theta_k) for k < i,
    B_theta[i] = (-sin theta_i, cos theta_i).
    """
    theta = as_vector("theta", theta, params.n_links)
    l = params.l  # noqa: E741
    d = theta[:, None] - theta[None, :]
    A = np.tril(-2.0 * l * np.cos(d), -1) - l * np.eye(params.n_links)
    B = np.column_stack((-np.sin(theta), np.cos(theta)))
    return A, B


def F_matrix(params: SnakeParams, theta) -> np.ndarray:
    """F (n, 2) with theta_dot = F r_dot, by the O(n) head-to-tail recursion."""
    theta = as_vector("theta", theta, params.n_links)
    lt = K.link_terms(theta, 0.0, 0.0, params.l)
    return lt[:, [K.C_F0, K.C_F1]].copy()


def E_matrix(n_links: int) -> np.ndarray:
    """E (n, n-1): E[j, j] = -1, E[j+1, j] = +1, so phi = E^T theta and Q_theta = E tau."""
    E = np.zeros((n_links, n_links - 1))
    j = np.arange(n_links - 1)
    E[j, j] = -1.0
    E[j + 1, j] = 1.0
    return E


def link_angle_rates(params: SnakeParams, theta, r_dot) -> np.ndarray:
    """theta_dot = F(theta) r_dot (n,) [rad/s]."""
    theta = as_vector("theta", theta, params.n_links)
    r_dot = as_vector("r_dot", r_dot, 2)
    lt = K.link_terms(theta, r_dot[0], r_dot[1], params.l)
    return lt[:, K.C_THD].copy()


def wheel_velocities(params: SnakeParams, theta, r_dot) -> np.ndarray:
    """Wheel velocities p_dot_i = s_i e_i (n, 2) [m/s] (no lateral component)."""
    theta = as_vector("theta", theta, params.n_links)
    r_dot = as_vector("r_dot", r_dot, 2)
    lt = K.link_terms(theta, r_dot[0], r_dot[1], params.l)
    return lt[:, [K.C_COS, K.C_SIN]] * lt[:, [K.C_S]]
