"""An env episode replayed through the ROS lockstep suite: the same physics (no rclpy here).

The suite's simulator node in ``mode: lockstep`` steps period k only when a ``joint_commands``
message stamped with state k's stamp has come, and holds that torque over the period with the
same :meth:`snake_sim.core.Simulator.step` as the env (:mod:`snake_gym.env`). So an episode's
torques, sent as the answers to the states, give the same states, to the bit: the joint
angles, rates and head position travel as float64 in CDR, unchanged.

The steps:

1. record the episode (:func:`snake_gym.record.record_episode`): its bag holds every
   command stamped with the state it answers, and the simulator's settings of the episode
   (the contact model and mu drawn, the periods, the robot) as the node's parameters;
2. start the simulator node with them (:func:`simulator_arguments`: ``-p`` pairs, lockstep,
   ``stop_at_s`` at the episode's last state) and ``snake-torque-player BAG``
   (:mod:`snake_tools.torque_player`), which answers every state with the bag's command of its
   stamp;
3. compare what the simulator published (a bag recorded with ``snake-record``, or any
   subscriber) with the episode (:func:`bag_states` reads the states of either bag).

::

    simulator --ros-args $(python -c "from snake_gym.replay import simulator_arguments; \\
        print(' '.join(simulator_arguments('runs/episode')))")
    snake-torque-player runs/episode

test/test_gym_replay.py runs exactly this with the real executables.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import NamedTuple

import numpy as np

from snake_bag import BagError, bag_info, read_bag
from snake_msgs_py import cdr_decode as cd
from snake_msgs_py import names as nm

__all__ = ["BagStates", "bag_states", "simulator_arguments", "simulator_parameters"]

#: The ``custom_data`` prefix of the simulator's parameters in an episode's bag.
SIMULATOR_PREFIX = "simulator:"


def simulator_parameters(bag: str | Path) -> dict[str, object]:
    """The simulator node's parameters an episode's bag was recorded with (``robot.*`` and
    the ``simulator:*`` values of its ``custom_data``), values parsed.

    Raises:
        BagError: no such bag, or a bag without them (not written by snake_gym.record).
    """
    custom = bag_info(bag, stamps=False)["custom_data"]
    values = {k: v for k, v in custom.items() if k.startswith("robot.")}
    values |= {k[len(SIMULATOR_PREFIX):]: v for k, v in custom.items()
               if k.startswith(SIMULATOR_PREFIX)}
    if not any(k.startswith(SIMULATOR_PREFIX) for k in custom):
        why = custom.get("replay_problem")
        raise BagError(f"{bag}: " + (f"the episode cannot be replayed by the simulator node: "
                                     f"{why}" if why else
                                     "no simulator parameters in its custom_data (a bag of "
                                     "snake_gym.record has simulator:dt_s, "
                                     "simulator:contact.model, ...)"))
    return {k: ast.literal_eval(v) for k, v in values.items()}


def _ros_value(value: object) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        return "[" + ",".join(repr(float(v)) for v in value) + "]"  # no space: one shell word
    return repr(value)


def simulator_arguments(bag: str | Path) -> list[str]:
    """``-p name:=value`` arguments (after ``--ros-args``) that make the simulator node run
    the episode of ``bag``: its parameters (:func:`simulator_parameters`), ``mode:=lockstep``
    and ``stop_at_s`` at the stamp of the bag's last state (floats as ``repr``: they
    round-trip)."""
    values = simulator_parameters(bag)
    last_ns = max(cd.decode_header(m.data)[0] for m in read_bag(
        bag, topics=[nm.robot_topic(nm.ROOT_NAMESPACE, nm.TOPIC_JOINT_STATES)]))
    values |= {"mode": "lockstep", "stop_at_s": last_ns * 1e-9}
    out: list[str] = []
    for name, value in values.items():
        out += ["-p", f"{name}:={_ros_value(value)}"]
    return out


class BagStates(NamedTuple):
    """The states of a bag, by stamp (those with a ``joint_states`` and a ``head_pose``).

    Attributes:
        stamp_ns: (K,) int64, increasing.
        phi: (K, n-1) joint angles [rad]; phi_dot: (K, n-1) joint rates [rad/s];
        effort_Nm: (K, n-1) the torque that led to the state [N m];
        xy: (K, 2) head position [m]; yaw_rad: (K,) head link angle from the quaternion
            [rad] (2 atan2(q_z, q_w): equal to theta_1 to rounding, not to the bit).
    """

    stamp_ns: np.ndarray
    phi: np.ndarray
    phi_dot: np.ndarray
    effort_Nm: np.ndarray
    xy: np.ndarray
    yaw_rad: np.ndarray


def bag_states(bag: str | Path, namespace: str = nm.ROOT_NAMESPACE) -> BagStates:
    """The states of ``bag`` (module docstring): the first ``joint_states`` and ``head_pose``
    of each stamp (a lockstep simulator re-publishes a state it waits on).

    Raises:
        BagError: no such bag, or no complete state in it.
    """
    js_topic = nm.robot_topic(namespace, nm.TOPIC_JOINT_STATES)
    pose_topic = nm.robot_topic(namespace, nm.TOPIC_HEAD_POSE)
    joints: dict[int, cd.JointStateData] = {}
    poses: dict[int, cd.PoseData] = {}
    for msg in read_bag(bag, topics=[js_topic, pose_topic]):
        if msg.topic == js_topic:
            js = cd.decode_joint_state(msg.data, names=False)
            joints.setdefault(js.stamp_ns, js)
        else:
            pose = cd.decode_pose(msg.data)
            poses.setdefault(pose.stamp_ns, pose)
    stamps = sorted(set(joints) & set(poses))
    if not stamps:
        raise BagError(f"{bag}: no state with both {js_topic} and {pose_topic}")
    return BagStates(
        stamp_ns=np.array(stamps, dtype=np.int64),
        phi=np.array([joints[s].position for s in stamps]),
        phi_dot=np.array([joints[s].velocity for s in stamps]),
        effort_Nm=np.array([joints[s].effort for s in stamps]),
        xy=np.array([poses[s].position[:2] for s in stamps]),
        yaw_rad=np.array([2.0 * np.arctan2(poses[s].orientation[2], poses[s].orientation[3])
                          for s in stamps]))
