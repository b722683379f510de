"""ROS 2 controller node: a thin shell around :mod:`snake_controller.core`.

Subscribes ``joint_states``, ``head_pose`` and ``head_twist`` (one state, three
messages with the same stamp; raw subscriptions read by :mod:`snake_msgs_py.cdr`, so no
message object is built per sample) and the latched ``goal_path``; for every
complete state it computes the joint torques of the configured controller and
publishes them on ``joint_commands`` stamped with the state's stamp, which is
what the simulator's lockstep mode waits for. The computation runs in the
callback that completes the state (not in a timer) so that the answer leaves
as soon as the state is in: about 0.1-0.2 ms of compute at n = 10.

* Without a goal the head-tracking controllers send nothing (the simulator
  then waits, or times out to zero torque) and warn, throttled; the serpenoid
  baseline, and any controller whose ``follows_goals`` is false, needs no goal.
* ``kind`` may be an installed plugin's ``<package>/<name>`` (docs/plugins.md): its every step
  is checked against the contract. A step that breaks it (a wrong shape, a NaN, a bad status,
  an exception of the plugin) is answered with zero torque, never NaN: the error, naming the
  plugin and what was wrong, is logged (throttled), counted (``contract_errors``) and the
  status is ``invalid_torque``; the node goes on with the next state.
* A goal with < 2 poses, a frame other than ``odom`` or NaN is rejected and
  counted; the previous goal stays in force. An accepted goal is acknowledged on
  ``goal_accepted`` (its stamp and this node's name; ``snake-goal`` waits for it).
* A malformed state (wrong number of joints, NaN) is rejected and counted; no
  command is sent for it.
* A state older than the last one answered (the simulator restarted) is taken
  as a new start.
* The gains (``k_per_s``, ``v_mps``, ``w_t``, ``c_wm``, the alpha_m search, ``lookahead_m``,
  ``tau_max_Nm``, ``serpenoid.*``) and ``diagnostics_period_s`` can be changed while it runs
  (``ros2 param set /controller k_per_s 2.0``): the next state is answered with them, on the
  goal in force. A serpenoid change of ``omega_radps`` or ``phase0_rad`` makes the reference
  jump (phi_ref depends on omega t). The rest is read-only.
* Before its endpoints exist, the node computes one throwaway command (loading the
  compiled kernels takes about a second), so the simulator, which waits for the
  ``joint_commands`` publisher, finds a controller that answers its first state at once.

Counters are published on ``/diagnostics`` once per second of wall time.
"""

from __future__ import annotations

import os

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

import snake_model as sm
from snake_msgs_py import cdr, cdr_decode
from snake_msgs_py import conventions as cv
from snake_msgs_py import conversions as cx
from snake_msgs_py.goal_sub import subscribe_goal
from snake_msgs_py.sync import StateAssembler, subscribe_state
from snake_node_kit.configured import ConfiguredNode
from snake_node_kit.cpu import CpuMeter
from snake_node_kit.runner import run_node, steady_clock

from .contract import STATUS_INVALID_TORQUE, take_goal
from .errors import ControllerContractError, PathError
from .factory import make_controller
from .node_config import ControllerNodeConfig
from .paths import LinePath, path_from_points

__all__ = ["ControllerNode", "controller_schema", "main", "read_goal"]


class ControllerNode(ConfiguredNode):
    """The controller as a ROS 2 node. ``kwargs`` go to ``Node``."""

    CONFIG = ControllerNodeConfig

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        cfg: ControllerNodeConfig = self.cfg
        self._params = cfg.robot
        self._kind = cfg.kind
        self._config = cfg.controller
        self._names = cv.joint_names(self._params.n_links)
        # the one controller object of the node: built (and its kernels loaded) here, handed
        # each new goal with set_path, so a goal change costs well under a control period
        self._law = self._warm_up()
        # a controller that ignores goals (the serpenoid gait) runs from the first state
        self._controller = None if getattr(self._law, "follows_goals", True) else self._law
        self._assembler = StateAssembler()
        self._last_stamp = -1
        self._last_command = None
        # the command, serialized once and rewritten for every state (snake_msgs_py.cdr)
        self._cmd_encoder = cdr.JointStateEncoder(self._names, command=True)
        # goals must be in the robot's world frame (snake_msgs_py.names.frames)
        self._world_frame = cv.frames(self.get_namespace()).world
        self.cpu = CpuMeter()
        self.counters = dict(commands=0, rejected_states=0, rejected_goals=0, goals=0,
                             no_goal=0, restarts=0, saturated=0, singular=0, resent=0,
                             contract_errors=0)
        self._last_status = "waiting for goal_path"
        self._pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, cv.QOS_STATE)
        subscribe_state(self, self._on_part, cv.QOS_STATE)
        self._pub_goal_ack = self.create_publisher(Header, cv.TOPIC_GOAL_ACCEPTED,
                                                   cv.QOS_GOAL_ACCEPTED)
        subscribe_goal(self, self._on_goal)  # latched and volatile goal publishers alike
        self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics,
                                             clock=steady_clock())
        # last: the simulator starts once this publisher is matched, so everything else of
        # the node exists by then
        self._pub_cmd = self.create_publisher(JointState, cv.TOPIC_JOINT_COMMANDS,
                                              cv.QOS_STREAM_PUBLISHER)
        self.get_logger().info(f"controller: {self._kind}, {self._params.n_links} links")

    def on_config_changed(self, old: ControllerNodeConfig, new: ControllerNodeConfig) -> None:
        """A run-time change (``ros2 param set``): the next state is answered with the new
        gains, on the goal in force (the controller core keeps no state between states)."""
        self._config = new.controller
        self._law = make_controller(self._kind, self._params, self._config,
                                    getattr(self._law, "path", None))
        if self._controller is not None:
            self._controller = self._law
        if new.diagnostics_period_s != old.diagnostics_period_s:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(new.diagnostics_period_s,
                                                 self._publish_diagnostics, clock=steady_clock())

    def _warm_up(self):
        """The node's controller, built after a throwaway one computed a command on a generic
        posture (the kernels load now, not at the first state; a plugin that keeps state
        starts from its first real state). Not in force before a goal (head tracking).
        """
        n = self._params.n_links
        path = LinePath((0.0, 0.0), (1.0, 0.0))  # the path of the default config
        theta = 0.3 * np.sin(np.arange(n, dtype=np.float64))
        try:
            make_controller(self._kind, self._params, self._config, path).compute(
                0.0, theta, np.zeros(2), np.array([0.05, 0.0]))
        except ControllerContractError as exc:
            self.get_logger().warn(f"warm-up step: {exc}")
        except sm.StateError:
            pass  # the kernels are loaded all the same
        return make_controller(self._kind, self._params, self._config, path)

    def _on_goal(self, data: bytes) -> None:
        try:
            stamp_ns, n_poses, _, path = read_goal(data, self._world_frame)
        except (cx.MessageError, PathError) as exc:
            self.counters["rejected_goals"] += 1
            self.log.warn_distinct(f"rejected goal_path: {exc}", throttle_duration_sec=1.0)
            return
        self.counters["goals"] += 1
        if take_goal(self._law, path):
            self._controller = self._law
        self.get_logger().info(f"new goal: {type(path).__name__} of {n_poses} poses")
        self._pub_goal_ack.publish(cdr.goal_ack_bytes(stamp_ns, self.get_fully_qualified_name()))

    def _on_part(self, key: str, data: bytes) -> None:
        try:
            done = self._assembler.add_raw(key, data)
        except cx.MessageError as exc:
            self.counters["rejected_states"] += 1
            self.log.warn(f"rejected state: {exc}", throttle_duration_sec=1.0)
            return
        if done is None:
            return
        stamp, joints, pose, twist = done
        if stamp < self._last_stamp:
            self.counters["restarts"] += 1
            self.get_logger().warn("state time went back: the simulator restarted")
        elif stamp == self._last_stamp:
            # the simulator re-publishes a state whose answer it did not get (e.g. sent before
            # its subscription had matched us): send the same answer again
            if self._last_command is not None:
                self._pub_cmd.publish(self._last_command)
                self.counters["resent"] += 1
            return
        try:
            theta, r, r_dot = cdr.state_from_decoded(joints, pose, twist, self._params.n_links)
        except cx.MessageError as exc:
            self.counters["rejected_states"] += 1
            self.log.warn(f"rejected state: {exc}", throttle_duration_sec=1.0)
            return
        if self._controller is None:
            self.counters["no_goal"] += 1
            self.log.warn("no goal_path yet: sending no command", throttle_duration_sec=2.0)
            return
        self.cpu.start()
        try:
            out = self._controller.compute(stamp * 1e-9, theta, r, r_dot)
        except ControllerContractError as exc:
            self.cpu.stop()
            self._contract_broken(stamp, exc)
            return
        except sm.StateError as exc:
            self.cpu.stop()
            self.counters["rejected_states"] += 1
            self.log.warn(f"rejected state: {exc}", throttle_duration_sec=1.0)
            return
        self.cpu.stop()
        self._last_stamp = stamp
        if out.n_saturated:
            self.counters["saturated"] += 1
        if out.rank == 1:
            self.counters["singular"] += 1
        self._last_status = out.status
        tau = out.tau_Nm if np.isfinite(out.tau_Nm).all() else np.zeros(self._params.n_joints)
        self._send(stamp, tau)

    def _send(self, stamp: int, tau: np.ndarray) -> None:
        self._last_command = self._cmd_encoder.encode_command(stamp, tau)
        self._pub_cmd.publish(self._last_command)
        self.counters["commands"] += 1

    def _contract_broken(self, stamp: int, exc: ControllerContractError) -> None:
        """A plugin's step broke the contract: zero torque for this state, logged, counted."""
        self.counters["contract_errors"] += 1
        self._last_status = STATUS_INVALID_TORQUE
        self.log.error(f"{exc}: zero torque sent ({self.counters['contract_errors']} such "
                       "steps)", throttle_duration_sec=1.0)
        self._last_stamp = stamp
        self._send(stamp, np.zeros(self._params.n_joints))

    def _publish_diagnostics(self) -> None:
        bad = self.counters["rejected_states"] + self.counters["rejected_goals"]
        level = "error" if self.counters["contract_errors"] else \
            "warn" if bad or self._controller is None else "ok"
        self._pub_diag.publish(cdr.diagnostics_bytes(
            self.get_clock().now().nanoseconds, f"{self.get_name()}: controller",
            "snake_controller", level,
            f"{self._kind}: {self._last_status}",
            {"kind": self._kind} | self.counters | {"pid": os.getpid()} | self.cpu.values()))


#: Every parameter of the controller node (the fields of ControllerNodeConfig).
controller_schema = ControllerNode.schema


def read_goal(data: bytes, world_frame: str):
    """A serialized ``goal_path`` read and checked as every host of a controller takes it
    (this node, the real-time edge): ``(stamp_ns, n_poses, points (k, 2) [m], path)``.

    Raises:
        snake_msgs_py.conversions.MessageError: not a goal in ``world_frame`` (named).
        snake_controller.errors.PathError: a degenerate path (named).
    """
    stamp_ns, n_poses, points = cdr_decode.goal_from_bytes(data, world_frame=world_frame)
    return stamp_ns, n_poses, points, path_from_points(points)


def main(args=None) -> int:
    """Entry point of ``ros2 run snake_controller controller``."""
    return run_node(ControllerNode, "controller", args)


if __name__ == "__main__":
    raise SystemExit(main())
