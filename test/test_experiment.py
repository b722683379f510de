"""Tests of the snake-experiment command and the offline runner (snake_study: scenario, run,
metrics, writers, experiment, figures)."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from snake_controller.paths import CirclePath, LinePath
from snake_model import SnakeParams, joint_positions, manipulability, side_forces
from snake_sim.core import SimConfig, advance_state
from snake_study.errors import ExperimentError
from snake_study.experiment import main
from snake_study.figures import body_points
from snake_study.metrics import summarize
from snake_study.run import run_experiment
from snake_study.scenario import ExperimentSetup, load_experiment_setup
from snake_study.writers import timeseries_columns

SHORT_S = 3.0
PERIOD_S = 0.01
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: The header for n = 4, written out by hand (not built by the code under test).
HEADER_N4 = (
    "t,x,y,vx,vy,theta_1,theta_2,theta_3,theta_4,phi_1,phi_2,phi_3,tau_1,tau_2,tau_3,"
    "f_1,f_2,f_3,f_4,sigma2,sigma2_ordinary,cross_track_m,slip_steps"
)
REQUIRED_SUMMARY_KEYS = (
    "winding_amplitude_m", "mean_side_force_N", "max_abs_side_force_N", "mean_torque_Nm",
    "distance_x_m", "rms_cross_track_m", "slip_steps", "wall_s", "real_time_factor",
)


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        header = next(csv.reader(fh))
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """A 3 s proposed run with n = 4 through the command line entry point."""
    out = tmp_path_factory.mktemp("short")
    rc = main(["--controller", "proposed", "--duration", str(SHORT_S), "--links", "4",
               "--out", str(out), "--quiet"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def compare_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("compare")
    assert main(["--compare", "--duration", "2", "--out", str(out), "--quiet"]) == 0
    return out


# ------------------------------------------------------------------------------ outputs


def test_csv_columns_and_rows(short_run):
    header, data = read_csv(short_run / "timeseries.csv")
    assert ",".join(header) == HEADER_N4
    assert timeseries_columns(4) == HEADER_N4.split(",")
    # rows t_k = k P for k = 0 .. duration / P: t = 0 is included
    n_rows = round(SHORT_S / PERIOD_S) + 1
    assert data.shape == (n_rows, len(header))
    np.testing.assert_allclose(data[:, 0], np.arange(n_rows) * PERIOD_S, rtol=0, atol=1e-12)
    cols = {name: data[:, i] for i, name in enumerate(header)}
    # phi = theta_{j+1} - theta_j, and the head starts at the default initial condition
    np.testing.assert_allclose(cols["phi_2"], cols["theta_3"] - cols["theta_2"], atol=1e-15)
    assert (cols["x"][0], cols["y"][0], cols["vx"][0], cols["vy"][0]) == (0.0, 0.0, 0.05, 0.0)
    assert cols["x"][-1] > 0.3  # the robot moved toward +x
    assert np.all(cols["slip_steps"] == 0)


def test_summary_keys_present_and_finite(short_run):
    s = json.loads((short_run / "summary.json").read_text())
    for key in REQUIRED_SUMMARY_KEYS:
        assert key in s, key
        assert isinstance(s[key], (int, float)) and math.isfinite(s[key]), (key, s[key])
    assert s["controller"] == "proposed"
    assert s["n_links"] == 4
    assert s["duration_s"] == SHORT_S
    assert s["parameters"]["robot"]["n_links"] == 4
    assert s["parameters"]["controller"]["v_mps"] == 0.35
    assert s["parameters"]["sim"]["dt_s"] == 0.001
    assert s["slip_steps"] == 0
    assert s["real_time_factor"] == pytest.approx(SHORT_S / s["wall_s"])
    # summary.json is summarize() of the CSV's arrays
    header, data = read_csv(short_run / "timeseries.csv")
    col = {name: i for i, name in enumerate(header)}
    taus = [col[f"tau_{j}"] for j in (1, 2, 3)]
    fs = [col[f"f_{i}"] for i in (1, 2, 3, 4)]
    again = summarize(data[:, 0], data[:, 1:3], data[:, 3:5], data[:, taus], data[:, fs])
    for key in ("winding_amplitude_m", "mean_side_force_N", "mean_torque_Nm", "distance_x_m",
                "rms_cross_track_m", "max_abs_side_force_N"):
        assert again[key] == pytest.approx(s[key], rel=1e-12), key


def test_figures_exist_and_are_small_pngs(short_run):
    for name in ("head_trace.png", "torque_norm.png", "side_force_norm.png", "sigma2.png"):
        p = short_run / name
        assert p.read_bytes()[:8] == PNG_MAGIC, name
        assert 5_000 < p.stat().st_size < 300_000, (name, p.stat().st_size)


def test_tau_column_is_held_until_the_next_row(short_run):
    """Row k's state advanced one period with row k's tau gives row k+1's state (exactly)."""
    header, data = read_csv(short_run / "timeseries.csv")
    n = 4
    params = SnakeParams(n_links=n)
    col = {name: i for i, name in enumerate(header)}
    x_cols = [col[f"theta_{i}"] for i in range(1, n + 1)] + [col[c] for c in ("x", "y", "vx", "vy")]
    tau_cols = [col[f"tau_{j}"] for j in range(1, n)]
    f_cols = [col[f"f_{i}"] for i in range(1, n + 1)]
    worst_prev = 0.0
    for k in (1, 17, 150, 298):
        x_k, x_next = data[k, x_cols], data[k + 1, x_cols]
        pred = advance_state(params, x_k, data[k, tau_cols], 10, 1e-3)
        np.testing.assert_allclose(pred, x_next, rtol=0, atol=1e-13)
        # the previous row's torque does not reproduce it: the convention is observable
        other = advance_state(params, x_k, data[k - 1, tau_cols], 10, 1e-3)
        worst_prev = max(worst_prev, np.abs(other - x_next).max())
        # f of the row = side forces at the row's state under the row's torque
        theta, r_dot = x_k[:n], x_k[n + 2:]
        f_row = side_forces(params, theta, r_dot, data[k, tau_cols])
        np.testing.assert_allclose(data[k, f_cols], f_row, rtol=1e-12, atol=1e-12)
        # sigma2 column: the proposed measure of the row's state
        s2 = manipulability(params, theta, r_dot, "proposed", rcond=1e-10)[1]
        assert data[k, col["sigma2"]] == pytest.approx(s2, rel=1e-12)
    assert worst_prev > 1e-9


def test_same_inputs_give_bit_identical_csv(short_run, tmp_path):
    rc = main(["--controller", "proposed", "--duration", str(SHORT_S), "--links", "4",
               "--out", str(tmp_path), "--quiet", "--no-figures"])
    assert rc == 0
    assert (tmp_path / "timeseries.csv").read_bytes() == (short_run / "timeseries.csv").read_bytes()
    assert not (tmp_path / "head_trace.png").exists()


def test_compare_writes_both_runs_and_ratios(compare_run):
    for kind in ("proposed", "ordinary"):
        assert (compare_run / kind / "timeseries.csv").is_file()
        assert (compare_run / kind / "summary.json").is_file()
    for name in ("head_trace", "torque_norm", "side_force_norm", "sigma2"):
        p = compare_run / f"compare_{name}.png"
        assert p.read_bytes()[:8] == PNG_MAGIC and p.stat().st_size < 300_000
    comp = json.loads((compare_run / "compare_summary.json").read_text())
    prop = json.loads((compare_run / "proposed" / "summary.json").read_text())
    ordi = json.loads((compare_run / "ordinary" / "summary.json").read_text())
    assert comp["runs"]["proposed"] == prop and comp["runs"]["ordinary"] == ordi
    ratios = comp["ratios_proposed_over_ordinary"]
    for key in ("winding_amplitude_m", "mean_side_force_N", "mean_torque_Nm"):
        assert ratios[key] == pytest.approx(prop[key] / ordi[key], rel=1e-12)
    # same inputs: the two runs start from the same state
    _, dp = read_csv(compare_run / "proposed" / "timeseries.csv")
    header, do = read_csv(compare_run / "ordinary" / "timeseries.csv")
    np.testing.assert_array_equal(dp[0, :5], do[0, :5])
    assert prop["parameters"] == ordi["parameters"]
    # the ordinary run's sigma2 column is the PROPOSED measure (comparable), the extra
    # column the ordinary one
    params = SnakeParams()
    col = {name: i for i, name in enumerate(header)}
    k = 120
    theta = do[k, [col[f"theta_{i}"] for i in range(1, 11)]]
    r_dot = do[k, [col["vx"], col["vy"]]]
    assert do[k, col["sigma2"]] == pytest.approx(
        manipulability(params, theta, r_dot, "proposed")[1], rel=1e-12)
    assert do[k, col["sigma2_ordinary"]] == pytest.approx(
        manipulability(params, theta, r_dot, "ordinary")[1], rel=1e-12)
    assert do[k, col["sigma2"]] != pytest.approx(do[k, col["sigma2_ordinary"]], rel=1e-3)


def test_progress_line_on_stderr(tmp_path, capsys):
    assert main(["--controller", "none", "--duration", "2", "--links", "4", "--out",
                 str(tmp_path), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "[none] t =" in err and "100 %" in err and "real time" in err


def test_config_file_sections(tmp_path):
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(
        "robot:\n  n_links: 5\n  m: 0.5\n"
        "sim:\n  dt_s: 0.002\n  control_period_s: 0.02\n"
        "controller:\n  control_rate_hz: 50.0\n  v_mps: 0.2\n"
    )
    out = tmp_path / "out"
    assert main(["--controller", "serpenoid", "--duration", "1", "--config", str(cfg),
                 "--out", str(out), "--quiet", "--no-figures"]) == 0
    header, data = read_csv(out / "timeseries.csv")
    assert header == timeseries_columns(5)
    assert data.shape[0] == 51  # 1 s / 20 ms + 1
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["robot"]["m"] == 0.5
    assert s["parameters"]["sim"]["control_period_s"] == 0.02
    assert s["parameters"]["controller"]["v_mps"] == 0.2
    assert s["parameters"]["config_file"] == str(cfg)
    # missing sections take the defaults; --links overrides robot.n_links
    only_ctl = tmp_path / "ctl.yaml"
    only_ctl.write_text("controller:\n  v_mps: 0.3\n")
    setup = load_experiment_setup(only_ctl, n_links=6)
    assert setup.params == SnakeParams(n_links=6)
    assert setup.sim == SimConfig()
    assert setup.controller.v_mps == 0.3


# ------------------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--controller", "bogus"], "bogus"),
        (["--duration", "-1"], "--duration.*-1"),
        (["--duration", "abc"], "--duration.*abc"),
        (["--duration", "nan"], "--duration.*nan"),
        (["--duration", "0.004"], "--duration.*0.004.*shorter than one control period"),
        (["--links", "2"], "--links.*2"),
        (["--links", "ten"], "--links.*ten"),
        (["--config", "/no/such/file.yaml"], "--config.*no such file"),
        (["--snapshots", "0"], "--snapshots.*0"),
        (["--compare", "--controller", "ordinary"], "not allowed with"),
    ],
)
def test_bad_arguments_exit_with_a_message(argv, match, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(tmp_path / "o"), "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "text, match",
    [
        ("robot:\n  m: -1.0\n", r"m must be > 0, got -1\.0"),
        ("sim:\n  dt_s: 0.0\n", r"dt_s must be > 0"),
        ("controller:\n  v_mps: fast\n", r"controller\.v_mps must be a number, got 'fast'"),
        ("robots:\n  m: 1.0\n", r"unknown top-level key\(s\) \['robots'\]"),
        ("- 1\n- 2\n", "must hold a mapping"),
        ("sim:\n  control_period_s: 0.02\n", r"control_rate_hz = 100\.0 Hz does not match"),
        ("sim:\n  initial:\n    phi_rad: [0.1, 0.2]\n", r"phi_rad must have n_links - 1 = 9"),
    ],
)
def test_bad_config_file_exits_naming_the_value(text, match, tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    with pytest.raises(SystemExit) as exc:
        main(["--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert str(cfg) in err


def test_run_experiment_rejects_bad_inputs():
    with pytest.raises(ExperimentError, match="kind must be one of .* got 'fast'"):
        run_experiment("fast", ExperimentSetup(), 1.0)
    with pytest.raises(ExperimentError, match=r"duration_s must be a finite number > 0.*inf"):
        run_experiment("proposed", ExperimentSetup(), math.inf)
    with pytest.raises(ExperimentError, match="shorter than one control period"):
        run_experiment("proposed", ExperimentSetup(), 0.005)


# ------------------------------------------------------------------------------ summarize


def synthetic_run(amp_m=0.3, period_s=2.0, span_s=20.0, y0_m=0.0):
    t = np.round(np.arange(0.0, span_s + 1e-9, 0.01), 10)
    r = np.column_stack((0.25 * t, y0_m + amp_m * np.sin(2.0 * np.pi * t / period_s)))
    r_dot = np.column_stack((np.full_like(t, 0.25),
                             amp_m * 2 * np.pi / period_s * np.cos(2 * np.pi * t / period_s)))
    tau = np.tile([3.0, 4.0, 0.0], (t.size, 1))  # ||tau|| = 5
    tau[t < 10.0] *= 2.0  # ||tau|| = 10 in the first half
    f = np.zeros((t.size, 4))
    f[t < 10.0, 0] = 1.0  # ||f|| = 1 in the first half
    f[t >= 10.0, 1] = -2.0  # ||f|| = 2 in the second half
    return t, r, r_dot, tau, f


def test_summarize_sine_trace():
    t, r, r_dot, tau, f = synthetic_run()
    s = summarize(t, r, r_dot, tau, f, f_max_N=1.5, slip_steps=np.arange(t.size) % 2,
                  wall_s=4.0, sigma2=np.where(t >= 10.0, 3.0, 1.0))
    assert s["second_half_start_s"] == 10.0
    assert s["winding_amplitude_m"] == pytest.approx(0.6, rel=1e-12)  # peak-to-peak 2 A
    assert s["rms_cross_track_m"] == pytest.approx(0.3 / math.sqrt(2.0), rel=2e-3)
    assert s["mean_side_force_N"] == pytest.approx(2.0)
    assert s["mean_side_force_first_half_N"] == pytest.approx(1.0)
    assert s["max_abs_side_force_N"] == 2.0
    assert s["mean_torque_Nm"] == pytest.approx(5.0)
    assert s["mean_torque_first_half_Nm"] == pytest.approx(10.0)
    assert s["max_abs_torque_Nm"] == 8.0
    assert s["distance_x_m"] == pytest.approx(5.0)
    assert s["mean_sigma2"] == 3.0 and s["mean_sigma2_first_half"] == 1.0
    assert s["slip_steps"] == t.size // 2
    assert s["slip_samples"] == np.count_nonzero(t >= 10.0)  # |f_2| = 2 > 1.5
    assert s["wall_s"] == 4.0 and s["real_time_factor"] == pytest.approx(5.0)
    json.dumps(s, allow_nan=False)  # JSON-ready


def test_summarize_measures_winding_across_the_path():
    """Winding = peak-to-peak of the cross-track error: an offset or a shifted line change
    nothing, a path through the trace's centre gives the same amplitude."""
    base = summarize(*synthetic_run())
    shifted = summarize(*synthetic_run(y0_m=1.0), path=LinePath((0.0, 1.0), (1.0, 0.0)))
    assert shifted["winding_amplitude_m"] == pytest.approx(base["winding_amplitude_m"])
    assert shifted["rms_cross_track_m"] == pytest.approx(base["rms_cross_track_m"])
    off = summarize(*synthetic_run(y0_m=1.0))
    assert off["winding_amplitude_m"] == pytest.approx(0.6)
    assert off["rms_cross_track_m"] > 1.0
    assert base["slip_steps"] is None and base["real_time_factor"] is None
    # a circle far away: the cross-track error is the radial distance minus R
    circ = summarize(*synthetic_run(), path=CirclePath((2.5, -50.0), 50.0))
    assert 0.5 < circ["winding_amplitude_m"] < 0.7


def test_summarize_rejects_bad_shapes():
    t, r, r_dot, tau, f = synthetic_run()
    with pytest.raises(ExperimentError, match=r"r must have shape \(2001, 2\), got \(2000, 2\)"):
        summarize(t, r[:-1], r_dot, tau, f)
    with pytest.raises(ExperimentError, match="strictly increasing"):
        summarize(t[::-1], r, r_dot, tau, f)
    with pytest.raises(ExperimentError, match="at least 2 samples"):
        summarize(t[:1], r[:1], r_dot[:1], tau[:1], f[:1])


def test_body_points_match_the_model():
    params = SnakeParams(n_links=6)
    theta = np.array([0.1, -0.2, 0.4, 0.0, 0.3, -0.5])
    r = np.array([1.0, -2.0])
    np.testing.assert_allclose(body_points(theta, r, params.l), joint_positions(params, theta, r),
                               atol=1e-15)


def test_sliding_metrics_by_hand():
    from snake_study.metrics import LOCK_IN_HOLD_S, sliding_metrics

    t = np.arange(6) * 0.5  # 0 .. 2.5 s
    sliding = np.zeros((6, 2), dtype=bool)
    sliding[0, 0] = sliding[1, 1] = True  # both wheels slide early, then stick
    v = np.zeros((6, 2))
    v[0, 0], v[1, 1], v[5, 0] = 0.2, -0.4, 9.0  # the last sample adds no distance
    m = sliding_metrics(t, sliding, v)
    assert m["sliding_fraction"] == 2 / 12
    assert m["slip_distance_m"] == [0.2 * 0.5, 0.4 * 0.5]
    assert m["lock_in_s"] == 1.0 and LOCK_IN_HOLD_S <= 2.5 - 1.0
    sliding[4, 0] = True  # a slide at 2.0 s: from 1.0 s only 1.0 s of sticking, enough
    assert sliding_metrics(t, sliding, v)["lock_in_s"] == 1.0
    sliding[3, 0] = True  # at 1.5 s: from 1.0 s only 0.5 s; from 2.5 s to the end
    assert sliding_metrics(t, sliding, v)["lock_in_s"] == 2.5
    sliding[5, 1] = True  # still sliding at the end: not locked in
    assert sliding_metrics(t, sliding, v)["lock_in_s"] is None
    assert sliding_metrics(t, None, None) == {
        "sliding_fraction": None, "slip_distance_m": None, "lock_in_s": None}
    with pytest.raises(ValueError, match="must be"):
        sliding_metrics(t, sliding[:3], v)


def test_a_coulomb_run_reports_its_sliding():
    import dataclasses

    from snake_study.metrics import run_summary

    def run(**contact):
        base = ExperimentSetup()
        sim = dataclasses.replace(base.sim, contact=dataclasses.replace(base.sim.contact,
                                                                        **contact))
        return run_summary(run_experiment("serpenoid", dataclasses.replace(base, sim=sim),
                                          1.0))

    exact = run()
    assert exact["sliding_fraction"] is None and exact["lock_in_s"] is None
    grip = run(model="coulomb", mu=50.0)  # no wheel needs that much: it never slides
    assert grip["sliding_fraction"] == 0.0 and grip["lock_in_s"] == 0.0
    assert grip["slip_distance_m"] == [0.0] * 10
    ice = run(model="coulomb", mu=0.3)  # the serpenoid gait needs more: wheels skid
    assert ice["sliding_fraction"] > 0.2 and max(ice["slip_distance_m"]) > 0.01
