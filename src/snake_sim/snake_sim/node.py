"""ROS 2 simulator node: a thin transport shell around :class:`snake_sim.loop.ControlLoop`.

The loop (:mod:`snake_sim.loop`, no rclpy) owns the sim clock, the stepping policy, command
acceptance, pause, reset and the counters; this node moves its states out on topics and the
``joint_commands`` inbox in, and owns what belongs to the transport: waiting for the peers,
re-publishing unanswered states, latency and deadline accounting.

Publishes, once per control period, ``joint_states``, ``head_pose`` and ``head_twist``;
``/clock`` (the simulator owns time) every ``clock_period_s`` and ``side_forces`` every
``side_forces_period_s`` of sim time (default 0.01 s: every state at the default 100 Hz
control rate, every tenth at 1 kHz; 0 = every state), and ``markers`` every
``marker_period_s``; applies the torques of ``joint_commands``. The messages are allocated
once and rewritten in place for every state.

Modes (parameter ``mode``):

* ``lockstep``: the simulation advances one control period only when the
  command answering its latest state (``header.stamp`` equal to the state's
  stamp) has arrived. Results are then independent of CPU load. Before the
  first command the simulator waits indefinitely, re-publishing its state every
  ``republish_period_s`` (wall) so that late subscribers get it; afterwards it
  re-publishes a state that is not answered within ``republish_period_s`` (an
  answer can be lost while DDS discovery completes; the controller then sends
  the same answer again), and if no answer comes within ``lockstep_timeout_s``
  (wall), it advances with zero torque and counts a timeout. Flow control on slower readers
  (:class:`snake_sim.timing.ProgressWindow`): with ``recorder_window_states`` > 0 it steps at
  most that many states past the newest state the recorder reports written
  (``record_progress``), with ``monitor_window_states`` > 0 at most that many past the newest
  state the manipulability monitor has answered (the stamps of its ``alpha_m``), so that the
  bag and the monitor's outputs hold every state at any load; after ``lockstep_timeout_s``
  (wall) without progress it steps on, warning (``record_waits``, ``monitor_waits`` and their
  ``_expired`` counts). On stop it waits (at most ``FLUSH_TIMEOUT_S``) until the monitor has
  answered the last state.
* ``free_running``: a wall timer advances the simulation at
  ``real_time_factor`` times wall time, holding the latest command; a command
  older than ``command_timeout_s`` (sim time) gives zero torque with a
  throttled warning.

Unusable commands (wrong length or names, NaN/inf) are rejected and counted,
and zero torque is applied in their place; stamps from the future are
rejected; duplicate or older stamps are ignored (counted as stale). Counters
are published on ``/diagnostics``.

``clock_period_s``, ``side_forces_period_s``, ``marker_period_s`` and
``diagnostics_period_s`` can be changed while it runs (``ros2 param set /simulator
marker_period_s 0.5``); every other parameter is read-only.

With ``stop_at_s`` > 0 the simulator steps up to the state at the last control period at or
before that sim time (states t = 0 .. stop_at_s inclusive), publishes /clock at it, and then
steps no more: it keeps running until stopped, publishing no new state, only /clock at that
last stamp again every ``republish_period_s`` (wall) for a late /clock subscriber. A run of a
given duration is exact at any load (``snake-bringup --duration`` sets it).

Services: ``reset`` (std_srvs/Trigger) puts the robot back to its initial
condition (sim time keeps running forward, so clocks never jump back);
``pause`` (std_srvs/SetBool) stops and restarts stepping.

Free-running stepping is anchored to wall time: at each tick of a wall timer
the simulator performs the periods due by then, round((wall - anchor) x
real_time_factor / control_period), so a short stall is caught up by stepping
several periods at once. A lag of more than ``max_lag_s`` (wall) is dropped
and counted (``late_periods``): an overloaded machine shows up as an achieved
real-time factor below the requested one (``rtf`` on ``/diagnostics``)
instead of a growing backlog.

Start only when connected: the simulator holds t = 0 (publishes no state, steps nothing)
until its own endpoints are matched with its peers: ``start_joint_states_subscribers``
subscribers of each state topic, ``joint_states``, ``head_pose`` and ``head_twist`` (the
controller; also manipulability and the recorder when they run: a reader assembles a state
from all three) and ``start_joint_commands_publishers`` publishers of ``joint_commands`` (the
controller), polled every 10 ms from a steady-clock timer (no callback blocks). Then it
publishes state 0 and starts stepping; after ``start_timeout_s`` (wall, 0 = never) it starts
anyway with an error message naming what is missing. ``/diagnostics`` are published while
waiting (``connected`` false).

Latency instrumentation: the wall time (``time.perf_counter``) from publishing
a state to receiving the first command stamped with it is kept for the last
``latency_window`` answered states; its median, p99 and maximum are on
``/diagnostics`` (``latency_median_ms``, ``latency_p99_ms``, ...) and
:meth:`SimulatorNode.latency_stats` returns them in-process. Deadline accounting: the
first command answering a state is a deadline miss (``deadline_misses``) when a newer state
was published before it arrived, or it came more than one control period (wall, /
real_time_factor) after its state; the tick jitter of the free-running stepping timer,
|actual - scheduled| tick time (wall), is kept over the same window (``jitter_p50_ms``,
``jitter_p99_ms``, ``jitter_max_ms``, ``jitter_samples``; :meth:`SimulatorNode.jitter_stats`).
See :mod:`snake_sim.timing`.

A control period whose integration becomes non-finite (absurd but finite
torques) is repeated with zero torque and counted (``unstable``); if even that
diverges, the robot is reset to its initial condition, sim time going on
(``diverged``, diagnostics level ERROR). The node never publishes NaN and
never dies of it.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict, deque
from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from snake_msgs_py import cdr, cdr_decode
from snake_msgs_py import conventions as cv
from snake_msgs_py import conversions as cx
from snake_msgs_py.markers import RobotMarkers
from snake_node_kit.configured import ConfiguredNode
from snake_node_kit.cpu import CpuMeter
from snake_node_kit.runner import run_node, steady_clock

from .core import Simulator
from .loop import FREE_RUNNING, LOCKSTEP, ControlLoop
from .node_config import SimulatorNodeConfig
from .streams import Every, StateMessages
from .timing import (
    ProgressWindow,
    deadline_missed,
    peers_matched,
    periods_in,
    window_stats_ms,
)

__all__ = ["SimulatorNode", "add_loop_services", "simulator_schema", "main"]


#: Published states remembered for matching their commands (latency, any mode).
_PUBLISHED_KEEP = 256
#: Smallest wall timer period of free-running stepping [s] (faster rates catch up per tick).
_MIN_TICK_S = 1e-3
#: On stop, wait at most this long for the readers to acknowledge the last states [s, wall].
FLUSH_TIMEOUT_S = 2.0
#: Poll period of the matched counts while waiting for the peers [s] (steady clock).
_PEER_POLL_S = 0.01


class SimulatorNode(ConfiguredNode):
    """The simulator as a ROS 2 node. ``kwargs`` go to ``Node`` (tests pass ``context=``).

    Attributes:
        counters: event counts (also on ``/diagnostics``): ``steps`` control periods
            advanced; ``commands`` usable-or-not commands answering a state;
            ``rejected`` malformed commands (wrong length or names, NaN/inf);
            ``future`` commands stamped after the latest state; ``stale``
            (lockstep) commands for an older state; ``timeouts`` periods stepped
            with zero torque because no (fresh) command came; ``late_periods``
            (free_running) periods dropped to stay anchored to wall time;
            ``unstable`` periods repeated with zero torque after a non-finite
            integration; ``diverged`` periods in which even zero torque gave a
            non-finite state (the robot was then reset to its initial condition,
            sim time going on); ``slip_steps`` physics steps with |f_i| > f_max;
            ``zero_torque_steps`` periods stepped with tau = 0; ``deadline_misses``
            states whose first answer arrived after the next state was published or due.
    """

    CONFIG = SimulatorNodeConfig

    def __init__(self, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        cfg: SimulatorNodeConfig = self.cfg
        self._params = cfg.robot
        n = self._params.n_links
        self._config = cfg.sim
        self._sim = Simulator(self._params, self._config)
        self._mode = cfg.mode
        self._rtf = cfg.real_time_factor
        period_wall_s = self._config.control_period_s / (
            self._rtf if self._mode == FREE_RUNNING else 1.0)
        self._loop = ControlLoop(
            self._sim, clock=time.monotonic, **cfg.loop_settings().as_kwargs(),
            tick_s=max(period_wall_s, _MIN_TICK_S), on_state=self._on_state,
            on_command=self._on_loop_command)
        # stop_at_s: the stamp of the last state stepped to (-1: step until stopped)
        self._end_ns = (periods_in(cfg.stop_at_s, self._config.control_period_s)
                        * self._loop.period_ns if cfg.stop_at_s > 0.0 else -1)
        self._end_logged = False
        self._republish_s = cfg.republish_period_s
        self._names = cv.joint_names(n)
        self._stepping = False  # the loop is in a period (CPU metering)
        self._seen = dict(unstable=0, diverged=0)  # loop counters already logged
        # the wheels' lateral velocities and stick/slide states: the coulomb contact mode only
        # (in the exact mode no wheel ever slides)
        self._coulomb = self._config.contact.model == "coulomb"
        # the loop's streams (snake_sim.streams: the encoders and their sim-time schedule,
        # shared with the real-time edge), in the robot's frames (names.frames: odom shared)
        self.frames = cv.frames(self.get_namespace())
        self._messages = StateMessages(n, self.frames)
        self._clock_every = Every(cfg.clock_period_s)
        self._f_every = Every(cfg.side_forces_period_s)
        self._last_f_ns = -1
        self._markers = RobotMarkers(self._params, period_s=cfg.marker_period_s,
                                     trail_length=cfg.trail_length, frame_id=self.frames.world,
                                     coulomb=self._coulomb)
        self.cpu = CpuMeter()
        self._make_topics()
        self._make_flow_control(cfg)
        # latency: publish wall time of recent states by stamp; samples [s]
        self._published: OrderedDict[int, float] = OrderedDict()
        self._latency_s: deque = deque(maxlen=cfg.latency_window)
        self._jitter_s: deque = deque(maxlen=cfg.latency_window)
        self._period_wall_s = period_wall_s
        self._last_publish_wall = 0.0
        self._wall_start = time.monotonic()
        self._diag_mark = (self._wall_start, 0)  # (wall, state_ns) at the last diagnostics
        self._rtf_achieved = float("nan")
        self._make_start(cfg)
        self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics,
                                             clock=steady_clock())
        self.get_logger().info(
            f"simulator: {n} links, dt {self._config.dt_s * 1e3:g} ms, control period "
            f"{self._config.control_period_s * 1e3:g} ms, mode {self._mode}"
            + (f" x{self._rtf:g}" if self._mode == "free_running" else "")
            + f", executor {cfg.executor}"
        )

    def _make_topics(self) -> None:
        """The publishers, the joint_commands inbox and the services."""
        self._pub_clock = self.create_publisher(Clock, cv.TOPIC_CLOCK, cv.QOS_CLOCK)
        stream = cv.QOS_STREAM_PUBLISHER
        self._pub_js = self.create_publisher(JointState, cv.TOPIC_JOINT_STATES, stream)
        self._pub_pose = self.create_publisher(PoseStamped, cv.TOPIC_HEAD_POSE, stream)
        self._pub_twist = self.create_publisher(TwistStamped, cv.TOPIC_HEAD_TWIST, stream)
        self._state_pubs = (self._pub_js, self._pub_pose, self._pub_twist)  # one state
        self._pub_f = self.create_publisher(Float64MultiArray, cv.TOPIC_SIDE_FORCES, stream)
        self._pub_slip = (self.create_publisher(Float64MultiArray, cv.TOPIC_WHEEL_SLIP, stream)
                          if self._coulomb else None)
        self._pub_markers = self.create_publisher(MarkerArray, cv.TOPIC_MARKERS, cv.QOS_MARKERS)
        self._pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS, cv.QOS_STATE)
        self._sub_cmd = self.create_subscription(
            JointState, cv.TOPIC_JOINT_COMMANDS, self._on_command, cv.QOS_COMMAND, raw=True
        )
        add_loop_services(self, self._reset, self._pause)

    def _make_flow_control(self, cfg: SimulatorNodeConfig) -> None:
        """Lockstep flow control on the readers' reported progress: the recorder's
        record_progress, the manipulability monitor's alpha_m stamps."""
        self._own_counters = dict(republished=0, deadline_misses=0, record_waits=0,
                                  record_waits_expired=0, monitor_waits=0,
                                  monitor_waits_expired=0)
        lockstep = self._mode == LOCKSTEP
        self._lockstep_timeout_s = cfg.lockstep_timeout_s
        self._windows = {
            name: ProgressWindow(states * self._loop.period_ns if lockstep else 0,
                                 cfg.lockstep_timeout_s)
            for name, states in (("record", cfg.recorder_window_states),
                                 ("monitor", cfg.monitor_window_states))}
        if self._windows["record"].window_ns:
            self.create_subscription(Header, cv.TOPIC_RECORD_PROGRESS, self._on_record_progress,
                                     cv.QOS_RECORD_PROGRESS)
        self._monitor_sub = None
        if self._windows["monitor"].window_ns:
            self._monitor_sub = self.create_subscription(
                Vector3Stamped, cv.TOPIC_ALPHA_M, self._on_monitor_output, cv.QOS_STATE,
                raw=True)

    def _make_start(self, cfg: SimulatorNodeConfig) -> None:
        """Start only when connected: t = 0 is held until the peers are matched; a state is
        three messages, so a reader needs all three topics matched."""
        self._wanted_peers = {
            f"{pub.topic_name} subscribers": cfg.start_joint_states_subscribers
            for pub in self._state_pubs}
        self._wanted_peers[f"{self._sub_cmd.topic_name} publishers"] = (
            cfg.start_joint_commands_publishers)
        self._start_timeout_s = cfg.start_timeout_s
        self._connected = False
        self._stopping = False  # stop_stepping(): a stop was requested
        self._peer_timer = self.create_timer(_PEER_POLL_S, self._wait_for_peers,
                                             clock=steady_clock())

    def on_config_changed(self, old: SimulatorNodeConfig, new: SimulatorNodeConfig) -> None:
        """A run-time change (``ros2 param set``) of a publish period: the next /clock,
        side_forces or markers message is due one new period after the last one (0: with
        every state; markers 0: none); the diagnostics timer is made anew. The physics, the
        mode and the stepping are read-only."""
        self._clock_every.retime(new.clock_period_s)
        self._f_every.retime(new.side_forces_period_s)
        self._markers.retime(new.marker_period_s)
        if new.diagnostics_period_s != old.diagnostics_period_s:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(new.diagnostics_period_s,
                                                 self._publish_diagnostics, clock=steady_clock())

    # ------------------------------------------------------------------ start
    def matched_peers(self) -> dict[str, int]:
        """Matched counts now: ``"<topic> subscribers"`` of joint_states, head_pose and
        head_twist, and ``"<joint_commands> publishers"`` (resolved topic names)."""
        matched = {f"{pub.topic_name} subscribers": pub.get_subscription_count()
                   for pub in self._state_pubs}
        matched[f"{self._sub_cmd.topic_name} publishers"] = self._sub_cmd.get_publisher_count()
        return matched

    def _wait_for_peers(self) -> None:
        matched = self.matched_peers()
        waited = time.monotonic() - self._wall_start
        if peers_matched(matched, self._wanted_peers):
            self.get_logger().info(
                f"peers matched after {waited:.3f} s ("
                + ", ".join(f"{k}: {v}" for k, v in matched.items()) + "): starting at t = 0")
        elif self._start_timeout_s > 0.0 and waited >= self._start_timeout_s:
            missing = ", ".join(f"{k}: {matched[k]} of {n}"
                                for k, n in self._wanted_peers.items() if matched[k] < n)
            self.get_logger().error(
                f"STARTING WITHOUT ALL PEERS: after start_timeout_s = {self._start_timeout_s:g} "
                f"s only {missing} are matched; the first periods may run with zero torque "
                "and a recorder may miss the first states")
        else:
            return
        self._peer_timer.cancel()
        self.destroy_timer(self._peer_timer)
        self._start()

    def _start(self) -> None:
        """Publish state 0 and start the stepping timers (once the peers are matched)."""
        self._connected = True
        self._diag_mark = (time.monotonic(), self._loop.stamp_ns)
        self._publish_state()
        if self._mode == LOCKSTEP:
            self.create_timer(0.02, self._lockstep_watchdog, clock=steady_clock())
            self._loop.start()
        else:
            tick_s = max(self._period_wall_s, _MIN_TICK_S)
            self._free_timer = self.create_timer(tick_s, self._free_tick, clock=steady_clock())
            self._loop.start()  # anchored now: the timer's first tick is one tick from now

    def _periods_left(self) -> int | None:
        """Periods the loop may still step before ``stop_at_s`` (None: no end)."""
        if self._end_ns < 0:
            return None
        return max(0, (self._end_ns - self._loop.stamp_ns) // self._loop.period_ns)

    @property
    def finished(self) -> bool:
        """Whether the state at ``stop_at_s`` is published and stepping has stopped."""
        return self._end_ns >= 0 and self._connected and self._loop.stamp_ns >= self._end_ns

    @property
    def connected(self) -> bool:
        """Whether the peers were matched (or start_timeout_s passed) and stepping started."""
        return self._connected

    # ------------------------------------------------------------------ access
    @property
    def sim(self) -> Simulator:
        return self._sim

    @property
    def loop(self) -> ControlLoop:
        """The control loop this node is the transport of."""
        return self._loop

    @property
    def counters(self) -> dict[str, int]:
        """Event counts (a new dict): the loop's (:data:`snake_sim.loop.LOOP_COUNTERS`) and
        the node's own ``republished`` and ``deadline_misses``."""
        return self._loop.counters | self._own_counters

    @property
    def state_stamp_ns(self) -> int:
        """Stamp [ns] of the latest published state (= its sim time)."""
        return self._loop.stamp_ns

    def latency_stats(self) -> dict[str, float]:
        """Wall time from publishing a state to receiving its command, over the window.

        Returns ``samples`` (count) and ``median_ms``, ``p99_ms``, ``max_ms`` (NaN
        without samples).
        """
        return window_stats_ms(self._latency_s)

    def jitter_stats(self) -> dict[str, float]:
        """|actual - scheduled| tick time of the free-running stepping timer, over the window.

        Same keys as :meth:`latency_stats` (``median_ms`` is the p50); no samples in lockstep.
        """
        return window_stats_ms(self._jitter_s)

    def flush(self, timeout_s: float = FLUSH_TIMEOUT_S) -> bool:
        """After the last step: wait (at most ``timeout_s``, wall) until every matched reliable
        reader has acknowledged what the state, side-force and clock publishers sent, so that a
        recorder still draining gets the last states before this process goes. False (logged)
        when some reader had not acknowledged in time."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        pubs = (*self._state_pubs, self._pub_f, self._pub_clock)
        acked = all(pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
                    for pub in pubs)
        if not acked:
            self.get_logger().warn(
                f"stopping: not every reader acknowledged the last states within {timeout_s:g} s "
                "(a recorder may miss them; snake-bag info shows it)")
        return acked

    def stop_stepping(self) -> None:
        """Step and publish no more (on a stop request: the last state stays the last)."""
        self._stopping = True

    def log_stop(self) -> None:
        """Log the stamp of the last state published: a bag of the run must end with it."""
        self.get_logger().info(f"stopped: the last state is t = {self._loop.stamp_ns * 1e-9:.3f}"
                               f" s (stamp {self._loop.stamp_ns} ns)")

    # ------------------------------------------------------------------ helpers
    def _publish_state(self, again: bool = False) -> None:
        """Publish the current state; ``again`` = a re-publication of the same stamp."""
        rep = self._loop.report
        t_ns = self._loop.stamp_ns
        self._published[t_ns] = time.perf_counter()  # latency is timed from here
        while len(self._published) > _PUBLISHED_KEEP:
            self._published.popitem(last=False)
        m = self._messages
        self._pub_js.publish(m.joint_states(t_ns, rep))
        self._pub_pose.publish(m.head_pose(t_ns, rep))
        self._pub_twist.publish(m.head_twist(t_ns, rep))
        # /clock after the state: the controller's answer does not wait for its time source.
        # A re-published state re-publishes the clock (a late subscriber gets its time), and
        # /clock ends at stop_at_s.
        if again or self._clock_every.due(t_ns) or t_ns == self._end_ns:
            self._pub_clock.publish(m.clock(t_ns))
        if (again and t_ns == self._last_f_ns) or (not again and self._f_every.due(t_ns)):
            self._last_f_ns = t_ns
            self._pub_f.publish(m.side_forces(rep))
            if self._pub_slip is not None:
                self._pub_slip.publish(m.wheel_slip(rep))
        now = time.monotonic()
        self._last_publish_wall = now
        if again:
            return
        if t_ns == self._end_ns and not self._end_logged:
            self._end_logged = True
            self.get_logger().info(f"stop_at_s reached: the state at {t_ns * 1e-9:.3f} s is the "
                                   "last one; stepping stopped")
        markers = self._markers.due(t_ns, rep)
        if markers is not None:
            self._pub_markers.publish(markers)

    def _on_loop_command(self, stamp_ns: int, tau: np.ndarray, output) -> None:
        """Loop hook: a period with ``tau`` begins (its CPU time is the physics')."""
        self._stepping = True
        self.cpu.start()

    def _on_state(self, loop: ControlLoop) -> None:
        """Loop hook: a new state (a stepped period, or a reset): log what it counted, publish."""
        if self._stepping:
            self.cpu.stop()
            self._stepping = False
        c = loop.counters
        if c["unstable"] > self._seen["unstable"]:
            self._seen["unstable"] = c["unstable"]
            self.log.error("the integration became non-finite: the period was repeated with "
                           "zero torque")
        if c["diverged"] > self._seen["diverged"]:
            self._seen["diverged"] = c["diverged"]
            self.log.error(
                "the state diverges even with zero torque: the robot is reset to its "
                "initial condition (sim time goes on)", throttle_duration_sec=1.0)
            self._markers.clear()
        if loop.report.slip:
            self.log.warn(
                f"side force above f_max = {self._params.f_max:g} N: the no-slip assumption "
                "is violated", throttle_duration_sec=1.0,
            )
        if self._connected:
            self._publish_state()

    # ---------------------------------------------------------------- callbacks
    def _on_command(self, data: bytes) -> None:
        wall = time.perf_counter()
        loop = self._loop
        try:
            msg = cdr.decode_joint_state(data)
        except cx.MessageError as exc:  # not even a stamp to answer: counted, ignored
            loop.reject_unreadable()
            self.log.warn(f"rejected joint command: {exc}", throttle_duration_sec=1.0)
            return
        stamp = msg.stamp_ns
        if self._connected:
            sent = self._published.pop(stamp, None)
            if sent is not None:
                self._latency_s.append(wall - sent)
                if deadline_missed(stamp, loop.stamp_ns, wall - sent, self._period_wall_s):
                    self._own_counters["deadline_misses"] += 1
        try:
            tau, problem = cx.command_torques(msg, self._names), None
        except cx.MessageError as exc:
            tau, problem = None, str(exc)
        verdict = loop.submit(stamp, tau, problem)
        if verdict == "future":
            self.log.warn(
                f"rejected joint command stamped {stamp * 1e-9:.6f} s, after the latest state "
                f"{loop.stamp_ns * 1e-9:.6f} s", throttle_duration_sec=1.0,
            )
        elif verdict == "rejected":
            self.log.warn(f"rejected joint command: {problem}; applying zero torque",
                          throttle_duration_sec=1.0)
        if self._mode == LOCKSTEP:
            self._lockstep_service()  # the answer steps the period at once (unless paused)

    def _on_record_progress(self, msg: Header) -> None:
        self._progress("record", cx.time_ns(msg.stamp))

    def _on_monitor_output(self, data: bytes) -> None:
        try:
            stamp, _ = cdr_decode.decode_header(data)
        except cx.MessageError:
            return  # not a progress report
        self._progress("monitor", stamp)

    def _progress(self, reader: str, stamp_ns: int) -> None:
        if self._windows[reader].report(stamp_ns) and self._connected and not self._loop.paused:
            self._lockstep_service()

    def _windows_allow(self) -> bool:
        """Whether the recorder and the monitor are near enough to step past the state."""
        now = time.monotonic()
        allowed = True
        for reader, window in self._windows.items():
            waits = window.waits
            verdict = window.verdict(self._loop.stamp_ns, now)
            self._own_counters[f"{reader}_waits"] += window.waits - waits
            if verdict == ProgressWindow.WAIT:
                allowed = False  # its next progress report steps on
            elif verdict == ProgressWindow.EXPIRED:  # until it reports again
                self._own_counters[f"{reader}_waits_expired"] += 1
                what = "recorder" if reader == "record" else "manipulability monitor"
                done = "recorded" if reader == "record" else "answered"
                self.log.warn(
                    f"the {what} reported no progress for lockstep_timeout_s = "
                    f"{self._lockstep_timeout_s:g} s (newest {done} state "
                    f"{window.progress_ns * 1e-9:.3f} s): stepping on, "
                    + ("the bag may miss states" if reader == "record"
                       else "its outputs may miss states"))
        return allowed

    def _lockstep_service(self) -> int:
        """Step a lockstep period if one is due and neither the recorder nor the monitor is
        too far behind."""
        if self._stopping or not self._windows_allow():
            return 0
        return self._loop.service(self._periods_left())

    def monitor_caught_up(self) -> bool:
        """Whether the monitor has answered the latest state (True when not waited for)."""
        window = self._windows["monitor"]
        return not window.window_ns or window.progress_ns >= self._loop.stamp_ns

    def wait_for_monitor(self, executor, timeout_s: float = FLUSH_TIMEOUT_S) -> bool:
        """After the last step (lockstep, ``monitor_window_states`` > 0): spin ``executor``
        (at most ``timeout_s``, wall) until the monitor has answered the last state, so that
        its outputs of the last states are out before the run is stopped. Not in free running
        (the run never waited for the monitor), and no longer once the monitor is gone (a
        launch stops every node at once)."""
        if self._mode != LOCKSTEP or self._monitor_sub is None:
            return True
        deadline = time.monotonic() + timeout_s
        while (not self.monitor_caught_up() and time.monotonic() < deadline
               and self._monitor_sub.get_publisher_count() > 0):
            executor.spin_once(timeout_sec=0.01)
        return self.monitor_caught_up()

    def _lockstep_watchdog(self) -> None:
        loop = self._loop
        if self._stopping:
            return
        if self.finished:
            self._end_clock_again()
            return
        if loop.paused or not self._connected:
            return
        waited_for = loop.stamp_ns
        if self._lockstep_service():  # an answer that came while paused, or a timeout
            if loop.counters["timeouts"] > self._seen.get("timeouts", 0):
                self._seen["timeouts"] = loop.counters["timeouts"]
                self.log.warn(
                    f"no joint command for the state at {waited_for * 1e-9:.3f} s within "
                    f"{self._lockstep_timeout_s:g} s: stepping with zero torque")
            return
        since_publish = time.monotonic() - self._last_publish_wall
        if since_publish >= self._republish_s:
            # before the first command, or a command lost before discovery completed both
            # ways: ask again
            if loop.counters["commands"]:
                self._own_counters["republished"] += 1
            self._publish_state(again=True)

    def _end_clock_again(self) -> None:
        """After ``stop_at_s``: /clock at the last stamp again every ``republish_period_s``
        (wall), so that a /clock subscriber matched late (snake-bringup's) sees where the
        time ended; nothing else is published again."""
        now = time.monotonic()
        if now - self._last_publish_wall >= self._republish_s:
            self._last_publish_wall = now
            self._pub_clock.publish(self._messages.clock(self._loop.stamp_ns))

    def _free_tick(self) -> None:
        loop = self._loop
        if self._stopping:
            return
        if self.finished:
            self._end_clock_again()
            return
        if loop.paused:
            return
        before = loop.counters["timeouts"]
        loop.service(self._periods_left())
        self._jitter_s.append(loop.last_tick_lateness_s)
        if loop.counters["timeouts"] > before:
            stamp, _ = loop.held_command
            self.log.warn(
                f"joint command is {(loop.stamp_ns - stamp) * 1e-9:.3f} s old "
                "(> command_timeout_s): zero torque", throttle_duration_sec=1.0,
            )

    def _reset(self) -> str:
        self._markers.clear()
        self._loop.reset()  # publishes the reset state (on_state) once connected
        return f"reset to the initial condition at sim time {self._loop.stamp_ns * 1e-9:.3f} s"

    def _pause(self, paused: bool) -> str:
        self._loop.pause(paused)
        return "paused" if self._loop.paused else "running"

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        wall0, ns0 = self._diag_mark
        if now > wall0:
            self._rtf_achieved = (self._loop.stamp_ns - ns0) * 1e-9 / (now - wall0)
        self._diag_mark = (now, self._loop.stamp_ns)
        c = self.counters
        warn = c["rejected"] + c["future"] + c["timeouts"] + c["unstable"] + c["slip_steps"]
        level = "error" if c["diverged"] else ("warn" if warn else "ok")
        t_s = self._loop.stamp_ns * 1e-9
        paused = self._loop.paused
        text = "paused" if paused else f"{self._mode}, t = {t_s:.2f} s"
        if not self._connected:
            text = "waiting for peers (" + ", ".join(
                f"{k}: {v} of {self._wanted_peers[k]}" for k, v in self.matched_peers().items()
            ) + ")"
        lat = self.latency_stats()
        jit = self.jitter_stats()
        extra = dict(
            pid=os.getpid(), mode=self._mode, paused=paused, sim_time_s=f"{t_s:.6f}",
            rtf=f"{self._rtf_achieved:.4f}", wall_s=f"{now - self._wall_start:.3f}",
            latency_samples=lat["samples"], latency_median_ms=f"{lat['median_ms']:.4f}",
            latency_p99_ms=f"{lat['p99_ms']:.4f}", latency_max_ms=f"{lat['max_ms']:.4f}",
            jitter_samples=jit["samples"], jitter_p50_ms=f"{jit['median_ms']:.4f}",
            jitter_p99_ms=f"{jit['p99_ms']:.4f}", jitter_max_ms=f"{jit['max_ms']:.4f}",
            connected=self._connected, **self.cpu.values(),
        )
        self._pub_diag.publish(cdr.diagnostics_bytes(
            self._loop.stamp_ns, f"{self.get_name()}: simulator", "snake_sim", level,
            text, c | extra))


def add_loop_services(node, reset: Callable[[], str], pause: Callable[[bool], str]) -> None:
    """The services of a loop's host on ``node``: ``reset`` (std_srvs/Trigger) and ``pause``
    (std_srvs/SetBool, data = pause). ``reset()`` and ``pause(paused)`` do it and return the
    response's message; the response is a success (neither can fail)."""
    def on_reset(request, response):
        response.message = reset()
        response.success = True
        return response

    def on_pause(request, response):
        response.message = pause(bool(request.data))
        response.success = True
        return response

    node.create_service(Trigger, cv.SERVICE_RESET, on_reset)
    node.create_service(SetBool, cv.SERVICE_PAUSE, on_pause)


#: Every parameter of the simulator node (the fields of SimulatorNodeConfig).
simulator_schema = SimulatorNode.schema


def main(args=None) -> int:
    """Entry point of ``ros2 run snake_sim simulator``."""
    return run_node(SimulatorNode, "simulator", args,
                    drain=lambda node, executor: (node.stop_stepping(),
                                                  node.wait_for_monitor(executor),
                                                  node.flush(), node.log_stop()))


if __name__ == "__main__":
    raise SystemExit(main())
