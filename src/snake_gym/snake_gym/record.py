"""An episode of the env into a rosbag2 MCAP bag that ``snake-report`` reads (no rclpy).

The env hands the loop's period record of every step to its ``on_period`` hook
(:class:`snake_sim.period.PeriodRecord`: state k, the torque held over [t_k, t_k+1)); an
:class:`EpisodeBag` takes them there and writes them as the real-time mode's edge writes the
records of its loop (``snake-realtime --record``): the messages are the loop's streams
(:class:`snake_sim.streams.PeriodMessages`, the bytes the simulator node publishes), written
through the suite's bag consumer (:class:`snake_tools.bag_sink.BagSink`: topic registration,
the ``/tf`` of every head pose, the metadata) into a :class:`snake_bag.BagWriter`. Per period,
in the order the separate nodes publish them: ``joint_states``, ``head_pose`` (and its
``/tf``), ``head_twist``, ``side_forces`` (and ``wheel_slip`` in the coulomb mode),
``/clock``, then ``joint_commands`` stamped with the state it answers. The state after the
last step is written too (it has no command). Log time = the stamp (sim time, k T_c);
publish time = the wall time of the write (strictly increasing, the publish order kept).

The bag's ``custom_data``: what every bag of the suite starts with (``recorded_by``,
``use_sim_time``, the robot's ``robot.*``), the simulator's settings of the episode as the
simulator node's parameters (``simulator:dt_s``, ``simulator:contact.model``, ...: what a
lockstep replay must run with, :func:`snake_gym.replay.simulator_arguments`), and the episode
(``episode.contact_model``, ``episode.mu``, ``episode.heading_rad``, ``episode.seed``,
``episode.steps``, ``episode.end``).

One episode per bag: the simulator starts again at t = 0 at each reset, and a bag's stamps
must not go back. :func:`record_episode` runs and records one episode.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snake_bag import DEFAULT_QOS_PROFILE, BagWriter
from snake_model import SnakeParams
from snake_model import schema as sc
from snake_msgs_py import names as nm
from snake_sim.core import InitialCondition, SimConfig, SimReport
from snake_sim.period import PeriodRecord
from snake_sim.streams import PeriodMessages
from snake_tools.bag_sink import BagSink, suite_metadata

from .env import WheeledSnakeEnv

__all__ = ["EpisodeBag", "RecordedEpisode", "record_episode", "simulator_values"]

#: The QoS the suite's stream publishers offer (reliable, volatile, keep last 1000), in the
#: bag's form (snake_msgs_py.conventions.QOS_STREAM_PUBLISHER without rclpy).
STREAM_QOS: dict[str, Any] = dict(DEFAULT_QOS_PROFILE, history="keep_last", depth=1000)
#: The QoS of the state topics' readers and of /tf (conventions.QOS_STATE).
STATE_QOS: dict[str, Any] = dict(DEFAULT_QOS_PROFILE, history="keep_last", depth=10)
#: The streams an episode's bag holds (the keys of snake_sim.streams).
STREAMS = ("joint_states", "head_pose", "head_twist", "side_forces", "wheel_slip", "clock",
           "joint_commands")


def simulator_values(params: SnakeParams, sim: SimConfig) -> dict[str, Any]:
    """The simulator node's parameters that give ``params`` and ``sim``: ``robot.*`` and the
    ``sim`` fields by their flat names (``dt_s``, ``initial.head_xy_m``, ``contact.mu``, ...;
    a None field, e.g. the default posture's ``initial.phi_rad``, is left out: the node's
    default is the same). A serpenoid start other than the default is given as its joint
    angles ``initial.phi_rad`` (the node builds the same link angles from them).

    Raises:
        ValueError: ``sim.initial.theta_rad`` is set (the node has no such parameter, and link
            angles rebuilt from joint angles and a heading differ in the last bits).
    """
    init = sim.initial
    if init.theta_rad is not None:
        raise ValueError("the simulator node takes no initial.theta_rad (a start given by link "
                         f"angles {init.theta_rad!r}); give phi_rad and heading_rad instead")
    if init.phi_rad is None and init != dataclasses.replace(InitialCondition(),
                                                            heading_rad=init.heading_rad,
                                                            head_xy_m=init.head_xy_m,
                                                            head_velocity_mps=init.head_velocity_mps):
        sim = dataclasses.replace(sim, initial=dataclasses.replace(
            init, phi_rad=tuple(float(v) for v in init.joint_angles(params.n_links))))
    out: dict[str, Any] = {}
    for prefix, obj in (("robot.", params), ("", sim)):
        for f in sc.flat_fields(type(obj)):
            value = obj
            for part in f.path:
                value = getattr(value, part)
            if value is not None:
                out[prefix + f.name] = list(value) if isinstance(value, tuple) else value
    return out


class EpisodeBag:
    """The bag of one episode of ``env`` (module docstring): set as ``env.on_period`` by
    :meth:`attach` before the reset, then :meth:`close` after the last step.

    Args:
        env: the (unwrapped) env whose periods are written.
        folder: the bag's folder (created; must not exist).
        recorded_by: the ``recorded_by`` value of the metadata.
    """

    def __init__(self, env: WheeledSnakeEnv, folder: str | Path, *,
                 recorded_by: str = "snake_gym.record") -> None:
        if not isinstance(env, WheeledSnakeEnv):
            raise TypeError(f"env must be a WheeledSnakeEnv (env.unwrapped), got {env!r}")
        self.env = env
        n = env.config.n_links
        frames = nm.frames(nm.ROOT_NAMESPACE)
        self.messages = PeriodMessages(n, frames)
        self.topics = {key: nm.robot_topic(nm.ROOT_NAMESPACE, getattr(nm, f"TOPIC_{key.upper()}"))
                       for key in STREAMS}
        writer = BagWriter(folder, custom_data={
            **suite_metadata(recorded_by, use_sim_time=True,
                             robot_values={f"robot.{k}": v for k, v in
                                           _flat(env.config.robot).items()}),
            "recording": "every period of one env episode, from the env's period records"})
        self.sink = BagSink(writer, head_pose_topic=self.topics["head_pose"], tf_qos=STATE_QOS,
                            frames=frames)
        self._wall_ns = 0
        self.periods = 0
        self._coulomb = False

    @property
    def path(self) -> Path:
        return self.sink.writer.path

    def attach(self) -> None:
        """Take the env's period records from its next reset on."""
        self.env.on_period = self.write_period

    def started(self) -> None:
        """The episode has been reset: declare the topics and the simulator's settings."""
        env = self.env
        self._coulomb = env.episode.contact_model == "coulomb"
        for key in STREAMS:
            if key == "wheel_slip" and not self._coulomb:
                continue
            topic = self.topics[key]
            self.sink.add_topic(topic, _type_of(topic), STREAM_QOS)
        try:
            values = simulator_values(env.config.robot, env.sim.config)
        except ValueError as exc:  # recorded all the same; a replay is refused, saying why
            self.sink.update_metadata({"replay_problem": str(exc)})
            return
        self.sink.update_metadata({f"simulator:{k}": repr(v) for k, v in values.items()
                                   if not k.startswith("robot.")})

    def _wall(self) -> int:
        self._wall_ns = max(time.time_ns(), self._wall_ns + 8)
        return self._wall_ns

    def _state_items(self, stamp: int, s, wall: int) -> list[tuple[str, bytes, int, int]]:
        m, t = self.messages, self.topics
        items = [(t["joint_states"], m.joint_states(stamp, s), stamp, wall),
                 (t["head_pose"], m.head_pose(stamp, s), stamp, wall),
                 (t["head_twist"], m.head_twist(stamp, s), stamp, wall),
                 (t["side_forces"], m.side_forces(s), stamp, wall + 1)]
        if self._coulomb:
            items.append((t["wheel_slip"], m.wheel_slip(s), stamp, wall + 1))
        items.append((t["clock"], m.clock(stamp), stamp, wall))
        return items

    def write_period(self, rec: PeriodRecord) -> None:
        """Period k: state k and the command held over it (the env's ``on_period``)."""
        if self.periods == 0:
            self.started()
        stamp, wall = rec.stamp_ns, self._wall()
        items = self._state_items(stamp, rec, wall)
        items.append((self.topics["joint_commands"], self.messages.joint_commands(rec), stamp,
                      wall + 4))
        self.sink.write_many(items, tf=self.messages.tf(stamp, rec))
        self.periods += 1

    def write_last_state(self, report: SimReport) -> None:
        """The state after the last period (no command answers it)."""
        if self.periods == 0:
            self.started()
        stamp = self.periods * self.env.period_ns
        self.sink.write_many(self._state_items(stamp, report, self._wall()),
                             tf=self.messages.tf(stamp, report))

    def close(self, extra: Mapping[str, str] | None = None) -> Path:
        """Write the metadata (``extra`` too) and close the bag; detach from the env."""
        if self.env.on_period == self.write_period:
            self.env.on_period = None
        if not self.sink.closed:
            self.sink.update_metadata({"periods_stepped": str(self.periods), **(extra or {})})
            self.sink.close()
        return self.path


def _flat(obj) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in sc.flat_fields(type(obj))}


def _type_of(topic: str) -> str:
    base = topic if topic == nm.TOPIC_CLOCK else topic.rsplit("/", 1)[-1]
    return nm.TOPIC_TYPES[base]


@dataclass(frozen=True)
class RecordedEpisode:
    """What :func:`record_episode` ran and wrote.

    Attributes:
        bag: the bag's folder.
        observations: (T+1, obs) from the reset's to the last step's.
        rewards: (T,) [m].
        torque_Nm: (T, n-1) the torques held (the clipped actions) [N m].
        theta: (T+1, n) link angles of the states [rad]; r: (T+1, 2) head positions [m];
            phi: (T+1, n-1) joint angles [rad] (as joint_states carries them).
        terminated, truncated: how the episode ended; end: the divergence reason,
            "truncated", or "" (the actions ran out).
        sim: the simulator's settings of the episode; infos: the step infos.
    """

    bag: Path
    observations: np.ndarray
    rewards: np.ndarray
    torque_Nm: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    r: np.ndarray
    terminated: bool
    truncated: bool
    end: str
    sim: SimConfig
    infos: list[dict[str, Any]]


def record_episode(env, policy, folder: str | Path, *, seed: int | None = None,
                   options: dict[str, Any] | None = None,
                   max_steps: int | None = None) -> RecordedEpisode:
    """Reset ``env`` (seeded), step it with ``policy`` until the episode ends, and record
    every period into a bag at ``folder`` (:class:`EpisodeBag`).

    ``policy``: an array of actions (T, n-1) (the episode stops after them, if it has not
    ended before), or a callable ``policy(observation) -> action``. ``max_steps``: at most
    this many steps (default: the env's episode).
    """
    raw = env.unwrapped
    bag = EpisodeBag(raw, folder)
    bag.attach()
    try:
        obs, _ = raw.reset(seed=seed, options=options)
        actions = None if callable(policy) else np.asarray(policy, dtype=np.float64)
        limit = raw.config.max_episode_steps if max_steps is None else int(max_steps)
        if actions is not None:
            limit = min(limit, len(actions))
        seen, rewards, torques, infos = [obs], [], [], []
        states = [raw.report]
        term = trunc = False
        for k in range(limit):
            obs, rew, term, trunc, info = raw.step(policy(obs) if actions is None
                                                   else actions[k])
            seen.append(obs)
            rewards.append(rew)
            torques.append(raw.last_torque_Nm)
            infos.append(info)
            states.append(raw.report)
            if term or trunc:
                break
        end = infos[-1]["divergence"] or ("truncated" if trunc else "") if infos else ""
        bag.write_last_state(raw.report)
        ep = raw.episode
        path = bag.close({"episode.contact_model": ep.contact_model, "episode.mu": repr(ep.mu),
                          "episode.heading_rad": repr(ep.heading_rad),
                          "episode.seed": repr(seed), "episode.steps": str(len(rewards)),
                          "episode.end": end})
    finally:
        bag.close()
    n = raw.config.n_links
    return RecordedEpisode(
        bag=path, observations=np.array(seen), rewards=np.array(rewards),
        torque_Nm=np.array(torques).reshape(-1, n - 1),
        theta=np.array([s.theta for s in states]), phi=np.array([s.phi for s in states]),
        r=np.array([s.r for s in states]), terminated=bool(term), truncated=bool(trunc),
        end=end, sim=raw.sim.config, infos=infos)
