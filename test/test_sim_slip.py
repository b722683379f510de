"""The coulomb contact mode of snake_sim (wheels that can slip): physics and numerics.

Scenario of most tests: the PD serpenoid gait from rest (bench/bench_slip.py), which makes
the wheels of the paper's robot skid in its first second when the lateral friction is
mu = 2 (mu m g = 13.3 N per wheel, far below the up to 363 N the exact model needs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_model import SnakeParams, StateError, dense, wheel_positions
from snake_sim.contact import (
    N_STATS,
    coulomb_hold,
    full_terms,
    lateral_velocities,
    solve_box_lcp,
    wheel_kinetic_energy,
)
from snake_sim.core import (
    ContactConfig,
    InitialCondition,
    SimConfig,
    SimConfigError,
    Simulator,
    load_sim_config,
)
from snake_sim.integrator import rk4_hold

N = 10
G_MPS2 = 9.81


def gait_torque(t_s: float, phi, phi_dot, n: int = N) -> np.ndarray:
    """PD law tracking phi_i = 0.5 sin(2 t + 2 pi (i-1)/n), kp = 50 N m/rad, kd = 5 N m s/rad."""
    i = np.arange(n - 1)
    ph = 2.0 * t_s + 2.0 * math.pi * i / n
    return 50.0 * (0.5 * np.sin(ph) - phi) + 5.0 * (1.0 * np.cos(ph) - phi_dot)


def _config(dt_s=1e-3, period_s=1e-3, mirror=False, **contact) -> SimConfig:
    i = np.arange(N - 1)
    phi0 = 0.5 * np.sin(2.0 * math.pi * i / N)
    if mirror:
        phi0 = -phi0
    return SimConfig(dt_s=dt_s, control_period_s=period_s,
                     initial=InitialCondition(phi_rad=tuple(phi0), head_velocity_mps=(0.0, 0.0)),
                     contact=ContactConfig(**contact))


def _run_gait(config: SimConfig, duration_s: float, params=None, mirror=False):
    sim = Simulator(params or SnakeParams(), config)
    rep = sim.last_report
    reps = []
    for _ in range(round(duration_s / config.control_period_s)):
        tau = gait_torque(rep.t_s, -rep.phi if mirror else rep.phi,
                          -rep.phi_dot if mirror else rep.phi_dot)
        rep = sim.step(-tau if mirror else tau)
        reps.append(rep)
    return sim, reps


def _energy_residual(rep, T0: float) -> float:
    return rep.kinetic_energy_J - T0 - (rep.joint_work_J - rep.dissipated_J - rep.friction_loss_J)


# ------------------------------------------------------------------ the full-coordinate terms


@pytest.mark.parametrize("n", [3, 4, 10])
def test_full_coordinate_terms_match_dense_model(rng, n):
    """M, the velocity-product force, D and G of the slide phase == snake_model.dense."""
    p = SnakeParams(n_links=n, D_xy=0.3, D_phi=0.02)
    theta = rng.normal(0.0, 0.7, n)
    thd = rng.normal(0.0, 1.0, n)
    rd = rng.normal(0.0, 1.0, 2)
    h = 1e-3
    A, M = np.empty((n + 2, n + 2)), np.empty((n + 2, n + 2))
    c, G = np.empty(n + 2), np.empty((n, n + 2))
    full_terms(theta, thd, p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, h, A, M, c, G)
    np.testing.assert_allclose(M, dense.mass_matrix(p, theta), rtol=0, atol=1e-13)
    np.testing.assert_allclose(c, dense.coriolis_matrix(p, theta, thd) @ thd, rtol=0, atol=1e-12)
    np.testing.assert_allclose((A - M) / h, dense.damping_matrix(p, theta), rtol=0, atol=1e-9)
    Gd = np.hstack((dense.A_theta(p, theta), dense.B_theta(p, theta)))
    np.testing.assert_allclose(G, Gd, rtol=0, atol=1e-14)
    v = np.r_[thd, rd]
    u = np.empty(n)
    lateral_velocities(theta, thd, rd[0], rd[1], p.l, u)
    np.testing.assert_allclose(u, Gd @ v, rtol=0, atol=1e-13)
    assert np.abs(u).max() > 0.1  # a generic velocity slips sideways
    assert wheel_kinetic_energy(theta, thd, rd[0], rd[1], p.m, p.l, p.J) == pytest.approx(
        0.5 * v @ dense.mass_matrix(p, theta) @ v, rel=1e-13)


def test_box_lcp_solution_is_complementary(rng):
    """solve_box_lcp returns the KKT point: bounds, sign conditions and zero free velocities."""
    for _ in range(20):
        n = 10
        B = rng.normal(size=(n, n))
        W = B @ B.T + 0.1 * np.eye(n)
        u_free = rng.normal(size=n)
        b = rng.uniform(0.05, 0.5, n)
        lam = np.zeros(n)
        _, exact = solve_box_lcp(W, u_free, b, lam)
        assert exact
        u = u_free + W @ lam
        free = np.abs(lam) < b
        assert np.all(np.abs(lam) <= b)
        assert np.abs(u[free]).max(initial=0.0) < 1e-12
        assert np.all(u[lam == b] <= 1e-15) and np.all(u[lam == -b] >= -1e-15)
        assert 0 < free.sum() < n  # both kinds occur: the test sees both branches


# ------------------------------------------------------------------ exact limit


def test_exact_is_the_default_and_reports_no_sliding(rng):
    assert SimConfig().contact.model == "exact"
    sim = Simulator(SnakeParams(), SimConfig())
    rep = sim.step(rng.normal(0.0, 1.0, 9))
    assert rep.contact_model == "exact" and not rep.sliding.any()
    assert rep.sliding.shape == (10,) and rep.sliding.dtype == bool
    np.testing.assert_array_equal(rep.lateral_velocity_mps, np.zeros(10))
    assert rep.friction_loss_J == 0.0 and rep.sliding_steps_total == 0


def test_coulomb_with_huge_mu_is_the_exact_mode(rng):
    """mu = 1e6: no wheel ever needs 6.7e6 N, every step is the exact RK4 step, bit for bit."""
    taus = rng.normal(0.0, 3.0, (100, 9))
    sim_e = Simulator(SnakeParams(), _config(period_s=1e-2))
    sim_c = Simulator(SnakeParams(), _config(period_s=1e-2, model="coulomb", mu=1e6))
    for tau in taus:
        re, rc = sim_e.step(tau), sim_c.step(tau)
        assert re.x.tobytes() == rc.x.tobytes()
        assert re.side_force_N.tobytes() == rc.side_force_N.tobytes()
        assert re.phi_dot.tobytes() == rc.phi_dot.tobytes()
        assert re.joint_work_J == rc.joint_work_J and re.dissipated_J == rc.dissipated_J
        assert re.kinetic_energy_J == pytest.approx(rc.kinetic_energy_J, rel=1e-13)
    assert rc.sliding_steps_total == 0 and rc.friction_loss_J == 0.0
    assert re.max_abs_side_force_N > 10.0  # a side force mu = 2 could not carry


def _forced_slide_run(x0, taus, dt_s, period_s):
    """The time-stepping branch alone (every step), mu = 1e6: the exact model to O(dt)."""
    p = SnakeParams()
    n = p.n_links
    z = np.concatenate((x0, [0.0, 0.0]))
    thd, lam, f, u = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    sliding = np.zeros(n, dtype=np.bool_)
    zd, st = np.zeros(n + 6), np.zeros(N_STATS)
    k = round(period_s / dt_s)
    args = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max, 1e6, 1e6, G_MPS2)
    coulomb_hold(z, thd, taus[0], 0, dt_s, *args, True, sliding, lam, f, u, zd, st)
    out = []
    for tau in taus:
        coulomb_hold(z, thd, tau, k, dt_s, *args, True, sliding, lam, f, u, zd, st)
        assert st[6] == k and st[3] == 0  # every step took the LCP branch, none slid
        out.append(z[: n + 4].copy())
    return np.array(out)


def test_time_stepping_branch_converges_to_the_exact_model_at_first_order(rng):
    """Huge mu through the slide branch only: error vs the exact RK4 halves with dt."""
    p = SnakeParams()
    period = 8e-3
    taus = rng.normal(0.0, 1.0, (60, 9))
    x0 = _config().initial.state(10)
    x0[12:] = (0.3, 0.1)
    ref = []
    z = np.concatenate((x0, [0.0, 0.0]))
    args = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max, np.empty(10), np.empty(16))
    for tau in taus:
        rk4_hold(z, tau, 8, 1e-3, *args)
        ref.append(z[:14].copy())
    ref = np.array(ref)
    assert np.abs(ref[-1, 10:12]).max() > 0.05  # the robot moves
    errs = [np.abs(_forced_slide_run(x0, taus, dt, period) - ref).max()
            for dt in (2e-3, 1e-3, 5e-4)]
    assert errs[0] < 5e-2, errs
    for a, b in zip(errs, errs[1:], strict=False):
        assert 1.7 < a / b < 2.3, errs


# ------------------------------------------------------------------ energy and convergence


def test_energy_balance_with_sliding_shrinks_with_dt():
    """Delta T = W - Q_viscous - Q_friction to O(dt): the residual halves with dt."""
    res, turnover = [], []
    for dt in (1e-3, 5e-4, 2.5e-4):
        sim, reps = _run_gait(_config(dt_s=dt, model="coulomb", mu=2.0), 0.5)
        rep = reps[-1]
        assert rep.sliding_steps_total > 0.5 * 0.5 / dt  # wheels slide most of the time
        assert rep.friction_loss_J > 1.0  # and Coulomb friction takes joules
        res.append(_energy_residual(rep, sim.reset().kinetic_energy_J))
        turnover.append(rep.joint_work_J)
    assert abs(res[0]) < 0.01 * turnover[0], (res, turnover)
    for a, b in zip(res, res[1:], strict=False):
        assert 1.8 < a / b < 2.2, res


def test_sliding_run_converges_at_first_order():
    """The state at 0.4 s (wheels skidding) converges at the method's order 1 in dt."""
    ref = _run_gait(_config(dt_s=1 / 32000, model="coulomb", mu=2.0), 0.4)[1][-1].x
    errs = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        rep = _run_gait(_config(dt_s=dt, model="coulomb", mu=2.0), 0.4)[1][-1]
        assert rep.sliding.any() or rep.sliding_steps_total > 0
        errs.append(np.abs(rep.x - ref).max())
    assert errs[0] < 1e-3, errs
    for a, b in zip(errs, errs[1:], strict=False):
        assert 1.6 < a / b < 2.5, errs


# ------------------------------------------------------------------ friction limit, symmetry


def test_friction_limit_sliding_at_kinetic_sticking_within_static():
    """Every physics step: a sliding wheel carries mu_k m g, a sticking one at most mu m g."""
    mu, mu_k = 2.0, 1.5
    p = SnakeParams()
    sim, reps = _run_gait(_config(model="coulomb", mu=mu, mu_kinetic=mu_k), 3.0)
    lim_s, lim_k = mu * p.m * G_MPS2, mu_k * p.m * G_MPS2
    n_slide = n_stick_at_static = 0
    for rep in reps:
        f, sl, u = rep.side_force_N, rep.sliding, rep.lateral_velocity_mps
        assert np.all(np.abs(f) <= lim_s * (1 + 1e-12))
        if sl.any():
            # a sliding wheel: kinetic friction opposing its lateral velocity (viscous
            # D_xy acts on top through the dynamics, not in f)
            np.testing.assert_allclose(np.abs(f[sl]), lim_k, rtol=1e-12)
            assert np.all(np.sign(f[sl]) == -np.sign(u[sl]))
            n_slide += sl.sum()
        assert np.all(u[~sl] == 0.0)
        n_stick_at_static += int((np.abs(f[~sl]) > lim_k * (1 + 1e-9)).sum())
    assert n_slide > 100  # wheels slid ...
    assert n_stick_at_static > 0  # ... and stuck wheels carried more than the kinetic limit
    assert sim.last_report.max_abs_side_force_N <= lim_s * (1 + 1e-12)


def test_a_sliding_wheel_sticks_again_under_the_static_limit():
    """mu_k = 0.5 << mu = 2: a sliding wheel whose velocity reaches zero is held by up to
    mu m g, not only mu_k m g (the slide step raises its bound when its velocity would reverse);
    one that reverses anyway carries the kinetic force."""
    mu, mu_k = 2.0, 0.5
    _, reps = _run_gait(_config(model="coulomb", mu=mu, mu_kinetic=mu_k), 3.0)
    lim_s, lim_k = mu * 0.68 * G_MPS2, mu_k * 0.68 * G_MPS2
    held_above_kinetic = reversed_ = 0
    for a, b in zip(reps, reps[1:], strict=False):
        again = a.sliding & ~b.sliding
        f = np.abs(b.side_force_N[again])
        assert np.all(f <= lim_s * (1 + 1e-12))
        held_above_kinetic += int((f > lim_k * (1 + 1e-9)).sum())
        both = a.sliding & b.sliding
        flip = both & (a.lateral_velocity_mps * b.lateral_velocity_mps < 0.0)
        np.testing.assert_allclose(np.abs(b.side_force_N[flip]), lim_k, rtol=1e-12)
        reversed_ += int(flip.sum())
    assert held_above_kinetic > 0, held_above_kinetic
    assert reversed_ > 0  # the other branch occurs too


def _momenta(p: SnakeParams, rep) -> tuple[np.ndarray, float]:
    """Linear momentum sum m p_dot_i [kg m/s] and angular momentum about the origin [kg m^2/s]."""
    n, th = p.n_links, rep.theta
    thd = rep.yaw_rate_radps + np.r_[0.0, np.cumsum(rep.phi_dot)]
    pos = wheel_positions(p, th, rep.r)
    nu = np.column_stack((-np.sin(th), np.cos(th)))
    c = np.tril(2.0 * np.ones((n, n)), -1) + np.eye(n)
    vel = rep.r_dot - p.l * (c * thd) @ nu
    P = p.m * vel.sum(axis=0)
    L = p.m * np.sum(pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0]) + p.J * thd.sum()
    return P, float(L)


def test_frictionless_ground_conserves_momentum_to_first_order(rng):
    """mu -> 0 and no viscous friction: every wheel slides, only internal joint torques act, so
    the linear and the angular momentum of the robot are conserved; the drift halves with dt.
    An independent check of the slide phase's M, c and G far from the exact model."""
    p = SnakeParams(D_xy=0.0, D_theta=0.0)
    taus = rng.normal(0.0, 1.0, (50, 9))
    drifts = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        cfg = SimConfig(dt_s=dt, contact=ContactConfig(model="coulomb", mu=1e-9),
                        initial=InitialCondition(head_velocity_mps=(0.3, 0.1)))
        sim = Simulator(p, cfg)
        P0, L0 = _momenta(p, sim.last_report)
        for tau in taus:
            rep = sim.step(tau)
        assert rep.sliding.all() and np.abs(rep.lateral_velocity_mps).max() > 0.3
        P, L = _momenta(p, rep)
        drifts.append(max(np.abs(P - P0).max(), abs(L - L0)))
    assert np.linalg.norm(P0) > 1.0 and drifts[0] < 0.03 * np.linalg.norm(P0), drifts
    for a, b in zip(drifts, drifts[1:], strict=False):
        assert 1.8 < a / b < 2.2, drifts


def test_mirrored_start_gives_mirrored_run():
    """theta -> -theta, y -> -y, tau -> -tau: the run is the mirror image, wheel for wheel."""
    _, a = _run_gait(_config(model="coulomb", mu=2.0), 1.0)
    _, b = _run_gait(_config(model="coulomb", mu=2.0, mirror=True), 1.0, mirror=True)
    assert a[-1].sliding_steps_total > 100
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_allclose(rb.theta, -ra.theta, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rb.r, ra.r * [1, -1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rb.side_force_N, -ra.side_force_N, rtol=0, atol=1e-6)
        np.testing.assert_allclose(rb.lateral_velocity_mps, -ra.lateral_velocity_mps, atol=1e-9)
        np.testing.assert_array_equal(rb.sliding, ra.sliding)
    assert np.abs(a[-1].r[1]) > 1e-3  # the run is not trivially symmetric itself


def test_restart_from_the_middle_gives_the_same_run(rng):
    """Slide state and warm start live in the simulator: reset() repeats the run bit for bit."""
    sim, reps = _run_gait(_config(period_s=1e-2, model="coulomb", mu=2.0), 0.5)
    sim.reset()
    rep = sim.last_report
    for r in reps:
        rep = sim.step(r.tau_Nm)
        assert rep.x.tobytes() == r.x.tobytes()
        np.testing.assert_array_equal(rep.sliding, r.sliding)
    assert reps[-1].sliding_steps_total == rep.sliding_steps_total > 0


# ------------------------------------------------------------------ config


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"model": "slippy"}, r"contact\.model must be one of .*'coulomb'\), got 'slippy'"),
        ({"mu": 0.0}, r"contact\.mu must be > 0.*got 0\.0"),
        ({"mu": -1.0}, r"contact\.mu must be"),
        ({"mu": 1.0, "mu_kinetic": 1.5}, r"mu_kinetic must be <= contact\.mu.*1\.5.*mu=1\.0"),
        ({"g_mps2": math.nan}, r"contact\.g_mps2 must be finite"),
    ],
)
def test_bad_contact_config_raises(kwargs, match):
    with pytest.raises(SimConfigError, match=match):
        ContactConfig(**kwargs)


def test_contact_config_from_yaml(tmp_path):
    path = tmp_path / "sim.yaml"
    path.write_text("sim:\n  contact:\n    model: coulomb\n    mu: 0.8\n")
    cfg = load_sim_config(path)
    assert cfg.contact.model == "coulomb" and cfg.contact.mu == 0.8
    assert cfg.contact.mu_kinetic is None and cfg.contact.mu_k == 0.8
    assert cfg.contact.g_mps2 == 9.81
    path.write_text("sim:\n  contact:\n    friction: 1.0\n")
    with pytest.raises(SimConfigError, match=r"unknown key\(s\) \['friction'\] in sim\.contact"):
        load_sim_config(path)


# ------------------------------------------------------------------ from rest, against MuJoCo


def _bench_slip():
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "bench_slip.py"
    spec = importlib.util.spec_from_file_location("bench_slip", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_slip"] = mod  # dataclasses look their module up here
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.modules.pop("bench_slip", None)
    return mod


@pytest.fixture(scope="module")
def slip_runs():
    """The 20 s runs from rest of bench/bench_slip.py: exact, coulomb mu = 2 (and mu = 50)."""
    bench = _bench_slip()
    return bench, {
        "exact": bench.run_ours("exact"),
        "coulomb": bench.run_ours("coulomb", 2.0),
        "coulomb50": bench.run_ours("coulomb", 50.0),
    }


def test_from_rest_exact_stalls_and_coulomb_gets_into_the_gait(slip_runs):
    _, runs = slip_runs
    exact, coulomb, c50 = runs["exact"], runs["coulomb"], runs["coulomb50"]
    # the exact model stalls: 3.1 m in 20 s, with side forces no wheel at mu = 2 could carry
    assert exact.distance_m < 5.0 and exact.steady_speed_mps < 0.2
    assert exact.gait_time_s == math.inf and exact.max_side_force_N > 300.0
    # with mu = 2 the wheels skid first (sideways faster than 0.25 m/s), then lock in
    assert coulomb.sliding_steps > 100 and 0.1 < coulomb.skid_end_s < 5.0
    assert coulomb.gait_time_s <= 5.0 and coulomb.steady_speed_mps > 2.0
    assert coulomb.distance_m > 10.0 * exact.distance_m
    assert coulomb.max_side_force_N <= 2.0 * 0.68 * 9.81 * (1 + 1e-12)
    assert coulomb.steady_lateral_rms_mps < 1e-3  # in the gait the wheels stick
    # mu = 50: almost the exact model again, it stalls
    assert c50.distance_m < 5.0 and c50.gait_time_s == math.inf


def test_from_rest_coulomb_matches_mujoco(slip_runs):
    """mu = 2: steady centre-of-mass speed within 5 %, distance in 20 s within 15 %."""
    import mujoco  # requirements.txt: the outside reference runs under make test, never skipped
    bench, runs = slip_runs
    mj = bench.run_mujoco(mujoco, 2.0)
    ours = runs["coulomb"]
    assert mj.steady_speed_mps > 2.0 and mj.skid_end_s > 0.1  # MuJoCo skids, then goes
    assert mj.gait_time_s < 10.0
    assert abs(ours.steady_speed_mps / mj.steady_speed_mps - 1.0) < 0.05, (ours, mj)
    assert abs(ours.distance_m / mj.distance_m - 1.0) < 0.15, (ours, mj)
    # and at mu = 50 MuJoCo stalls like the exact model
    mj50 = bench.run_mujoco(mujoco, 50.0)
    assert mj50.distance_m < 5.0 and mj50.gait_time_s == math.inf


def test_bench_slip_cost_quick_run(tmp_path):
    """bench_slip --cost runs both kernels on both workloads and writes them (no timing check)."""
    import json

    bench = _bench_slip()
    out = tmp_path / "cost.json"
    args = ["--no-compare", "--cost", "--sizes", "4", "--cost-duration", "0.2", "--repeats", "1"]
    assert bench.main([*args, "--json", str(out)]) == 0
    rows = {r["workload"]: r for r in json.loads(out.read_text())["cost"]}
    assert set(rows) == {"stick", "slide"}
    for r in rows.values():
        assert r["n"] == 4 and r["exact_us_per_step"] > 0.0 and r["coulomb_us_per_step"] > 0.0
    assert rows["stick"]["mean_sliding_wheels"] == 0.0
    assert rows["slide"]["mean_sliding_wheels"] > 0.0


def test_reported_rates_are_the_actual_rates_while_sliding():
    """In a slide step q+ = q + h v+: the reported phi_dot and r_dot are the step's rates."""
    _, reps = _run_gait(_config(model="coulomb", mu=2.0), 0.3)
    checked = 0
    for prev, rep in zip(reps, reps[1:], strict=False):
        if rep.sliding.any():
            np.testing.assert_allclose((rep.phi - prev.phi) / 1e-3, rep.phi_dot, atol=1e-9)
            np.testing.assert_allclose((rep.r - prev.r) / 1e-3, rep.r_dot, atol=1e-9)
            assert np.abs(rep.lateral_velocity_mps[rep.sliding]).min() > 0.0
            checked += 1
    assert checked > 100


def test_diverging_coulomb_state_raises_and_restores():
    """A non-finite period restores the state AND the slide state: the run goes on as if the
    bad torque had never been applied (bit for bit against a twin that never saw it)."""
    cfg = _config(period_s=1e-2, model="coulomb", mu=2.0)
    sim, twin = Simulator(SnakeParams(), cfg), Simulator(SnakeParams(), cfg)
    for _ in range(20):
        rep = sim.last_report
        tau = gait_torque(rep.t_s, rep.phi, rep.phi_dot)
        rep = sim.step(tau)
        twin.step(tau)
    assert rep.sliding.any()  # the bad period starts while wheels slide
    before = sim.x
    with pytest.raises(StateError, match=r"state became non-finite"):
        sim.step(np.full(9, 1e300))
    np.testing.assert_array_equal(sim.x, before)
    for _ in range(5):
        tau = gait_torque(rep.t_s, rep.phi, rep.phi_dot)
        rep, rt = sim.step(tau), twin.step(tau)
        assert rep.x.tobytes() == rt.x.tobytes()
        np.testing.assert_array_equal(rep.sliding, rt.sliding)
        assert rep.sliding_steps_total == rt.sliding_steps_total
        assert rep.friction_loss_J == rt.friction_loss_J
