"""Controller plugins (snake_controller.plugins, docs/plugins.md): found by entry point, checked
against the contract, and run unchanged in every host.

The example package (examples/snake_controller_example) is installed once into a temporary
folder (``pip install --target``, nothing in the venv changes) that goes on ``sys.path`` here
and on ``PYTHONPATH`` for the commands: the ROS controller node (snake-bringup, lockstep),
snake-experiment and snake-sweep (a local Dask cluster), and snake-realtime at 1 kHz. Each
host's torques are checked against the plugin called offline on the states the host recorded.
The broken plugins of the error tests are distributions written by hand (a ``.dist-info``
folder with ``entry_points.txt`` beside their module), which is all ``importlib.metadata``
reads.
"""

from __future__ import annotations

import csv
import json
import math
import os
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from snake_controller.config import ControllerConfig
from snake_controller.contract import check_output
from snake_controller.errors import (
    ControllerConfigError,
    ControllerContractError,
    ControllerPluginError,
)
from snake_controller.factory import CONTROLLER_KINDS, ControllerFactory, make_controller
from snake_controller.node_config import ControllerNodeConfig
from snake_controller.plugins import CheckedController, load_plugin_settings, plugin_kinds
from snake_model import SnakeParams, StateError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "snake_controller_example"
SETTINGS = EXAMPLE / "config" / "phase_gait.yaml"
KIND = "snake_controller_example/phase_gait"
PARAMS = SnakeParams()
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def example_site(tmp_path_factory) -> Path:
    """The example package installed into a temporary folder (built from a copy, so that no
    build/ or egg-info folder is left in the repository)."""
    base = tmp_path_factory.mktemp("plugin_site")
    src = base / "src"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("build", "*.egg-info",
                                                                 "__pycache__"))
    site = base / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-index", "--disable-pip-version-check",
                    "--target", str(site), str(src)], check=True, capture_output=True)
    return site


@pytest.fixture
def with_example(example_site, monkeypatch) -> Path:
    """The example on sys.path here and on PYTHONPATH for child processes."""
    monkeypatch.syspath_prepend(str(example_site))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(example_site), *filter(None, [os.environ.get("PYTHONPATH")])]))
    return example_site


#: Settings of the host tests, unlike the defaults (so a host that lost plugin_config shows).
GAIT = dict(amplitude_rad=0.45, omega_radps=-0.7, heading_gain=0.2, kd_Nms_per_rad=0.3)


@pytest.fixture
def gait_file(tmp_path) -> Path:
    return _settings(tmp_path, "gait.json", **GAIT)


def _settings(tmp_path: Path, name: str, **values) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(values))  # JSON: a YAML reader takes it too
    return path


def _state(rng, n=PARAMS.n_links):
    theta = rng.uniform(-0.5, 0.5, n)
    return theta, rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.2, 0.2, 2)


def _offline_tau(run, settings: Path | str, path=None) -> np.ndarray:
    """The plugin's torques on the recorded states of ``run`` (a fresh controller reading the
    settings file ``settings``; "" = the defaults)."""
    ctl = make_controller(KIND, run.params, ControllerConfig(plugin_config=str(settings)), path)
    return np.array([ctl.compute(t, th, r, rd).tau_Nm
                     for t, th, r, rd in zip(run.t, run.theta, run.r, run.r_dot, strict=True)])


def _assert_plugin_torques(run, settings: Path, atol: float, path=None) -> None:
    """``run``'s torques are the plugin's with ``settings``, and not with the defaults."""
    np.testing.assert_allclose(run.tau, _offline_tau(run, settings, path), rtol=0, atol=atol)
    assert np.abs(run.tau - _offline_tau(run, "", path)).max() > 1e-3
    assert np.abs(run.tau).max() > 0.05  # a real gait, not zero torque


# ------------------------------------------------------------------ found by name, checked


def test_example_is_found_built_and_reads_its_settings(with_example, tmp_path, rng, gait_file):
    assert KIND in plugin_kinds()
    shipped = make_controller(KIND, PARAMS, ControllerConfig(plugin_config=str(SETTINGS)))
    assert shipped.settings == make_controller(KIND, PARAMS).settings  # the file: the defaults
    cfg = ControllerConfig(plugin_config=str(gait_file))
    ctl = make_controller(KIND, PARAMS, cfg)
    assert isinstance(ctl, CheckedController) and ctl.follows_goals
    assert ctl.settings.amplitude_rad == 0.45  # the file's value, read through plugin_config
    theta, r, r_dot = _state(rng)
    out = ctl.compute(0.3, theta, r, r_dot)
    check_output(out, PARAMS.n_joints, KIND)
    assert out.tau_Nm.shape == (PARAMS.n_joints,) and np.abs(out.tau_Nm).max() > 0.01
    # another settings file, another gait: plugin_config reaches the plugin
    other = ControllerConfig(plugin_config=str(_settings(tmp_path, "g.json", amplitude_rad=0.1)))
    tau2 = make_controller(KIND, PARAMS, other).compute(0.3, theta, r, r_dot).tau_Nm
    assert not np.allclose(tau2, out.tau_Nm)
    # the steering term: the same state left or right of the path turns the other way
    beta_l, xt_l = ctl.steering(np.zeros(PARAMS.n_links), np.array([0.0, 1.0]))
    beta_r, xt_r = ctl.steering(np.zeros(PARAMS.n_links), np.array([0.0, -1.0]))
    assert xt_l > 0 > xt_r and beta_l == -beta_r and beta_l > 0
    with pytest.raises(ControllerPluginError, match=r"'snake_controller_example/phase_gait'.*"
                                                    r"unknown key 'amplitude'"):
        make_controller(KIND, PARAMS, ControllerConfig(
            plugin_config=str(_settings(tmp_path, "bad.json", amplitude=0.1))))
    with pytest.raises(ControllerPluginError, match=r"cannot read controller.plugin_config"):
        load_plugin_settings(str(tmp_path / "missing.yaml"))


def test_builtin_outputs_keep_the_contract_the_plugins_are_held_to(rng):
    theta, r, r_dot = _state(rng)
    for kind in CONTROLLER_KINDS:
        check_output(make_controller(kind, PARAMS).compute(0.1, theta, r, r_dot),
                     PARAMS.n_joints, kind)


def test_unknown_kind_names_it_and_lists_what_is_available(with_example):
    for bad in ("pid", "nope/gait", "snake_controller_example/other"):
        with pytest.raises(ControllerPluginError) as err:
            make_controller(bad, PARAMS)
        text = str(err.value)
        assert repr(bad) in text and KIND in text
        assert "proposed, ordinary, none, serpenoid" in text
    with pytest.raises(ControllerConfigError, match=r"controller\.kind must be one of .*"
                                                    r"snake_controller_example/phase_gait.*"
                                                    r"got 'nope/gait'"):
        ControllerNodeConfig(kind="nope/gait")
    assert ControllerNodeConfig(kind=KIND).kind == KIND  # the node's validator takes plugins
    with pytest.raises(ControllerConfigError, match=r"got 'nope/gait'"):
        ControllerFactory("nope/gait", PARAMS)


BROKEN = '''
import numpy as np
from snake_controller.contract import ControllerBase, ControlOutput


def _out(n, **changes):
    z = np.zeros(2)
    values = dict(tau_Nm=np.zeros(n), alpha_t=z, alpha_m=z, alpha=z, v_t=z, w_m=0.0,
                  sigma2=0.0, sigma2_measure="proposed", candidate_sigma2=np.empty(0),
                  best_index=-1, cross_track_m=0.0, n_saturated=0, rank=-1, status="ok")
    values.update(changes)
    return ControlOutput(**values)


class Good(ControllerBase):
    def compute(self, t_s, theta, r, r_dot):
        return _out(self.params.n_joints, tau_Nm=np.full(self.params.n_joints, 0.25))


class BadShape(ControllerBase):
    def compute(self, t_s, theta, r, r_dot):
        return _out(self.params.n_joints, tau_Nm=np.zeros(3))


class NanTorque(ControllerBase):
    follows_goals = False  # runs from the first state, as the serpenoid does

    def compute(self, t_s, theta, r, r_dot):
        tau = np.zeros(self.params.n_joints)
        tau[4] = np.nan
        return _out(self.params.n_joints, tau_Nm=tau)


class BadStatus(ControllerBase):
    def compute(self, t_s, theta, r, r_dot):
        return _out(self.params.n_joints, status="fine")


class ReturnsDict(ControllerBase):
    def compute(self, t_s, theta, r, r_dot):
        return {"tau_Nm": np.zeros(self.params.n_joints)}


class Raises(ControllerBase):
    def compute(self, t_s, theta, r, r_dot):
        return 1 / 0


class BadInit(ControllerBase):
    def __init__(self, params, config=None, path=None):
        raise RuntimeError("no policy file")
'''

ENTRY_POINTS = """[snake_controller.controllers]
good = broken_plugins_mod:Good
bad_shape = broken_plugins_mod:BadShape
nan_torque = broken_plugins_mod:NanTorque
bad_status = broken_plugins_mod:BadStatus
returns_dict = broken_plugins_mod:ReturnsDict
raises = broken_plugins_mod:Raises
bad_init = broken_plugins_mod:BadInit
missing = broken_plugins_gone:Controller
"""


@pytest.fixture
def broken(tmp_path, monkeypatch) -> Path:
    """The distribution ``Broken-Plugins`` (kinds broken_plugins/...) on sys.path."""
    site = tmp_path / "broken_site"
    info = site / "Broken_Plugins-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: Broken-Plugins\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    (site / "broken_plugins_mod.py").write_text(BROKEN)
    monkeypatch.syspath_prepend(str(site))
    return site


@pytest.mark.parametrize("name, message", [
    ("bad_shape", r"tau_Nm has shape \(3,\), expected \(9,\)"),
    ("nan_torque", r"tau_Nm holds NaN or inf: \[0\.0, 0\.0, 0\.0, 0\.0, nan"),
    ("bad_status", r"status 'fine' is not one of \('ok', 'saturated'"),
    ("returns_dict", r"compute returned dict, expected a snake_controller\.contract\."
                     r"ControlOutput"),
    ("raises", r"compute raised ZeroDivisionError: division by zero"),
])
def test_a_step_that_breaks_the_contract_names_the_plugin(broken, rng, name, message):
    kind = f"broken_plugins/{name}"  # the distribution's name, normalised
    ctl = make_controller(kind, PARAMS)
    theta, r, r_dot = _state(rng)
    with pytest.raises(ControllerContractError, match=rf"^controller '{kind}': {message}"):
        ctl.compute(0.0, theta, r, r_dot)
    assert ctl.violations == 1 and ctl.last_violation.startswith(f"controller '{kind}'")
    # a bad input is still the caller's StateError, named, before the plugin runs
    with pytest.raises(StateError, match="theta must have shape"):
        ctl.compute(0.0, theta[:3], r, r_dot)
    assert ctl.violations == 1


def test_a_plugin_that_does_not_load_or_build_is_named(broken):
    with pytest.raises(ControllerPluginError, match=r"controller plugin 'broken_plugins/missing' "
                                                    r"\(missing = broken_plugins_gone:Controller"
                                                    r"\) failed to load: ModuleNotFoundError: "
                                                    r"No module named 'broken_plugins_gone'"):
        make_controller("broken_plugins/missing", PARAMS)
    with pytest.raises(ControllerPluginError, match=r"controller plugin 'broken_plugins/bad_init'"
                                                    r": BadInit\(params, config, path\) raised "
                                                    r"RuntimeError: no policy file"):
        make_controller("broken_plugins/bad_init", PARAMS)


def test_a_host_outside_strict_mode_takes_a_broken_step_as_zero_torque(broken):
    """The real-time loop's rule (ControlLoop, not strict): counted, zero torque, goes on."""
    from snake_sim.core import Simulator
    from snake_sim.loop import ControlLoop

    sim = Simulator(PARAMS)
    loop = ControlLoop(sim, controller=make_controller("broken_plugins/nan_torque", PARAMS))
    tau = []
    loop.on_command = lambda stamp, t, out: tau.append(t.copy())
    for _ in range(3):
        loop.control_period()
    assert loop.counters["control_errors"] == 3 and loop.counters["bad_torques"] == 0
    assert np.all(np.array(tau) == 0.0) and np.isfinite(sim.last_report.theta).all()
    good = ControlLoop(Simulator(PARAMS), controller=make_controller("broken_plugins/good",
                                                                     PARAMS))
    assert good.control_period().tau_Nm[0] == 0.25 and good.counters["control_errors"] == 0


def test_controller_node_answers_a_broken_step_with_zero_torque(broken, monkeypatch):
    """The ROS controller node neither crashes nor publishes NaN: zero torque for that state,
    the error counted, the status invalid_torque, and the next state answered the same way."""
    rp = _require_ros()
    from sensor_msgs.msg import JointState
    from test_ros_nodes import PERIOD_NS, Harness, StateFeeder

    from snake_msgs_py import conventions as cv
    from snake_msgs_py import conversions as cx

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with rp.DomainLease(f"{__name__}.node_contract") as lease:
        h = Harness(lease.domain_id)
        try:
            cmds = h.record(JointState, cv.TOPIC_JOINT_COMMANDS)
            ctl = h.controller(kind="broken_plugins/nan_torque")
            feed = StateFeeder(h)
            for k in (1, 2):
                feed.publish(k * PERIOD_NS)
                h.spin_until(lambda k=k: len(cmds) == k, what=f"the answer to state {k}")
            assert [cx.time_ns(c.header.stamp) for c in cmds] == [PERIOD_NS, 2 * PERIOD_NS]
            assert all(list(c.effort) == [0.0] * (PARAMS.n_links - 1) for c in cmds)
            assert ctl.counters["contract_errors"] == 2 and ctl.counters["commands"] == 2
            assert ctl._last_status == "invalid_torque"
        finally:
            h.close()


def test_snake_experiment_exits_2_naming_a_plugin_that_breaks_the_contract(broken, tmp_path,
                                                                           capsys):
    from snake_study import experiment

    rc = experiment.main(["--controller", "broken_plugins/bad_shape", "--duration", "0.05",
                          "--out", str(tmp_path / "out"), "--no-figures", "--quiet"])
    assert rc == 2
    assert "snake-experiment: error: controller 'broken_plugins/bad_shape': tau_Nm has shape " \
           "(3,), expected (9,)" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        experiment.main(["--controller", "broken_plugins/nothing", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "got 'broken_plugins/nothing'" in capsys.readouterr().err


def test_factory_pickles_the_kind_and_resolves_it_in_a_fresh_process(with_example, tmp_path,
                                                                     rng, gait_file):
    factory = ControllerFactory(KIND, PARAMS, ControllerConfig(plugin_config=str(gait_file)))
    data = pickle.dumps(factory)
    assert b"PhaseGaitController" not in data  # the kind string travels, not the class
    (tmp_path / "factory.pkl").write_bytes(data)
    theta, r, r_dot = _state(rng)
    np.save(tmp_path / "state.npy", np.concatenate([theta, r, r_dot]))
    script = textwrap.dedent("""
        import pickle, sys
        import numpy as np
        d = sys.argv[1]
        factory = pickle.load(open(d + "/factory.pkl", "rb"))
        assert "snake_controller_example.phase_gait" not in sys.modules
        s = np.load(d + "/state.npy")
        out = factory().compute(0.7, s[:-4], s[-4:-2], s[-2:])
        assert "snake_controller_example.phase_gait" in sys.modules
        np.save(d + "/tau.npy", out.tau_Nm)
    """)
    subprocess.run([sys.executable, "-c", script, str(tmp_path)], check=True, env=os.environ)
    expected = factory().compute(0.7, theta, r, r_dot).tau_Nm
    np.testing.assert_array_equal(np.load(tmp_path / "tau.npy"), expected)
    default = make_controller(KIND, PARAMS).compute(0.7, theta, r, r_dot).tau_Nm
    assert np.abs(default - expected).max() > 1e-3  # the settings file was read there


def test_contract_check_is_cheap(with_example, rng):
    """The wrapper's checks cost little beside the plugin's own step (bench numbers:
    docs/plugins.md); a loose bound, only to catch a check that went quadratic or slow."""
    import time

    ctl = make_controller(KIND, PARAMS, ControllerConfig(plugin_config=str(SETTINGS)))
    theta, r, r_dot = _state(rng)
    out = ctl.compute(0.1, theta, r, r_dot)
    t0 = time.perf_counter()
    for _ in range(2000):
        check_output(out, PARAMS.n_joints, KIND)
    per_call_s = (time.perf_counter() - t0) / 2000
    assert per_call_s < 100e-6, per_call_s


# ------------------------------------------------------------------ the three hosts


def _require_ros():
    rp = pytest.importorskip("rosproc")
    pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
    return rp


def test_ros_controller_node_publishes_the_plugins_torques(with_example, tmp_path, gait_file):
    """snake-bringup, lockstep, the controller node running the plugin: every recorded command
    is the plugin's answer to the recorded state."""
    rp = _require_ros()
    from snake_study.load_bag import load_run

    params_file = tmp_path / "plugin.yaml"
    params_file.write_text(f"/**/controller:\n  ros__parameters:\n    kind: {KIND}\n"
                           f"    plugin_config: {gait_file}\n")
    suite = rp.Suite(f"{__name__}.node", tmp_path)
    bag = tmp_path / "bag"
    p = rp.RosProcess([BIN / "snake-bringup", "--config", str(params_file), "--duration", "2",
                       "--record", str(bag), "--log-dir", str(tmp_path / "logs")],
                      tmp_path / "bringup.log", suite.env(), "snake-bringup")
    suite.procs.append(p)
    try:
        p.start()
        assert p.wait(120.0) == 0, p.output()
    finally:
        assert suite.close() == []
    run = load_run(bag)
    assert run.kind == KIND and len(run.t) == 201
    _assert_plugin_torques(run, gait_file, 1e-12, run.path)
    serpenoid = make_controller("serpenoid", run.params)
    assert not np.allclose(serpenoid.compute(run.t[50], run.theta[50], run.r[50],
                                             run.r_dot[50]).tau_Nm, run.tau[50], atol=1e-3)


def test_snake_experiment_and_a_sweep_run_the_plugin(with_example, tmp_path, gait_file):
    """snake-experiment --controller <plugin> and snake-sweep over two settings files (a local
    Dask cluster): the sweep's rows are the experiment's numbers, the torques the plugin's."""
    slow = _settings(tmp_path, "slow.json", amplitude_rad=0.3, omega_radps=-0.8)
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(f"controller:\n  plugin_config: {gait_file}\n")
    out = tmp_path / "exp"
    res = subprocess.run([BIN / "snake-experiment", "--controller", KIND, "--duration", "0.5",
                          "--config", str(cfg), "--out", str(out), "--no-figures", "--quiet"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == KIND
    with (out / "timeseries.csv").open() as f:
        rows = list(csv.DictReader(f))
    n_j = PARAMS.n_joints
    tau = np.array([[float(row[f"tau_{j + 1}"]) for j in range(n_j)] for row in rows])
    state = np.array([[float(row[k]) for k in ("t", "x", "y", "vx", "vy")]
                      + [float(row[f"theta_{i + 1}"]) for i in range(PARAMS.n_links)]
                      for row in rows])
    ctl = make_controller(KIND, PARAMS, ControllerConfig(plugin_config=str(gait_file)))
    default = make_controller(KIND, PARAMS)
    for k in (0, 10, len(rows) - 1):
        s = state[k]
        np.testing.assert_allclose(ctl.compute(s[0], s[5:], s[1:3], s[3:5]).tau_Nm, tau[k],
                                   rtol=1e-9, atol=1e-9)
        assert np.abs(default.compute(s[0], s[5:], s[1:3], s[3:5]).tau_Nm - tau[k]).max() > 1e-3

    spec = tmp_path / "spec.yaml"
    spec.write_text(f"duration_s: 0.5\ncontrollers: [{KIND}]\n"
                    f"grid:\n  controller.plugin_config: ['{gait_file}', '{slow}']\n")
    res = subprocess.run([BIN / "snake-sweep", str(spec), "--out", str(tmp_path / "sweep"),
                          "--workers", "1", "--no-figure", "--quiet"],
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    with (tmp_path / "sweep" / "results.csv").open() as f:
        results = list(csv.DictReader(f))
    assert len(results) == 2 and all(r["error"] == "" and r["controller"] == KIND
                                     for r in results)
    by_file = {r["controller.plugin_config"]: r for r in results}
    same = by_file[str(gait_file)]
    for key in ("mean_torque_Nm", "mean_side_force_N", "distance_x_m"):
        assert math.isclose(float(same[key]), summary[key], rel_tol=1e-12), key
    assert not math.isclose(float(by_file[str(slow)]["mean_torque_Nm"]),
                            summary["mean_torque_Nm"], rel_tol=1e-3)


def test_snake_realtime_runs_the_plugin_at_1khz_every_period_recorded(with_example, tmp_path,
                                                                     gait_file):
    rp = _require_ros()
    from snake_bag import bag_info
    from snake_study.load_bag import load_run

    suite = rp.Suite(f"{__name__}.realtime", tmp_path)
    bag, stats = tmp_path / "bag", tmp_path / "stats.json"
    try:
        rc, output = suite.run(
            "snake_bringup", "snake-realtime", "--record", str(bag), "--duration", "1",
            "--stats-json", str(stats), "--rt-priority", "0", "--ros-args",
            "-p", "simulator:mode:=free_running", "-p", "simulator:control_period_s:=0.001",
            "-p", f"controller:kind:={KIND}", "-p", f"controller:plugin_config:={gait_file}",
            timeout_s=120.0)
        assert rc == 0, output
    finally:
        assert suite.close() == []
    numbers = json.loads(stats.read_text())
    assert numbers["steps"] == 1000 and numbers["edge_records"] == 1000
    assert numbers["control_errors"] == 0 and numbers["record_overflows"] == 0
    assert numbers["controller_error"] == ""
    counts = {t["name"]: t["message_count"] for t in bag_info(bag)["topics"]}
    assert counts["/joint_states"] == counts["/joint_commands"] == 1000
    assert bag_info(bag)["custom_data"]["controller:kind"] == repr(KIND)
    run = load_run(bag)
    assert len(run.t) == 1000
    # the loop's time is k K dt, the bag's the stamp k P: equal to rounding
    _assert_plugin_torques(run, gait_file, 1e-9)

