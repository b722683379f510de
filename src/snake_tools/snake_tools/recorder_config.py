"""Configuration of the recorder node (``snake-record``), declared once (no rclpy at import).

The ROS parameters of node ``recorder`` are the fields of :class:`RecorderNodeConfig`
(:mod:`snake_node_kit.params` declares them); ``config/snake.yaml`` is generated from it.
"""

from __future__ import annotations

import dataclasses

from snake_bag import DEFAULT_COMPRESSION, DEFAULT_FLUSH_PERIOD_S
from snake_model import SnakeParams
from snake_model import schema as sc

__all__ = ["COMPRESSIONS", "RecorderError", "RecorderNodeConfig", "suite_topic_names"]

#: Chunk compressions of the bag writer.
COMPRESSIONS = ("zstd", "lz4", "none")


class RecorderError(ValueError):
    """The recorder cannot start as configured; the message names the setting."""


def suite_topic_names() -> tuple[str, ...]:
    """Every topic of :data:`snake_msgs_py.conventions.SUITE_TOPICS` (imported when called)."""
    from snake_msgs_py.conventions import SUITE_TOPICS

    return tuple(SUITE_TOPICS)


@sc.config(key="recorder", error=RecorderError, title="recorder parameter")
@dataclasses.dataclass(frozen=True)
class RecorderNodeConfig:
    """Parameters of the recorder node.

    The ``robot.*`` parameters (shared by every node through ``/**``) are declared too and
    stored in the bag's ``custom_data`` (``robot.m: "0.68"``, ...), so that a report made
    from the bag alone knows the robot. ``output`` names one run's bag and belongs on the
    command line (``--output DIR`` or ``-p output:=DIR``): rcl gives a node-specific value
    of a ``--params-file`` precedence over ``-p``, so a shared file does not set it.
    """

    robot: SnakeParams = sc.section(SnakeParams, description="the robot (stored in the bag)")
    output: str = sc.field("", description="bag folder to create; '' = "
                           "runs/bag-<YYYYmmdd-HHMMSS> (relative to the working directory); "
                           "must not exist or be empty")
    topics: tuple[str, ...] = sc.field(
        kind="strs", min_length=1, default_factory=suite_topic_names,
        description="topics to record (resolved against the node's namespace and remaps); "
                    "default: every suite topic")
    compression: str = sc.field(DEFAULT_COMPRESSION, choices=COMPRESSIONS,
                                description="MCAP chunk compression")
    flush_period_s: float = sc.field(
        DEFAULT_FLUSH_PERIOD_S, unit="s", low=0.0, high=60.0,
        description="close the open chunk and hand it to the OS this often (wall); a "
                    "SIGKILL loses at most about this much; 0 = only on close")
    split_size_mb: float = sc.field(
        0.0, unit="MiB", low=0.0, high=1.0e6,
        description="start a new file NAME_<k>.mcap before it would exceed this size; "
                    "0 = no split by size")
    split_duration_s: float = sc.field(
        0.0, unit="s", low=0.0, high=1.0e7,
        description="start a new file when its messages span more than this (log time); "
                    "0 = no split by duration")
    discovery_period_s: float = sc.field(
        0.5, unit="s", low=0.0, low_open=True, high=60.0,
        description="look for publishers of wanted topics this often (wall)")
    executor: str = sc.field(
        "single_threaded", choices=("single_threaded", "events"),
        description="executor spinning the recorder: single_threaded stores the DDS source "
                    "timestamp as publish_time; events (rclpy.experimental.EventsExecutor, "
                    "several times the message rate) cannot pass message info in this rclpy, "
                    "so publish_time is the wall time of reception")

    def __post_init__(self) -> None:
        sc.check_fields(self)
