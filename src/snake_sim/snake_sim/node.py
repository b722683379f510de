"""ROS 2 simulator node: a thin shell around :class:`snake_sim.core.Simulator`.

Publishes, once per control period, ``/clock`` (the simulator owns time),
``joint_states``, ``head_pose``, ``head_twist`` and ``side_forces``, and
``markers`` every ``marker_period_s`` of sim time; applies the torques of
``joint_commands``.

Modes (parameter ``mode``):

* ``lockstep``: the simulation advances one control period only when the
  command answering its latest state (``header.stamp`` equal to the state's
  stamp) has arrived. Results are then independent of CPU load. Before the
  first command the simulator waits indefinitely, re-publishing its state every
  ``republish_period_s`` (wall) so that late subscribers get it; afterwards, if
  no answer comes within ``lockstep_timeout_s`` (wall), it advances with zero
  torque and counts a timeout.
* ``free_running``: a wall timer advances the simulation at
  ``real_time_factor`` times wall time, holding the latest command; a command
  older than ``command_timeout_s`` (sim time) gives zero torque with a
  throttled warning.

Unusable commands (wrong length or names, NaN/inf) are rejected and counted,
and zero torque is applied in their place; stamps from the future are
rejected; duplicate or older stamps are ignored (counted as stale). Counters
are published on ``/diagnostics``.

Services: ``reset`` (std_srvs/Trigger) puts the robot back to its initial
condition (sim time keeps running forward, so clocks never jump back);
``pause`` (std_srvs/SetBool) stops and restarts stepping.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

import snake_model as sm
from snake_msgs_py import conventions as cv
from snake_msgs_py import conversions as cx
from snake_msgs_py.markers import robot_markers
from snake_msgs_py.params import ParamSpec, declare, robot_params, robot_schema

from .core import InitialCondition, SimConfig, Simulator

__all__ = ["SimulatorNode", "simulator_schema", "main"]

MODES = ("lockstep", "free_running")


def simulator_schema() -> list[ParamSpec]:
    """Every parameter of the simulator node."""
    return robot_schema() + [
        ParamSpec("dt_s", 1e-3, "Physics step (classic RK4) [s].", 0.0, 1.0, low_exclusive=True),
        ParamSpec("control_period_s", 0.01,
                  "Control period: torque held (zero-order hold) and state published [s]; "
                  "an integer multiple of dt_s.", 0.0, 10.0, low_exclusive=True),
        ParamSpec("mode", "lockstep", "Stepping mode.", choices=MODES),
        ParamSpec("real_time_factor", 1.0, "free_running: sim time per wall time [-].",
                  0.0, 1000.0, low_exclusive=True),
        ParamSpec("command_timeout_s", 0.05,
                  "free_running: a command older than this (sim time) gives zero torque [s].",
                  0.0, 3600.0, low_exclusive=True),
        ParamSpec("lockstep_timeout_s", 1.0,
                  "lockstep: wall time to wait for the answer to a state before stepping with "
                  "zero torque [s].", 0.0, 3600.0, low_exclusive=True),
        ParamSpec("republish_period_s", 0.5,
                  "lockstep: while waiting for the first command, re-publish the state this "
                  "often (wall) [s].", 0.0, 60.0, low_exclusive=True),
        ParamSpec("marker_period_s", 0.1, "Markers every this much sim time [s]; 0 = none.",
                  0.0, 3600.0),
        ParamSpec("trail_length", 300, "Head trail points kept for the markers [-].", 0, 100000),
        ParamSpec("initial.phi_rad", [0.0],
                  "Initial joint angles phi_1..phi_{n-1} [rad]; [0.0] (one zero) selects the "
                  "default serpenoid posture a = 0.3 rad, T = 1.", kind=list),
        ParamSpec("initial.heading_rad", 0.0, "Initial mean link angle [rad].", -10.0, 10.0),
        ParamSpec("initial.head_xy_m", [0.0, 0.0], "Initial head position (x, y) [m].",
                  kind=list),
        ParamSpec("initial.head_velocity_mps", [0.05, 0.0],
                  "Initial head velocity (x, y) [m/s].", kind=list),
        ParamSpec("diagnostics_period_s", 1.0, "Diagnostics every this much wall time [s].",
                  0.0, 3600.0, low_exclusive=True),
    ]


class SimulatorNode(Node):
    """The simulator as a ROS 2 node. ``kwargs`` go to ``Node`` (tests pass ``context=``)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        values = declare(self, simulator_schema())
        self._params = robot_params(values)
        n = self._params.n_links
        phi = values["initial.phi_rad"]
        if phi == [0.0]:
            phi = None
        elif len(phi) != n - 1:
            raise ValueError(
                f"parameter 'initial.phi_rad' must have {n - 1} entries, got {len(phi)}"
            )
        for name in ("initial.head_xy_m", "initial.head_velocity_mps"):
            if len(values[name]) != 2:
                raise ValueError(f"parameter {name!r} must have 2 entries, got {values[name]!r}")
        initial = InitialCondition(
            phi_rad=None if phi is None else tuple(phi),
            heading_rad=values["initial.heading_rad"],
            head_xy_m=tuple(values["initial.head_xy_m"]),
            head_velocity_mps=tuple(values["initial.head_velocity_mps"]),
        )
        self._config = SimConfig(
            dt_s=values["dt_s"], control_period_s=values["control_period_s"], initial=initial
        )
        self._sim = Simulator(self._params, self._config)
        self._mode = values["mode"]
        self._rtf = values["real_time_factor"]
        self._command_timeout_ns = int(round(values["command_timeout_s"] * 1e9))
        self._lockstep_timeout_s = values["lockstep_timeout_s"]
        self._republish_s = values["republish_period_s"]
        self._marker_period_s = values["marker_period_s"]
        self._names = cv.joint_names(n)
        self._period_ns = int(round(self._config.control_period_s * 1e9))

        self._pub_clock = self.create_publisher(Clock, cv.TOPIC_CLOCK, cv.QOS_CLOCK)
        self._pub_js = self.create_publisher(JointState, cv.TOPIC_JOINT_STATES, cv.QOS_STATE)
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from std_msgs.msg import Float64MultiArray

        self._pub_pose = self.create_publisher(PoseStamped, cv.TOPIC_HEAD_POSE, cv.QOS_STATE)
        self._pub_twist = self.create_publisher(TwistStamped, cv.TOPIC_HEAD_TWIST, cv.QOS_STATE)
        self._pub_f = self.create_publisher(Float64MultiArray, cv.TOPIC_SIDE_FORCES, cv.QOS_STATE)
        self._pub_markers = self.create_publisher(MarkerArray, cv.TOPIC_MARKERS, cv.QOS_MARKERS)
        self._pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, cv.QOS_STATE)
        self.create_subscription(
            JointState, cv.TOPIC_JOINT_COMMANDS, self._on_command, cv.QOS_COMMAND
        )
        self.create_service(Trigger, cv.SERVICE_RESET, self._on_reset)
        self.create_service(SetBool, cv.SERVICE_PAUSE, self._on_pause)

        self.counters = dict(
            steps=0, commands=0, rejected=0, future=0, stale=0, timeouts=0, slip_steps=0,
            zero_torque_steps=0,
        )
        self._paused = False
        self._started = False  # lockstep: first command seen
        self._trail: deque = deque(maxlen=max(1, values["trail_length"]))
        self._next_marker_s = 0.0
        self._latest_tau = np.zeros(n - 1)
        self._latest_tau_stamp_ns = -1
        self._report = self._sim.reset()
        # stamps are integer multiples of the control period, so they compare exactly
        self._state_ns = 0
        self._last_publish_wall = 0.0
        self._publish_state()

        if self._mode == "lockstep":
            self.create_timer(0.02, self._lockstep_watchdog)
        else:
            self.create_timer(self._config.control_period_s / self._rtf, self._free_tick)
        self.create_timer(values["diagnostics_period_s"], self._publish_diagnostics)
        self.get_logger().info(
            f"simulator: {n} links, dt {self._config.dt_s * 1e3:g} ms, control period "
            f"{self._config.control_period_s * 1e3:g} ms, mode {self._mode}"
        )

    # ------------------------------------------------------------------ helpers
    @property
    def sim(self) -> Simulator:
        return self._sim

    def _publish_state(self) -> None:
        rep = self._report
        t_ns = self._state_ns
        clock = Clock()
        clock.clock = cx.time_msg(t_ns)
        self._pub_clock.publish(clock)
        self._pub_js.publish(
            cx.joint_state_msg(t_ns, self._names, rep.phi, rep.phi_dot, rep.tau_Nm)
        )
        self._pub_pose.publish(cx.pose_msg(t_ns, rep.r[0], rep.r[1], rep.yaw_rad))
        self._pub_twist.publish(
            cx.twist_msg(t_ns, rep.r_dot[0], rep.r_dot[1], rep.yaw_rate_radps)
        )
        self._pub_f.publish(cx.labelled_array_msg(rep.side_force_N, "wheel"))
        self._trail.append((float(rep.r[0]), float(rep.r[1])))
        if self._marker_period_s > 0.0 and rep.t_s + 1e-12 >= self._next_marker_s:
            self._next_marker_s = rep.t_s + self._marker_period_s
            self._pub_markers.publish(
                robot_markers(self._params, rep.theta, rep.r, t_ns, list(self._trail))
            )
        self._last_publish_wall = time.monotonic()

    def _advance(self, tau: np.ndarray) -> None:
        if not np.any(tau):
            self.counters["zero_torque_steps"] += 1
        self._report = self._sim.step(tau)
        self._state_ns += self._period_ns
        self.counters["steps"] += 1
        self.counters["slip_steps"] += int(self._report.slip_steps_in_period)
        if self._report.slip:
            self.get_logger().warn(
                f"side force above f_max = {self._params.f_max:g} N: the no-slip assumption "
                "is violated", throttle_duration_sec=1.0,
            )
        self._publish_state()

    # ---------------------------------------------------------------- callbacks
    def _on_command(self, msg: JointState) -> None:
        stamp = cx.time_ns(msg.header.stamp)
        try:
            tau = cx.command_torques(msg, self._names)
        except cx.MessageError as exc:
            self.counters["rejected"] += 1
            self.get_logger().warn(f"rejected joint command: {exc}", throttle_duration_sec=1.0)
            tau = None
        if stamp > self._state_ns:
            self.counters["future"] += 1
            self.get_logger().warn(
                f"rejected joint command stamped {stamp} ns, after the latest state "
                f"{self._state_ns} ns", throttle_duration_sec=1.0,
            )
            return
        if self._mode == "lockstep":
            if stamp != self._state_ns:
                self.counters["stale"] += 1
                return
            self.counters["commands"] += 1
            self._started = True
            if self._paused:
                self._pending = tau if tau is not None else np.zeros(self._params.n_joints)
                return
            self._advance(tau if tau is not None else np.zeros(self._params.n_joints))
        else:
            self.counters["commands"] += 1
            if tau is None:
                self._latest_tau = np.zeros(self._params.n_joints)
            else:
                self._latest_tau = tau
            self._latest_tau_stamp_ns = stamp

    _pending = None

    def _lockstep_watchdog(self) -> None:
        if self._paused:
            return
        if self._pending is not None:
            tau, self._pending = self._pending, None
            self._advance(tau)
            return
        waited = time.monotonic() - self._last_publish_wall
        if not self._started:
            if waited >= self._republish_s:
                self._publish_state()
            return
        if waited >= self._lockstep_timeout_s:
            self.counters["timeouts"] += 1
            self.get_logger().warn(
                f"no joint command for the state at {self._state_ns * 1e-9:.3f} s within "
                f"{self._lockstep_timeout_s:g} s: stepping with zero torque",
                throttle_duration_sec=1.0,
            )
            self._advance(np.zeros(self._params.n_joints))

    def _free_tick(self) -> None:
        if self._paused:
            return
        age = self._state_ns - self._latest_tau_stamp_ns
        if self._latest_tau_stamp_ns < 0 or age > self._command_timeout_ns:
            if self._latest_tau_stamp_ns >= 0:
                self.counters["timeouts"] += 1
                self.get_logger().warn(
                    f"joint command is {age * 1e-9:.3f} s old (> command_timeout_s): zero torque",
                    throttle_duration_sec=1.0,
                )
            tau = np.zeros(self._params.n_joints)
        else:
            tau = self._latest_tau
        self._advance(tau)

    def _on_reset(self, request, response):
        t_keep = self._state_ns
        self._report = self._sim.reset()
        # sim time keeps running forward: the reset state is stamped one period later
        self._state_ns = t_keep + self._period_ns
        self._trail.clear()
        self._latest_tau = np.zeros(self._params.n_joints)
        self._latest_tau_stamp_ns = -1
        self._publish_state()
        response.success = True
        response.message = (
            f"reset to the initial condition at sim time {self._state_ns * 1e-9:.3f} s"
        )
        return response

    def _on_pause(self, request, response):
        self._paused = bool(request.data)
        response.success = True
        response.message = "paused" if self._paused else "running"
        return response

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = cx.time_msg(self._state_ns)
        st = DiagnosticStatus()
        st.name = f"{self.get_name()}: simulator"
        st.hardware_id = "snake_sim"
        bad = self.counters["rejected"] + self.counters["future"] + self.counters["timeouts"]
        warn = bad or self.counters["slip_steps"]
        st.level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
        t_s = self._state_ns * 1e-9
        st.message = "paused" if self._paused else f"{self._mode}, t = {t_s:.2f} s"
        st.values = [KeyValue(key=k, value=str(v)) for k, v in self.counters.items()]
        msg.status = [st]
        self._pub_diag.publish(msg)


def main(args=None) -> int:
    """Entry point of ``ros2 run snake_sim simulator``."""
    rclpy.init(args=args)
    node = None
    try:
        node = SimulatorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, sm.SnakeModelError, ParameterException) as exc:
        # a bad parameter: say which, exit non-zero, no traceback
        import sys

        print(f"simulator: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
