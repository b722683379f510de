"""Configuration of the Foxglove bridge node (``snake-foxglove``), declared once (no rclpy).

The ROS parameters of node ``foxglove`` are the fields of :class:`FoxgloveNodeConfig`
(:mod:`snake_node_kit.params` declares them); ``config/snake.yaml`` and the table in
``docs/foxglove.md`` are generated from it (``scripts/gen_config.py``).

Forwarding rates (``rate_hz.<topic>``, one per suite topic, ``/clock`` as ``rate_hz.clock``)
are upper bounds in wall time: a message is forwarded when at least ``1 / rate`` seconds
of wall time have passed since the last one forwarded on that topic; 0 forwards every
message. The defaults forward the low-rate topics (goal, diagnostics, markers) in full and
the per-step state topics at most 50 times a second, which is all a viewer draws; the
cost of full rate is measured by ``bench/bench_foxglove.py`` (docs/foxglove.md).
"""

from __future__ import annotations

import dataclasses
import ipaddress

from snake_model import SnakeParams
from snake_model import schema as sc
from snake_node_kit.node_fields import diagnostics_period_field, executor_field

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "FoxgloveConfigError",
    "FoxgloveNodeConfig",
    "OWN_NAMESPACE",
    "ForwardRates",
    "rate_key",
]

#: Loopback: nothing outside this machine can connect unless ``host`` says otherwise.
DEFAULT_HOST = "127.0.0.1"
#: The port Foxglove's "Foxglove WebSocket" connection proposes.
DEFAULT_PORT = 8765
#: The entry of ``namespaces`` that names the bridge node's own namespace.
OWN_NAMESPACE = "."
#: Default bound of the per-step state topics [Hz] (wall).
STATE_RATE_HZ = 50.0


class FoxgloveConfigError(ValueError):
    """The bridge cannot start as configured; the message names the parameter."""


def rate_key(topic: str) -> str:
    """The ``rate_hz`` field of a suite topic: the name without its leading ``/``."""
    return topic.lstrip("/")


def _rate(default: float, what: str):
    return sc.field(default, unit="Hz", low=0.0, high=1.0e6,
                    description=f"forward {what} at most this often (wall); 0 = every message")


@sc.config(key="rate_hz", error=FoxgloveConfigError, title="foxglove rate")
@dataclasses.dataclass(frozen=True)
class ForwardRates:
    """Forwarding bound per suite topic [Hz], by :func:`rate_key` of the topic name."""

    clock: float = _rate(10.0, "/clock")
    joint_states: float = _rate(STATE_RATE_HZ, "joint_states")
    head_pose: float = _rate(STATE_RATE_HZ, "head_pose")
    head_twist: float = _rate(STATE_RATE_HZ, "head_twist")
    side_forces: float = _rate(STATE_RATE_HZ, "side_forces")
    wheel_slip: float = _rate(STATE_RATE_HZ, "wheel_slip")
    markers: float = _rate(0.0, "markers")
    manipulability: float = _rate(STATE_RATE_HZ, "manipulability")
    manipulability_detail: float = _rate(STATE_RATE_HZ, "manipulability_detail")
    alpha_m: float = _rate(STATE_RATE_HZ, "alpha_m")
    goal_path: float = _rate(0.0, "goal_path")
    goal_accepted: float = _rate(0.0, "goal_accepted")
    joint_commands: float = _rate(STATE_RATE_HZ, "joint_commands")
    diagnostics: float = _rate(0.0, "/diagnostics")

    def __post_init__(self) -> None:
        sc.check_fields(self)

    def for_topic(self, topic: str) -> float:
        """The bound [Hz] of a suite topic name (as in :data:`conventions.SUITE_TOPICS`).

        Raises:
            FoxgloveConfigError: the topic has no rate field.
        """
        key = rate_key(topic)
        if key not in {f.name for f in dataclasses.fields(self)}:
            raise FoxgloveConfigError(f"no foxglove rate_hz parameter for topic {topic!r}")
        return float(getattr(self, key))


@sc.config(key="foxglove", error=FoxgloveConfigError, title="foxglove parameter")
@dataclasses.dataclass(frozen=True)
class FoxgloveNodeConfig:
    """Parameters of the Foxglove bridge node.

    The server is unauthenticated: anyone who reaches ``host:port`` sees every topic and can
    send goals. ``host`` is loopback unless set explicitly.
    """

    robot: SnakeParams = sc.section(SnakeParams, description="the robot (drawn in the scene)")
    host: str = sc.field(DEFAULT_HOST, description="address the WebSocket server binds "
                         "(an IP address; the server is unauthenticated, so anything but "
                         "loopback exposes the suite to the network)")
    port: int = sc.field(DEFAULT_PORT, unit="-", low=0, high=65535,
                         description="TCP port of the WebSocket server; 0 = any free port "
                                     "(the log line 'listening on ws://...' names it)")
    namespaces: tuple[str, ...] = sc.field(
        kind="strs", min_length=1, default_factory=lambda: (OWN_NAMESPACE,),
        description="the robots shown: the namespace of each robot's topics, resolved "
                    "against the node's namespace like a topic name ('.' = the node's own, "
                    "snake1 = <node namespace>/snake1, /snake2 as it is); several draw "
                    "several robots in one scene (snake-foxglove --namespace NS, repeated)")
    rate_hz: ForwardRates = sc.section(ForwardRates, description="forwarding bounds")
    scene_period_s: float = sc.field(0.1, unit="s", low=0.0, low_open=True, high=60.0,
                                     description="publish the 3D scene this often (wall), "
                                                 "when a new state arrived")
    trail_period_s: float = sc.field(0.05, unit="s", low=0.0, high=60.0,
                                     description="add a head position to the trail every "
                                                 "this much sim time (0 = every head_pose)")
    trail_points: int = sc.field(2000, unit="-", low=2, high=1_000_000,
                                 description="head positions kept in the trail")
    force_scale_m_per_N: float = sc.field(0.0, unit="m/N", low=0.0,
                                          description="drawn length of a side-force arrow "
                                                      "per newton; 0 = from the run's own "
                                                      "forces (the median over the last 100 "
                                                      "scenes of each scene's largest |f_i| "
                                                      "is drawn 0.4-1 force_arrow_m long; "
                                                      "the scene shows the scale)")
    force_arrow_m: float = sc.field(1.0, unit="m", low=0.0, low_open=True, high=100.0,
                                    description="with force_scale_m_per_N = 0: drawn length "
                                                "of a typical largest side force (the scale "
                                                "is rounded to 1, 2 or 5 times a power of "
                                                "ten newtons per metre)")
    force_warn_fraction: float = sc.field(0.8, unit="-", low=0.0, low_open=True, high=1.0,
                                          description="a side-force arrow turns red when "
                                                      "|f_i| exceeds this fraction of f_max")
    alpha_m_scale_m_per_mps2: float = sc.field(0.5, unit="m/(m/s^2)", low=0.0, low_open=True,
                                               description="drawn length of the alpha_m "
                                                           "arrow per m/s^2")
    goal_ray_m: float = sc.field(50.0, unit="m", low=0.0, high=1.0e6,
                                 description="the goal's first and last segments are drawn "
                                             "extended by this much (the controller follows "
                                             "them as rays)")
    diagnostics_period_s: float = diagnostics_period_field()
    executor: str = executor_field()

    def __post_init__(self) -> None:
        sc.check_fields(self)
        try:
            ipaddress.ip_address(self.host)
        except ValueError:
            raise FoxgloveConfigError(
                f"foxglove.host must be an IP address (e.g. {DEFAULT_HOST}), got {self.host!r}"
            ) from None
