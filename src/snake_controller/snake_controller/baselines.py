"""Baselines in the interface of the head-tracking controller.

* Head tracking without the manipulability term: ``make_controller("none", ...)``,
  i.e. :class:`snake_controller.core.HeadTrackingController` with measure "none"
  (alpha = w_t alpha_t, eqs. 22 and 24).
* :class:`SerpenoidController`: Hirose's open-loop serpenoid gait, each joint
  driven by PD control toward eq. (21),

      phi_ref_i(t) = a sin(omega t + phase0 + 2 pi T (i - 1) / n),   i = 1 .. n-1
      tau_i = Kp (phi_ref_i - phi_i) + Kd (phi_ref_dot_i - phi_dot_i)

  with phi = E^T theta (phi_j = theta_{j+1} - theta_j) and phi_dot = E^T F r_dot
  (:func:`snake_model.link_angle_rates`). It ignores the path (open loop); the
  cross-track error is still reported. Parameters: :class:`SerpenoidConfig`.
"""

from __future__ import annotations

import math

import numpy as np

from snake_model import SnakeParams, link_angle_rates

from .config import ControllerConfig
from .contract import ControllerBase, ControlOutput, check_state, joint_torque_output
from .paths import DesiredPath

__all__ = ["SerpenoidController"]


class SerpenoidController(ControllerBase):
    """Serpenoid gait by joint PD control (module docstring); ``compute`` as the other controllers.

    Args:
        params: the robot.
        config: ``config.serpenoid`` holds the gait and the gains, ``config.tau_max_Nm``
            the torque limit, ``config.path`` the path used for the cross-track report.
        path: the path for the report (default ``config.path.build()``).
    """

    kind = "serpenoid"
    #: the gait ignores the desired path (it is kept only for the cross-track report)
    follows_goals = False

    def __init__(self, params: SnakeParams, config: ControllerConfig | None = None,
                 path: DesiredPath | None = None):
        super().__init__(params, config, path)
        n = params.n_links
        self._wave = 2.0 * math.pi * self.config.serpenoid.T_waves * np.arange(n - 1) / n

    def reference(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(phi_ref (n-1,) [rad], phi_ref_dot (n-1,) [rad/s])`` of eq. (21) at t_s."""
        s = self.config.serpenoid
        ph = s.omega_radps * t_s + s.phase0_rad + self._wave
        return s.a_rad * np.sin(ph), s.a_rad * s.omega_radps * np.cos(ph)

    def compute(self, t_s, theta, r, r_dot) -> ControlOutput:
        """PD torques toward the serpenoid reference at time t_s [s]."""
        t, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        s = self.config.serpenoid
        phi_ref, phi_ref_dot = self.reference(t)
        phi = np.diff(theta)
        phi_dot = np.diff(link_angle_rates(self.params, theta, r_dot))
        tau = s.kp_Nm_per_rad * (phi_ref - phi) + s.kd_Nms_per_rad * (phi_ref_dot - phi_dot)
        return joint_torque_output(self.params, theta, r_dot, tau, self.config.tau_max_Nm,
                                   self.path.cross_track_error(r), self.config.pinv_rcond)
