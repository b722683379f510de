"""Tests of the pure simulator core snake_sim.core (RK4, ZOH, slip, energy, config)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from snake_model import (
    SnakeParams,
    StateError,
    constraint_matrices,
    forward_dynamics,
    kinetic_energy,
    manipulability,
    serpenoid_angles,
    side_forces,
    state_derivative,
    wheel_positions,
    wheel_velocities,
)
from snake_sim.core import (
    DEFAULT_HEAD_SPEED_MPS,
    InitialCondition,
    SimConfig,
    SimConfigError,
    SimReport,
    Simulator,
    advance_state,
    load_sim_config,
    rk4_hold,
    sim_config_from_mapping,
)

ROOT = Path(__file__).resolve().parents[1]
SIM_YAML = ROOT / "config" / "sim.yaml"


@pytest.fixture
def params() -> SnakeParams:
    return SnakeParams()


def _theta_dot(rep: SimReport) -> np.ndarray:
    """Link rates rebuilt from the reported head yaw rate and joint rates."""
    return rep.yaw_rate_radps + np.concatenate(([0.0], np.cumsum(rep.phi_dot)))


def _ivp_reference(params, x0, taus, period_s):
    """States at the period ends from DOP853 (rtol 1e-10), torque held per period."""
    x = np.array(x0, dtype=float)
    out = []
    for tau in taus:
        sol = solve_ivp(
            lambda _t, y, tau=tau: state_derivative(params, y, tau),
            (0.0, period_s),
            x,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
        )
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


def _manual_rk4(params, x, tau, n_steps, h):
    """Textbook RK4 on snake_model.state_derivative (the independent reference)."""
    x = np.array(x, dtype=float)
    for _ in range(n_steps):
        k1 = state_derivative(params, x, tau)
        k2 = state_derivative(params, x + 0.5 * h * k1, tau)
        k3 = state_derivative(params, x + 0.5 * h * k2, tau)
        k4 = state_derivative(params, x + h * k3, tau)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def _simulate(params, config, taus):
    sim = Simulator(params, config)
    return sim, [sim.step(tau) for tau in taus]


def _time_varying_taus(rng, n_joints, n_periods, period_s, amp):
    """Sinusoids sampled at the period starts plus noise: a new torque every period."""
    phase = rng.uniform(0.0, 2.0 * np.pi, n_joints)
    t = np.arange(n_periods)[:, None] * period_s
    return amp * np.sin(2.0 * t + phase) + 0.3 * amp * rng.normal(size=(n_periods, n_joints))


# ------------------------------------------------------------------ accuracy


@pytest.mark.parametrize("n_links", [4, 10])
def test_rk4_matches_solve_ivp_constant_torque(rng, n_links):
    params = SnakeParams(n_links=n_links)
    tau = rng.normal(0.0, 0.1, n_links - 1)
    n_periods = 300  # 3 s
    sim, reps = _simulate(params, SimConfig(), [tau] * n_periods)
    ref = _ivp_reference(params, sim.config.initial.state(n_links), [tau] * n_periods, 0.01)
    xs = np.array([r.x for r in reps])
    # the motion is not trivial: the head moves and the body turns
    assert np.linalg.norm(xs[-1, n_links : n_links + 2]) > 0.05
    err = np.abs(xs - ref).max()
    assert err < 3e-7, err


def test_rk4_matches_solve_ivp_time_varying_torque(rng, params):
    n_periods = 300
    taus = _time_varying_taus(rng, params.n_joints, n_periods, 0.01, 0.3)
    _, reps = _simulate(params, SimConfig(), taus)
    ref = _ivp_reference(params, SimConfig().initial.state(params.n_links), taus, 0.01)
    err = np.abs(np.array([r.x for r in reps]) - ref).max()
    assert err < 3e-6, err


def test_rk4_is_fourth_order(rng, params):
    """Halving dt divides the global error by ~2^4 = 16 (classic RK4)."""
    period = 0.008
    n_periods = 150
    taus = _time_varying_taus(rng, params.n_joints, n_periods, period, 0.3)
    ref = _ivp_reference(params, SimConfig().initial.state(params.n_links), taus, period)
    errs = []
    for dt in (4e-3, 2e-3):
        _, reps = _simulate(params, SimConfig(dt_s=dt, control_period_s=period), taus)
        errs.append(np.abs(np.array([r.x for r in reps]) - ref).max())
    ratio = errs[0] / errs[1]
    assert 11.0 < ratio < 22.0, (errs, ratio)


def test_zero_order_hold_matches_manual_rk4(rng, params):
    """Torque changes only at period boundaries: step() == textbook RK4 with tau held."""
    config = SimConfig(dt_s=1e-3, control_period_s=5e-3)
    sim = Simulator(params, config)
    x = sim.x
    for _ in range(30):
        tau = rng.normal(0.0, 0.5, params.n_joints)
        rep = sim.step(tau)
        x = _manual_rk4(params, x, tau, 5, 1e-3)
        np.testing.assert_allclose(rep.x, x, rtol=0.0, atol=1e-12)
        np.testing.assert_array_equal(rep.tau_Nm, tau)
    assert rep.period_index == 30
    assert rep.t_s == pytest.approx(30 * 5e-3, abs=1e-15)
    # a torque switched in the middle of a period gives a measurably different state
    tau_a, tau_b = rng.normal(0.0, 0.5, (2, params.n_joints))
    x_zoh = _manual_rk4(params, x, tau_a, 5, 1e-3)
    x_mid = _manual_rk4(params, _manual_rk4(params, x, tau_a, 3, 1e-3), tau_b, 2, 1e-3)
    assert np.abs(sim.step(tau_a).x - x_zoh).max() < 1e-12
    assert np.abs(x_zoh - x_mid).max() > 1e-8


def test_report_outputs_are_consistent_with_snake_model(rng, params):
    sim = Simulator(params, SimConfig())
    for _ in range(20):
        rep = sim.step(rng.normal(0.0, 1.0, params.n_joints))
    n = params.n_links
    np.testing.assert_array_equal(rep.theta, rep.x[:n])
    np.testing.assert_array_equal(rep.r, rep.x[n : n + 2])
    np.testing.assert_array_equal(rep.r_dot, rep.x[n + 2 :])
    np.testing.assert_array_equal(rep.phi, np.diff(rep.theta))
    assert rep.yaw_rad == rep.theta[0]
    f = side_forces(params, rep.theta, rep.r_dot, rep.tau_Nm)
    np.testing.assert_allclose(rep.side_force_N, f, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        rep.r_ddot, forward_dynamics(params, rep.theta, rep.r_dot, rep.tau_Nm), atol=1e-12
    )
    assert rep.kinetic_energy_J == pytest.approx(
        kinetic_energy(params, rep.theta, rep.r_dot), rel=1e-12
    )
    assert rep.max_abs_side_force_N >= np.abs(rep.side_force_N).max()
    assert np.all(np.abs(rep.side_force_N) > 0.0)
    # the arrays are copies and read-only
    with pytest.raises(ValueError):
        rep.theta[0] = 1.0
    assert not np.shares_memory(rep.x, sim.x)


# ------------------------------------------------------------------ constraint


def test_no_sideslip_constraint_exact_at_every_report(rng, params):
    taus = _time_varying_taus(rng, params.n_joints, 200, 0.01, 1.0)
    _, reps = _simulate(params, SimConfig(), taus)
    worst = 0.0
    for rep in reps:
        A, B = constraint_matrices(params, rep.theta)
        worst = max(worst, np.abs(A @ _theta_dot(rep) + B @ rep.r_dot).max())
    assert worst < 1e-12, worst
    assert max(np.abs(r.phi_dot).max() for r in reps) > 0.5  # the joints really move


def test_wheels_do_not_slip_along_the_integrated_motion(rng, params):
    """Finite differences of the integrated wheel positions have no lateral part."""
    sim = Simulator(params, SimConfig())
    d = 1e-5
    for _ in range(5):
        for _ in range(20):
            rep = sim.step(rng.normal(0.0, 1.0, params.n_joints))
        tau = rep.tau_Nm
        x1 = advance_state(params, rep.x, tau, 1, d)
        x2 = advance_state(params, x1, tau, 1, d)
        n = params.n_links
        p0, p1, p2 = (wheel_positions(params, x[:n], x[n : n + 2]) for x in (rep.x, x1, x2))
        p_dot = (-3.0 * p0 + 4.0 * p1 - p2) / (2.0 * d)
        nu = np.column_stack((-np.sin(rep.theta), np.cos(rep.theta)))
        e = np.column_stack((np.cos(rep.theta), np.sin(rep.theta)))
        lateral = np.einsum("ij,ij->i", p_dot, nu)
        along = np.einsum("ij,ij->i", p_dot, e)
        assert np.abs(along).max() > 0.05
        assert np.abs(lateral).max() < 1e-6 * np.abs(along).max(), lateral


# ------------------------------------------------------------------ energy


def test_energy_balance_joint_work_equals_kinetic_plus_dissipated(rng, params):
    sim = Simulator(params, SimConfig())
    r0 = sim.last_report
    assert r0.joint_work_J == 0.0 and r0.dissipated_J == 0.0
    prev = r0
    for _ in range(200):  # 2 s
        rep = sim.step(rng.normal(0.0, 0.2, params.n_joints))
        # with tau held the period's work is exactly tau . delta(phi)
        assert rep.joint_work_J - prev.joint_work_J == pytest.approx(
            rep.tau_Nm @ (rep.phi - prev.phi), rel=1e-9, abs=1e-15
        )
        assert rep.dissipated_J >= prev.dissipated_J
        prev = rep
    dT = rep.kinetic_energy_J - r0.kinetic_energy_J
    balance = rep.joint_work_J - rep.dissipated_J
    scale = abs(rep.joint_work_J) + rep.dissipated_J + r0.kinetic_energy_J
    assert rep.dissipated_J > 1e-3 and abs(dT) > 1e-2  # energy really flows
    # RK4 truncation at dt = 1 ms (see the next test): ~1e-8 of the energy turnover
    assert abs(dT - balance) < 5e-8 * scale, (dT, balance)


def test_energy_residual_is_rk4_truncation(rng, params):
    """The balance residual shrinks ~16x when dt halves: no modelling gap, just RK4."""
    taus = rng.normal(0.0, 1.0, (200, params.n_joints))
    res = []
    for dt in (2e-3, 1e-3):
        sim, reps = _simulate(params, SimConfig(dt_s=dt), taus)
        rep = reps[-1]
        T0 = kinetic_energy(params, sim.config.initial.theta(10), (DEFAULT_HEAD_SPEED_MPS, 0.0))
        res.append(abs(rep.kinetic_energy_J - T0 - rep.joint_work_J + rep.dissipated_J))
    assert 10.0 < res[0] / res[1] < 25.0, res


# ------------------------------------------------------------------ slip


def test_slip_flag_and_counts_with_tiny_f_max(rng, params):
    tau = rng.normal(0.0, 5.0, params.n_joints)
    tight = Simulator(params.replace(f_max=1e-3), SimConfig())
    loose = Simulator(params, SimConfig())
    for i in range(1, 6):
        rt = tight.step(tau)
        rl = loose.step(tau)
        assert rt.slip and rt.slip_steps_in_period == 10
        assert rt.slip_steps_total == 10 * i
        assert not rl.slip and rl.slip_steps_in_period == 0 and rl.slip_steps_total == 0
        np.testing.assert_array_equal(rt.x, rl.x)  # slip is reported, not modelled
    assert tight.reset().slip_steps_total == 0


def test_slip_counts_every_physics_step(rng, params):
    """Per-step count == an independent count with snake_model.side_forces after each step."""
    config = SimConfig(dt_s=1e-3, control_period_s=1e-2)
    taus = rng.normal(0.0, 2.0, (8, params.n_joints))
    x = config.initial.state(params.n_links)
    step_max = []  # max |f_i| at the end of each physics step, per period
    for tau in taus:
        row = []
        for _ in range(10):
            x = _manual_rk4(params, x, tau, 1, 1e-3)
            n = params.n_links
            row.append(np.abs(side_forces(params, x[:n], x[n + 2 :], tau)).max())
        step_max.append(row)
    step_max = np.array(step_max)
    values = np.sort(step_max.ravel())
    i = len(values) // 2
    f_max = 0.5 * (values[i - 1] + values[i])  # about half the steps slip
    expected = (step_max > f_max).sum(axis=1)
    assert 0 < expected.sum() < step_max.size
    sim = Simulator(params.replace(f_max=float(f_max)), config)
    got = [sim.step(tau).slip_steps_in_period for tau in taus]
    np.testing.assert_array_equal(got, expected)
    assert sim.last_report.slip_steps_total == expected.sum()
    assert sim.last_report.slip == bool(step_max[-1, -1] > f_max)


# ------------------------------------------------------------------ initial condition


def test_default_initial_condition(params):
    ic = InitialCondition()
    sim = Simulator(params, SimConfig())
    rep = sim.reset()
    np.testing.assert_allclose(rep.phi, serpenoid_angles(10, 0.3, 1.0, 0.0), atol=1e-15)
    assert abs(rep.theta.mean()) < 1e-15  # heading: mean link angle along +x
    np.testing.assert_array_equal(rep.r, [0.0, 0.0])
    np.testing.assert_array_equal(rep.r_dot, [DEFAULT_HEAD_SPEED_MPS, 0.0])
    assert DEFAULT_HEAD_SPEED_MPS == 0.05
    assert rep.t_s == 0.0 and rep.period_index == 0
    np.testing.assert_array_equal(rep.tau_Nm, np.zeros(9))
    assert rep.kinetic_energy_J > 0.0
    for measure, s2_min in (("proposed", 10.0), ("ordinary", 1e-2)):
        s1, s2 = manipulability(params, rep.theta, rep.r_dot, measure)
        assert s2 > s2_min, (measure, s1, s2)
    # the straight posture, by contrast, is singular
    _, s2_straight = manipulability(params, np.zeros(10), rep.r_dot)
    assert s2_straight < 1e-9
    # the explicit default is the same state
    full = InitialCondition.default(10)
    assert full.phi_rad is not None and len(full.phi_rad) == 9
    np.testing.assert_allclose(full.state(10), ic.state(10), atol=1e-15)


def test_configurable_initial_condition(params):
    phi = tuple(0.1 * np.sin(np.arange(9)))
    ic = InitialCondition(
        phi_rad=phi, heading_rad=0.7, head_xy_m=(1.0, -2.0), head_velocity_mps=(0.0, 0.1)
    )
    rep = Simulator(params, SimConfig(initial=ic)).last_report
    np.testing.assert_allclose(rep.phi, phi, atol=1e-15)
    assert rep.theta.mean() == pytest.approx(0.7, abs=1e-15)
    np.testing.assert_array_equal(rep.r, [1.0, -2.0])
    np.testing.assert_array_equal(rep.r_dot, [0.0, 0.1])
    theta = tuple(np.linspace(0.2, -0.4, 10))
    rep = Simulator(params, SimConfig(initial=InitialCondition(theta_rad=theta))).last_report
    np.testing.assert_array_equal(rep.theta, theta)
    # the link rates at the start obey the constraint whatever r_dot is
    A, B = constraint_matrices(params, rep.theta)
    assert np.abs(A @ _theta_dot(rep) + B @ rep.r_dot).max() < 1e-14


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt_s": 0.0}, r"dt_s must be > 0, got 0\.0"),
        ({"dt_s": -1e-3}, r"dt_s must be > 0"),
        ({"dt_s": math.nan}, r"dt_s must be finite, got nan"),
        ({"dt_s": True}, r"dt_s must be a number"),
        ({"control_period_s": math.inf}, r"control_period_s must be finite"),
        ({"control_period_s": 0.0105}, r"control_period_s must be an integer multiple.*0\.0105"),
        ({"dt_s": 0.02}, r"control_period_s must be an integer multiple.*dt_s=0\.02"),
        ({"initial": {"phi_rad": [0.1]}}, r"initial must be an InitialCondition"),
    ],
)
def test_bad_sim_config_raises(kwargs, match):
    with pytest.raises(SimConfigError, match=match):
        SimConfig(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"phi_rad": (0.1, math.nan)}, r"initial\.phi_rad\[1\] must be finite, got nan"),
        ({"phi_rad": 0.3}, r"initial\.phi_rad must be a sequence"),
        ({"heading_rad": math.inf}, r"initial\.heading_rad must be finite"),
        ({"head_xy_m": (0.0,)}, r"initial\.head_xy_m must have 2 entries"),
        ({"head_velocity_mps": (0.0, math.nan)}, r"initial\.head_velocity_mps\[1\]"),
        ({"phi_rad": (0.1,) * 9, "theta_rad": (0.0,) * 10}, r"both set"),
        ({"theta_rad": (0.0,) * 10, "heading_rad": 0.5}, r"initial\.heading_rad must be 0\.0"),
        ({"serpenoid_a_rad": "big"}, r"initial\.serpenoid_a_rad must be a number"),
    ],
)
def test_bad_initial_condition_raises(kwargs, match):
    with pytest.raises(SimConfigError, match=match):
        InitialCondition(**kwargs)


def test_wrong_length_posture_raises_at_simulator(params):
    for ic, match in (
        (InitialCondition(phi_rad=(0.1,) * 4), r"initial\.phi_rad must have n_links - 1 = 9"),
        (InitialCondition(theta_rad=(0.1,) * 9), r"initial\.theta_rad must have n_links = 10"),
    ):
        with pytest.raises(SimConfigError, match=match):
            Simulator(params, SimConfig(initial=ic))


def test_sim_config_error_is_value_error():
    assert issubclass(SimConfigError, ValueError)


@pytest.mark.parametrize(
    ("tau", "match"),
    [
        (np.zeros(8), r"tau_Nm must have shape \(9,\), got \(8,\)"),
        (np.zeros((9, 1)), r"tau_Nm must have shape"),
        (np.r_[np.zeros(8), np.nan], r"tau_Nm holds NaN or inf"),
        (np.r_[np.zeros(8), -np.inf], r"tau_Nm holds NaN or inf"),
        (["a"] * 9, r"tau_Nm must be an array of numbers"),
        (None, r"tau_Nm must have shape \(9,\), got \(\)"),
    ],
)
def test_bad_tau_raises_state_error_and_leaves_state(params, tau, match):
    sim = Simulator(params, SimConfig())
    before = sim.x
    with pytest.raises(StateError, match=match):
        sim.step(tau)
    np.testing.assert_array_equal(sim.x, before)
    assert sim.t_s == 0.0


def test_diverging_state_raises_and_restores(params):
    sim = Simulator(params, SimConfig())
    sim.step(np.full(9, 0.1))
    before = sim.x
    with pytest.raises(StateError, match=r"state became non-finite.*t = 0\.01"):
        sim.step(np.full(9, 1e300))
    np.testing.assert_array_equal(sim.x, before)
    assert sim.t_s == pytest.approx(0.01)


# ------------------------------------------------------------------ determinism, API


def test_same_inputs_give_bit_identical_outputs(rng, params):
    taus = rng.normal(0.0, 1.0, (50, params.n_joints))
    sim_a, reps_a = _simulate(params, SimConfig(), taus)
    _, reps_b = _simulate(params, SimConfig(), taus)
    sim_a.reset()
    reps_c = [sim_a.step(t) for t in taus]
    for ra, rb, rc in zip(reps_a, reps_b, reps_c, strict=True):
        for name in ("x", "side_force_N", "phi_dot", "r_ddot"):
            assert getattr(ra, name).tobytes() == getattr(rb, name).tobytes()
            assert getattr(ra, name).tobytes() == getattr(rc, name).tobytes()
        for name in ("joint_work_J", "dissipated_J", "kinetic_energy_J", "t_s"):
            assert getattr(ra, name) == getattr(rb, name) == getattr(rc, name)


def test_run_closes_the_loop(params):
    sim = Simulator(params, SimConfig())
    seen = []

    def controller(rep: SimReport) -> np.ndarray:
        seen.append(rep.t_s)
        return -0.5 * rep.phi_dot  # joint damping

    reps = sim.run(controller, 0.5)
    assert len(reps) == 50
    np.testing.assert_allclose(seen, np.arange(50) * 0.01, atol=1e-15)
    np.testing.assert_allclose([r.t_s for r in reps], np.arange(1, 51) * 0.01, atol=1e-15)
    for prev, rep in zip([sim.reset(), *reps[:-1]], reps, strict=False):
        np.testing.assert_array_equal(rep.tau_Nm, -0.5 * prev.phi_dot)
    with pytest.raises(SimConfigError, match=r"duration_s must be >= 0"):
        sim.run(controller, -1.0)


def test_advance_state_matches_simulator(rng, params):
    tau = rng.normal(0.0, 0.5, params.n_joints)
    sim = Simulator(params, SimConfig())
    x0 = sim.x
    rep = sim.step(tau)
    np.testing.assert_array_equal(advance_state(params, x0, tau, 10, 1e-3), rep.x)
    # the compiled kernel itself, on an augmented state
    z = np.concatenate((x0, [0.0, 0.0]))
    f = np.empty(10)
    zd = np.empty(16)
    slip, max_f, T = rk4_hold(z, tau, 10, 1e-3, 0.68, 0.5, 5.8e-3, 1e-3, 8.4e-3, 0.0, 500.0, f, zd)
    np.testing.assert_array_equal(z[:14], rep.x)
    assert (slip, max_f, T) == (0, rep.max_abs_side_force_N, rep.kinetic_energy_J)
    with pytest.raises(SimConfigError, match=r"n_steps must be an integer >= 0"):
        advance_state(params, x0, tau, -1, 1e-3)


# ------------------------------------------------------------------ YAML


def test_shipped_sim_yaml_matches_defaults():
    cfg = load_sim_config(SIM_YAML)
    assert cfg == SimConfig()
    assert cfg.steps_per_period == 10


def test_sim_yaml_loader(tmp_path):
    path = tmp_path / "sim.yaml"
    path.write_text(
        "sim:\n  dt_s: 0.0005\n  control_period_s: 0.02\n"
        "  initial:\n    phi_rad: [0.1, -0.2, 0.3]\n    head_velocity_mps: [0.0, 0.0]\n"
    )
    cfg = load_sim_config(path)
    assert cfg.steps_per_period == 40
    assert cfg.initial.phi_rad == (0.1, -0.2, 0.3)
    assert cfg.initial.head_velocity_mps == (0.0, 0.0)
    rep = Simulator(SnakeParams(n_links=4), cfg).last_report
    np.testing.assert_allclose(rep.phi, [0.1, -0.2, 0.3], atol=1e-15)
    path.write_text("sim:\n  dt: 0.001\n")
    with pytest.raises(SimConfigError, match=r"unknown key\(s\) \['dt'\] in sim"):
        load_sim_config(path)
    path.write_text("sim:\n  initial:\n    speed: 1.0\n")
    with pytest.raises(SimConfigError, match=r"unknown key\(s\) \['speed'\] in sim\.initial"):
        load_sim_config(path)
    path.write_text("robot:\n  n_links: 10\n")
    with pytest.raises(SimConfigError, match=r"no top-level key 'sim'"):
        load_sim_config(path)
    with pytest.raises(SimConfigError, match=r"control_period_s must be an integer multiple"):
        sim_config_from_mapping({"dt_s": 0.003})


def test_config_is_frozen():
    cfg = SimConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.dt_s = 0.1  # type: ignore[misc]


# ------------------------------------------------------------------ benchmark smoke test


def test_bench_sim_quick_run(tmp_path):
    """bench/bench_sim.py runs, times what it says and writes complete JSON (no timing check)."""
    import importlib.util
    import json
    import sys

    spec = importlib.util.spec_from_file_location("bench_sim", ROOT / "bench" / "bench_sim.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_sim"] = bench  # dataclasses look their module up here
    try:
        spec.loader.exec_module(bench)
        ref, ref_dot = bench.gait_reference(10, 0.3)
        np.testing.assert_allclose(ref, serpenoid_angles(10, 0.5, 1.0, 0.6), atol=1e-15)
        h = 1e-6
        np.testing.assert_allclose(
            ref_dot,
            (bench.gait_reference(10, 0.3 + h)[0] - bench.gait_reference(10, 0.3 - h)[0]) / (2 * h),
            atol=1e-8,
        )
        out = tmp_path / "bench.json"
        args = ["--sizes", "4", "--duration", "0.1", "--repeats", "1", "--no-mujoco"]
        assert bench.main([*args, "--json", str(out)]) == 0
    finally:
        sys.modules.pop("bench_sim", None)
    data = json.loads(out.read_text())
    (res,) = data["results"]
    assert res["n"] == 4
    assert res["kernel_us_per_step"] > 0.0 and res["step_us_per_period"] > 0.0
    assert res["slip_steps"] == 0 and res["constraint_residual_mps"] < 1e-12
    assert res["head_displacement_m"] > 0.0
    assert math.isnan(res["mujoco_us_per_step"])


def test_bench_mujoco_model_starts_in_the_same_state(tmp_path):
    """The MuJoCo comparison model starts where the simulator does."""
    import importlib.util
    import sys

    import mujoco  # requirements.txt: the outside reference runs under make test, never skipped

    spec = importlib.util.spec_from_file_location("bench_sim", ROOT / "bench" / "bench_sim.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_sim"] = bench
    try:
        spec.loader.exec_module(bench)
        sim = bench._sim(6)
        model = mujoco.MjModel.from_xml_string(bench.mujoco_xml(sim.params))
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = bench._mj_initial_state(mujoco, model, sim)
        mujoco.mj_forward(model, data)
    finally:
        sys.modules.pop("bench_sim", None)
    p = sim.params
    centres = np.array([data.site(f"c{i}").xpos[:2] for i in range(1, 7)])
    np.testing.assert_allclose(centres, wheel_positions(p, sim.theta, sim.r), atol=1e-12)
    v = data.sensordata.reshape(6, 3)  # wheel-centre velocity in the link frame
    e = np.column_stack((np.cos(sim.theta), np.sin(sim.theta)))
    speed = np.einsum("ij,ij->i", wheel_velocities(p, sim.theta, sim.r_dot), e)
    np.testing.assert_allclose(v[:, 0], speed, atol=1e-12)
    assert np.abs(speed).max() > 0.01
    assert np.abs(v[:, 1]).max() < 1e-12  # no lateral wheel velocity at the start
    assert model.nu == 5 and model.opt.timestep == bench.DT_S
