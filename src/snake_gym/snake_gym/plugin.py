"""The learned gait as a controller of the suite: :class:`LearnedGaitController`.

It keeps the controller contract (:mod:`snake_controller.contract`): built from
``(params, config, path)``, ``compute(t_s, theta, r, r_dot) -> ControlOutput``. It reads the
policy file (:func:`snake_gym.gait.load_policy`, what ``snake-gait-search`` writes) named by
the controller's ``plugin_config`` setting, or given as ``policy_file``, and answers

    o   = observe(theta, phi_dot, r, r_dot, goal, L)      (snake_gym.layout, the env's observation)
    tau = gait_torques(p, o, t_s, tau_max)                (snake_gym.gait)

with phi_dot = E^T F(theta) r_dot, the joint rates of the no-sideslip constraint (the contract
hands a controller (theta, r, r_dot) only), and the goal from the controller's path: for a
:class:`~snake_controller.paths.LinePath` the env's goal line through its start along its
direction (so on the env's episodes the torques are those of the offline rollout), for any
other path the line tangent to it at the head's closest point. In the exact contact mode
phi_dot is the env's observation exactly; in the coulomb mode, while a wheel slides, the env
observes the actual rates instead, and the deployed gait sees the constraint's.

The torque is clipped at the policy's tau_max, and at ``config.tau_max_Nm`` when that is
lower; the status is "saturated" when a joint was clipped. sigma2 is the proposed measure of
the posture, for monitoring only, as the serpenoid baseline reports it.

The gait depends on time and the current state only, so it runs at any control period: the
env's 10 ms, or 1 ms in the 1 kHz real-time loop.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from snake_controller.config import ControllerConfig
from snake_controller.contract import (
    ControllerBase,
    ControlOutput,
    check_state,
    joint_torque_output,
)
from snake_controller.errors import ControllerConfigError
from snake_controller.paths import DesiredPath, LinePath
from snake_model import SnakeParams, link_angle_rates

from .gait import GaitError, GaitPolicy, gait_torques, load_policy
from .layout import GoalLine, observe

__all__ = ["PLUGIN_NAME", "LearnedGaitController", "goal_line_of"]

#: The name the controller is chosen by (``controller.kind``).
PLUGIN_NAME = "snake_gym/learned_gait"


def goal_line_of(path: DesiredPath, r: np.ndarray) -> GoalLine:
    """The env's goal line that ``path`` stands for at head position ``r`` (module
    docstring)."""
    if isinstance(path, LinePath):
        d = path.direction
        return GoalLine((float(path.start[0]), float(path.start[1])),
                        math.atan2(float(d[1]), float(d[0])))
    cp = path.closest(r)
    return GoalLine((float(cp.point[0]), float(cp.point[1])),
                    math.atan2(float(cp.tangent[1]), float(cp.tangent[0])))


class LearnedGaitController(ControllerBase):
    """The learned gait behind the controller contract (module docstring).

    Args:
        params: the robot (its n_links must be the policy's).
        config: the controller configuration; its ``plugin_config`` (when the configuration
            has one) names the policy file, its ``tau_max_Nm`` may lower the torque bound.
        path: the goal (default ``config.path.build()``).
        policy_file: the policy file, when not named by ``config.plugin_config``.

    Raises:
        ControllerConfigError: no policy file, an unreadable or bad one, or one learned for
            another number of links (the message names the file).
    """

    kind = PLUGIN_NAME

    def __init__(self, params: SnakeParams, config: ControllerConfig | None = None,
                 path: DesiredPath | None = None, *, policy_file: str | Path | None = None):
        super().__init__(params, config, path)
        source = policy_file if policy_file is not None else getattr(
            self.config, "plugin_config", None)
        if not source:
            raise ControllerConfigError(
                f"{PLUGIN_NAME}: controller.plugin_config must name a policy file (written by "
                f"snake-gait-search, e.g. config/learned_gait.yaml), got {source!r}")
        try:
            policy = load_policy(source)
        except GaitError as exc:
            raise ControllerConfigError(f"{PLUGIN_NAME}: {exc}") from None
        if policy.n_links != params.n_links:
            raise ControllerConfigError(
                f"{PLUGIN_NAME}: the policy file {str(source)!r} is for n_links = "
                f"{policy.n_links}, the robot has {params.n_links}")
        self.policy: GaitPolicy = policy
        limit = self.config.tau_max_Nm
        self.tau_max_Nm = policy.tau_max_Nm if limit is None else min(limit, policy.tau_max_Nm)
        self._obs = np.empty(2 * (params.n_links - 1) + 4)

    def observation(self, theta: np.ndarray, r: np.ndarray, r_dot: np.ndarray) -> np.ndarray:
        """The env's observation of (theta, r, r_dot) with the constraint's joint rates."""
        phi_dot = np.diff(link_angle_rates(self.params, theta, r_dot))
        goal = goal_line_of(self.path, r)
        return observe(theta, phi_dot, r, r_dot, goal, self.policy.lookahead_m, out=self._obs)

    def compute(self, t_s, theta, r, r_dot) -> ControlOutput:
        """The gait's torques at time t_s [s] (module docstring)."""
        t, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        obs = self.observation(theta, r, r_dot)
        raw = gait_torques(self.policy.params, obs, t, math.inf)
        return joint_torque_output(self.params, theta, r_dot, raw, self.tau_max_Nm,
                                   self.path.cross_track_error(r), self.config.pinv_rcond)
