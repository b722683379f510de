"""The learned gait: its policy family, the CMA-ES search on Dask, the plugin controller.

* the policy's shapes, bounds and equation (the serpenoid baseline is a point of the family);
* a tiny search (2 generations, popsize 4, short episodes) is reproducible bit for bit, the
  same in this process and on a Dask cluster, and through the command line;
* the plugin controller gives the offline rollout's torques for the same states;
* the deployments (lockstep ROS node, 1 kHz real-time loop) once the plugin mechanism exists.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from snake_controller.baselines import SerpenoidController
from snake_controller.config import ControllerConfig, SerpenoidConfig
from snake_controller.errors import ControllerConfigError
from snake_controller.paths import LinePath
from snake_gym import gait, search
from snake_gym.layout import EnvConfig, Episode, GoalLine, observation_size, observe
from snake_gym.plugin import LearnedGaitController
from snake_model import SnakeParams, link_angle_rates
from snake_sim.core import ContactConfig, SimConfig, Simulator

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "gait_search.yaml"
SHIPPED_POLICY = ROOT / "config" / "learned_gait.yaml"


@pytest.fixture
def rng():
    return np.random.default_rng(20261225)


def _tiny_doc(seed: int = 3) -> dict:
    doc = yaml.safe_load(CONFIG.read_text())
    doc = copy.deepcopy(doc)
    doc["seed"] = seed
    doc["env"]["episode_s"] = 0.3
    doc["search"].update(generations=2, popsize=4, train_episodes=1)
    doc["compare"] = {"seeds": [5], "controllers": ["learned", "serpenoid"]}
    return doc


def _random_obs(rng, n: int) -> np.ndarray:
    return rng.normal(0.0, 0.5, observation_size(n))


# ------------------------------------------------------------------------------ policy

def test_policy_shape_and_bound(rng):
    for n in (2, 5, 10):
        for _ in range(20):
            p = rng.uniform([0, -8, 0.5, 0, 0, -2], [1, 0, 2, 50, 5, 2])
            tau = gait.gait_torques(p, _random_obs(rng, n), float(rng.uniform(0, 10)), 1.5)
            assert tau.shape == (n - 1,)
            assert np.all(np.abs(tau) <= 1.5)
    with pytest.raises(gait.GaitError, match=r"params must have shape \(6,\)"):
        gait.gait_torques(np.zeros(5), _random_obs(rng, 10), 0.0, 3.0)
    with pytest.raises(gait.GaitError, match="2\\(n-1\\)\\+4 entries.*got 7"):
        gait.gait_torques(np.zeros(6), np.zeros(7), 0.0, 3.0)


def test_policy_equation_by_hand():
    """a = 0, Kd = 0: tau_j = Kp (k_steer atan2(g_left, g_fwd) - phi_j)."""
    n = 4
    obs = np.zeros(observation_size(n))
    obs[:3] = [0.1, -0.2, 0.05]
    obs[-2:] = [0.5, 0.5]  # the goal point 45 degrees to the left
    p = np.array([0.0, -1.0, 1.0, 2.0, 0.0, 0.4])
    expected = 2.0 * (0.4 * math.pi / 4 - obs[:3])
    np.testing.assert_allclose(gait.gait_torques(p, obs, 3.7, 10.0), expected, rtol=1e-14)
    # the wave: a sin(omega t + 2 pi T (j-1)/n), Kd on its rate, steering off
    p = np.array([0.3, -2.0, 1.0, 1.0, 0.5, 0.0])
    t = 0.8
    ph = -2.0 * t + 2 * math.pi * np.arange(3) / n
    expected = (0.3 * np.sin(ph) - obs[:3]) + 0.5 * (0.3 * -2.0 * np.cos(ph))
    np.testing.assert_allclose(gait.gait_torques(p, obs, t, 10.0), expected, rtol=1e-13)


def test_serpenoid_baseline_is_a_point_of_the_family(rng):
    """k_steer = 0 with the baseline's parameters gives SerpenoidController's torques (its
    joint rates are E^T F r_dot: the observation's in the exact mode)."""
    robot = SnakeParams(n_links=10)
    s = SerpenoidConfig(a_rad=0.4, T_waves=1.3, omega_radps=-1.7, kp_Nm_per_rad=4.0,
                        kd_Nms_per_rad=0.3)
    ctl = SerpenoidController(robot, ControllerConfig(serpenoid=s, tau_max_Nm=2.0))
    p = np.array([0.4, -1.7, 1.3, 4.0, 0.3, 0.0])
    goal = GoalLine((0.0, 0.0), 0.3)
    for _ in range(20):
        theta = rng.normal(0, 0.4, 10)
        r, r_dot = rng.normal(0, 1, 2), rng.normal(0, 0.5, 2)
        t = float(rng.uniform(0, 20))
        obs = observe(theta, np.diff(link_angle_rates(robot, theta, r_dot)), r, r_dot, goal,
                      0.5)
        np.testing.assert_allclose(gait.gait_torques(p, obs, t, 2.0),
                                   ctl.compute(t, theta, r, r_dot).tau_Nm,
                                   rtol=1e-12, atol=1e-12)


def test_policy_file_round_trip_and_errors(tmp_path, rng):
    p = rng.uniform(-1, 1, 6)
    pol = gait.GaitPolicy(p, 2.5, 7, 0.4)
    gait.save_policy(tmp_path / "p.yaml", pol, {"note": "x"})
    back = gait.load_policy(tmp_path / "p.yaml")
    assert np.array_equal(back.params, p) and back.tau_max_Nm == 2.5
    assert back.n_links == 7 and back.lookahead_m == 0.4
    doc = yaml.safe_load((tmp_path / "p.yaml").read_text())
    del doc["params"]["k_steer"]
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(gait.GaitError, match=r"bad.yaml.*missing \['k_steer'\]"):
        gait.load_policy(tmp_path / "bad.yaml")
    doc["family"] = "linear"
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(gait.GaitError, match="family must be 'serpenoid_pd_steer'"):
        gait.load_policy(tmp_path / "bad.yaml")
    with pytest.raises(gait.GaitError, match="tau_max_Nm must be a finite number > 0"):
        gait.GaitPolicy(p, -1.0, 7)


# ------------------------------------------------------------------------------ config

@pytest.mark.parametrize("name", ["gait_search.yaml", "gait_search_exact.yaml"])
def test_shipped_config_loads(name):
    cfg = search.load_search_config(ROOT / "config" / name)
    assert np.all(cfg.low <= cfg.start) and np.all(cfg.start <= cfg.high)
    # the start is the serpenoid baseline of the suite
    s = SerpenoidConfig()
    assert cfg.start.tolist() == [s.a_rad, s.omega_radps, s.T_waves, s.kp_Nm_per_rad,
                                  s.kd_Nms_per_rad, 0.0]
    assert set(cfg.compare_models) == {"exact", "coulomb"}


@pytest.mark.parametrize("change, match", [
    (lambda d: d["search"]["bounds"].update(a_rad=[1.0, 0.5]), r"search.bounds.a_rad.*low < high"),
    (lambda d: d["search"]["start"].update(k_steer=9.0), r"outside search.bounds.*k_steer"),
    (lambda d: d.update(seed=0), r"seed must be an integer >= 1, got 0"),
    (lambda d: d["env"].update(episode_s=-1.0), r"env: episode_s must be a finite number > 0"),
    (lambda d: d["search"].update(popsiz=3), r"search: unknown keys \['popsiz'\]"),
    (lambda d: d["compare"].update(controllers=["proposed:9"]), r"'proposed:9'.*TAU_MAX"),
    (lambda d: d["compare"].update(controllers=["ppo"]), r"'ppo' is not one of"),
])
def test_bad_config_names_the_key(change, match):
    doc = _tiny_doc()
    change(doc)
    with pytest.raises(search.SearchConfigError, match=match):
        search.search_config_from_mapping(doc)


# ------------------------------------------------------------------------------ rollouts

def test_episode_return_sums_the_layout_reward():
    """The progress terms telescope to s(r_end) - s(r_0), replayed through a fresh
    simulator with the recorded torques; the costs are >= 0."""
    env = EnvConfig(episode_s=0.5)
    ep = Episode("coulomb", 1.5, 0.4)
    taus = []
    res = search.episode_return(env, ep, search.gait_act(np.array(
        [0.5, -3.0, 1.0, 6.0, 0.4, 0.5]), env.tau_max_Nm), lambda rep, tau: taus.append(tau))
    assert res.steps == len(taus) == 50 and res.ended == "truncated"
    sim = Simulator(env.robot, SimConfig(contact=ContactConfig(model="coulomb", mu=1.5)))
    for tau in taus:
        rep = sim.step(tau)
    u = np.array([math.cos(0.4), math.sin(0.4)])
    assert res.progress_m == pytest.approx(float(rep.r @ u), abs=1e-12)
    assert res.side_force_cost_m > 0 and res.torque_cost_m > 0
    assert res.return_m == pytest.approx(
        res.progress_m - res.side_force_cost_m - res.torque_cost_m, abs=1e-12)


def test_divergence_ends_the_episode_with_the_penalty():
    env = EnvConfig(episode_s=5.0, max_joint_angle_rad=0.2)
    res = search.episode_return(env, Episode("exact", 2.0, 0.0), search.gait_act(
        np.array([1.0, -2.0, 1.0, 20.0, 0.0, 0.0]), env.tau_max_Nm))
    assert res.ended.startswith("joint angle") and res.steps < 500
    assert res.return_m < res.progress_m - env.divergence_penalty_m + 1e-12


# ------------------------------------------------------------------------------ search

@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                       protocol="tcp://", host="127.0.0.1", scheduler_port=0,
                                       dashboard_address="127.0.0.1:0")
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def _files(out: Path) -> dict[str, bytes]:
    return {name: (out / name).read_bytes() for name in ("policy.yaml", "curve.csv")}


def test_tiny_search_is_reproducible_here_and_on_dask(tmp_path, dask_client):
    cfg = search.search_config_from_mapping(_tiny_doc(seed=3))
    serial = search.run_search(cfg)
    again = search.run_search(cfg)
    on_dask = search.run_search(cfg, dask_client)
    for i, res in enumerate((serial, again, on_dask)):
        search.write_search(res, cfg, tmp_path / str(i), figure=False)
    assert _files(tmp_path / "0") == _files(tmp_path / "1") == _files(tmp_path / "2")
    # the curve: generation 0 (the start), then one row per generation
    curve = serial.curve
    assert [r[0] for r in curve] == [0, 1, 2] and [r[1] for r in curve] == [1, 5, 9]
    assert np.all(np.diff([r[4] for r in curve]) >= 0.0)
    assert serial.best_return_m == max(r[2] for r in curve)
    assert np.all(serial.best_params >= cfg.low) and np.all(serial.best_params <= cfg.high)
    # the best candidate's return is its fitness, evaluated afresh
    assert np.mean(search.evaluate_gait(serial.best_params, cfg.env,
                                        search.training_episodes(cfg))) == serial.best_return_m
    other = search.run_search(search.search_config_from_mapping(_tiny_doc(seed=4)))
    assert not np.array_equal(other.best_params, serial.best_params)


def test_command_line_writes_the_same_files(tmp_path, dask_client):
    doc = _tiny_doc(seed=3)
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(doc))
    cfg = search.load_search_config(tmp_path / "tiny.yaml")
    search.write_search(search.run_search(cfg), cfg, tmp_path / "lib", figure=False)
    rc = search.main(["--config", str(tmp_path / "tiny.yaml"), "--out", str(tmp_path / "cli"),
                      "--scheduler", dask_client.scheduler.address, "--quiet"])
    assert rc == 0
    assert _files(tmp_path / "cli") == _files(tmp_path / "lib")
    assert (tmp_path / "cli" / "curve.png").stat().st_size > 1000
    table = (tmp_path / "cli" / "compare.md").read_text()
    rows = [ln for ln in table.splitlines()[2:] if ln]
    assert [ln.split("|")[1:3] for ln in rows] == [
        [" learned ", " exact "], [" learned ", " coulomb "],
        [" serpenoid ", " exact "], [" serpenoid ", " coulomb "]]
    policy = gait.load_policy(tmp_path / "cli" / "policy.yaml")
    written = yaml.safe_load((tmp_path / "cli" / "policy.yaml").read_text())
    assert written["config"] == doc and policy.n_links == cfg.env.n_links


def test_command_line_refuses_a_bad_config(tmp_path, capsys):
    doc = _tiny_doc()
    doc["search"]["popsize"] = 1
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(SystemExit) as exc:
        search.main(["--config", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "search.popsize must be an integer >= 2, got 1" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------ plugin

def _policy_file(tmp_path: Path, params) -> Path:
    path = tmp_path / "policy.yaml"
    gait.save_policy(path, gait.GaitPolicy(np.asarray(params, dtype=float), 3.0, 10, 0.5), {})
    return path


@pytest.mark.parametrize("heading", [0.0, 0.25])
def test_plugin_gives_the_offline_rollouts_torques(tmp_path, heading):
    """For the states of an offline rollout (exact mode), the plugin controller's torques are
    the rollout's, bit for bit; driving the simulator itself it repeats the rollout."""
    params = [0.45, -2.5, 1.1, 6.0, 0.3, 0.6]
    env = EnvConfig(episode_s=1.0)
    seen = []
    search.episode_return(env, Episode("exact", 2.0, heading),
                          search.gait_act(np.array(params), env.tau_max_Nm),
                          lambda rep, tau: seen.append((rep, tau)))
    path = LinePath((0.0, 0.0), (math.cos(heading), math.sin(heading)))
    ctl = LearnedGaitController(env.robot, ControllerConfig(), path,
                                policy_file=_policy_file(tmp_path, params))
    for rep, tau in seen:
        out = ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
        assert np.array_equal(out.tau_Nm, tau), rep.t_s
    assert {ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot).status
            for rep, _ in seen} <= {"ok", "saturated"}
    sim = Simulator(env.robot, SimConfig())
    for rep, _ in seen:
        assert np.array_equal(sim.last_report.x, rep.x)
        sim.step(ctl.compute(sim.t_s, sim.theta, sim.r, sim.r_dot).tau_Nm)


def test_plugin_errors_name_the_policy(tmp_path):
    robot = SnakeParams(n_links=10)
    with pytest.raises(ControllerConfigError, match="plugin_config must name a policy file"):
        LearnedGaitController(robot, ControllerConfig())
    with pytest.raises(ControllerConfigError, match="cannot read the policy file.*nowhere"):
        LearnedGaitController(robot, policy_file=tmp_path / "nowhere.yaml")
    with pytest.raises(ControllerConfigError, match="is for n_links = 10, the robot has 6"):
        LearnedGaitController(SnakeParams(n_links=6),
                              policy_file=_policy_file(tmp_path, [0.3, -1, 1, 5, 0.5, 0]))


def test_plugin_counts_saturation_under_a_lower_limit(tmp_path):
    robot = SnakeParams(n_links=10)
    ctl = LearnedGaitController(robot, ControllerConfig(tau_max_Nm=0.5),
                                policy_file=_policy_file(tmp_path, [1.0, -3, 1, 20, 1, 0]))
    theta = np.zeros(10)
    out = ctl.compute(0.3, theta, np.zeros(2), np.array([0.1, 0.0]))
    assert np.max(np.abs(out.tau_Nm)) == 0.5 and out.n_saturated > 0
    assert out.status == "saturated"


def test_shipped_policy_loads_and_runs():
    if not SHIPPED_POLICY.is_file():
        pytest.fail(f"{SHIPPED_POLICY} is missing: the learned gait of docs/gait_search.md")
    pol = gait.load_policy(SHIPPED_POLICY)
    ctl = LearnedGaitController(SnakeParams(n_links=pol.n_links), policy_file=SHIPPED_POLICY)
    out = ctl.compute(0.0, np.zeros(pol.n_links), np.zeros(2), np.array([0.05, 0.0]))
    assert out.tau_Nm.shape == (pol.n_links - 1,) and np.isfinite(out.tau_Nm).all()


# ------------------------------------------------------------------------------ deployment

def _plugin_config_or_skip(policy_file: Path) -> ControllerConfig:
    """The controller config that chooses the learned gait by name, or a skip naming why the
    plugin mechanism (controller kinds found by entry point) is not on this tree."""
    from snake_controller.factory import make_controller
    from snake_gym.plugin import PLUGIN_NAME

    try:
        cfg = ControllerConfig(plugin_config=str(policy_file))
    except TypeError as exc:
        pytest.skip(f"the controller plugin mechanism is not on this tree (ControllerConfig "
                    f"has no plugin_config: {exc})")
    try:
        make_controller(PLUGIN_NAME, SnakeParams(), cfg)
    except ControllerConfigError as exc:
        pytest.skip(f"the controller plugin mechanism is not on this tree: make_controller"
                    f"({PLUGIN_NAME!r}) says {exc}")
    return cfg


def _offline_torques(policy_file: Path, duration_s: float, period_s: float = 0.01
                     ) -> np.ndarray:
    """The torques of the offline rollout (the env at control period ``period_s``, exact
    mode, the x axis as the goal)."""
    pol = gait.load_policy(policy_file)
    taus = []
    search.episode_return(EnvConfig(n_links=pol.n_links, episode_s=duration_s,
                                    control_period_s=period_s),
                          Episode("exact", 2.0, 0.0), search.gait_act(pol.params, 3.0),
                          lambda rep, tau: taus.append(tau))
    return np.array(taus)


def test_lockstep_ros_node_gives_the_offline_rollouts_torques(tmp_path):
    """snake-bringup (lockstep, separate nodes) with the learned gait chosen by name: the
    recorded commands are the gait's answers to the recorded states, and equal the offline
    rollout's torques to rounding (the messages carry the yaw as a quaternion)."""
    _plugin_config_or_skip(SHIPPED_POLICY)
    pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
    import rosproc as rp

    from snake_gym.plugin import PLUGIN_NAME
    from snake_study.load_bag import load_run

    rp.require_executables(("snake_bringup", "snake-bringup"))
    params = tmp_path / "plugin.yaml"
    params.write_text(f"/**/controller:\n  ros__parameters:\n    kind: {PLUGIN_NAME}\n"
                      f"    plugin_config: {SHIPPED_POLICY}\n")
    suite = rp.Suite(f"{__name__}.lockstep", tmp_path)
    try:
        bag = tmp_path / "bag"
        rc, out = suite.run("snake_bringup", "snake-bringup", "--config", str(params),
                            "--duration", "1.5", "--record", str(bag), "--mode", "lockstep",
                            "--log-dir", str(tmp_path / "logs"), timeout_s=120.0)
        assert rc == 0, out
        run = load_run(bag)
        assert run.kind == PLUGIN_NAME and len(run.t) == 151  # t = 0 .. 1.5 s
        # every command is the gait's answer to the recorded state (the state as the
        # messages carry it: the head's yaw through a quaternion, time through the stamp)
        ctl = LearnedGaitController(run.params, ControllerConfig(), LinePath(),
                                    policy_file=SHIPPED_POLICY)
        answers = np.array([ctl.compute(t, th, r, rd).tau_Nm for t, th, r, rd in
                            zip(run.t, run.theta, run.r, run.r_dot, strict=True)])
        np.testing.assert_allclose(run.tau, answers, rtol=0, atol=1e-12)
        # and the closed loop is the offline rollout's, to rounding
        ref = _offline_torques(SHIPPED_POLICY, 1.5)
        np.testing.assert_allclose(run.tau[:150], ref, rtol=0, atol=1e-9)
        assert np.abs(ref).max() > 0.1  # the gait acts
    finally:
        assert suite.close() == []


def test_real_time_loop_at_1_khz_records_every_period(tmp_path):
    """snake-realtime, free running at 1 kHz with the learned gait in the loop: every period
    stepped is in the bag (states and commands), nothing dropped, and the torques are those
    of the offline rollout at a 1 ms control period."""
    _plugin_config_or_skip(SHIPPED_POLICY)
    pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
    import json

    import rosproc as rp

    from snake_bag import bag_info
    from snake_gym.plugin import PLUGIN_NAME
    from snake_study.load_bag import load_run

    rp.require_executables(("snake_bringup", "snake-realtime"))
    suite = rp.Suite(f"{__name__}.realtime", tmp_path)
    try:
        bag, stats = tmp_path / "bag", tmp_path / "stats.json"
        rc, out = suite.run("snake_bringup", "snake-realtime", "--record", str(bag),
                            "--duration", "1", "--stats-json", str(stats),
                            "--rt-priority", "0", "--ros-args",
                            "-p", "simulator:mode:=free_running",
                            "-p", "simulator:control_period_s:=0.001",
                            "-p", f"controller:kind:={PLUGIN_NAME}",
                            "-p", f"controller:plugin_config:={SHIPPED_POLICY}",
                            timeout_s=120.0)
        assert rc == 0, out
        numbers = json.loads(stats.read_text())
        steps = numbers["steps"]
        assert steps == 1000 and numbers["edge_records"] == steps
        assert numbers["record_overflows"] == 0 and numbers.get("control_errors", 0) == 0
        counts = {t["name"]: t["message_count"] for t in bag_info(bag)["topics"]}
        assert counts["/joint_states"] == steps and counts["/joint_commands"] == steps
        meta = bag_info(bag)["custom_data"]
        assert meta["controller:kind"] == repr(PLUGIN_NAME)
        # the gait at a 1 ms period is the offline rollout at 1 ms (time k dt in both)
        run = load_run(bag)
        ref = _offline_torques(SHIPPED_POLICY, 1.0, 0.001)
        np.testing.assert_array_equal(run.tau, ref)
    finally:
        assert suite.close() == []
