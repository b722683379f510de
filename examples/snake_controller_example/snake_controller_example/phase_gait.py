"""A serpenoid gait by joint PD control, steered toward the goal path: an example plugin.

Kind ``snake_controller_example/phase_gait`` (docs/plugins.md). Each joint follows a travelling
wave plus a common steering offset beta that turns the robot toward the path:

    phi_ref_i(t) = a sin(omega t + 2 pi T (i - 1) / n) + beta,          i = 1 .. n-1
    beta         = clip(-k_psi wrap(psi_d - psi_body), -beta_max, beta_max)
    tau_i        = Kp (phi_ref_i - phi_i) + Kd (phi_ref_dot_i - phi_dot_i)

with phi_j = theta_{j+1} - theta_j, phi_dot = diff(theta_dot), theta_dot = F(theta) r_dot
(:func:`snake_model.link_angle_rates`), psi_body = mean(theta) (the body's heading: the wave
averages out over the links), psi_d the direction of the path's look-ahead guidance at the
head (``controller.lookahead_m``). A positive beta bends the body counter-clockwise from head
to tail, which turns the robot clockwise: hence the minus sign (found in simulation; with
k_psi = 0.1 the head ends nearer the path than the unsteered gait from 1 m either side of
it, docs/plugins.md). The torques are clipped at ``controller.tau_max_Nm`` when it
is set. The controller keeps no state between steps (the phase is omega t), so a host may call
it for any state in any order; it follows goals (``set_path`` of ControllerBase).

Its settings come from the file ``controller.plugin_config`` (YAML or JSON; every key is
optional, :class:`GaitSettings` holds the defaults); config/phase_gait.yaml is an example.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from snake_controller.contract import (
    ControllerBase,
    ControlOutput,
    check_state,
    control_status,
)
from snake_controller.errors import ControllerConfigError
from snake_controller.plugins import load_plugin_settings
from snake_model import link_angle_rates, manipulability

__all__ = ["GaitSettings", "PhaseGaitController"]


@dataclasses.dataclass(frozen=True)
class GaitSettings:
    """The gait and its steering (module docstring); read with :meth:`from_mapping`.

    Attributes:
        amplitude_rad: joint amplitude a [rad].
        waves: body waves T along the n links [-].
        omega_radps: angular frequency omega [rad/s] (< 0 moves head first).
        kp_Nm_per_rad: joint PD proportional gain Kp [N m/rad].
        kd_Nms_per_rad: joint PD derivative gain Kd [N m s/rad].
        heading_gain: steering offset per radian of heading error k_psi [-].
        max_offset_rad: limit beta_max of the steering offset [rad].
    """

    amplitude_rad: float = 0.6
    waves: float = 1.0
    omega_radps: float = -0.5
    kp_Nm_per_rad: float = 5.0
    kd_Nms_per_rad: float = 0.5
    heading_gain: float = 0.1
    max_offset_rad: float = 0.25

    @classmethod
    def from_mapping(cls, data: Mapping, source: str) -> GaitSettings:
        """Settings from a mapping (missing keys: defaults).

        Raises ControllerConfigError naming ``source`` and the key for an unknown key or a
        value that is not a finite number (negative for a gain or a limit).
        """
        known = [f.name for f in dataclasses.fields(cls)]
        values = {}
        for key, value in data.items():
            if key not in known:
                raise ControllerConfigError(f"{source}: unknown key {key!r}; known: {known}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ControllerConfigError(f"{source}: {key} must be a finite number, "
                                            f"got {value!r}")
            if key != "omega_radps" and value < 0:
                raise ControllerConfigError(f"{source}: {key} must be >= 0, got {value!r}")
            values[key] = float(value)
        return cls(**values)


class PhaseGaitController(ControllerBase):
    """The steered serpenoid gait of the module docstring, in the suite's contract.

    Args:
        params: the robot.
        config: ``config.plugin_config`` names the settings file ("" = the defaults),
            ``config.lookahead_m`` the look-ahead of the guidance, ``config.tau_max_Nm`` the
            torque limit.
        path: the path to steer toward (default ``config.path.build()``).
    """

    def __init__(self, params, config=None, path=None) -> None:
        super().__init__(params, config, path)
        source = f"controller.plugin_config {self.config.plugin_config!r}"
        self.settings = GaitSettings.from_mapping(load_plugin_settings(self.config), source)
        n = params.n_links
        # built once: the per-step work allocates only the small result arrays
        self._wave = 2.0 * math.pi * self.settings.waves * np.arange(n - 1) / n
        self._zero2 = np.zeros(2)
        self._zero2.flags.writeable = False  # shared by every output: nobody may write it
        self._no_candidates = np.empty(0)

    def reference(self, t_s: float, beta_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """``(phi_ref (n-1,) [rad], phi_ref_dot (n-1,) [rad/s])`` at t_s with offset beta."""
        s = self.settings
        ph = s.omega_radps * t_s + self._wave
        return s.amplitude_rad * np.sin(ph) + beta_rad, \
            s.amplitude_rad * s.omega_radps * np.cos(ph)

    def steering(self, theta: np.ndarray, r: np.ndarray) -> tuple[float, float]:
        """``(beta [rad], cross-track error [m])``: the offset toward the path at the head."""
        s = self.settings
        direction, cross_track_m = self.path.guidance_and_cross_track(r, self.config.lookahead_m)
        psi_d = math.atan2(direction[1], direction[0])
        err = math.remainder(psi_d - float(np.mean(theta)), 2.0 * math.pi)
        beta = min(max(-s.heading_gain * err, -s.max_offset_rad), s.max_offset_rad)
        return beta, cross_track_m

    def compute(self, t_s, theta, r, r_dot) -> ControlOutput:
        """PD torques toward the steered wave at time t_s [s] for the state (theta (n,) [rad],
        r (2,) [m], r_dot (2,) [m/s])."""
        t, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        s = self.settings
        beta, cross_track_m = self.steering(theta, r)
        phi_ref, phi_ref_dot = self.reference(t, beta)
        phi_dot = np.diff(link_angle_rates(self.params, theta, r_dot))
        tau = s.kp_Nm_per_rad * (phi_ref - np.diff(theta)) \
            + s.kd_Nms_per_rad * (phi_ref_dot - phi_dot)
        n_sat = 0
        tau_max = self.config.tau_max_Nm
        if tau_max is not None:
            n_sat = int(np.count_nonzero(np.abs(tau) > tau_max))
            tau = np.clip(tau, -tau_max, tau_max)
        s2 = manipulability(self.params, theta, r_dot, "proposed",
                            rcond=self.config.pinv_rcond)[1]
        return ControlOutput(
            tau_Nm=tau, alpha_t=self._zero2, alpha_m=self._zero2, alpha=self._zero2,
            v_t=self._zero2, w_m=0.0, sigma2=float(s2) if math.isfinite(s2) else 0.0,
            sigma2_measure="proposed", candidate_sigma2=self._no_candidates, best_index=-1,
            cross_track_m=cross_track_m, n_saturated=n_sat, rank=-1,
            status=control_status(False, False, 2, n_sat))
