"""The one state layout of the suite and its dynamics contract.

    x = [theta_1 .. theta_n, x_F, y_F, x_F_dot, y_F_dot]     shape (n + 4,)

theta absolute link angles [rad], r = (x_F, y_F) the head (front tip of link 1)
[m], r_dot its velocity [m/s]. The link angle rates are not part of the state:
theta_dot = F(theta) r_dot holds by construction, so an integrator of

    x_dot = f(x, tau) = [F(theta) r_dot, r_dot, r_ddot(theta, r_dot, tau)]

keeps the no-sideslip constraint exact at every step.
"""

from __future__ import annotations

import numpy as np

from . import kernels as K
from .params import SnakeParams
from .validation import as_vector

__all__ = ["state_size", "pack_state", "unpack_state", "state_derivative"]


def state_size(params: SnakeParams) -> int:
    """Length of the state vector, n + 4."""
    return params.n_links + 4


def pack_state(params: SnakeParams, theta, r, r_dot) -> np.ndarray:
    """Build x from theta (n,), r (2,) and r_dot (2,)."""
    return np.concatenate(
        (
            as_vector("theta", theta, params.n_links),
            as_vector("r", r, 2),
            as_vector("r_dot", r_dot, 2),
        )
    )


def unpack_state(params: SnakeParams, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(theta, r, r_dot)`` views of x."""
    x = np.asarray(x, dtype=np.float64)
    n = params.n_links
    if x.shape != (n + 4,):
        from .errors import StateError

        raise StateError(f"x must have shape ({n + 4},), got {x.shape}")
    return x[:n], x[n : n + 2], x[n + 2 :]


def state_derivative(params: SnakeParams, x, tau) -> np.ndarray:
    """x_dot = f(x, tau) of the layout above (validated)."""
    x = as_vector("x", x, params.n_links + 4)
    tau = as_vector("tau", tau, params.n_joints)
    return K.state_derivative_kernel(
        x, tau, params.m, params.l, params.J, params.D_xy, params.D_theta, params.D_phi
    )
