"""Configuration of the simulator node, declared once (pure: no rclpy at import).

The ROS parameters of node ``simulator`` are the fields of :class:`SimulatorNodeConfig`:
the robot (``robot.*``), the simulator core's :class:`snake_sim.core.SimConfig` flattened
(``dt_s``, ``control_period_s``, ``initial.*``; the posture alternatives ``theta_rad`` and
``serpenoid_*`` are not parameters) and the node's own settings.
"""

from __future__ import annotations

import dataclasses

from snake_model import SnakeParams
from snake_model import schema as sc
from snake_node_kit.node_fields import (
    diagnostics_period_field,
    executor_field,
    marker_period_field,
    stream_period_field,
)

from .core import SimConfig, SimConfigError
from .loop import DEFAULTS, LOOP_MODES, LoopSettings

__all__ = ["MODES", "SimulatorNodeConfig"]

#: Stepping modes of the simulator node.
MODES = LOOP_MODES


@sc.config(key="simulator", error=SimConfigError, title="simulator parameter")
@dataclasses.dataclass(frozen=True)
class SimulatorNodeConfig:
    """Parameters of the simulator node (see :mod:`snake_sim.node` for the modes)."""

    robot: SnakeParams = sc.section(SnakeParams, description="the robot")
    sim: SimConfig = sc.section(SimConfig, ros_prefix="", description="the simulator core")
    mode: str = sc.field(DEFAULTS.mode, choices=MODES, description="stepping mode")
    real_time_factor: float = sc.field(DEFAULTS.real_time_factor, unit="-", low=0.0,
                                       low_open=True, high=1000.0,
                                       description="free_running: sim time per wall time")
    command_timeout_s: float = sc.field(
        DEFAULTS.command_timeout_s, unit="s", low=0.0, low_open=True, high=3600.0,
        description="free_running: a command older than this (sim time) gives zero torque")
    lockstep_timeout_s: float = sc.field(
        DEFAULTS.lockstep_timeout_s, unit="s", low=0.0, low_open=True, high=3600.0,
        description="lockstep: wall time to wait for the answer to a state before stepping "
                    "with zero torque")
    republish_period_s: float = sc.field(
        0.5, unit="s", low=0.0, low_open=True, high=60.0,
        description="lockstep: re-publish a state not answered yet this often (wall): before "
                    "the first command, and while waiting for an answer that may have been "
                    "lost")
    marker_period_s: float = marker_period_field()
    clock_period_s: float = stream_period_field(
        "/clock", " (the time of use_sim_time nodes advances in these steps)")
    side_forces_period_s: float = stream_period_field("side_forces")
    publish_period_s: float = sc.field(
        0.01, unit="s", low=0.0, high=3600.0,
        description="real-time mode (snake-realtime) only: publish joint_states, head_pose, "
                    "head_twist, joint_commands, manipulability and alpha_m every this much "
                    "sim time (0 = every period; the bag holds every period regardless); the "
                    "separate simulator publishes every state")
    trail_length: int = sc.field(300, unit="-", low=0, high=100000,
                                 description="head trail points kept for the markers, one per "
                                             "marker_period_s of sim time")
    diagnostics_period_s: float = diagnostics_period_field()
    max_lag_s: float = sc.field(
        DEFAULTS.max_lag_s, unit="s", low=0.0, high=10.0,
        description="free_running: most lag behind wall time that is caught up by stepping "
                    "several periods at once; a larger lag is dropped and counted")
    latency_window: int = sc.field(
        2000, unit="-", low=10, high=1000000,
        description="state-to-command latencies kept for the statistics on /diagnostics")
    recorder_window_states: int = sc.field(
        0, unit="-", low=0, high=100000,
        description="lockstep: step at most this many states past the newest one the "
                    "recorder reports written (record_progress), so a lockstep bag holds "
                    "every state at any load (keep it below the recorder's history depth, "
                    "1000); after lockstep_timeout_s without progress it steps on, warning; "
                    "0 = do not wait for a recorder (snake-bringup sets 100 when recording)")
    monitor_window_states: int = sc.field(
        0, unit="-", low=0, high=8,
        description="lockstep: step at most this many states past the newest one the "
                    "manipulability monitor has answered (the stamps of its alpha_m), so "
                    "its outputs hold every state at any load (keep it below its state "
                    "history depth, 10); after lockstep_timeout_s without progress it steps "
                    "on, warning; 0 = do not wait for a monitor (snake-bringup sets 5)")
    start_joint_states_subscribers: int = sc.field(
        1, unit="-", low=0, high=1000,
        description="hold t = 0 (publish no state, step nothing) until this many subscribers "
                    "of each of joint_states, head_pose and head_twist are matched "
                    "(controller, manipulability, recorder)")
    start_joint_commands_publishers: int = sc.field(
        1, unit="-", low=0, high=1000,
        description="hold t = 0 until this many publishers of joint_commands are matched "
                    "(the controller)")
    stop_at_s: float = sc.field(
        0.0, unit="s", low=0.0, high=1e9,
        description="stop stepping after the state at the last period at or before this sim "
                    "time (states t = 0 .. stop_at_s inclusive: 3001 states for 30 s at "
                    "100 Hz; /clock reaches it); the node keeps running until stopped; "
                    "0 = step until stopped (snake-bringup --duration sets it)")
    start_timeout_s: float = sc.field(
        30.0, unit="s", low=0.0, high=86400.0,
        description="start anyway, with a warning, after waiting this long (wall) for the "
                    "peers; 0 = wait indefinitely")
    executor: str = executor_field()

    def __post_init__(self) -> None:
        sc.check_fields(self)

    def loop_settings(self) -> LoopSettings:
        """The stepping settings of these parameters (:class:`snake_sim.loop.LoopSettings`)."""
        return LoopSettings(**{f.name: getattr(self, f.name)
                               for f in dataclasses.fields(LoopSettings)})
