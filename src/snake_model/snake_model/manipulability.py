"""Dynamic manipulability of the wheeled snake: ordinary and proposed (side force).

Ordinary measure (eq. 13 with erratum 6): the ellipse {M~^-1 F^T E tau : |tau| <= 1}
of head accelerations [m/s^2 per N m] reachable with unit joint torque.

Proposed measure (eqs. 17-20): the ellipse {M~^-1 F^T E X^+ N f^ : |f^| <= 1} of
head accelerations [m/s^2] reachable while each side force stays below its
margin, N = diag(max(f_max - |Y_i|, 0)) (eq. 18; entries where the centrifugal
and friction side force |Y_i| already reaches f_max are clamped at 0 and
counted in ``n_clamped``).

sigma1 >= sigma2 are the semi-axes of the ellipse; sigma2 is the measure.
Both are computed from a 2x2 Gram matrix in O(n) (no SVD of an n x n-1 matrix;
see :func:`snake_model.kernels.proposed_gram`). At the singular postures
(straight body, single arc) F^T E has rank 1 and sigma2 = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .errors import ParameterError
from .params import SnakeParams
from .validation import as_vector

__all__ = ["MEASURES", "Manipulability", "manipulability", "manipulability_ellipse"]

MEASURES = ("proposed", "ordinary")

#: Relative cut-off of the pseudo-inverse X^+ in eq. (19) (as ``numpy.linalg.pinv``).
DEFAULT_PINV_RCOND = 1e-10
#: The O(n) form is used while s_min(L)/s_max(L) is above about this value; closer
#: to rank loss of X the matrix is formed and ``pinv(X, rcond)`` is used.
FAST_PATH_TOL = 1e-8


@dataclass(frozen=True)
class Manipulability:
    """The manipulability ellipse at one state.

    Attributes:
        measure: "proposed" or "ordinary".
        sigma1, sigma2: semi-axes, sigma1 >= sigma2 >= 0 ([m/s^2] for the proposed
            measure, [m/s^2 / (N m)] for the ordinary one).
        major_axis, minor_axis: (2,) unit vectors in the world frame.
        n_clamped: wheels whose margin f_max - |Y_i| was <= 0 (eq. 18).
        near_x_rank_loss: True when X was close to rank loss (a head
            acceleration that needs almost no side force), so that the ellipse
            was computed from ``pinv(X, rcond)`` instead of the O(n) form.
    """

    measure: str
    sigma1: float
    sigma2: float
    major_axis: np.ndarray
    minor_axis: np.ndarray
    n_clamped: int
    near_x_rank_loss: bool


def _check(params, theta, r_dot, measure, rcond):
    if measure not in MEASURES:
        raise ParameterError(f"measure must be one of {MEASURES}, got {measure!r}")
    if not (0.0 <= rcond < 1.0):
        raise ParameterError(f"rcond must be in [0, 1), got {rcond!r}")
    return as_vector("theta", theta, params.n_links), as_vector("r_dot", r_dot, 2)


def manipulability_ellipse(
    params: SnakeParams,
    theta,
    r_dot,
    measure: str = "proposed",
    *,
    rcond: float = DEFAULT_PINV_RCOND,
) -> Manipulability:
    """The manipulability ellipse of ``measure`` at (theta, r_dot).

    r_dot enters only the proposed measure, through Y(theta, r_dot) in N.
    """
    theta, r_dot = _check(params, theta, r_dot, measure, rcond)
    s1, s2, vx, vy, n_clamped, rank_def = K.sigma_kernel(
        theta, r_dot[0], r_dot[1], params.m, params.l, params.J, params.D_xy,
        params.D_theta, params.D_phi, params.f_max, rcond, FAST_PATH_TOL,
        measure == "proposed",
    )
    return Manipulability(
        measure=measure,
        sigma1=float(s1),
        sigma2=float(s2),
        major_axis=np.array([vx, vy]),
        minor_axis=np.array([-vy, vx]),
        n_clamped=int(n_clamped),
        near_x_rank_loss=bool(rank_def),
    )


def manipulability(
    params: SnakeParams,
    theta,
    r_dot,
    measure: str = "proposed",
    *,
    rcond: float = DEFAULT_PINV_RCOND,
) -> tuple[float, float]:
    """``(sigma1, sigma2)`` of the chosen measure at (theta, r_dot)."""
    theta, r_dot = _check(params, theta, r_dot, measure, rcond)
    s1, s2, _, _, _, _ = K.sigma_kernel(
        theta, r_dot[0], r_dot[1], params.m, params.l, params.J, params.D_xy,
        params.D_theta, params.D_phi, params.f_max, rcond, FAST_PATH_TOL,
        measure == "proposed",
    )
    return float(s1), float(s2)
