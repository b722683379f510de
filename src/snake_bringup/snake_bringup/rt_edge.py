"""``snake-realtime``: the control loop in a process of its own, ROS at its edge.

    snake-realtime [--record DIR] [--duration S] [--wait-for-goal S] [--rt-priority P]
                   [--cpu-latency-qos] [--queue-mb MB] [--stats-json FILE]
                   [--no-manipulability] [--ros-args ...]

also ``snake-bringup --loop in-process``. Two processes, as ros2_control splits its controller
manager from the transport:

* **the loop process** (:mod:`snake_sim.realtime`, spawned, no rclpy): the simulator core and
  the controller in one thread, paced to absolute deadlines, at ``SCHED_FIFO`` where allowed;
* **this edge process**: the nodes ``simulator``, ``controller`` and ``manipulability`` with
  their usual names, parameters (``--params-file`` / ``-p node:name:=value`` as for the
  separate nodes) and topics, fed from the loop's records through a bounded queue
  (faster-fifo: shared memory, a lock held only while bytes are copied). The loop never waits
  on DDS: if the edge falls behind in free running, records are dropped and counted
  (``record_overflows``, logged, written into the bag's metadata); in lockstep the loop waits.

What the edge does with every period's record:

* **Recording (``--record DIR``), by construction**: the bag is written from the records, not
  from DDS: every period's ``joint_states``, ``head_pose``, ``head_twist``, ``joint_commands``
  (the command applied over the period), ``manipulability`` (the controller's own sigma2) and
  ``alpha_m`` (its alpha_m); ``side_forces`` and ``/clock`` at their periods; goals,
  ``/diagnostics`` and the loop's counters. Same rosbag2 MCAP layout as ``snake-record``:
  log time = the stamp (sim time), publish time = the wall time of the period.
* **Publishing**: the same topics every ``publish_period_s`` of sim time (a simulator parameter,
  default 0.01 s: 100 Hz; 0 = every period), ``/clock`` every ``clock_period_s``,
  ``side_forces`` every ``side_forces_period_s``, ``markers`` every ``marker_period_s``.
* **In**: ``goal_path`` (checked as the controller node checks it, written into the bag, handed
  to the loop; when the loop has the new path in force, ``controller`` acknowledges it on
  ``goal_accepted``, which ``snake-goal`` waits for), the ``reset`` and ``pause`` services.

sigma2 and alpha_m come from the controller's output in the loop: the search runs once per
period. Without a goal the loop follows the controller's configured path (``controller.path``,
default the x axis), as ``snake-experiment`` does; with ``--wait-for-goal S`` the loop starts
once a goal is in (at most S seconds), so that period 0 runs with it. A controller of your own
runs in the loop as an installed plugin (``-p controller:kind:=<package>/<name>``, its settings
file ``-p controller:plugin_config:=FILE``; docs/plugins.md): the loop process resolves it by
name. A plugin step that breaks the contract is a zero-torque period, counted
(``control_errors``) and logged here with the plugin's message.

Stopping: SIGINT/SIGTERM stop the loop after its period; the edge writes every record still in
the queue, then closes the bag (summary and ``metadata.yaml``). Exit 0; 2 for a bad parameter
(one line); 1 when the loop process died.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from snake_node_kit.cli import new_path, non_negative_float
from snake_sim.period import layout_for

#: Default size [MiB] of the loop -> edge queue by simulator mode (``--queue-mb``).
QUEUE_MB = {"free_running": 16.0, "lockstep": 1.0}

__all__ = ["PROG", "RealtimeEdge", "main"]

PROG = "snake-realtime"
#: Wait this long for the loop process to come up (its first start compiles nothing: the
#: numba cache is warm after ``make venv``, but a cold cache takes tens of seconds).
START_TIMEOUT_S = 120.0
#: The edge takes the loop's records this often [s] (at 1 kHz: 5 records a turn).
DRAIN_PERIOD_S = 0.005


class RealtimeEdge:
    """The ROS side of the real-time mode: a composition of the loop's consumers.

    ``RealtimeEdge(context, record=DIR)`` makes the three nodes (their parameters are
    declared and checked here: a bad value raises before anything runs) and, with ``record``,
    the bag. Every period record from the loop goes through the same consumers as elsewhere:
    the loop's streams (:class:`snake_sim.streams.PeriodMessages`, encoded once), the bag
    consumer (:class:`snake_tools.bag_sink.BagSink`: every period, the /tf rule), the publishers
    on their sim-time schedule (:class:`snake_sim.streams.Every`), the robot's markers
    (:class:`snake_msgs_py.markers.RobotMarkers`); the services are the simulator node's
    (:func:`snake_sim.node.add_loop_services`), goals are read as the controller node reads them
    (:func:`snake_controller.node.read_goal`). :meth:`spec` is what the loop process is to run;
    :meth:`on_item` takes what it sends; :attr:`inbox` (set by the caller) is where goals and
    service requests go.
    """

    def __init__(self, context=None, *, record: Path | None = None, duration_s: float = 0.0,
                 rt_priority: int = 50, manipulability: bool = True,
                 cpu_latency_qos: bool = False) -> None:
        from snake_controller.factory import ControllerFactory
        from snake_msgs_py import cdr
        from snake_msgs_py import conventions as cv
        from snake_sim.realtime import LoopSpec
        from snake_sim.streams import PeriodMessages

        # imported here, not at module level: the spawned loop process imports this module
        # (as its __main__ under ``python -m``) and must not load rclpy
        self._cv = cv
        self._cdr = cdr
        sim_cfg, ctl_cfg = self._make_nodes(context, manipulability)
        self.config = sim_cfg
        self.params = sim_cfg.robot
        self.kind = ctl_cfg.kind
        self.ctl_config = ctl_cfg
        self.layout = layout_for(self.params.n_links)
        self._spec = LoopSpec(
            params=self.params, sim=sim_cfg.sim,
            controller=ControllerFactory(ctl_cfg.kind, self.params, ctl_cfg.controller),
            loop=sim_cfg.loop_settings(), rt_priority=rt_priority, duration_s=duration_s,
            cpu_latency_qos=cpu_latency_qos)
        # the robot's frames from the nodes' namespace (snake_msgs_py.names.frames)
        self.frames = cv.frames(self.sim_node.get_namespace())
        self._coulomb = sim_cfg.sim.contact.model == "coulomb"
        self.messages = PeriodMessages(self.params.n_links, self.frames)
        self._make_publishers()
        self._make_schedules(sim_cfg)
        self._lock = threading.Lock()  # the bag and the counters: drain thread and executor
        self.inbox: Any = None
        self.loop_values: dict[str, Any] = {}
        self.started: dict[str, Any] = {}
        self.stopped: dict[str, Any] | None = None
        self.counts = dict(records=0, published_periods=0, goals_received=0, goals=0,
                           rejected_goals=0)
        self._latest_stamp = 0
        self._wall_offset_s = time.time() - time.monotonic()
        self.goals_taken: list[tuple[int, bool, str]] = []
        self.cpu = dict(record_cpu_s=0.0, publish_cpu_s=0.0)
        self._cpu0 = time.process_time()
        self.lateness_s: list[float] = []  # per record: start - deadline of its period [s]
        self.work_s: list[float] = []  # per record: its period's work before the step [s]
        self.bag = None if record is None else self._open_bag(record)
        self.sim_node.get_logger().info(
            f"real-time edge: {self.params.n_links} links, control period "
            f"{sim_cfg.sim.control_period_s * 1e3:g} ms, mode {sim_cfg.mode}, controller "
            f"{ctl_cfg.kind} in the loop process, publishing every "
            f"{sim_cfg.publish_period_s * 1e3:g} ms of sim time"
            + (f", recording every period into {record}" if record is not None else ""))

    # ------------------------------------------------------------------ set-up
    def _make_nodes(self, context, manipulability: bool):
        """The nodes ``simulator``, ``controller`` and (optionally) ``manipulability`` with
        their declared and checked parameters; the simulator's and the controller's config."""
        from rclpy.node import Node

        from snake_controller.node_config import ControllerNodeConfig, ManipulabilityNodeConfig
        from snake_node_kit.overrides import check_node_overrides
        from snake_node_kit.params import declare, parameter_specs
        from snake_sim.node_config import SimulatorNodeConfig

        self.nodes: list = []
        self.sim_node = Node("simulator", context=context)
        self.nodes.append(self.sim_node)
        # its publish periods are writable as on the separate simulator node
        sim_cfg: SimulatorNodeConfig = declare(self.sim_node, SimulatorNodeConfig,
                                               on_change=self._sim_config_changed)
        self.ctl_node = Node("controller", context=context)
        self.nodes.append(self.ctl_node)
        ctl_cfg: ControllerNodeConfig = declare(self.ctl_node, ControllerNodeConfig)
        self.man_node = None
        if manipulability:
            self.man_node = Node("manipulability", context=context)
            self.nodes.append(self.man_node)
            declare(self.man_node, ManipulabilityNodeConfig)
        for node, cls in zip(self.nodes, (SimulatorNodeConfig, ControllerNodeConfig,
                                          ManipulabilityNodeConfig), strict=False):
            # a key of the parameter file that the node does not declare: refused, as the
            # separate nodes refuse it
            check_node_overrides(node, [spec.name for spec in parameter_specs(cls)])
        if ctl_cfg.robot != sim_cfg.robot:
            raise ValueError(
                "the controller's robot.* parameters differ from the simulator's: "
                f"{ctl_cfg.robot} != {sim_cfg.robot}; the loop runs one robot")
        return sim_cfg, ctl_cfg

    def _make_publishers(self) -> None:
        """The topics of the three nodes, as the separate nodes publish them; the services,
        the goal subscription and the diagnostics timer."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, Float64MultiArray, Header
        from visualization_msgs.msg import MarkerArray

        from snake_msgs_py.goal_sub import subscribe_goal
        from snake_node_kit.runner import steady_clock
        from snake_sim.node import add_loop_services

        cv = self._cv
        stream = cv.QOS_STREAM_PUBLISHER
        sn, cn = self.sim_node, self.ctl_node
        mn = self.man_node or self.ctl_node
        self._pubs = {
            "joint_states": sn.create_publisher(JointState, cv.TOPIC_JOINT_STATES, stream),
            "head_pose": sn.create_publisher(PoseStamped, cv.TOPIC_HEAD_POSE, stream),
            "head_twist": sn.create_publisher(TwistStamped, cv.TOPIC_HEAD_TWIST, stream),
            "side_forces": sn.create_publisher(Float64MultiArray, cv.TOPIC_SIDE_FORCES, stream),
            **({"wheel_slip": sn.create_publisher(Float64MultiArray, cv.TOPIC_WHEEL_SLIP,
                                                  stream)} if self._coulomb else {}),
            "clock": sn.create_publisher(Clock, cv.TOPIC_CLOCK, cv.QOS_CLOCK),
            "joint_commands": cn.create_publisher(JointState, cv.TOPIC_JOINT_COMMANDS, stream),
            "manipulability": mn.create_publisher(Float64, cv.TOPIC_MANIPULABILITY, stream),
            "alpha_m": mn.create_publisher(Vector3Stamped, cv.TOPIC_ALPHA_M, stream),
        }
        self._pub_markers = sn.create_publisher(MarkerArray, cv.TOPIC_MARKERS, cv.QOS_MARKERS)
        self._pub_diag = sn.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, cv.QOS_STATE)
        self._pub_goal_diag = cn.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS,
                                                  cv.QOS_STATE)
        subscribe_goal(cn, self._on_goal)  # latched and volatile goal publishers alike
        self._pub_goal_ack = cn.create_publisher(Header, cv.TOPIC_GOAL_ACCEPTED,
                                                 cv.QOS_GOAL_ACCEPTED)
        add_loop_services(sn, self._reset, self._pause)
        self._diag_timer = sn.create_timer(self.config.diagnostics_period_s,
                                           self._publish_diagnostics, clock=steady_clock())

    def _make_schedules(self, sim_cfg) -> None:
        """The sim-time schedules: into the bag every period, side_forces and /clock at their
        periods; on the topics every ``publish_period_s``, side_forces and /clock at theirs
        (at most as often as recorded), the markers."""
        from snake_msgs_py.markers import RobotMarkers
        from snake_sim.streams import Every

        self._record_f = Every(sim_cfg.side_forces_period_s)
        self._record_clock = Every(sim_cfg.clock_period_s)
        self._publish = Every(sim_cfg.publish_period_s)
        self._publish_f = Every(sim_cfg.side_forces_period_s)
        self._publish_clock = Every(sim_cfg.clock_period_s)
        self._markers = RobotMarkers(self.params, period_s=sim_cfg.marker_period_s,
                                     trail_length=sim_cfg.trail_length,
                                     frame_id=self.frames.world, coulomb=self._coulomb)
        self._retime_to = None  # a run-time change of the periods, for the drain thread

    def _sim_config_changed(self, old, new) -> None:
        """``ros2 param set /simulator ...`` of a publish period (executor thread): the
        diagnostics timer is made anew here; the streams are retimed by the drain thread at
        its next record (the next message one new period after the last), as on the
        simulator node."""
        from snake_node_kit.runner import steady_clock

        self.config = new
        self._retime_to = new
        if new.diagnostics_period_s != old.diagnostics_period_s:
            self.sim_node.destroy_timer(self._diag_timer)
            self._diag_timer = self.sim_node.create_timer(
                new.diagnostics_period_s, self._publish_diagnostics, clock=steady_clock())
        self.sim_node.get_logger().info(
            f"publish periods: /clock {new.clock_period_s:g} s, side_forces "
            f"{new.side_forces_period_s:g} s, markers {new.marker_period_s:g} s")

    def _retime(self, cfg) -> None:
        for every, period_s in ((self._record_f, cfg.side_forces_period_s),
                                (self._publish_f, cfg.side_forces_period_s),
                                (self._record_clock, cfg.clock_period_s),
                                (self._publish_clock, cfg.clock_period_s),
                                (self._markers, cfg.marker_period_s)):
            if every.period_ns != int(round(period_s * 1e9)):
                every.retime(period_s)

    def spec(self):
        """The :class:`snake_sim.realtime.LoopSpec` the loop process runs."""
        return self._spec

    @property
    def writer(self):
        """The bag's writer (None without ``record``)."""
        return None if self.bag is None else self.bag.writer

    def _open_bag(self, folder: Path):
        from snake_bag import BagWriter
        from snake_node_kit.params import parameter_values
        from snake_tools.bag_sink import BagSink, suite_metadata

        cv = self._cv
        sim_values = parameter_values(self.config)
        writer = BagWriter(folder, custom_data={
            **suite_metadata("snake_bringup.rt_edge", use_sim_time=True,
                             robot_values=sim_values),
            "recording": "every period, from the loop's own records",
            "control_period_s": repr(self.config.sim.control_period_s),
            # every other parameter the loop runs with, node:name as on the command line
            **{f"simulator:{k}": repr(v) for k, v in sim_values.items()
               if not k.startswith("robot.")},
            **{f"controller:{k}": repr(v) for k, v in parameter_values(self.ctl_config).items()
               if not k.startswith("robot.")},
        })
        bag = BagSink(writer, head_pose_topic=self._pubs["head_pose"].topic_name,
                      tf_qos=cv.QOS_STATE, frames=self.frames)
        self._topic = {key: pub.topic_name for key, pub in self._pubs.items()}
        self._topic["goal"] = self.ctl_node.resolve_topic_name(cv.TOPIC_GOAL_PATH)
        self._topic["diag"] = self._pub_diag.topic_name
        for pub in self._pubs.values():
            bag.add_topic(pub.topic_name, cv.SUITE_TOPICS[_base(pub.topic_name)][0],
                          pub.qos_profile)
        for key in ("goal", "diag"):
            name = self._topic[key]
            bag.add_topic(name, *cv.SUITE_TOPICS[_base(name)])
        # /tf is declared with the head poses' first transform (the bag consumer's rule)
        return bag

    # ------------------------------------------------------------ from the loop
    def on_item(self, item: Any) -> None:
        """Take one record (bytes) or event (tuple) from the loop process."""
        if isinstance(item, bytes | bytearray | memoryview):
            self._on_record(item)
        else:
            self._on_event(item)

    def _on_record(self, data) -> None:
        c0 = time.thread_time()
        if self._retime_to is not None:
            cfg, self._retime_to = self._retime_to, None
            self._retime(cfg)
        rec = self.layout.unpack(data)
        stamp = rec.stamp_ns
        self._latest_stamp = stamp
        self.counts["records"] += 1
        self.lateness_s.append(rec.lateness_s)
        self.work_s.append(rec.work_s)
        m = self.messages
        out = {"joint_states": m.joint_states(stamp, rec), "head_pose": m.head_pose(stamp, rec),
               "head_twist": m.head_twist(stamp, rec),
               "manipulability": m.manipulability(rec), "alpha_m": m.alpha_m(rec),
               "joint_commands": m.joint_commands(rec)}
        f_due = self._record_f.due(stamp)
        if f_due:
            out["side_forces"] = m.side_forces(rec)
            if self._coulomb:
                out["wheel_slip"] = m.wheel_slip(rec)
        clock_due = self._record_clock.due(stamp)
        if clock_due:
            out["clock"] = m.clock(stamp)
        if self.bag is not None:
            self._write_period(rec, out)
        c1 = time.thread_time()
        self.cpu["record_cpu_s"] += c1 - c0
        self._publish_period(rec, out, f_due, clock_due)
        self.cpu["publish_cpu_s"] += time.thread_time() - c1

    def _write_period(self, rec, out: dict[str, bytes]) -> None:
        """Every period into the bag: log time = the stamp (sim time), publish time = the wall
        time of the period, in the order the separate nodes publish a period (the state, its
        side forces, sigma2, alpha_m, the command: the report pairs by publish order)."""
        stamp = rec.stamp_ns
        wall_ns = int((rec.wall_s + self._wall_offset_s) * 1e9)
        t = self._topic
        items = [(t["joint_states"], out["joint_states"], stamp, wall_ns),
                 (t["head_pose"], out["head_pose"], stamp, wall_ns),
                 (t["head_twist"], out["head_twist"], stamp, wall_ns)]
        for key in ("side_forces", "wheel_slip"):
            if key in out:
                items.append((t[key], out[key], stamp, wall_ns + 1))
        if "clock" in out:
            items.append((t["clock"], out["clock"], stamp, wall_ns))
        items += [(t["manipulability"], out["manipulability"], stamp, wall_ns + 2),
                  (t["alpha_m"], out["alpha_m"], stamp, wall_ns + 3),
                  (t["joint_commands"], out["joint_commands"], stamp, wall_ns + 4)]
        with self._lock:
            self.bag.write_many(items, tf=self.messages.tf(stamp, rec))

    def _publish_period(self, rec, out: dict[str, bytes], f_due: bool, clock_due: bool) -> None:
        """The topics on their sim-time schedule (the same bytes as the bag's)."""
        stamp = rec.stamp_ns
        p = self._pubs
        if self._publish.due(stamp):
            self.counts["published_periods"] += 1
            for key in ("joint_states", "head_pose", "head_twist", "joint_commands",
                        "manipulability", "alpha_m"):
                p[key].publish(out[key])
        if f_due and self._publish_f.due(stamp):
            p["side_forces"].publish(out["side_forces"])
            if self._coulomb:
                p["wheel_slip"].publish(out["wheel_slip"])
        if clock_due and self._publish_clock.due(stamp):
            p["clock"].publish(out["clock"])
        markers = self._markers.due(stamp, rec)
        if markers is not None:
            self._pub_markers.publish(markers)

    def _on_event(self, event: tuple) -> None:
        what = event[0]
        log = self.sim_node.get_logger()
        if what == "started":
            self.started = dict(event[1])
            info = event[1]
            log.info(f"loop process {info['pid']} started at {info['scheduling']}"
                     + (" (rclpy is loaded there: its threads compete with the loop)"
                        if info["rclpy_loaded"] else ", no rclpy in it"))
        elif what == "stats":
            self._take_values(event[1])
        elif what == "stopped":
            self._take_values(event[1])
            self.stopped = dict(event[1])
        elif what == "goal_taken":
            self._goal_taken(*event[1:])

    def _goal_taken(self, stamp: int, ok: bool, text: str) -> None:
        self.goals_taken.append((stamp, ok, text))
        clog = self.ctl_node.get_logger()
        if ok:
            self.counts["goals"] += 1
            clog.info(f"new goal in force in the loop: {text}")
            # the goal is in the bag (written on arrival) and in force: acknowledge it
            self._pub_goal_ack.publish(self._cdr.goal_ack_bytes(
                stamp, self.ctl_node.get_fully_qualified_name()))
        else:
            self.counts["rejected_goals"] += 1
            clog.warn(f"rejected goal_path: {text}")

    def _take_values(self, values: dict) -> None:
        old = self.loop_values.get("record_overflows", 0)
        old_errors = self.loop_values.get("control_errors", 0)
        self.loop_values = dict(values)
        failed = values.get("control_errors", 0) - old_errors
        if failed > 0:
            self.ctl_node.get_logger().error(
                f"{failed} periods ran with zero torque: the controller failed "
                f"({values.get('controller_error') or 'a rejected state'})")
        lost = values.get("record_overflows", 0) - old
        if lost > 0:
            self.sim_node.get_logger().error(
                f"{lost} period records were dropped: the edge fell behind the loop (the bag "
                "and the topics miss those periods; bag metadata record_overflows)")

    # ------------------------------------------------------------------- into the loop
    def _send(self, event: tuple) -> None:
        if self.inbox is not None:
            self.inbox.put(event, block=True, timeout=1.0)

    def _on_goal(self, data: bytes) -> None:
        from snake_controller.node import read_goal

        try:
            stamp, _, points, _ = read_goal(data, self.frames.world)
        except ValueError as exc:  # a MessageError or a PathError, named
            self.counts["rejected_goals"] += 1
            self.ctl_node.get_logger().warn(f"rejected goal_path: {exc}")
            return
        self.counts["goals_received"] += 1
        if self.bag is not None:
            with self._lock:
                self.bag.write(self._topic["goal"], bytes(data), self._latest_stamp,
                               time.time_ns())
        self._send(("goal", stamp, np.asarray(points, dtype=np.float64)))

    def _reset(self) -> str:
        self._markers.clear()
        self._send(("reset",))
        return "reset requested: the loop resets at its next period"

    def _pause(self, paused: bool) -> str:
        self._send(("pause", paused))
        return "paused" if paused else "running"

    # ------------------------------------------------------------------ diagnostics
    def diagnostics_values(self) -> dict[str, Any]:
        return self.loop_values | {f"edge_{k}": v for k, v in self.counts.items()}

    def _publish_diagnostics(self) -> None:
        cdr = self._cdr
        v = self.diagnostics_values()
        bad = v.get("record_overflows", 0) or v.get("diverged", 0)
        text = (f"real-time loop, {v.get('mode', '?')}, t = {v.get('sim_time_s', 0.0):.2f} s, "
                f"{v.get('scheduling', '?')}")
        msg = cdr.diagnostics_bytes(self._latest_stamp, "simulator: simulator",
                                    "snake_sim", "error" if bad else "ok", text, v)
        self._pub_diag.publish(msg)
        ctl = cdr.diagnostics_bytes(self._latest_stamp, "controller: controller",
                                    "snake_controller", "ok", f"{self.kind}: in the loop",
                                    {"kind": self.kind, "goals": self.counts["goals"],
                                     "rejected_goals": self.counts["rejected_goals"]})
        self._pub_goal_diag.publish(ctl)
        if self.bag is not None:
            with self._lock:
                now = time.time_ns()
                self.bag.write(self._topic["diag"], msg, self._latest_stamp, now)
                self.bag.write(self._topic["diag"], ctl, self._latest_stamp, now + 1)

    def summary(self) -> dict[str, Any]:
        """The run in numbers: the loop's final counters, the edge's, the tick lateness."""
        v = dict(self.stopped or self.loop_values)
        lat = np.asarray(self.lateness_s) * 1e3
        work = np.asarray(self.work_s) * 1e3
        stats = {}
        if lat.size:
            stats = dict(lateness_p50_ms=float(np.median(lat)),
                         lateness_p99_ms=float(np.percentile(lat, 99)),
                         lateness_max_ms=float(lat.max()),
                         control_p50_ms=float(np.median(work)),
                         control_p99_ms=float(np.percentile(work, 99)))
        return v | {f"edge_{k}": c for k, c in self.counts.items()} | stats | {
            f"edge_{k}": c for k, c in self.cpu.items()} | {
            "edge_process_cpu_s": time.process_time() - self._cpu0,
            "loop_started": self.started}

    # ------------------------------------------------------------------- closing
    def close(self) -> Path | None:
        """Write the final counters into the bag's metadata and close it (idempotent)."""
        if self.bag is None or self.bag.closed:
            return None if self.bag is None else self.bag.writer.path
        self._publish_diagnostics()
        v = self.stopped or self.loop_values
        extra = {
            "record_overflows": str(v.get("record_overflows", "unknown")),
            "periods_stepped": str(v.get("steps", "unknown")),
            "records_written": str(self.counts["records"]),
            "loop_scheduling": str(v.get("scheduling", "unknown")),
            "loop_stopped_cleanly": "true" if self.stopped is not None else "false",
            # the loop died: the bag ends before the run did
            "cut_short": "false" if self.stopped is not None else "true",
        }
        with self._lock:
            self.bag.update_metadata(extra)
            self.bag.close()
        return self.bag.writer.path

    def destroy(self) -> None:
        for node in reversed(self.nodes):
            node.destroy_node()


class _LoopThread(threading.Thread):
    """The loop as a thread of the edge process (``--loop-thread``), shaped like the process."""

    def __init__(self, spec, out_q, in_q) -> None:
        super().__init__(name="snake-loop", daemon=True)
        self._args = (spec, out_q, in_q)
        self.exitcode: int | None = None

    def run(self) -> None:
        from snake_sim.realtime import run_loop

        try:
            run_loop(*self._args)
            self.exitcode = 0
        except BaseException:
            self.exitcode = 1
            raise

    def terminate(self) -> None:
        """A thread cannot be killed; it is a daemon and ends with the process."""


def _base(topic: str) -> str:
    """The suite's name of a resolved topic (``/ns/joint_states`` -> ``joint_states``; the
    absolute ``/clock`` and ``/diagnostics``, also remapped into a namespace as
    ``/ns/clock``, -> ``/clock``)."""
    base = topic.rsplit("/", 1)[-1]
    return "/" + base if base in ("clock", "diagnostics") else base


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--record", type=new_path, default=None, metavar="DIR",
                   help="record every period into the bag folder DIR (must not exist)")
    p.add_argument("--duration", type=non_negative_float("s"), default=0.0, metavar="S",
                   help="stop after S seconds of sim time (default 0: until Ctrl-C)")
    p.add_argument("--rt-priority", type=int, default=50, metavar="P",
                   help="SCHED_FIFO priority of the loop thread where the OS allows it "
                        "(1-99, default 50; 0: normal priority)")
    p.add_argument("--cpu-latency-qos", action="store_true",
                   help="hold /dev/cpu_dma_latency at 0 us while the loop runs (idle CPUs poll "
                        "instead of halting: fewer late wake-ups on a VM, idle CPUs spin)")
    p.add_argument("--queue-mb", type=non_negative_float("MiB"), default=None, metavar="MB",
                   help="size of the loop -> edge queue (default: free running "
                        f"{QUEUE_MB['free_running']:g} MiB, about 30 s of records at 1 kHz, "
                        f"n = 10; lockstep {QUEUE_MB['lockstep']:g} MiB: the loop waits for "
                        "the edge there, and a short queue bounds how far the bag lags the "
                        "loop, so a stop writes the rest within a second)")
    p.add_argument("--wait-for-goal", type=non_negative_float("s"), default=0.0, metavar="S",
                   help="start the loop once a goal_path is in, waiting at most S seconds "
                        "(wall; default 0: at once, on the configured path)")
    p.add_argument("--stats-json", type=Path, default=None, metavar="FILE",
                   help="write the run's numbers (counters, late periods, tick lateness "
                        "percentiles) to FILE at the end")
    p.add_argument("--loop-thread", action="store_true",
                   help="for measurement: run the loop as a thread of this process instead of "
                        "a process of its own (rclpy's threads then compete with it for the "
                        "GIL; docs/ros.md)")
    p.add_argument("--no-manipulability", action="store_true",
                   help="no manipulability node (sigma2 and alpha_m go out from 'controller')")
    return p


def _wait_for_goal(edge: RealtimeEdge, executor, wait_s: float, stop, context) -> None:
    """``--wait-for-goal``: spin until a goal is in (at most ``wait_s`` of wall time)."""
    deadline = time.monotonic() + wait_s
    while (wait_s > 0.0 and not edge.counts["goals_received"]
           and time.monotonic() < deadline and not stop.is_set() and context.ok()):
        executor.spin_once(timeout_sec=0.01)
    if wait_s > 0.0 and not edge.counts["goals_received"]:
        edge.ctl_node.get_logger().warn(
            f"no goal_path within --wait-for-goal {wait_s:g} s: the loop starts on the "
            "configured path")


def _start_loop(edge: RealtimeEdge, out_q, in_q, thread: bool):
    """The loop as a spawned process of its own (or, for measurement, a thread of this one)."""
    import multiprocessing as mp
    import os

    from snake_sim.realtime import loop_process_main

    if thread:  # for measurement: the loop shares this process (and its GIL)
        proc = _LoopThread(edge.spec(), out_q, in_q)
    else:
        proc = mp.get_context("spawn").Process(
            target=loop_process_main, name="snake-loop",
            args=(edge.spec(), out_q, in_q, os.getpid()), daemon=True)
    proc.start()
    return proc


def _drain(edge: RealtimeEdge, proc, out_q, done: threading.Event) -> None:
    """The edge's drain thread: take the loop's records and events until it has stopped."""
    import queue

    while True:
        # alive before the read: if it was gone already, everything it sent is in the
        # queue now, and an empty read means there is nothing more
        alive = proc.is_alive()
        # poll, never wait on the queue: a waiting reader makes every put of the loop
        # signal it (a system call and a wake-up per period)
        try:
            items = out_q.get_many_nowait(max_messages_to_get=10000)
        except queue.Empty:
            items = ()
        for item in items:
            edge.on_item(item)
        if edge.stopped is not None or (not items and not alive):
            break
        if not items:
            time.sleep(DRAIN_PERIOD_S)
    done.set()


def _finish(edge: RealtimeEdge, executor, proc, in_q, drainer, done, stats_json) -> int:
    """Stop the loop, write what it still sends, close the bag, log the run; the exit code."""
    from snake_node_kit.runner import shutdown_quietly

    code = 0
    log = edge.sim_node.get_logger()
    if proc.is_alive() and edge.stopped is None:
        try:
            in_q.put(("stop",), block=True, timeout=1.0)
        except Exception:  # noqa: BLE001 - the loop may be gone already
            pass
    while not done.is_set() and drainer.is_alive():
        executor.spin_once(timeout_sec=0.05)
        if not proc.is_alive() and not drainer.is_alive():
            break
    drainer.join(timeout=60.0)
    proc.join(timeout=5.0)
    if edge.stopped is None:
        log.error(f"the loop process ended without stopping cleanly (exit code "
                  f"{proc.exitcode}); the bag holds what it sent")
        code = 1
    path = edge.close()
    summary = edge.summary()
    log.info(
        f"loop: {summary.get('steps', 0)} periods stepped, {summary.get('late', 0)} "
        f"late, {summary.get('late_periods', 0)} dropped behind the clock, tick "
        f"lateness p99 {summary.get('lateness_p99_ms', float('nan')):.3f} ms, "
        f"{summary.get('record_overflows', 0)} records dropped by a full queue")
    if path is not None:
        log.info(f"bag closed: {path} ({edge.counts['records']} periods)")
    if stats_json is not None:
        import json

        stats_json.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    shutdown_quietly(executor)
    edge.destroy()
    if proc.is_alive():
        proc.terminate()
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Run the real-time mode until SIGINT/SIGTERM or --duration; the exit code."""
    import faster_fifo
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.utilities import remove_ros_args

    from snake_bag import BagError
    from snake_node_kit.cli import print_error
    from snake_node_kit.runner import bad_input_errors, ros_process

    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    if not 0 <= args.rt_priority <= 99:
        print_error(PROG, f"--rt-priority must be in 0..99, got {args.rt_priority}")
        return 2
    bad_input = bad_input_errors(BagError)
    with ros_process(argv, repeat_signal_exits=False) as stop:
        context = rclpy.get_default_context()
        try:
            edge = RealtimeEdge(context, record=args.record, duration_s=args.duration,
                                rt_priority=args.rt_priority,
                                manipulability=not args.no_manipulability,
                                cpu_latency_qos=args.cpu_latency_qos)
        except bad_input as exc:
            print_error(PROG, exc)
            return 2
        executor = SingleThreadedExecutor(context=context)
        for node in edge.nodes:
            executor.add_node(node)
        queue_mb = QUEUE_MB[edge.spec().loop.mode] if args.queue_mb is None else args.queue_mb
        out_q = faster_fifo.Queue(max_size_bytes=max(1, int(queue_mb * 1024 * 1024)))
        in_q = faster_fifo.Queue(max_size_bytes=1024 * 1024)
        edge.inbox = in_q  # a goal taken before the loop starts waits there for period 0
        _wait_for_goal(edge, executor, args.wait_for_goal, stop, context)
        proc = _start_loop(edge, out_q, in_q, args.loop_thread)
        done = threading.Event()
        drainer = threading.Thread(target=_drain, args=(edge, proc, out_q, done),
                                   name="snake-edge-drain", daemon=True)
        drainer.start()
        try:
            while not stop.is_set() and context.ok() and not done.is_set():
                executor.spin_once(timeout_sec=0.05)
        finally:
            code = _finish(edge, executor, proc, in_q, drainer, done, args.stats_json)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
