"""Tests of snake-report (snake_study.report): the experiment's metrics from a bag.

The bag here is written without DDS from a closed-loop run of snake-experiment's own code
(run_experiment), with the messages the nodes publish for it (conversions of
snake_msgs_py, sim-time log times, the recorder's custom_data). The report made from that
bag alone must give the experiment's summary metrics (to rounding: theta is rebuilt from the
head yaw and the joint angles) and its figures. test_replay.py runs the report on a bag
recorded from real processes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

import msg_builders as mb  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from test_recorder import ros_env  # noqa: E402

import snake_model as sm  # noqa: E402
from snake_bag import BagWriter  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_study.figures import RUN_FIGURES  # noqa: E402
from snake_study.metrics import run_summary  # noqa: E402
from snake_study.report import ReportError, load_run, main  # noqa: E402
from snake_study.run import run_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WALL0 = 1_800_000_000_000_000_000  # [ns]


@pytest.fixture(scope="module")
def experiment():
    return run_experiment("proposed", duration_s=1.0)


def _diag(hardware_id: str, message: str, **values) -> DiagnosticArray:
    st = DiagnosticStatus(name=hardware_id, hardware_id=hardware_id, message=message)
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return DiagnosticArray(status=[st])


def write_suite_bag(folder: Path, res, *, chunk_size: int = 1 << 20,
                    wheel_slip: bool = True) -> Path:
    """The topics the simulator, controller and manipulability nodes publish for ``res``.

    A coulomb run (``res.sliding`` not None) also gets ``wheel_slip`` (unless ``wheel_slip`` is
    False), and its ``side_forces`` are what the simulator reports: the ground's force, which
    after a physics step with a sliding wheel is the friction impulse / dt, not eq. (16) (here:
    eq. (16) clipped to mu m g on the rows where a wheel slides or slid at the row before).
    """
    p = res.params
    n = p.n_links
    names = cv.joint_names(n)
    types = {name: entry[0] for name, entry in cv.SUITE_TOPICS.items()}
    custom = {"recorded_by": "test", "use_sim_time": "true",
              **{f"robot.{k}": repr(v) for k, v in p.as_dict().items()}}
    with BagWriter(folder, flush_period_s=None, chunk_size=chunk_size,
                   custom_data=custom) as w:
        for name, type_name in types.items():
            w.add_topic("/" + name.lstrip("/"), type_name)

        def put(topic: str, msg, t_ns: int) -> None:
            w.write("/" + topic.lstrip("/"), serialize_message(msg), t_ns,
                    WALL0 + t_ns // 2)  # the publisher's wall clock: twice real time

        put(cv.TOPIC_GOAL_PATH, cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]]), 0)
        applied = np.zeros(n - 1)
        for k, t_s in enumerate(res.t):
            t_ns = int(round(t_s * 1e9))
            clock = Clock()
            clock.clock = cx.time_msg(t_ns)
            put(cv.TOPIC_CLOCK, clock, t_ns)
            phi = np.diff(res.theta[k])
            put(cv.TOPIC_JOINT_STATES, cx.joint_state_msg(t_ns, names, phi, phi * 0, applied),
                t_ns)
            put(cv.TOPIC_HEAD_POSE, mb.pose_msg(t_ns, *res.r[k], res.theta[k, 0]), t_ns)
            put(cv.TOPIC_HEAD_TWIST, mb.twist_msg(t_ns, *res.r_dot[k], 0.0), t_ns)
            f_sim = sm.side_forces(p, res.theta[k], res.r_dot[k], applied)  # previous torque
            if res.sliding is not None and res.sliding[max(k - 1, 0):k + 1].any():
                grip = res.setup.sim.contact.mu * p.m * res.setup.sim.contact.g_mps2
                f_sim = np.clip(f_sim, -grip, grip)
            put(cv.TOPIC_SIDE_FORCES, mb.labelled_array_msg(f_sim, "wheel"), t_ns)
            if res.sliding is not None and wheel_slip:
                put(cv.TOPIC_WHEEL_SLIP, cx.fill_wheel_slip(
                    Float64MultiArray(), res.lateral_velocity_mps[k], res.sliding[k]), t_ns)
            put(cv.TOPIC_JOINT_COMMANDS, mb.command_msg(t_ns, names, res.tau[k]), t_ns)
            detail = [0.0, res.sigma2[k], 0.0, res.sigma2_ordinary[k], 0.0, 0.0, 0.0, 0.0]
            put(cv.TOPIC_MANIPULABILITY_DETAIL, mb.labelled_array_msg(detail, "m"), t_ns)
            put(cv.TOPIC_ALPHA_M, mb.vector_msg(t_ns, 0.0, 0.0), t_ns)
            applied = res.tau[k]
            if k % 50 == 0:
                put(cv.TOPIC_DIAGNOSTICS, _diag("snake_controller", "proposed: tracking"), t_ns)
                put(cv.TOPIC_DIAGNOSTICS, _diag("snake_sim", "lockstep", slip_steps=k // 50),
                    t_ns)
    return folder


def test_bag_arrays_equal_the_experiment_run(tmp_path, experiment):
    res = experiment
    run = load_run(write_suite_bag(tmp_path / "bag", res))
    assert run.kind == "proposed" and run.params == res.params
    assert run.provenance["tau_source"] == "joint_commands"
    assert run.provenance["sigma2_source"] == "manipulability_detail"
    assert run.provenance["path_source"] == "goal_path"
    np.testing.assert_allclose(run.t, res.t, rtol=0, atol=1e-15)  # integer-ns stamps
    np.testing.assert_array_equal(run.r, res.r)
    np.testing.assert_array_equal(run.r_dot, res.r_dot)
    np.testing.assert_array_equal(run.tau, res.tau)
    np.testing.assert_allclose(run.theta, res.theta, rtol=0, atol=1e-13)
    np.testing.assert_allclose(run.f, res.f, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(run.sigma2, res.sigma2)
    assert run.provenance["side_force_check_max_abs_N"] < 1e-9  # the robot is the simulator's
    assert run.slip_steps is None and run.slip_steps_counter == 2  # /diagnostics counter
    assert run.total_slip_steps == 2 and run.wall_s == pytest.approx(0.5)
    assert not run.problems


def test_summary_has_the_experiment_keys_and_values(tmp_path, experiment):
    res = experiment
    bag = write_suite_bag(tmp_path / "bag", res)
    out = tmp_path / "report"
    assert main([str(bag), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    expected = run_summary(res)
    assert set(expected) <= set(summary)
    skip = {"wall_s", "real_time_factor", "slip_steps", "parameters", "conventions",
            "max_abs_side_force_physics_N", "joint_work_J", "dissipated_J",
            "controller_status_counts"}
    for key, value in expected.items():
        if key in skip:
            continue
        if isinstance(value, float):
            assert summary[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert summary[key] == value, key
    assert summary["real_time_factor"] == pytest.approx(2.0)
    assert sorted(p.name for p in out.glob("*.png")) == sorted(RUN_FIGURES)
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.split(",")[:5] == ["t", "x", "y", "vx", "vy"]
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == len(res.t)


def test_wrong_parameters_are_reported(tmp_path, experiment):
    bag = write_suite_bag(tmp_path / "bag", experiment)
    config = tmp_path / "robot.yaml"
    config.write_text("robot:\n  n_links: 10\n  m: 1.5\n")
    run = load_run(bag, config=config)
    assert run.params.m == 1.5 and run.provenance["params_source"].startswith("--config")
    assert any("not the simulator's" in p for p in run.problems)
    config.write_text("robot:\n  n_links: 6\n")
    with pytest.raises(ReportError, match="9 joints but .* n_links = 6"):
        load_run(bag, config=config)


def test_without_commands_or_manipulability_the_torque_and_sigma2_come_from_elsewhere(
        tmp_path, experiment):
    res = experiment
    src = write_suite_bag(tmp_path / "full", res)
    from snake_bag import read_bag

    with BagWriter(tmp_path / "states", flush_period_s=None) as w:
        for m in read_bag(src):
            if m.topic in ("/joint_commands", "/manipulability_detail", "/alpha_m"):
                continue
            w.add_topic(m.topic, m.type)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    run = load_run(tmp_path / "states")
    assert run.provenance["tau_source"].startswith("joint_states.effort")
    assert run.provenance["sigma2_source"] == "model"
    assert len(run.t) == len(res.t) - 1  # the last state has no next one
    np.testing.assert_array_equal(run.tau, res.tau[:-1])  # the torque held over each period
    np.testing.assert_allclose(run.sigma2, res.sigma2[:-1], rtol=1e-9)


def test_garbage_missing_and_truncated_input(tmp_path, experiment, capsys, lease):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(np.random.default_rng(5).bytes(4000))
    res = subprocess.run([sys.executable, "-m", "snake_study.report", str(garbage)],
                         capture_output=True, text=True, timeout=60, cwd=str(tmp_path),
                         env=ros_env(lease()))
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "not an MCAP file" in res.stderr, res.stderr
    assert main([str(tmp_path / "nothing")]) == 2
    assert "no such bag" in capsys.readouterr().err
    clock_only = tmp_path / "clock"
    with BagWriter(clock_only, flush_period_s=None) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", serialize_message(Clock()), 1)
    assert main([str(clock_only)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no joint_states, head_pose, head_twist" in err


def _killed_bag(tmp_path, experiment):
    """A recording cut off as by kill -9: no metadata.yaml, the file without its summary."""
    bag = write_suite_bag(tmp_path / "cut", experiment, chunk_size=4000)
    data = (bag / "cut_0.mcap").read_bytes()
    (bag / "metadata.yaml").unlink()
    (bag / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    return bag


def test_a_bag_cut_short_is_refused_with_exit_1_naming_the_repair(tmp_path, experiment, lease):
    """As snake-bag info (exit 1, 'snake-bag recover'): one line, nothing written."""
    from snake_tools.bag_cli import main as bag_main

    bag = _killed_bag(tmp_path, experiment)
    assert bag_main(["info", str(bag)]) == 1  # what snake-bag info says of it
    out = tmp_path / "cut-report"
    res = subprocess.run([sys.executable, "-m", "snake_study.report", str(bag), "--out",
                          str(out), "--no-figures"], capture_output=True, text=True,
                         timeout=120, cwd=str(tmp_path), env=ros_env(lease()))
    assert res.returncode == 1 and res.stdout == "", res
    assert res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith(f"snake-report: error: {bag} was cut short"), res.stderr
    assert "cut_0.mcap" in res.stderr and f"'snake-bag recover {bag}'" in res.stderr
    assert "--allow-damaged" in res.stderr
    assert not out.exists()
    with pytest.raises(ReportError, match="was cut short"):
        load_run(bag)


def test_a_bag_cut_short_is_reported_with_allow_damaged_or_once_recovered(
        tmp_path, experiment, capsys):
    from snake_bag import recover_bag

    bag = _killed_bag(tmp_path, experiment)
    out = tmp_path / "cut-report"
    assert main([str(bag), "--out", str(out), "--no-figures", "--allow-damaged"]) == 0
    captured = capsys.readouterr()
    assert "warning" in captured.err and "cut_0.mcap" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert 10 < summary["n_samples"] < len(experiment.t)
    assert summary["bag"]["damaged"] is True
    recover_bag(bag)  # what the error line says to do
    again = tmp_path / "recovered-report"
    assert main([str(bag), "--out", str(again), "--no-figures"]) == 0
    assert json.loads((again / "summary.json").read_text())["n_samples"] == summary["n_samples"]


#: Run in a fresh interpreter: no ROS Python package can be imported (rclpy, rosidl, message
#: packages), then the report reads the bag given as argv[1] and writes argv[2].
_WITHOUT_ROS = r"""
import importlib.abc, json, sys

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split(".")[0]
        if (top in ("rclpy", "rpyutils", "builtin_interfaces", "rcl_interfaces")
                or top.startswith("rosidl") or top.endswith("_msgs")):
            raise ModuleNotFoundError(f"blocked: {name}")
        return None

sys.meta_path.insert(0, NoRos())
from snake_study.load_bag import load_run
from snake_study.report import main

run = load_run(sys.argv[1])
assert main([sys.argv[1], "--out", sys.argv[2], "--no-figures"]) == 0
ros = sorted(m for m in sys.modules if m.split(".")[0] == "rclpy" or m.endswith("_msgs"))
print(json.dumps({"kind": run.kind, "rows": len(run.t), "tau": run.tau.tolist(),
                  "sigma2": run.sigma2.tolist(), "slip": run.slip_steps_counter,
                  "path": run.provenance["path_source"], "problems": list(run.problems),
                  "ros": ros}))
"""


def test_the_report_reads_a_bag_where_no_ros_package_can_be_imported(tmp_path, experiment):
    bag = write_suite_bag(tmp_path / "bag", experiment)
    res = subprocess.run([sys.executable, "-c", _WITHOUT_ROS, str(bag), str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout.splitlines()[-1])
    want = load_run(bag)
    assert got["ros"] == [] and got["problems"] == []
    assert (got["kind"], got["rows"], got["slip"], got["path"]) == (
        want.kind, len(want.t), want.slip_steps_counter, want.provenance["path_source"])
    np.testing.assert_array_equal(got["tau"], want.tau)
    np.testing.assert_array_equal(got["sigma2"], want.sigma2)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["n_samples"] == len(want.t)


def test_a_topic_of_another_type_is_not_read(tmp_path, experiment):
    src = write_suite_bag(tmp_path / "full", experiment)
    from snake_bag import read_bag

    with BagWriter(tmp_path / "other", flush_period_s=None) as w:
        for m in read_bag(src):
            kind = "std_msgs/msg/Float64MultiArray" if m.topic == "/alpha_m" else m.type
            w.add_topic(m.topic, kind)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    run = load_run(tmp_path / "other")
    assert any("/alpha_m is a std_msgs/msg/Float64MultiArray, expected geometry_msgs/msg/"
               "Vector3Stamped; not read" in p for p in run.problems)
    assert run.provenance["sigma2_source"] == "model"
    with BagWriter(tmp_path / "bad_state", flush_period_s=None) as w:
        for m in read_bag(src):
            kind = "geometry_msgs/msg/Vector3Stamped" if m.topic == "/head_twist" else m.type
            w.add_topic(m.topic, kind)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    with pytest.raises(ReportError, match="/head_twist is a geometry_msgs/msg/Vector3Stamped"):
        load_run(tmp_path / "bad_state")


def test_damaged_messages_in_a_bag_are_skipped_with_a_problem_line(tmp_path, experiment):
    src = write_suite_bag(tmp_path / "full", experiment)
    from snake_bag import read_bag

    with BagWriter(tmp_path / "damaged", flush_period_s=None) as w:
        for i, m in enumerate(read_bag(src)):
            data = m.data[:9] if m.topic in ("/goal_path", "/diagnostics") and i % 2 else m.data
            w.add_topic(m.topic, m.type)
            w.write(m.topic, data, m.log_time_ns, m.publish_time_ns)
    run = load_run(tmp_path / "damaged")
    skipped = [p for p in run.problems if "does not deserialize" in p]
    assert skipped and all("truncated" in p and p.endswith("skipped") for p in skipped)


def test_a_coulomb_bag_is_checked_only_where_the_wheels_stick(tmp_path):
    """The parameter check compares side_forces with eq. (16): in the coulomb mode only at the
    states where no wheel slides (there and at the state before), where the two agree."""
    import dataclasses

    from snake_study.scenario import ExperimentSetup

    base = ExperimentSetup()
    setup = dataclasses.replace(
        base, sim=dataclasses.replace(base.sim, contact=dataclasses.replace(
            base.sim.contact, model="coulomb", mu=0.3)),
        controller=dataclasses.replace(base.controller, tau_max_Nm=1.0))
    res = run_experiment("ordinary", setup, 3.0)
    assert res.sliding[:100].any() and not res.sliding[-50:].any()  # skids, then sticks
    run = load_run(write_suite_bag(tmp_path / "coulomb", res))
    assert not [p for p in run.problems if "differ from the model" in p], run.problems
    s = run_summary(run)
    assert s["sliding_fraction"] == pytest.approx(run_summary(res)["sliding_fraction"])
    # without wheel_slip the report cannot tell the friction force from eq. (16)
    blind = load_run(write_suite_bag(tmp_path / "blind", res, wheel_slip=False))
    assert [p for p in blind.problems if "differ from the model" in p]
    # and where the wheels stick, wrong robot parameters are still found
    wrong = tmp_path / "robot.yaml"
    wrong.write_text("robot:\n  m: 0.9\n")
    bad = load_run(tmp_path / "coulomb", config=wrong)
    assert [p for p in bad.problems if "are not the simulator's" in p], bad.problems


def _with_controller_diagnostics(src: Path, dst: Path, *arrays: DiagnosticArray) -> Path:
    """A copy of the bag ``src`` in which each of the controller's ``/diagnostics`` messages
    (hardware id snake_controller) is replaced by ``arrays`` (the simulator's are kept)."""
    from snake_bag import read_bag
    from snake_msgs_py import cdr_decode as cd

    with BagWriter(dst, flush_period_s=None) as w:
        for m in read_bag(src):
            w.add_topic(m.topic, m.type)
            ids = [st.hardware_id for st in cd.decode_diagnostics(m.data).status] if (
                m.topic == "/diagnostics") else []
            for data in ([serialize_message(a) for a in arrays] if "snake_controller" in ids
                         else [m.data]):
                w.write(m.topic, data, m.log_time_ns, m.publish_time_ns)
    return dst


@pytest.mark.parametrize("text", ["proposed: tracking", "tracking", ""])
def test_the_controller_kind_is_its_diagnostics_kind_value_not_its_text(tmp_path, experiment,
                                                                        text):
    """The kind is the ``kind`` value of the controller's status, whatever its text says (one
    naming another kind, one without ':', none); the manipulability node's status (the same
    hardware id, no kind value, a text that looks like a kind) does not change it."""
    bag = _with_controller_diagnostics(
        write_suite_bag(tmp_path / "full", experiment), tmp_path / "keyed",
        _diag("snake_controller", text, kind="ordinary", commands=3),
        _diag("snake_controller", "proposed: 12 states", states=12))
    assert load_run(bag).kind == "ordinary"
    out = tmp_path / "out"
    assert main([str(bag), "--out", str(out), "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["controller"] == "ordinary"


@pytest.mark.parametrize("text, kind", [("proposed: tracking", "proposed"), ("tracking", None)])
def test_a_bag_from_before_the_kind_value_takes_the_kind_from_the_status_text(
        tmp_path, experiment, text, kind):
    """Bags recorded before the controller published ``kind``: the text before ':'."""
    bag = _with_controller_diagnostics(
        write_suite_bag(tmp_path / "full", experiment), tmp_path / "old",
        _diag("snake_controller", text, commands=3))
    assert load_run(bag).kind == kind
