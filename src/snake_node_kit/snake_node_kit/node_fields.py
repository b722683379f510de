"""Parameters the nodes of the suite share: the executor, the diagnostics, marker and stream
periods.

Field declarations (:func:`snake_model.schema.field`) for the node configuration classes;
pure Python, no rclpy.
"""

from __future__ import annotations

from typing import Any

from snake_model import schema as sc

__all__ = ["DEFAULT_EXECUTOR", "EXECUTORS", "diagnostics_period_field", "executor_field",
           "marker_period_field", "stream_period_field"]

#: Executor kinds of the ``executor`` parameter.
EXECUTORS = ("events", "single_threaded")
#: Measured default (docs/ros.md, bench/bench_ros.py).
DEFAULT_EXECUTOR = "events"


def executor_field() -> Any:
    """The ``executor`` parameter: which rclpy executor spins the node."""
    return sc.field(DEFAULT_EXECUTOR, choices=EXECUTORS,
                    description="executor spinning the node: events = "
                                "rclpy.experimental.EventsExecutor (lower latency), "
                                "single_threaded = rclpy.executors.SingleThreadedExecutor")


def diagnostics_period_field() -> Any:
    """The ``diagnostics_period_s`` parameter (wall time)."""
    return sc.field(1.0, unit="s", low=0.0, low_open=True, high=3600.0, read_only=False,
                    description="diagnostics every this much wall time")


def marker_period_field() -> Any:
    """The ``marker_period_s`` parameter (sim time; 0 = no markers)."""
    return sc.field(0.1, unit="s", low=0.0, high=3600.0, read_only=False,
                    description="markers every this much sim time; 0 = none")


def stream_period_field(what: str, note: str = "") -> Any:
    """A per-state stream decimated by sim time (``clock_period_s``, ``side_forces_period_s``,
    ``detail_period_s``): default 0.01 s, with every state at the default 100 Hz control."""
    return sc.field(0.01, unit="s", low=0.0, high=3600.0, read_only=False,
                    description=f"publish {what} with the first state at or after every this "
                                f"much sim time{note}; 0 = with every state")
