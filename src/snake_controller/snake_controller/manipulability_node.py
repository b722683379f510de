"""ROS 2 manipulability node: sigma2 and alpha_m of the robot's current state.

For every complete state (``joint_states`` + ``head_pose`` + ``head_twist``
with one stamp) it publishes

* ``manipulability`` (std_msgs/Float64): sigma2 of the configured ``measure``;
* ``manipulability_detail`` (std_msgs/Float64MultiArray): sigma1, sigma2 of both
  measures, alpha_m, the number of clamped side-force margins and the X
  rank-loss flag (labels in ``snake_msgs_py.conventions.MANIPULABILITY_DETAIL_LABELS``),
  for the first state at or after every ``detail_period_s`` of sim time (default 0.01 s:
  every state at 100 Hz; 0 = every state); between them only the configured measure's
  ellipse is computed;
* ``alpha_m`` (geometry_msgs/Vector3Stamped, frame odom): the constant-norm head
  acceleration that improves ``measure``, found by the controller's own law
  (:meth:`snake_controller.core.HeadTrackingController.law`, the same call the controller
  makes). The search holds the head acceleration at w_t alpha_t + w_m alpha_m;
  alpha_t is the controller's eq. (22) for the latched ``goal_path`` when there is one,
  else it is 0 (an accepted goal is acknowledged on ``goal_accepted``, a rejected one is
  not);
* ``markers``: the ellipse of ``measure`` and the alpha_m arrow at the head,
  every ``marker_period_s`` of sim time.

The search settings, ``marker_period_s``, ``detail_period_s``, ``ellipse_scale_m`` and
``diagnostics_period_s`` can be changed while it runs (``ros2 param set``).

Counters (states, rejected states and goals, goals, simulator restarts) are
published on ``/diagnostics``. It is the suite's monitor of locomotability;
the controller node runs the same search itself (so that its command needs no
extra hop).
"""

from __future__ import annotations

import os

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64, Float64MultiArray, Header
from visualization_msgs.msg import MarkerArray

import snake_model as sm
from snake_msgs_py import cdr, cdr_decode
from snake_msgs_py import conventions as cv
from snake_msgs_py import conversions as cx
from snake_msgs_py.goal_sub import subscribe_goal
from snake_msgs_py.markers import manipulability_markers
from snake_msgs_py.sync import StateAssembler, subscribe_state
from snake_node_kit.configured import ConfiguredNode
from snake_node_kit.cpu import CpuMeter
from snake_node_kit.runner import run_node, steady_clock

from .core import HeadTrackingController
from .errors import PathError
from .node_config import ManipulabilityNodeConfig
from .paths import path_from_points

__all__ = ["ManipulabilityNode", "manipulability_schema", "main"]


class ManipulabilityNode(ConfiguredNode):
    """The manipulability monitor as a ROS 2 node. ``kwargs`` go to ``Node``."""

    CONFIG = ManipulabilityNodeConfig

    def __init__(self, **kwargs) -> None:
        super().__init__("manipulability", **kwargs)
        cfg: ManipulabilityNodeConfig = self.cfg
        self._params = cfg.robot
        self._cfg = cfg
        self._law = HeadTrackingController(cfg.robot, cfg.search)  # its path: none until a goal
        self._has_goal = False
        self._assembler = StateAssembler()
        self._next_marker_ns = 0
        self._marker_period_ns = int(round(cfg.marker_period_s * 1e9))
        self._detail_period_ns = int(round(cfg.detail_period_s * 1e9))
        self._next_detail_ns = 0
        self._last_stamp = -1
        self.counters = dict(states=0, rejected_states=0, rejected_goals=0, goals=0, restarts=0)
        self._sig = np.empty(cfg.search.n_directions)
        # messages published for every state: allocated once, rewritten in place
        self._s2_encoder = cdr.Float64Encoder()
        self._detail_encoder = cdr.LabelledArrayEncoder.labelled("manipulability", 8)
        self.frames = cv.frames(self.get_namespace())  # the robot's frames (odom is shared)
        self._am_encoder = cdr.VectorEncoder(self.frames.world)
        self.cpu = CpuMeter()
        stream = cv.QOS_STREAM_PUBLISHER
        self._pub_s2 = self.create_publisher(Float64, cv.TOPIC_MANIPULABILITY, stream)
        self._pub_detail = self.create_publisher(
            Float64MultiArray, cv.TOPIC_MANIPULABILITY_DETAIL, stream
        )
        self._pub_am = self.create_publisher(Vector3Stamped, cv.TOPIC_ALPHA_M, stream)
        self._pub_markers = self.create_publisher(MarkerArray, cv.TOPIC_MARKERS, cv.QOS_MARKERS)
        self._pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, cv.QOS_STATE)
        self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics,
                                             clock=steady_clock())
        self._warm_up()  # before the state subscriptions: the simulator starts once they match
        subscribe_state(self, self._on_part, cv.QOS_STATE)
        self._pub_goal_ack = self.create_publisher(Header, cv.TOPIC_GOAL_ACCEPTED,
                                                   cv.QOS_GOAL_ACCEPTED)
        subscribe_goal(self, self._on_goal)  # latched and volatile goal publishers alike

    def on_config_changed(self, old: ManipulabilityNodeConfig,
                          new: ManipulabilityNodeConfig) -> None:
        """A run-time change: the search runs with the new settings on the goal in force, and
        the next marker / detail is due one new period after the last one."""
        self._cfg = new
        self._law = HeadTrackingController(self._params, new.search, self._law.path)
        if new.search.n_directions != old.search.n_directions:
            self._sig = np.empty(new.search.n_directions)
        marker_ns = int(round(new.marker_period_s * 1e9))
        detail_ns = int(round(new.detail_period_s * 1e9))
        self._next_marker_ns += marker_ns - self._marker_period_ns
        self._next_detail_ns += detail_ns - self._detail_period_ns
        self._marker_period_ns, self._detail_period_ns = marker_ns, detail_ns
        if new.diagnostics_period_s != old.diagnostics_period_s:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(new.diagnostics_period_s,
                                                 self._publish_diagnostics, clock=steady_clock())

    def _on_goal(self, data: bytes) -> None:
        try:
            stamp_ns, _, points = cdr_decode.goal_from_bytes(
                data, world_frame=self.frames.world)
            self._law.set_path(path_from_points(points))  # the same law, a new path
        except (cx.MessageError, PathError) as exc:
            self.counters["rejected_goals"] += 1
            self.log.warn_distinct(f"rejected goal_path: {exc}", throttle_duration_sec=1.0)
            return
        self._has_goal = True
        self.counters["goals"] += 1
        self._pub_goal_ack.publish(cdr.goal_ack_bytes(stamp_ns, self.get_fully_qualified_name()))

    def _measure(self, theta: np.ndarray, r_dot: np.ndarray, alpha_t: np.ndarray,
                 both: bool) -> tuple[float, float, dict]:
        """alpha_m (x, y) [m/s^2] of the search and the ellipses: the node's measure, and
        with ``both`` the other one too."""
        out = self._law.law(theta, r_dot, alpha_t, candidates=self._sig)
        amx, amy = float(out.alpha_m[0]), float(out.alpha_m[1])
        p, s, measure = self._params, self._cfg.search, self._cfg.measure
        ells = {
            name: sm.manipulability_ellipse(p, theta, r_dot, name, rcond=s.pinv_rcond)
            for name in ("proposed", "ordinary") if both or name == measure
        }
        return amx, amy, ells

    def _warm_up(self) -> None:
        """One throwaway measurement on a generic posture: the compiled kernels load now, not
        on the first state (in lockstep the simulator runs on meanwhile, unanswered by us)."""
        n = self._params.n_links
        theta = 0.3 * np.sin(np.arange(n, dtype=np.float64))
        try:
            self._measure(theta, np.array([0.05, 0.0]), np.zeros(2), True)
        except sm.StateError:
            pass  # the kernels are loaded all the same

    def _alpha_t(self, r: np.ndarray, r_dot: np.ndarray) -> np.ndarray:
        """Eq. (22) of the controller for the goal path [m/s^2]; 0 without a goal."""
        return self._law.tracking(r, r_dot)[1] if self._has_goal else np.zeros(2)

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
        if stamp < self._last_stamp:  # the simulator restarted: its time went back
            self.counters["restarts"] += 1
            self._next_marker_ns = 0
            self._next_detail_ns = 0
        self._last_stamp = stamp
        p = self._params
        try:
            theta, r, r_dot = cdr.state_from_decoded(joints, pose, twist, p.n_links)
        except cx.MessageError as exc:
            self.counters["rejected_states"] += 1
            self.log.warn(f"rejected state: {exc}", throttle_duration_sec=1.0)
            return
        self.cpu.start()
        measure = self._cfg.measure
        detail_due = stamp >= self._next_detail_ns
        amx, amy, ells = self._measure(theta, r_dot, self._alpha_t(r, r_dot), detail_due)
        ell = ells[measure]
        self.cpu.stop()
        sigma2 = ell.sigma2 if np.isfinite(ell.sigma2) else 0.0
        self._pub_s2.publish(self._s2_encoder.encode(float(sigma2)))
        if detail_due:
            self._next_detail_ns = stamp + self._detail_period_ns
            detail = [
                ells["proposed"].sigma1, ells["proposed"].sigma2,
                ells["ordinary"].sigma1, ells["ordinary"].sigma2,
                amx, amy, ells["proposed"].n_clamped,
                float(ells["proposed"].near_x_rank_loss),
            ]
            detail = [x if np.isfinite(x) else 0.0 for x in detail]
            self._pub_detail.publish(self._detail_encoder.encode(detail))
        self._pub_am.publish(self._am_encoder.encode(stamp, amx, amy))
        self.counters["states"] += 1
        if self._marker_period_ns > 0 and stamp >= self._next_marker_ns:
            self._next_marker_ns = stamp + self._marker_period_ns
            self._pub_markers.publish(manipulability_markers(
                stamp, r, ell.sigma1, ell.sigma2, ell.major_axis, (amx, amy),
                ellipse_scale_m=self._cfg.ellipse_scale_m, frame_id=self.frames.world,
            ))


    def _publish_diagnostics(self) -> None:
        bad = self.counters["rejected_states"] + self.counters["rejected_goals"]
        self._pub_diag.publish(cdr.diagnostics_bytes(
            self.get_clock().now().nanoseconds, f"{self.get_name()}: manipulability",
            "snake_controller", "warn" if bad else "ok",
            f"{self._cfg.measure}, {self.counters['states']} states",
            self.counters | {"pid": os.getpid()} | self.cpu.values()))


#: Every parameter of the manipulability node (the fields of ManipulabilityNodeConfig).
manipulability_schema = ManipulabilityNode.schema


def main(args=None) -> int:
    """Entry point of ``ros2 run snake_controller manipulability``."""
    return run_node(ManipulabilityNode, "manipulability", args)


if __name__ == "__main__":
    raise SystemExit(main())
