"""The suite as a user runs it: every node its own process, started like ``ros2 run``.

Two isolated worlds (each its own leased ROS_DOMAIN_ID, loopback only):

* lockstep, namespace ``/lockstep``: simulator (head starting at y = 1 m) + controller +
  manipulability with the shipped ``config/snake.yaml`` (its node keys made ``/**/<node>`` so it
  applies under a namespace) as ``--params-file``, goal = the x axis
  from a latched test publisher; run for 20 s of sim time. Its head trace must equal the
  offline closed loop of the same scenario (snake_study.run.run_experiment, or the
  direct Simulator/controller loop) within 1 mm, and converge to the x axis.
* free running, namespace ``/free``: simulator at real_time_factor 1 + controller, goal sent by
  the ``snake-goal`` CLI; the controller is then killed and the simulator must fall back to zero
  torque with a throttled warning.

Waits are bounded polls (matched counts, received stamps), never sleeps for discovery.
No assertion depends on wall-clock speed.
"""

from __future__ import annotations

import math
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "snake.yaml"
PERIOD_NS = 10_000_000
LOCKSTEP_S = 20.0
HEAD_Y0_M = 1.0


def _require_executables() -> None:
    rp.require_executables(("snake_sim", "simulator"), ("snake_controller", "controller"),
                           ("snake_controller", "manipulability"), ("snake_bringup", "snake-goal"))



def namespaced_params(path: Path, overrides: dict[str, dict]) -> Path:
    """The shipped snake.yaml with ``/**/<node>`` keys and ``overrides`` applied.

    rcl matches a plain ``simulator:`` key only to the node /simulator (root namespace), and a
    plain ``-p name:=value`` does not beat a value the file sets for the node (ROS 2 merges -p
    into the file's ``/**`` section, which comes first), so the run's own values go into the
    file: ``overrides = {"simulator": {"initial.head_xy_m": [0.0, 1.0]}}``.
    """
    data = yaml.safe_load(CONFIG.read_text())
    for node, values in overrides.items():
        for dotted, value in values.items():
            *parents, leaf = dotted.split(".")
            d = data[node if node.startswith("/") else f"/**/{node}"]["ros__parameters"]
            for key in parents:
                d = d.setdefault(key, {})
            d[leaf] = value
    path.write_text(yaml.safe_dump({k if k.startswith("/") else f"/**/{k}": v
                                    for k, v in data.items()}))
    return path


def _by_stamp(msgs) -> dict[int, object]:
    return {cx.time_ns(m.header.stamp): m for m in msgs}


def offline_head_trace(duration_s: float, head_xy_m: tuple[float, float]) -> np.ndarray:
    """(N+1, 2) head positions of the offline closed loop, x-axis goal, proposed controller.

    tau_k = controller(state_k) is held over period k, exactly as in lockstep.
    """
    from snake_sim.core import InitialCondition, SimConfig

    initial = InitialCondition(head_xy_m=head_xy_m)
    try:
        from snake_study.run import run_experiment
        from snake_study.scenario import ExperimentSetup
    except ImportError:  # the experiment module is not there: the same loop, directly
        import snake_model as sm
        from snake_controller.core import ControllerConfig, LinePath
        from snake_controller.factory import make_controller
        from snake_sim.core import Simulator

        params = sm.SnakeParams()
        sim = Simulator(params, SimConfig(initial=initial))
        ctl = make_controller("proposed", params, ControllerConfig(),
                              LinePath((0.0, 0.0), (1.0, 0.0)))
        rep = sim.reset()
        trace = [rep.r.copy()]
        for _ in range(round(duration_s / sim.config.control_period_s)):
            rep = sim.step(ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot).tau_Nm)
            trace.append(rep.r.copy())
        return np.array(trace)
    setup = ExperimentSetup(sim=SimConfig(initial=initial))
    return run_experiment("proposed", setup, duration_s).r


# ------------------------------------------------------------------------ lockstep world


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory):
    """The lockstep world, run to LOCKSTEP_S of sim time; yields (suite, recorded topics)."""
    _require_executables()
    suite = rp.Suite(f"{__name__}.lockstep", tmp_path_factory.mktemp("lockstep"),
                     namespace="/lockstep")
    try:
        obs = suite.observer
        rec = dict(
            pose=obs.subscribe(PoseStamped, cv.TOPIC_HEAD_POSE),
            js=obs.subscribe(JointState, cv.TOPIC_JOINT_STATES),
            cmd=obs.subscribe(JointState, cv.TOPIC_JOINT_COMMANDS),
            s2=obs.subscribe(Float64, cv.TOPIC_MANIPULABILITY),
            clock=obs.subscribe(Clock, cv.TOPIC_CLOCK),
        )
        obs.diagnostics()
        goal = obs.publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        params = namespaced_params(suite.log_dir / "snake_ns.yaml", {
            "simulator": {"initial.head_xy_m": [0.0, HEAD_Y0_M], "diagnostics_period_s": 0.2},
            "controller": {"diagnostics_period_s": 0.2},
        })
        common = ["--ros-args", "--params-file", str(params), "-r", "__ns:=/lockstep"]
        sim_time = ["-p", "use_sim_time:=true"]
        rec["procs"] = dict(
            sim=suite.start("snake_sim", "simulator", *common),
            ctl=suite.start("snake_controller", "controller", *common, *sim_time),
            man=suite.start("snake_controller", "manipulability", *common, *sim_time),
        )
        # The observer must hear everything from state 0 on. Without a goal the controller
        # sends nothing and the lockstep simulator waits at state 0 (re-publishing it), so the
        # goal goes out only once the observer is matched with every publisher.
        for key in ("pose", "js", "cmd", "s2"):
            obs.wait_publishers(rec[key], 1, timeout_s=30.0)
        obs.wait_subscribers(goal, 4, timeout_s=30.0)  # controller + manipulability, 2 readers each
        # Our readers seeing the publishers does not mean the simulator's writers see our
        # readers yet (discovery is per direction), and a state published before that is not
        # delivered to us. Without a goal the simulator re-publishes state 0 every
        # republish_period_s, so wait until we have it on every recorded state topic.
        obs.wait_until(lambda: all(0 in _by_stamp(rec[k].snapshot()) for k in ("pose", "js"))
                       and any(cx.time_ns(m.clock) == 0 for m in rec["clock"].snapshot()),
                       30.0, "state 0 at the observer")
        assert obs.counter("simulator", "steps") <= 0, "the loop started without a goal"
        goal.publish(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]]))
        end_ns = round(LOCKSTEP_S * 1e9)
        obs.wait_until(lambda: end_ns in _by_stamp(rec["pose"].snapshot()), 120.0,
                       f"head_pose at {LOCKSTEP_S:g} s of sim time")
        for node, key in (("simulator", "steps"), ("controller", "commands"),
                          ("manipulability", "states")):
            obs.wait_until(lambda node=node, key=key: obs.counter(node, key) >= LOCKSTEP_S * 100,
                           20.0, f"the {node}'s diagnostics")
        yield suite, rec
    finally:
        rp.close_suite(suite)


def test_lockstep_reproduces_the_offline_experiment(lockstep):
    _, rec = lockstep
    poses = _by_stamp(rec["pose"].snapshot())
    n = round(LOCKSTEP_S * 100)
    missing = [k for k in range(n + 1) if k * PERIOD_NS not in poses]
    assert not missing, f"head_pose missing for periods {missing[:10]}"
    ros = np.array([[poses[k * PERIOD_NS].pose.position.x, poses[k * PERIOD_NS].pose.position.y]
                    for k in range(n + 1)])
    offline = offline_head_trace(LOCKSTEP_S, (0.0, HEAD_Y0_M))
    assert offline.shape == ros.shape
    err = np.linalg.norm(ros - offline, axis=1)
    assert err.max() <= 1e-3, f"head trace differs by {err.max():.3g} m at row {err.argmax()}"


def test_lockstep_head_converges_to_the_goal_line(lockstep):
    _, rec = lockstep
    poses = sorted(_by_stamp(rec["pose"].snapshot()).items())
    t = np.array([k for k, _ in poses]) * 1e-9
    x = np.array([m.pose.position.x for _, m in poses])
    y = np.abs([m.pose.position.y for _, m in poses])  # cross-track error of the x axis
    assert y[0] == pytest.approx(HEAD_Y0_M)
    first, last = y[t < 4.0], y[t >= LOCKSTEP_S - 4.0]
    assert last.mean() < 0.5 * first.mean(), (first.mean(), last.mean())
    assert last.max() < 0.6 * HEAD_Y0_M
    assert x[-1] - x[0] > 3.0  # and it travels along +x


def test_lockstep_rates_sim_time_and_counters(lockstep):
    suite, rec = lockstep
    obs = suite.observer
    st = sorted(set(_by_stamp(rec["js"].snapshot())))
    n = round(LOCKSTEP_S * 100)
    assert st[: n + 1] == [k * PERIOD_NS for k in range(n + 1)]  # one state per period
    clock = [cx.time_ns(m.clock) for m in rec["clock"].snapshot()]
    assert clock and clock == sorted(clock) and clock[-1] >= n * PERIOD_NS
    # every state answered once, by the state's stamp, before the next state
    cmd = [cx.time_ns(m.header.stamp) for m in rec["cmd"].snapshot()]
    assert sorted(set(cmd))[:n] == [k * PERIOD_NS for k in range(n)]
    assert all(np.isfinite(m.effort).all() for m in rec["cmd"].snapshot())
    # the monitor's counter reached n in the fixture; its last outputs may still be queued in
    # the observer's executor (topics are not ordered against each other): wait for them
    obs.wait_until(lambda: len(rec["s2"]) >= n, 20.0, f"{n} manipulability messages")
    assert all(math.isfinite(m.data) for m in rec["s2"].snapshot())
    sim = obs.latest_diagnostics("simulator")
    assert sim["mode"] == "lockstep"
    for key in ("timeouts", "rejected", "future", "unstable"):
        assert sim[key] == "0", (key, sim)
    assert int(sim["commands"]) >= int(sim["steps"]) >= n
    assert int(sim["latency_samples"]) > 0 and float(sim["latency_median_ms"]) > 0.0
    ctl = obs.latest_diagnostics("controller")
    assert ctl["goals"] == "1" and ctl["rejected_goals"] == "0"
    assert ctl["kind"] == "proposed"  # what snake-report reads the controller kind from
    assert int(ctl["commands"]) >= n
    man = obs.latest_diagnostics("manipulability")
    assert int(man["states"]) >= n and man["rejected_states"] == "0"


def test_lockstep_nodes_stop_cleanly_on_sigint(lockstep):
    suite, rec = lockstep
    for name, proc in rec["procs"].items():
        assert proc.running, f"{name} died: {proc.output()}"
    codes = {name: proc.stop() for name, proc in rec["procs"].items()}
    assert codes == {name: 0 for name in codes}, {n: p.output() for n, p in rec["procs"].items()}
    for proc in rec["procs"].values():
        assert "Traceback" not in proc.output()


# ------------------------------------------------------------------------ free-running world


@pytest.fixture(scope="module")
def free(tmp_path_factory):
    _require_executables()
    suite = rp.Suite(f"{__name__}.free", tmp_path_factory.mktemp("free"), namespace="/free")
    try:
        yield suite
    finally:
        rp.close_suite(suite)


def test_free_running_with_goal_cli_then_controller_loss(free):
    obs = free.observer
    js = obs.subscribe(JointState, cv.TOPIC_JOINT_STATES)
    obs.diagnostics()
    ns = ["--ros-args", "-r", "__ns:=/free"]
    # command_timeout_s generous: on a loaded machine a round trip can take 0.1 s and more
    sim = free.start("snake_sim", "simulator", *ns, "-p", "mode:=free_running",
                     "-p", "diagnostics_period_s:=0.2", "-p", "command_timeout_s:=0.5")
    ctl = free.start("snake_controller", "controller", *ns, "-p", "use_sim_time:=true")
    obs.wait_publishers(js, 1, timeout_s=30.0)
    obs.wait_graph(lambda n: n.count_subscribers("/free/goal_path") >= 1, "the controller")
    rc, out = free.run("snake_bringup", "snake-goal", "line", *ns, timeout_s=60.0)
    assert rc == 0 and "sent a line of 2 poses on /free/goal_path" in out, out
    assert "acknowledged by /free/controller" in out, out
    ctl.wait_for_output(r"new goal: LinePath", 10.0)

    # free running: sim time advances on its own, one state per period; commands arrive
    obs.wait_until(lambda: obs.counter("simulator", "commands") >= 50, 30.0, "50 commands")
    msgs = js.snapshot()
    st = [cx.time_ns(m.header.stamp) for m in msgs]
    assert np.all(np.diff(st) == PERIOD_NS)
    assert any(np.any(m.effort) for m in msgs), "no controller torque was ever applied"
    values = obs.latest_diagnostics("simulator")
    assert values["mode"] == "free_running" and float(values["rtf"]) > 0.0

    # the controller dies: the held command goes stale, zero torque, counted, warned
    ctl.kill()
    timeouts = obs.counter("simulator", "timeouts")
    obs.wait_until(lambda: obs.counter("simulator", "timeouts") >= timeouts + 20, 30.0,
                   "20 command timeouts")
    sim.wait_for_output(r"joint command is .* old \(> command_timeout_s\): zero torque", 10.0)
    t_dead = cx.time_ns(js.last().header.stamp)
    obs.wait_until(lambda: cx.time_ns(js.last().header.stamp) > t_dead + 20 * PERIOD_NS, 30.0,
                   "states after the controller died")
    late = [m for m in js.snapshot() if cx.time_ns(m.header.stamp) > t_dead]
    assert all(list(m.effort) == [0.0] * len(m.effort) for m in late)
    assert all(np.isfinite(list(m.position) + list(m.velocity)).all() for m in js.snapshot())
    # throttled: far fewer warnings than timeouts
    warnings = sim.output().count("joint command is")
    assert warnings < obs.counter("simulator", "timeouts") / 5
    assert sim.stop() == 0, sim.output()


# ------------------------------------------------------------------------ CLIs


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    _require_executables()
    suite = rp.Suite(f"{__name__}.cli", tmp_path_factory.mktemp("cli"))
    try:
        yield suite
    finally:
        rp.close_suite(suite)


@pytest.mark.parametrize(
    "args, message",
    [
        (["waypoints", "1.0", "2.0"], "at least two points"),
        (["waypoints", "1.0", "2.0", "3.0"], "pairs X Y"),
        (["circle", "--center", "0", "0", "--radius", "-1"], "--radius must be > 0"),
        (["line", "--direction", "0", "0"], "non-zero vector"),
        (["spiral"], "invalid choice"),
    ],
)
def test_goal_cli_rejects_bad_goals(cli, args, message):
    rc, out = cli.run("snake_bringup", "snake-goal", "--wait-s", "0.1", *args,
                      timeout_s=30.0, name="snake-goal-bad")
    assert rc == 2 and message in out, out


def test_goal_cli_without_subscriber_exits_1(cli):
    rc, out = cli.run("snake_bringup", "snake-goal", "--wait-s", "0.2", "circle",
                      "--center", "1", "2", "--radius", "3", timeout_s=30.0,
                      name="snake-goal-alone")
    assert rc == 1 and "not acknowledged within 0.2 s by /controller" in out, out


def test_ros2_run_finds_the_executables(cli):
    """The real ``ros2 run`` (ros2_command.py) resolves the same files."""
    import subprocess

    from ros2_command import ros2

    ros2 = str(ros2())
    out = subprocess.run([ros2, "pkg", "executables", "snake_sim"], capture_output=True,
                         text=True, env=cli.env(), timeout=60)
    assert "snake_sim simulator" in out.stdout, out
    proc = subprocess.run([ros2, "run", "snake_sim", "simulator", "--ros-args", "-p",
                           "dt_s:=-1.0"], capture_output=True, text=True, env=cli.env(),
                          timeout=60)
    assert proc.returncode != 0 and "dt_s" in proc.stderr


def test_sigterm_also_stops_a_node_cleanly(cli):
    proc = cli.start("snake_sim", "simulator", name="sim-term")
    proc.wait_for_output(r"simulator: 10 links", 30.0)
    proc.signal(signal.SIGTERM)
    assert proc.wait(15.0) == 0, proc.output()
    assert "Traceback" not in proc.output()
