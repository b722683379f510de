"""``snake-torque-player``: answer a lockstep simulator with a bag's commands, state by state.

    snake-torque-player BAG [--namespace NS] [--idle-timeout S] [--ros-args ...]

Plays the controller's part for a lockstep simulator node (``mode: lockstep``): for every
``joint_states`` message whose header stamp t_k has a ``joint_commands`` message stamped t_k in
the bag, it publishes that command's stored CDR bytes (raw, so the simulator gets exactly the
recorded float64 torques) on ``joint_commands``. The simulator steps period k with it and
publishes state k+1, which the player answers in turn; a re-published state is answered again
(the simulator ignores a duplicate). So the bag's torque sequence is held over the same
periods as when it was recorded, whatever the load: a bag of an env episode
(``snake_gym.record``) or of a lockstep run replays through the ROS suite into the same states
(``snake_gym.replay``).

The player subscribes the three state topics (``joint_states``, ``head_pose``, ``head_twist``),
as a controller does, so the simulator's start condition counts it. It exits 0 once it has
seen a state stamped after the last command (every command answered), 1 when no new state has
come for ``--idle-timeout`` seconds (wall) before that, 2 for a bag without commands; SIGINT or
SIGTERM stop it (exit 0 when every command was answered, else 1).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from snake_bag import BagError, read_bag
from snake_msgs_py import cdr_decode as cd
from snake_msgs_py import names as nm
from snake_msgs_py.fields import MessageError

__all__ = ["PROG", "load_commands", "main"]

PROG = "snake-torque-player"


def load_commands(bag: str | Path, namespace: str = nm.ROOT_NAMESPACE) -> dict[int, bytes]:
    """The bag's ``joint_commands`` (of the robot in ``namespace``) by header stamp [ns]: the
    stored CDR bytes of the first command of each stamp.

    Raises:
        BagError: no such bag, or no such topic in it (named).
    """
    topic = nm.robot_topic(namespace, nm.TOPIC_JOINT_COMMANDS)
    commands: dict[int, bytes] = {}
    for msg in read_bag(bag, topics=[topic]):
        try:
            stamp, _ = cd.decode_header(msg.data)
        except MessageError as exc:
            raise BagError(f"{bag}: a {topic} message is unreadable: {exc}") from None
        commands.setdefault(stamp, bytes(msg.data))
    if not commands:
        raise BagError(f"{bag}: no {topic} messages to play")
    return commands


class TorquePlayer:
    """The answering node's part: ``on_state`` publishes the command of the state's stamp."""

    def __init__(self, node, commands: dict[int, bytes]) -> None:
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from sensor_msgs.msg import JointState

        from snake_msgs_py import conventions as cv

        self.node = node
        self.commands = commands
        self.last_stamp_ns = max(commands)
        self.answered: set[int] = set()
        self.latest_ns = -1
        self.latest_wall_s = time.monotonic()
        self.publisher = node.create_publisher(JointState, cv.TOPIC_JOINT_COMMANDS,
                                               cv.QOS_COMMAND)
        self._subs = [node.create_subscription(JointState, cv.TOPIC_JOINT_STATES, self.on_state,
                                               cv.QOS_STATE),
                      node.create_subscription(PoseStamped, cv.TOPIC_HEAD_POSE, _ignore,
                                               cv.QOS_STATE),
                      node.create_subscription(TwistStamped, cv.TOPIC_HEAD_TWIST, _ignore,
                                               cv.QOS_STATE)]

    @property
    def done(self) -> bool:
        """A state after the last command has come: every command was answered."""
        return self.latest_ns > self.last_stamp_ns

    def on_state(self, msg) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp > self.latest_ns:
            self.latest_ns = stamp
            self.latest_wall_s = time.monotonic()
        data = self.commands.get(stamp)
        if data is not None:
            self.publisher.publish(data)
            self.answered.add(stamp)


def _ignore(msg) -> None:
    """The other two parts of a state: subscribed so the simulator counts a state reader."""


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[2])
    ap.add_argument("bag", type=Path, help="bag folder (or .mcap file) with joint_commands")
    ap.add_argument("--namespace", default=nm.ROOT_NAMESPACE,
                    help="the robot's namespace in the bag (default: the root)")
    ap.add_argument("--idle-timeout", type=float, default=30.0, metavar="S",
                    help="give up after S seconds (wall) without a new state (default 30)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``snake-torque-player``; returns the exit code."""
    from rclpy.utilities import remove_ros_args

    from snake_node_kit.runner import ros_process

    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    if not args.idle_timeout > 0:
        print(f"{PROG}: error: --idle-timeout must be > 0, got {args.idle_timeout}",
              file=sys.stderr)
        return 2
    try:
        commands = load_commands(args.bag, args.namespace)
    except (BagError, nm.NamespaceError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    with ros_process(argv, repeat_signal_exits=False) as stop:
        node = rclpy.create_node("torque_player")
        executor = SingleThreadedExecutor()
        try:
            player = TorquePlayer(node, commands)
            executor.add_node(node)
            print(f"{PROG}: {len(commands)} commands of {args.bag} to answer", flush=True)
            while not (stop.is_set() or player.done):
                executor.spin_once(timeout_sec=0.05)
                if time.monotonic() - player.latest_wall_s > args.idle_timeout:
                    break
            print(f"{PROG}: answered {len(player.answered)} of {len(commands)} states "
                  f"(latest state stamp {player.latest_ns} ns)", flush=True)
            return 0 if player.done else 1
        finally:
            executor.shutdown()
            node.destroy_node()


if __name__ == "__main__":
    sys.exit(main())
