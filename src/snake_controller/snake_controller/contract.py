"""The contract every controller of the suite keeps (no rclpy).

A controller is built from ``(params, config, path)`` and offers
``compute(t_s, theta, r, r_dot) -> ControlOutput``. This module holds what the
head-tracking controller (:mod:`snake_controller.core`), the baselines
(:mod:`snake_controller.baselines`) and the dense reference
(:mod:`snake_controller.reference`) share: the output record, the status
values, the input check and the constructor check. The factory that picks a
controller by kind sits above them all (:mod:`snake_controller.factory`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_model import SnakeParams, StateError, manipulability

from .config import ControllerConfig
from .errors import ControllerConfigError, ControllerContractError
from .paths import DesiredPath

__all__ = [
    "STATUS_OK",
    "STATUS_SATURATED",
    "STATUS_SINGULAR",
    "STATUS_SEARCH_FAILED",
    "STATUS_INVALID_TORQUE",
    "STATUSES",
    "SIGMA2_MEASURES",
    "ControlOutput",
    "ControllerBase",
    "check_controller_args",
    "check_output",
    "check_state",
    "all_finite",
    "control_status",
    "joint_torque_output",
    "take_goal",
]

#: Everything nominal.
STATUS_OK = "ok"
#: At least one joint torque was clipped at tau_max (see ``n_saturated``).
STATUS_SATURATED = "saturated"
#: F^T E had rank < 2 at this posture: part of alpha cannot be produced (see ``rank``).
STATUS_SINGULAR = "singular"
#: No alpha_m candidate had a finite score; alpha_m = 0 was used.
STATUS_SEARCH_FAILED = "search_failed"
#: The torque came out non-finite (never observed; guarded): zero torque was sent.
STATUS_INVALID_TORQUE = "invalid_torque"
#: Every status a ControlOutput may carry, least severe first.
STATUSES = (STATUS_OK, STATUS_SATURATED, STATUS_SINGULAR, STATUS_SEARCH_FAILED,
            STATUS_INVALID_TORQUE)
#: The measures ``ControlOutput.sigma2_measure`` may name.
SIGMA2_MEASURES = ("proposed", "ordinary")

@dataclass(frozen=True)
class ControlOutput:
    """Result of one control step.

    Attributes:
        tau_Nm: (n-1,) joint torques to apply [N m] (after the torque limit).
        alpha_t: (2,) tracking acceleration of eq. (22) [m/s^2] (zeros for the serpenoid).
        alpha_m: (2,) manipulability acceleration [m/s^2] (zeros for "none"/serpenoid).
        alpha: (2,) commanded head acceleration w_t alpha_t + w_m alpha_m [m/s^2].
        v_t: (2,) desired head velocity [m/s].
        w_m: weight of alpha_m, c |r_dot| / v [-].
        sigma2: sigma2 of the current posture for ``sigma2_measure``.
        sigma2_measure: the measure of ``sigma2``: the searched one, or "proposed"
            for kind "none" and the serpenoid (monitoring only).
        candidate_sigma2: (K,) score of each alpha_m candidate (-inf: not finite);
            empty when no search ran.
        best_index: index of the chosen candidate, -1 when no search ran or it failed.
        cross_track_m: signed cross-track error of the head [m] (left positive).
        n_saturated: number of joints clipped at tau_max.
        rank: rank of F^T E used by eq. (24) (2 normally; -1 for the serpenoid).
        status: the most severe of the STATUS_* constants that applies
            (invalid_torque > search_failed > singular > saturated > ok).
    """

    tau_Nm: np.ndarray
    alpha_t: np.ndarray
    alpha_m: np.ndarray
    alpha: np.ndarray
    v_t: np.ndarray
    w_m: float
    sigma2: float
    sigma2_measure: str
    candidate_sigma2: np.ndarray
    best_index: int
    cross_track_m: float
    n_saturated: int
    rank: int
    status: str


def all_finite(arr: np.ndarray) -> bool:
    """Whether every entry of the float array ``arr`` is finite.

    A sum of finite floats is finite or overflows, and a NaN or inf entry makes it NaN or
    inf: so a finite sum proves every entry finite (the fast path, a fifth of
    ``np.isfinite(arr).all()`` for the short arrays of a control step); only a sum that is
    not finite is checked entry by entry.
    """
    return math.isfinite(sum(arr.tolist())) or bool(np.isfinite(arr).all())


def check_state(params: SnakeParams, t_s, theta, r, r_dot):
    """Validate one controller input; returns float64 copies ``(t, theta, r, r_dot)``.

    Raises :class:`snake_model.StateError` naming the argument for a wrong
    shape or a NaN/inf entry.
    """
    if isinstance(t_s, bool):
        raise StateError(f"t_s must be a finite number [s], got {t_s!r}")
    try:
        t = float(t_s)
    except (TypeError, ValueError):
        raise StateError(f"t_s must be a finite number [s], got {t_s!r}") from None
    if not math.isfinite(t):
        raise StateError(f"t_s must be a finite number [s], got {t_s!r}")
    out = [t]
    for name, value, size, unit in (
        ("theta", theta, params.n_links, "rad"),
        ("r", r, 2, "m"),
        ("r_dot", r_dot, 2, "m/s"),
    ):
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise StateError(f"{name} must be a ({size},) array [{unit}], got {value!r}") from None
        if arr.shape != (size,):
            raise StateError(f"{name} must have shape ({size},) [{unit}], got {arr.shape}")
        if not all_finite(arr):
            raise StateError(f"{name} holds NaN or inf: {arr.tolist()}")
        out.append(arr)
    return tuple(out)


_VECTORS_2 = ("alpha_t", "alpha_m", "alpha", "v_t")
_FINITE_SCALARS = ("w_m", "sigma2", "cross_track_m")
_INTS = ("best_index", "n_saturated", "rank")


def _contract_error(who: str, what: str) -> ControllerContractError:
    return ControllerContractError(f"controller {who!r}: {what}")


def check_output(out, n_joints: int, who: str) -> None:
    """Check one ``compute`` result against the contract; the checks of a plugin's every step.

    The contract (:class:`ControlOutput`): ``tau_Nm`` a float64 ndarray of shape (n_joints,),
    finite; ``alpha_t``, ``alpha_m``, ``alpha``, ``v_t`` real ndarrays of shape (2,), finite;
    ``w_m``, ``sigma2``, ``cross_track_m`` finite real numbers; ``candidate_sigma2`` a 1-D
    ndarray (-inf allowed: a candidate without a finite score); ``best_index``, ``n_saturated``
    and ``rank`` integers with -1 <= best_index < len(candidate_sigma2), 0 <= n_saturated <=
    n_joints, rank in -1..2; ``sigma2_measure`` one of :data:`SIGMA2_MEASURES`; ``status`` one
    of :data:`STATUSES`. A few microseconds per call at n = 10 (docs/plugins.md).

    Raises:
        ControllerContractError: the first rule broken, naming ``who`` (the controller's
            kind), the field, what it holds and what was expected, e.g.
            ``controller 'pkg/name': tau_Nm has shape (3,), expected (9,)``.
    """
    if type(out) is not ControlOutput:
        raise _contract_error(who, f"compute returned {type(out).__name__}, expected a "
                                   "snake_controller.contract.ControlOutput")
    tau = out.tau_Nm
    if type(tau) is not np.ndarray:
        raise _contract_error(who, f"tau_Nm is a {type(tau).__name__}, expected a float64 "
                                   f"numpy array of shape ({n_joints},)")
    if tau.shape != (n_joints,):
        raise _contract_error(who, f"tau_Nm has shape {tau.shape}, expected ({n_joints},)")
    if tau.dtype != np.float64:
        raise _contract_error(who, f"tau_Nm has dtype {tau.dtype}, expected float64")
    if not all_finite(tau):
        raise _contract_error(who, f"tau_Nm holds NaN or inf: {tau.tolist()}")
    for name in _VECTORS_2:
        v = getattr(out, name)
        if type(v) is not np.ndarray or v.shape != (2,):
            shape = v.shape if isinstance(v, np.ndarray) else type(v).__name__
            raise _contract_error(who, f"{name} has shape {shape}, expected (2,)")
        if v.dtype.kind not in "fiu":
            raise _contract_error(who, f"{name} has dtype {v.dtype}, expected float64")
        a, b = v.tolist()
        if not (math.isfinite(a) and math.isfinite(b)):
            raise _contract_error(who, f"{name} holds NaN or inf: {[a, b]}")
    for name in _FINITE_SCALARS:
        x = getattr(out, name)
        if isinstance(x, bool) or not isinstance(x, (float, int, np.floating, np.integer)) \
                or not math.isfinite(x):
            raise _contract_error(who, f"{name} must be a finite number, got {x!r}")
    cand = out.candidate_sigma2
    if type(cand) is not np.ndarray or cand.ndim != 1:
        raise _contract_error(who, f"candidate_sigma2 must be a 1-D numpy array, got {cand!r}")
    for name in _INTS:
        i = getattr(out, name)
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise _contract_error(who, f"{name} must be an integer, got {i!r}")
    if not (out.best_index == -1 or 0 <= out.best_index < cand.shape[0]):
        raise _contract_error(who, f"best_index {out.best_index} is not -1 or an index of "
                                   f"candidate_sigma2 ({cand.shape[0]} entries)")
    if not 0 <= out.n_saturated <= n_joints:
        raise _contract_error(who, f"n_saturated {out.n_saturated} is not in 0..{n_joints}")
    if not -1 <= out.rank <= 2:
        raise _contract_error(who, f"rank {out.rank} is not in -1..2")
    if out.sigma2_measure not in SIGMA2_MEASURES:
        raise _contract_error(who, f"sigma2_measure {out.sigma2_measure!r} is not one of "
                                   f"{SIGMA2_MEASURES}")
    if out.status not in STATUSES:
        raise _contract_error(who, f"status {out.status!r} is not one of {STATUSES}")


def control_status(invalid: bool, search_failed: bool, rank: int, n_sat: int) -> str:
    """The most severe STATUS_* that applies to one step.

    Order: invalid_torque > search_failed > singular (rank of F^T E < 2) >
    saturated (``n_sat`` joints clipped) > ok.
    """
    if invalid:
        return STATUS_INVALID_TORQUE
    if search_failed:
        return STATUS_SEARCH_FAILED
    if rank < 2:
        return STATUS_SINGULAR
    if n_sat > 0:
        return STATUS_SATURATED
    return STATUS_OK


def joint_torque_output(params: SnakeParams, theta: np.ndarray, r_dot: np.ndarray,
                        tau_Nm: np.ndarray, tau_max_Nm: float | None, cross_track_m: float,
                        pinv_rcond: float) -> ControlOutput:
    """The output of a controller that commands joint torques directly (a gait: no head
    acceleration, no alpha_m search), e.g. the serpenoid baseline and the learned gait.

    ``tau_Nm`` is clipped at ``tau_max_Nm`` (None: no limit; the clipped joints are counted in
    ``n_saturated``); a non-finite torque is replaced by zero torque with status
    invalid_torque. sigma2 is the proposed measure's at (theta, r_dot), for monitoring only;
    the alpha terms are zero and ``rank`` is -1.
    """
    n_sat = 0
    if tau_max_Nm is not None:
        n_sat = int(np.count_nonzero(np.abs(tau_Nm) > tau_max_Nm))
        tau_Nm = np.clip(tau_Nm, -tau_max_Nm, tau_max_Nm)
    invalid = not np.isfinite(tau_Nm).all()
    if invalid:
        tau_Nm = np.zeros(params.n_joints)
    s2 = manipulability(params, theta, r_dot, "proposed", rcond=pinv_rcond)[1]
    zero = np.zeros(2)
    return ControlOutput(
        tau_Nm=tau_Nm, alpha_t=zero, alpha_m=zero.copy(), alpha=zero.copy(), v_t=zero.copy(),
        w_m=0.0, sigma2=float(s2) if math.isfinite(s2) else 0.0, sigma2_measure="proposed",
        candidate_sigma2=np.empty(0), best_index=-1, cross_track_m=cross_track_m,
        n_saturated=n_sat, rank=-1, status=control_status(invalid, False, 2, n_sat))


def check_controller_args(params: SnakeParams, config: ControllerConfig | None,
                          path: DesiredPath | None) -> tuple[ControllerConfig, DesiredPath]:
    """Check a controller's constructor arguments; returns ``(config, path)`` with defaults.

    ``config`` defaults to ``ControllerConfig()``, ``path`` to ``config.path.build()``.
    Raises :class:`ControllerConfigError` naming the argument of a wrong type.
    """
    if not isinstance(params, SnakeParams):
        raise ControllerConfigError(f"params must be a SnakeParams, got {params!r}")
    config = ControllerConfig() if config is None else config
    if not isinstance(config, ControllerConfig):
        raise ControllerConfigError(f"config must be a ControllerConfig, got {config!r}")
    path = config.path.build() if path is None else path
    if not isinstance(path, DesiredPath):
        raise ControllerConfigError(f"path must be a DesiredPath, got {path!r}")
    return config, path


class ControllerBase:
    """What every controller of the suite holds, checked once: the robot, its configuration
    and the desired path.

    Args:
        params: the robot (:class:`snake_model.SnakeParams`).
        config: the controller configuration (default ``ControllerConfig()``).
        path: the desired path (default ``config.path.build()``).

    Raises:
        ControllerConfigError: an argument of the wrong type (named).
    """

    #: Whether a goal (a new desired path) changes what the controller does: the goal rule
    #: of :func:`take_goal`. A gait that ignores the path (the serpenoid) sets it False.
    follows_goals = True

    def __init__(self, params: SnakeParams, config: ControllerConfig | None = None,
                 path: DesiredPath | None = None) -> None:
        self.config, self.path = check_controller_args(params, config, path)
        self.params = params

    def set_path(self, path: DesiredPath) -> None:
        """Follow ``path`` from the next step on: a new goal for the same controller (nothing
        is rebuilt or compiled; the law depends on the path only through its guidance).

        Raises :class:`ControllerConfigError` if ``path`` is not a :class:`DesiredPath`.
        """
        if not isinstance(path, DesiredPath):
            raise ControllerConfigError(f"path must be a DesiredPath, got {path!r}")
        self.path = path


def take_goal(controller, path: DesiredPath) -> bool:
    """The goal rule, the one place it is written: a new goal is handed to the running
    controller (``set_path``: nothing is rebuilt, the next state is answered on it) unless the
    controller does not follow goals (``follows_goals`` False, e.g. the serpenoid gait, whose
    gait ignores the path); True when the goal is in force.

    The controller node, the real-time loop and the offline runs all take goals through it.
    """
    if not getattr(controller, "follows_goals", True):
        return False
    controller.set_path(path)
    return True
