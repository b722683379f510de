"""Bad input and faults, with the real executables as processes (like ``ros2 run``).

* A lockstep simulator answered by a test-side "controller" that sends malformed commands
  (NaN, wrong length, wrong names, inf, a stamp from the future): zero torque is applied, every
  rejection is counted on /diagnostics and logged (throttled), nothing NaN is published, and the
  loop goes on with good commands.
* Simulator + controller in lockstep: bad goals are rejected (previous goal kept); the
  controller is SIGKILLed (the simulator times out to zero torque, counted, and keeps stepping)
  and a new controller process restores the loop; the simulator is SIGKILLed and restarted (the
  controller sees time go back and keeps answering).
* Parameter validation at start: bad ``-p`` values and bad values in a ``--params-file`` stop a
  node with exit code 2 and a message naming the parameter.
* ``snake-bringup``: a short run exits 0 and leaves no process behind; a broken node makes it
  exit 1 naming the node.

Each world has its own leased ROS_DOMAIN_ID; all traffic is loopback; waits are bounded polls.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "snake.yaml"
N = 10
NAMES = cv.joint_names(N)
PERIOD_NS = 10_000_000




def _cmd(stamp_ns: int, tau, names=NAMES) -> JointState:
    msg = JointState()
    msg.header.stamp = cx.time_msg(stamp_ns)
    msg.name = list(names)
    msg.effort = [float(t) for t in tau]
    return msg


def _finite(msgs) -> bool:
    return all(np.isfinite(list(m.position) + list(m.velocity) + list(m.effort)).all()
               for m in msgs)


# ------------------------------------------------------------------------ malformed commands

GOOD_TAU = 0.1
LAST_ANSWERED = 30


def _answer(k: int, stamp: int) -> JointState | None:
    """The scripted answer to state k: four malformed, one from the future, then good ones."""
    ok = np.full(N - 1, GOOD_TAU)
    if k == 0:
        return _cmd(stamp, np.where(np.arange(N - 1) == 4, math.nan, GOOD_TAU))
    if k == 1:
        return _cmd(stamp, ok[:-1], NAMES[:-1])
    if k == 2:
        return _cmd(stamp, ok, [n.upper() for n in NAMES])
    if k == 3:
        return _cmd(stamp, np.where(np.arange(N - 1) == 0, -math.inf, GOOD_TAU))
    if k == 4:
        return _cmd(stamp + 3 * PERIOD_NS, ok)  # stamped in the future: no answer to state 4
    if k <= LAST_ANSWERED:
        return _cmd(stamp, ok)
    return None


@pytest.fixture(scope="module")
def bad_commands(tmp_path_factory):
    rp.require_executables(("snake_sim", "simulator"))
    suite = rp.Suite(f"{__name__}.commands", tmp_path_factory.mktemp("commands"))
    try:
        obs = suite.observer
        pub = obs.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
        answered: set[int] = set()

        def on_state(msg: JointState) -> None:
            stamp = cx.time_ns(msg.header.stamp)
            k = stamp // PERIOD_NS
            if k in answered:
                return  # a re-published state
            reply = _answer(k, stamp)
            if reply is not None:
                answered.add(k)
                pub.publish(reply)

        js = obs.subscribe(JointState, cv.TOPIC_JOINT_STATES)
        pose = obs.subscribe(PoseStamped, cv.TOPIC_HEAD_POSE)
        # the third part of a state: the simulator holds t = 0 until every part has a reader
        obs.subscribe(TwistStamped, cv.TOPIC_HEAD_TWIST)
        obs.diagnostics()
        # answer only once the command publisher is matched (else state 0 is answered into
        # the void): the callback is attached after the match
        # the lockstep timeout is what ends period 4 (answered from the future only); it must
        # be long enough for this process to answer every other state on a loaded machine
        sim = suite.start("snake_sim", "simulator", "--ros-args", "-p", "lockstep_timeout_s:=1.0",
                          "-p", "diagnostics_period_s:=0.1", "-p", "republish_period_s:=0.1")
        obs.wait_subscribers(pub, 1, timeout_s=30.0)
        obs.wait_publishers(js, 1, timeout_s=30.0)
        obs.subscribe(JointState, cv.TOPIC_JOINT_STATES, callback=on_state)
        end = (LAST_ANSWERED + 1) * PERIOD_NS
        obs.wait_until(lambda: any(cx.time_ns(m.header.stamp) >= end for m in js.snapshot()),
                       60.0, f"state {LAST_ANSWERED + 1}")
        obs.wait_until(lambda: obs.counter("simulator", "steps") >= LAST_ANSWERED + 1, 10.0,
                       "the diagnostics after the run")
        yield sim, js, pose, obs
    finally:
        rp.close_suite(suite)


def test_malformed_commands_give_zero_torque_and_are_counted(bad_commands):
    sim, js, pose, obs = bad_commands
    by_k = {cx.time_ns(m.header.stamp) // PERIOD_NS: m for m in js.snapshot()}
    zero, good = [0.0] * (N - 1), [GOOD_TAU] * (N - 1)
    # state k+1 carries the torque applied over period k
    for k in range(0, 4):
        assert list(by_k[k + 1].effort) == zero, f"period {k}: bad command not zeroed"
    assert list(by_k[5].effort) == zero  # period 4 timed out (its answer was from the future)
    for k in range(5, LAST_ANSWERED + 1):
        assert list(by_k[k + 1].effort) == good, f"period {k}"
    diag = obs.latest_diagnostics("simulator")
    assert diag["rejected"] == "4", diag
    assert diag["future"] == "1", diag
    assert int(diag["timeouts"]) >= 1
    assert int(diag["commands"]) >= LAST_ANSWERED
    log = sim.output()
    assert "rejected joint command" in log
    assert "after the latest state" in log
    assert sim.running, log


def test_nothing_published_is_nan(bad_commands):
    _, js, pose, _ = bad_commands
    assert _finite(js.snapshot())
    assert all(math.isfinite(m.pose.position.x + m.pose.position.y + m.pose.orientation.z)
               for m in pose.snapshot())


# ------------------------------------------------------------------------ peers that die


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    """Lockstep simulator + controller with a latched x-axis goal from the test."""
    rp.require_executables(("snake_sim", "simulator"), ("snake_controller", "controller"))
    suite = rp.Suite(f"{__name__}.loop", tmp_path_factory.mktemp("loop"))
    try:
        obs = suite.observer
        rec = dict(js=obs.subscribe(JointState, cv.TOPIC_JOINT_STATES), obs=obs)
        obs.diagnostics()
        goal = obs.publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        goal.publish(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]]))
        # the shipped file as is; its node sections beat plain "-p name:=v" (ROS 2 precedence),
        # so the overrides are node-qualified
        rec["sim_args"] = ["--ros-args", "--params-file", str(CONFIG),
                           "-p", "simulator:lockstep_timeout_s:=0.3",
                           "-p", "simulator:diagnostics_period_s:=0.1"]
        rec["ctl_args"] = ["--ros-args", "--params-file", str(CONFIG), "-p", "use_sim_time:=true",
                           "-p", "controller:diagnostics_period_s:=0.1"]
        rec["sim"] = suite.start("snake_sim", "simulator", *rec["sim_args"])
        rec["ctl"] = suite.start("snake_controller", "controller", *rec["ctl_args"])
        obs.wait_publishers(rec["js"], 1, timeout_s=30.0)
        obs.wait_until(lambda: _sim(rec, "commands") >= 100, 60.0, "100 lockstep commands")
        yield suite, rec
    finally:
        rp.close_suite(suite)


def _sim(rec, key: str) -> float:
    """A counter of the current simulator process (-1 before its first diagnostics)."""
    return rec["obs"].counter("simulator", key, pid=rec["sim"].pid)


def _ctl(rec, key: str) -> float:
    return rec["obs"].counter("controller", key, pid=rec["ctl"].pid)


def _stamp(rec) -> int:
    last = rec["js"].last()
    return -1 if last is None else cx.time_ns(last.header.stamp)


def test_bad_goals_are_rejected_and_the_previous_goal_kept(loop):
    suite, rec = loop
    obs = suite.observer
    # a second latched writer: a controller started later gets both samples; the bad one is
    # rejected, the good one accepted, whatever the order
    bad_pub = obs.publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    obs.wait_subscribers(bad_pub, 1, timeout_s=30.0)
    one = cx.path_msg(0, [[3.0, 3.0]])
    wrong_frame = cx.path_msg(0, [[0.0, 5.0], [1.0, 5.0]])
    wrong_frame.header.frame_id = "map"
    nan = cx.path_msg(0, [[0.0, 0.0], [math.nan, 1.0]])
    for i, bad in enumerate((one, wrong_frame, nan), 1):
        bad_pub.publish(bad)
        obs.wait_until(lambda i=i: _ctl(rec, "rejected_goals") >= i, 15.0,
                       f"bad goal {i} rejected")
    ctl = obs.latest_diagnostics("controller", pid=rec["ctl"].pid)
    assert ctl["goals"] == "1" and ctl["rejected_goals"] == "3"
    log = rec["ctl"].output()
    assert "rejected goal_path: goal path has 1 poses" in log
    # still tracking the x axis, answering every state: no timeouts
    steps = _sim(rec, "steps")
    obs.wait_until(lambda: _sim(rec, "steps") >= steps + 50, 30.0, "50 steps")
    assert _sim(rec, "timeouts") == 0
    assert rec["ctl"].running
    obs.node.destroy_publisher(bad_pub)


def test_controller_killed_then_restarted(loop):
    suite, rec = loop
    obs = suite.observer
    rec["ctl"].kill()  # SIGKILL: no goodbye to the graph
    t_kill = _stamp(rec)
    timeouts = _sim(rec, "timeouts")
    obs.wait_until(lambda: _sim(rec, "timeouts") >= timeouts + 5, 30.0,
                   "lockstep timeouts after the controller died")
    obs.wait_until(lambda: _stamp(rec) >= t_kill + 5 * PERIOD_NS, 10.0, "sim time to advance")
    # The observer may lag behind the simulator: states it had not yet received when the
    # controller died still carry that controller's torques. What must hold: once a period
    # ran with zero torque after the kill, every later one does (the dead controller never
    # answers again), and there are such periods.
    zero = [0.0] * (N - 1)
    late = sorted((m for m in rec["js"].snapshot() if cx.time_ns(m.header.stamp) > t_kill),
                  key=lambda m: cx.time_ns(m.header.stamp))
    first_zero = next((i for i, m in enumerate(late) if list(m.effort) == zero), None)
    assert first_zero is not None, "no zero-torque period after the kill"
    assert all(list(m.effort) == zero for m in late[first_zero:])
    assert len(late) - first_zero >= 3
    # the node-qualified override beat the file's lockstep_timeout_s = 1.0
    assert "within 0.3 s: stepping with zero torque" in rec["sim"].output()

    rec["ctl"] = suite.start("snake_controller", "controller", *rec["ctl_args"])
    commands = _sim(rec, "commands")
    obs.wait_until(lambda: _sim(rec, "commands") >= commands + 100, 60.0,
                   "100 commands from the new controller")
    obs.wait_until(lambda: _ctl(rec, "commands") >= 100, 10.0, "the new controller's count")
    # recovered: the timeout count stands still while the loop runs
    t1 = _sim(rec, "timeouts")
    steps = _sim(rec, "steps")
    obs.wait_until(lambda: _sim(rec, "steps") >= steps + 100, 30.0, "100 steps")
    assert _sim(rec, "timeouts") == t1
    assert _finite(rec["js"].snapshot())


def test_simulator_restarted_controller_keeps_answering(loop):
    suite, rec = loop
    obs = suite.observer
    t_before = _stamp(rec)
    assert t_before > 100 * PERIOD_NS
    rec["sim"].kill()
    rec["js"].clear()
    rec["sim"] = suite.start("snake_sim", "simulator", *rec["sim_args"])
    # the new simulator starts at t = 0 and only advances when the controller answers; its
    # own diagnostics (by pid) count the steps: this observer may match its states only after
    # it has run past t_before (lockstep runs many times faster than real time)
    rec["sim"].wait_for_output(r"starting at t = 0", 60.0)
    obs.wait_until(lambda: _sim(rec, "steps") >= 100, 60.0, "the restarted simulator to advance")
    rec["ctl"].wait_for_output(r"state time went back: the simulator restarted", 10.0)
    obs.wait_until(lambda: _ctl(rec, "restarts") >= 1, 10.0, "the controller's restart count")
    assert rec["ctl"].running and "Traceback" not in rec["ctl"].output()
    assert _sim(rec, "timeouts") == 0  # the loop runs: every state answered


# ------------------------------------------------------------------------ parameters

BAD_PARAMS = {
    "sim -p dt_s negative": ("snake_sim", "simulator", ["-p", "dt_s:=-1.0"], "dt_s"),
    "sim -p dt_s zero": ("snake_sim", "simulator", ["-p", "dt_s:=0.0"], "'dt_s' must be > 0"),
    "sim -p mode": ("snake_sim", "simulator", ["-p", "mode:=fast"], "'mode' must be one of"),
    "sim -p dt_s type": ("snake_sim", "simulator", ["-p", "dt_s:=fast"], "dt_s"),
    "sim period not a multiple": ("snake_sim", "simulator",
                                  ["-p", "control_period_s:=0.0025", "-p", "dt_s:=0.001"],
                                  "control_period_s must be an integer multiple"),
    "sim yaml": ("snake_sim", "simulator", ["--params-file", "{bad_yaml}"], "lockstep_timeout_s"),
    "controller yaml": ("snake_controller", "controller", ["--params-file", "{bad_yaml}"],
                        "'kind' must be one of"),
    "controller -p robot.m": ("snake_controller", "controller", ["-p", "robot.m:=-0.5"],
                              "robot.m"),
    "manipulability -p measure": ("snake_controller", "manipulability",
                                  ["-p", "measure:=best"], "'measure' must be one of"),
}


def bad_yaml(path: Path, *, simulator: bool = True) -> Path:
    """The shipped snake.yaml with a bad controller value (and a bad simulator value)."""
    data = yaml.safe_load(CONFIG.read_text())
    if simulator:
        data["/**/simulator"]["ros__parameters"]["lockstep_timeout_s"] = -2.0
    data["/**/controller"]["ros__parameters"]["kind"] = "pid"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def rejected(tmp_path_factory):
    """Every BAD_PARAMS case started at once; {case: (exit code, output)}."""
    rp.require_executables(("snake_sim", "simulator"), ("snake_controller", "controller"))
    tmp = tmp_path_factory.mktemp("params")
    yaml_path = str(bad_yaml(tmp / "bad.yaml"))
    suite = rp.Suite(f"{__name__}.params", tmp)
    try:
        procs = {}
        for i, (case, (pkg, exe, args, _)) in enumerate(BAD_PARAMS.items()):
            args = [a.replace("{bad_yaml}", yaml_path) for a in args]
            procs[case] = suite.start(pkg, exe, "--ros-args", *args, name=f"case{i}")
        yield {case: (p.wait(60.0), p.output()) for case, p in procs.items()}
    finally:
        rp.close_suite(suite)


@pytest.mark.parametrize("case", list(BAD_PARAMS))
def test_bad_parameter_stops_the_node_naming_it(rejected, case):
    rc, out = rejected[case]
    message = BAD_PARAMS[case][3]
    assert rc == 2, out
    assert message in out, out
    assert "Traceback" not in out, out


# ------------------------------------------------------------------------ bring-up

STARTED = re.compile(r"started (.*); logs in")


@pytest.fixture(scope="module")
def bringups(tmp_path_factory):
    """A good 3 s bring-up and one whose recorder dies at its start, run side by side."""
    rp.require_executables(("snake_bringup", "snake-bringup"))
    tmp = tmp_path_factory.mktemp("bringup")
    good = rp.Suite(f"{__name__}.bringup-ok", tmp / "ok")
    bad = rp.Suite(f"{__name__}.bringup-bad", tmp / "bad")
    free = rp.Suite(f"{__name__}.bringup-free", tmp / "free")
    try:
        p_free = free.start("snake_bringup", "snake-bringup", "--duration", "1", "--no-record",
                            "--no-goal", "--mode", "free_running",
                            "--log-dir", str(tmp / "free" / "nodes"))
        p_ok = good.start("snake_bringup", "snake-bringup", "--duration", "3", "--no-record",
                          "--log-dir", str(tmp / "ok" / "nodes"))
        # a node that dies after it started (its parameters are fine: a bad value is refused
        # before anything starts, test_param_file.py): a recorder whose folder cannot be made
        (tmp / "a_file").write_text("")
        p_bad = bad.start("snake_bringup", "snake-bringup", "--duration", "3",
                          "--record", str(tmp / "a_file" / "bag"),
                          "--log-dir", str(tmp / "bad" / "nodes"))
        # the children's pids while bring-up runs
        children = STARTED.search(p_ok.wait_for_output(STARTED.pattern, 60.0).string).group(1)
        pids = {name: int(pid) for name, pid in re.findall(r"(\w+) \(pid (\d+)\)", children)}
        rc_ok, rc_bad, rc_free = p_ok.wait(120.0), p_bad.wait(120.0), p_free.wait(120.0)
        yield dict(ok=(rc_ok, p_ok.output(), pids, good, tmp / "ok" / "nodes"),
                   bad=(rc_bad, p_bad.output()),
                   free=(rc_free, p_free.output(), tmp / "free" / "nodes"))
    finally:
        for s in (good, bad, free):
            rp.close_suite(s)


def test_bringup_runs_to_the_duration_and_stops_every_node(bringups):
    rc, out, pids, suite, log_dir = bringups["ok"]
    assert rc == 0, out
    assert "stopped (done)" in out
    assert set(pids) >= {"simulator", "controller", "manipulability"}, out
    for name, pid in pids.items():
        assert not Path(f"/proc/{pid}").exists() or _is_zombie(pid), f"{name} ({pid}) left"
    assert rp.processes_with_token(suite.token) == []
    for name in ("simulator", "controller", "manipulability"):
        text = (log_dir / f"{name}.log").read_text()
        assert "Traceback" not in text, text
    assert "new goal: LinePath" in (log_dir / "controller.log").read_text()


def _is_zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_bringup_mode_option_overrides_the_config(bringups):
    rc, out, log_dir = bringups["free"]
    assert rc == 0, out
    assert "mode free_running" in (log_dir / "simulator.log").read_text()
    assert "no goal_path yet" in (log_dir / "controller.log").read_text()  # --no-goal


def test_bringup_with_a_broken_node_exits_1_naming_it(bringups):
    rc, out = bringups["bad"]
    assert rc == 1, out
    assert re.search(r"FAILED: recorder \(exit code [1-9]", out), out
    assert "Not a directory" in out  # the tail of the recorder's log
