"""One physics: an env episode in a bag that snake-report reads, and replayed through ROS.

* ``snake_gym.record.record_episode`` writes every period of an episode; the bag holds the
  env's states bit for bit, every command stamped with its state, and ``snake-report`` (the
  installed command) reads it: all states, one row per command, the robot from the bag, no
  problem (its check of the recorded side forces against eq. 16 holds to round-off).
* The episode's torques (coulomb mode, mu drawn, wheels sliding), played by
  ``snake-torque-player`` to the lockstep simulator node (both real executables, started with
  ``snake_gym.replay.simulator_arguments``), give the env's states: joint angles, rates,
  efforts and head position bit-equal (float64 in CDR), the head yaw as the same quaternion.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_gym.env import WheeledSnakeEnv
from snake_gym.record import record_episode
from snake_gym.replay import bag_states, simulator_arguments, simulator_parameters

PERIOD_NS = 10_000_000


def _gait(n_steps: int, rng, n: int = 10) -> np.ndarray:
    """A travelling wave of joint torques with a little noise [N m]."""
    t = np.arange(n_steps)[:, None] * 0.01
    j = np.arange(n - 1)[None, :]
    return 0.3 * np.sin(2 * math.pi * (t - j / (n - 1))) + rng.normal(0, 0.02, (n_steps, n - 1))


def _check_bag_holds_the_episode(ep) -> None:
    states = bag_states(ep.bag)
    steps = len(ep.rewards)
    np.testing.assert_array_equal(states.stamp_ns, np.arange(steps + 1) * PERIOD_NS)
    np.testing.assert_array_equal(states.phi, ep.phi)
    np.testing.assert_array_equal(states.xy, ep.r)
    np.testing.assert_array_equal(states.effort_Nm[1:], ep.torque_Nm)
    np.testing.assert_allclose(states.yaw_rad, ep.theta[:, 0], rtol=0, atol=1e-12)


def test_an_episode_bag_is_read_by_snake_report(tmp_path, rng):
    env = WheeledSnakeEnv(mu_range=(0.5, 2.0))
    ep = record_episode(env, _gait(80, rng), tmp_path / "episode", seed=4)
    assert len(ep.rewards) == 80 and not ep.terminated and ep.end == ""
    _check_bag_holds_the_episode(ep)
    params = simulator_parameters(ep.bag)
    assert params["contact.mu"] == env.episode.mu and params["contact.model"] == "exact"
    report = Path(sys.prefix) / "bin" / "snake-report"
    res = subprocess.run([str(report), str(ep.bag), "--out", str(tmp_path / "report"),
                          "--no-figures"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    bag = summary["bag"]
    assert (bag["states"], bag["rows"], summary["n_samples"]) == (81, 80, 80)
    assert bag["tau_source"] == "joint_commands" and bag["gaps"] == [] and not bag["cut_short"]
    assert bag["params_source"] == "bag custom_data" and summary["problems"] == []
    assert bag["side_force_check_max_abs_N"] < 1e-9
    # the last row is the last state with a command: the one before the final state
    assert summary["final_head_xy_m"] == pytest.approx(ep.r[-2].tolist(), abs=1e-15)
    assert summary["max_abs_torque_Nm"] == pytest.approx(np.abs(ep.torque_Nm).max())
    rows = np.genfromtxt(tmp_path / "report" / "timeseries.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(rows["tau_1"], ep.torque_Nm[:, 0])


def test_a_coulomb_episode_bag_holds_the_wheel_slip(tmp_path, rng):
    env = WheeledSnakeEnv(contact_models=("coulomb",), mu_range=(0.3, 0.3))
    ep = record_episode(env, 3.0 * _gait(40, rng), tmp_path / "slip", seed=1)
    _check_bag_holds_the_episode(ep)
    assert sum(info["sliding_steps"] for info in ep.infos) > 0  # the wheels did slide
    from snake_bag import bag_info

    counts = {t["name"]: t["message_count"] for t in bag_info(ep.bag)["topics"]}
    assert counts["/wheel_slip"] == counts["/joint_states"] == len(ep.rewards) + 1
    assert simulator_parameters(ep.bag)["contact.model"] == "coulomb"


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
    import rosproc as rp
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from sensor_msgs.msg import JointState

    from snake_msgs_py import conventions as cv

    rp.require_executables(("snake_sim", "simulator"), ("snake_tools", "snake-torque-player"))
    folder = tmp_path_factory.mktemp("gym_replay")
    # the coulomb mode with a drawn mu, and torques that make wheels slide: the contact model
    # and mu must reach the simulator node too
    env = WheeledSnakeEnv(contact_models=("coulomb",), mu_range=(0.3, 0.5))
    ep = record_episode(env, 3.0 * _gait(120, np.random.default_rng(7)), folder / "episode",
                        seed=0)
    assert sum(info["sliding_steps"] for info in ep.infos) > 0
    suite = rp.Suite(__name__, folder)
    try:
        obs = suite.observer
        js = obs.subscribe(JointState, cv.TOPIC_JOINT_STATES)
        pose = obs.subscribe(PoseStamped, cv.TOPIC_HEAD_POSE)
        obs.subscribe(TwistStamped, cv.TOPIC_HEAD_TWIST)
        # two state readers (this observer and the player) before state 0 goes out
        suite.start("snake_sim", "simulator", "--ros-args", *simulator_arguments(ep.bag),
                    "-p", "start_joint_states_subscribers:=2", "-p", "republish_period_s:=0.2")
        player = suite.start("snake_tools", "snake-torque-player", str(ep.bag))
        assert player.wait(90.0) == 0, player.output()
        last = len(ep.rewards) * PERIOD_NS
        for rec in (js, pose):
            obs.wait_until(lambda r=rec: any(_stamp(m) == last for m in r.snapshot()), 30.0,
                           f"the last state on {rec.topic}")
        yield ep, js.snapshot(), pose.snapshot(), player.output()
    finally:
        rp.close_suite(suite)


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _first_by_stamp(msgs) -> dict[int, object]:
    out: dict[int, object] = {}
    for m in msgs:
        out.setdefault(_stamp(m), m)
    return out


def test_the_episode_replayed_in_lockstep_gives_the_same_states(replayed):
    ep, js_msgs, pose_msgs, output = replayed
    steps = len(ep.rewards)
    assert f"answered {steps} of {steps} states" in output
    js, pose = _first_by_stamp(js_msgs), _first_by_stamp(pose_msgs)
    stamps = np.arange(steps + 1) * PERIOD_NS
    assert set(stamps) <= set(js) and set(stamps) <= set(pose)
    phi = np.array([js[s].position for s in stamps])
    effort = np.array([js[s].effort for s in stamps])
    xy = np.array([(pose[s].pose.position.x, pose[s].pose.position.y) for s in stamps])
    np.testing.assert_array_equal(effort[1:], ep.torque_Nm)  # the torques arrived unchanged
    np.testing.assert_array_equal(phi, ep.phi)
    np.testing.assert_array_equal(xy, ep.r)
    recorded = bag_states(ep.bag)
    np.testing.assert_array_equal(np.array([js[s].velocity for s in stamps]), recorded.phi_dot)
    yaw = np.array([2.0 * math.atan2(pose[s].pose.orientation.z, pose[s].pose.orientation.w)
                    for s in stamps])
    np.testing.assert_array_equal(yaw, recorded.yaw_rad)
    np.testing.assert_allclose(yaw, ep.theta[:, 0], rtol=0, atol=1e-12)
    assert np.linalg.norm(ep.r[-1] - ep.r[0]) > 0.05  # the gait moved the robot


def test_the_player_refuses_a_bag_without_commands(tmp_path):
    pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
    player = Path(sys.prefix) / "bin" / "snake-torque-player"
    missing = tmp_path / "nothing"
    res = subprocess.run([str(player), str(missing)], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2 and res.stderr.startswith("snake-torque-player: error: ")
    assert str(missing) in res.stderr
    res = subprocess.run([str(player), str(missing), "--idle-timeout", "0"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "--idle-timeout must be > 0, got 0.0" in res.stderr


def test_the_simulator_parameters_give_the_episodes_start(tmp_path):
    from snake_gym.record import simulator_values
    from snake_sim.core import InitialCondition

    env = WheeledSnakeEnv(n_links=6, initial=InitialCondition(serpenoid_a_rad=0.4,
                                                              heading_rad=0.2))
    env.reset(seed=0)
    values = simulator_values(env.config.robot, env.sim.config)
    node_start = InitialCondition(phi_rad=tuple(values["initial.phi_rad"]),
                                  heading_rad=values["initial.heading_rad"])
    np.testing.assert_array_equal(node_start.state(6), env.sim.config.initial.state(6))
    assert "initial.phi_rad" not in simulator_values(env.config.robot,
                                                     WheeledSnakeEnv(n_links=6).sim_config(
                                                         env.episode))
    odd = WheeledSnakeEnv(n_links=6, initial=InitialCondition(theta_rad=(0.0,) * 6))
    ep = record_episode(odd, np.zeros((3, 5)), tmp_path / "odd", seed=0)
    from snake_bag import BagError

    with pytest.raises(BagError, match="cannot be replayed.*initial.theta_rad"):
        simulator_parameters(ep.bag)
