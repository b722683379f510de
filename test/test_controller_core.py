"""Tests of the pure controller core (snake_controller.*), closed loop through snake_sim."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import random_state

from snake_controller.baselines import SerpenoidController
from snake_controller.core import (
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_SINGULAR,
    CirclePath,
    ControllerConfig,
    ControllerConfigError,
    HeadTrackingController,
    LinePath,
    PathConfig,
    PathError,
    PolylinePath,
    SerpenoidConfig,
    config_from_mapping,
    load_controller_config,
)
from snake_controller.factory import make_controller
from snake_controller.reference import DenseReferenceController, dense_rollout
from snake_controller.search import candidate_angles, rollout_kernel, search_kernel
from snake_model import (
    SnakeParams,
    StateError,
    forward_dynamics,
    link_angle_rates,
    manipulability,
    serpenoid_angles,
    serpenoid_theta,
)
from snake_sim.core import InitialCondition, SimConfig, Simulator

REPO = Path(__file__).resolve().parents[1]
PARAMS = SnakeParams()


# ----------------------------------------------------------------------------- helpers


def closed_loop(kind: str, duration_s: float, *, config: ControllerConfig | None = None,
                path=None, initial: InitialCondition | None = None, params=PARAMS):
    """Run controller ``kind`` against the simulator (1 ms RK4, 100 Hz hold).

    Returns ``(reset_report, reports, outputs)``.
    """
    sim = Simulator(params, SimConfig(dt_s=1e-3, control_period_s=0.01,
                                      initial=initial or InitialCondition()))
    rep0 = sim.reset()
    ctl = make_controller(kind, params, config or ControllerConfig(), path)
    rep = rep0
    reports, outputs = [], []
    for _ in range(round(duration_s / 0.01)):
        out = ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
        rep = sim.step(out.tau_Nm)
        reports.append(rep)
        outputs.append(out)
    return rep0, reports, outputs


def window_metrics(reports, start: int, stop: int):
    """(peak-to-peak head y [m], mean |f| [N], mean |tau| [N m], mean x speed [m/s])."""
    r = np.array([x.r for x in reports[start:stop]])
    f = np.array([np.linalg.norm(x.side_force_N) for x in reports[start:stop]])
    tau = np.array([np.linalg.norm(x.tau_Nm) for x in reports[start:stop]])
    dt = reports[stop - 1].t_s - reports[start].t_s
    return np.ptp(r[:, 1]), f.mean(), tau.mean(), (r[-1, 0] - r[0, 0]) / dt


def fine_rk4_theta(params, theta, r_dot, a, horizon_s, steps):
    """Independent fine RK4 of theta_dot = F(theta)(r_dot + a t) with the validated public API."""
    th = np.array(theta, dtype=float)
    h = horizon_s / steps

    def rate(x, t):
        return link_angle_rates(params, x, r_dot + a * t)

    for k in range(steps):
        t = k * h
        k1 = rate(th, t)
        k2 = rate(th + 0.5 * h * k1, t + 0.5 * h)
        k3 = rate(th + 0.5 * h * k2, t + 0.5 * h)
        k4 = rate(th + h * k3, t + h)
        th = th + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return th


def generic_state(rng, n=10):
    theta = serpenoid_theta(n, rng.uniform(0.2, 0.6), rng.uniform(0.7, 1.3), rng.uniform(0, 6.3))
    theta = theta + rng.normal(0.0, 0.05, n)
    r = rng.normal(0.0, 0.5, 2)
    r_dot = np.array([rng.uniform(0.1, 0.4), rng.normal(0.0, 0.05)])
    return theta, r, r_dot


# ----------------------------------------------------------------------------- config


def test_defaults_are_the_papers_values():
    c = ControllerConfig()
    assert (c.k_per_s, c.v_mps, c.w_t, c.c_wm) == (1.0, 0.35, 1.0, 0.3)
    assert (c.measure, c.n_directions, c.horizon_s, c.alpha_m_norm_mps2) == (
        "proposed", 16, 0.5, 1.0)
    assert c.tau_max_Nm is None
    assert c.path.kind == "line" and c.path.direction == (1.0, 0.0)


def test_shipped_yaml_equals_the_defaults():
    cfg = load_controller_config(REPO / "config" / "controller.yaml")
    assert cfg == ControllerConfig()


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("v_mps", 0.0, r"controller\.v_mps must be > 0.*0\.0"),
        ("v_mps", -0.35, r"controller\.v_mps must be > 0"),
        ("k_per_s", float("nan"), r"controller\.k_per_s must be finite"),
        ("measure", "manipulability", r"controller\.measure must be one of .*'manipulability'"),
        ("n_directions", 1, r"controller\.n_directions must be >= 2, got 1"),
        ("n_directions", 16.0, r"controller\.n_directions must be an integer"),
        ("n_directions", True, r"controller\.n_directions must be an integer"),
        ("horizon_s", 0.0, r"controller\.horizon_s must be > 0"),
        ("rollout_steps", 0, r"controller\.rollout_steps must be >= 1"),
        ("alpha_m_norm_mps2", -1.0, r"controller\.alpha_m_norm_mps2 must be > 0"),
        ("lookahead_m", 0.0, r"controller\.lookahead_m must be > 0"),
        ("tau_max_Nm", 0.0, r"controller\.tau_max_Nm must be > 0"),
        ("rcond", 1.0, r"controller\.rcond must be < 1"),
        ("c_wm", "0.3", r"controller\.c_wm must be a number, got '0.3'"),
    ],
)
def test_bad_config_values_raise_naming_the_field(field, value, match):
    with pytest.raises(ControllerConfigError, match=match):
        ControllerConfig(**{field: value})


def test_nested_and_file_errors():
    with pytest.raises(ControllerConfigError, match=r"unknown key\(s\) \['gain'\] in controller"):
        config_from_mapping({"gain": 1.0})
    with pytest.raises(ControllerConfigError,
                       match=r"unknown key\(s\) \['freq'\] in controller\.serpenoid"):
        config_from_mapping({"serpenoid": {"freq": 1.0}})
    with pytest.raises(ControllerConfigError, match=r"path\.kind must be one of"):
        PathConfig(kind="spline")
    with pytest.raises(ControllerConfigError, match=r"path \(polyline\).*at least 2 points, got 1"):
        PathConfig(kind="polyline", points=[[0.0, 0.0]])
    with pytest.raises(ControllerConfigError, match=r"serpenoid\.kp_Nm_per_rad must be >= 0"):
        SerpenoidConfig(kp_Nm_per_rad=-1.0)
    with pytest.raises(ControllerConfigError, match="cannot read controller config"):
        load_controller_config(REPO / "config" / "does_not_exist.yaml")
    with pytest.raises(ControllerConfigError, match="no top-level key 'controller'"):
        load_controller_config(REPO / "config" / "robot.yaml")
    # YAML-style input: ints for floats, lists for pairs, nested mappings
    cfg = config_from_mapping({"v_mps": 1, "path": {"kind": "polyline",
                                                     "points": [[0, 0], [3, 1]]}})
    assert cfg.v_mps == 1.0 and isinstance(cfg.v_mps, float)
    assert cfg.path.points == ((0.0, 0.0), (3.0, 1.0))
    assert isinstance(cfg.path.build(), PolylinePath)


# ----------------------------------------------------------------------------- paths


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: PolylinePath([]), r"shape \(k, 2\)"),
        (lambda: PolylinePath([[1.0, 2.0]]), "at least 2 points, got 1"),
        (lambda: PolylinePath([[0, 0], [1, 0], [1, 0]]), "points 1 and 2 coincide"),
        (lambda: PolylinePath([[0, 0], [np.nan, 1]]), "must be finite"),
        (lambda: LinePath((0, 0), (0, 0)), "direction must be non-zero"),
        (lambda: CirclePath((0, 0), 0.0), "radius must be a finite number > 0"),
        (lambda: CirclePath((0, 0), -2.0), "radius must be a finite number > 0"),
        (lambda: LinePath((0, 0), (1, 0)).guidance((0, 0), 0.0), "lookahead_m must be"),
    ],
)
def test_bad_paths_raise(make, match):
    with pytest.raises(PathError, match=match):
        make()


def test_line_guidance_and_cross_track():
    path = LinePath((0.0, 0.0), (2.0, 0.0))
    L = 2.0
    for y in (-1.5, -0.2, 0.0, 0.7):
        g = path.guidance((3.0, y), L)
        np.testing.assert_allclose(g, np.array([L, -y]) / math.hypot(L, y), atol=1e-15)
        assert path.cross_track_error((3.0, y)) == pytest.approx(y)  # left of +x is +y
    with pytest.raises(StateError, match="r .*head position"):
        path.guidance((np.nan, 0.0))


@pytest.mark.parametrize("path", [LinePath((0.5, -1.0), (1.0, 2.0)),
                                  PolylinePath([(0, 0), (4, 0), (4, 3), (10, 3)]),
                                  CirclePath((1.0, 2.0), 3.0)], ids=repr)
def test_guidance_and_cross_track_in_one_query_equal_the_two_queries(rng, path):
    for _ in range(20):
        r = rng.uniform(-5, 8, 2)
        g, offset = path.guidance_and_cross_track(r, 1.5)
        assert np.array_equal(g, path.guidance(r, 1.5))
        assert offset == path.cross_track_error(r)
    with pytest.raises(StateError, match="r .*head position"):
        path.guidance_and_cross_track((0.0, np.inf))


def test_polyline_geometry(rng):
    path = PolylinePath([(0, 0), (4, 0), (4, 3), (10, 3)])
    assert path.length_m == pytest.approx(13.0)
    np.testing.assert_allclose(path.point_at(5.5), [4.0, 1.5])
    np.testing.assert_allclose(path.point_at(-1.0), [-1.0, 0.0])  # first segment extended back
    np.testing.assert_allclose(path.point_at(15.0), [12.0, 3.0])  # last segment extended on
    cp = path.closest((5.0, 1.0))  # right of the upward segment x = 4
    np.testing.assert_allclose(cp.point, [4.0, 1.0])
    assert cp.s_m == pytest.approx(5.0) and cp.offset_m == pytest.approx(-1.0)
    for _ in range(50):  # the closest point is never farther than every vertex / any foot
        r = rng.uniform(-3, 12, 2)
        cp = path.closest(r)
        d = np.linalg.norm(r - cp.point)
        assert d <= np.min(np.linalg.norm(path.points - r, axis=1)) + 1e-12
        np.testing.assert_allclose(path.point_at(cp.s_m), cp.point, atol=1e-12)
        assert np.linalg.norm(path.guidance(r, 1.5)) == pytest.approx(1.0)


def test_circle_geometry():
    ccw = CirclePath((1.0, 2.0), 3.0, ccw=True)
    cw = CirclePath((1.0, 2.0), 3.0, ccw=False)
    # on the circle at angle 0 the ccw direction of travel is +y; cw is -y
    np.testing.assert_allclose(ccw.closest((4.0, 2.0)).tangent, [0.0, 1.0])
    np.testing.assert_allclose(cw.closest((4.0, 2.0)).tangent, [0.0, -1.0])
    # outside the circle: to the right of ccw travel, to the left of cw travel
    assert ccw.cross_track_error((5.0, 2.0)) == pytest.approx(-1.0)
    assert cw.cross_track_error((5.0, 2.0)) == pytest.approx(1.0)
    # the look-ahead point is on the circle, L ahead along the arc
    q = ccw.lookahead_point((4.0, 2.0), 3.0 * math.pi / 2)
    np.testing.assert_allclose(q, [1.0, 5.0], atol=1e-12)
    assert np.all(np.isfinite(ccw.guidance((1.0, 2.0))))  # the centre itself


# ----------------------------------------------------------------------------- control law


def test_control_law_terms_and_alpha_m_norm(rng):
    for norm in (0.5, 1.0, 2.0):
        cfg = ControllerConfig(alpha_m_norm_mps2=norm, k_per_s=1.3, c_wm=0.4, w_t=0.8)
        ctl = make_controller("proposed", PARAMS, cfg)
        for _ in range(4):
            theta, r, r_dot = generic_state(rng)
            out = ctl.compute(0.0, theta, r, r_dot)
            assert np.linalg.norm(out.alpha_m) == pytest.approx(norm, rel=1e-12)
            assert np.linalg.norm(out.v_t) == pytest.approx(cfg.v_mps, rel=1e-12)
            np.testing.assert_allclose(out.v_t, cfg.v_mps * ctl.path.guidance(r, cfg.lookahead_m))
            np.testing.assert_allclose(out.alpha_t, 1.3 * (out.v_t - r_dot), atol=1e-15)
            assert out.w_m == pytest.approx(0.4 * np.linalg.norm(r_dot) / cfg.v_mps)
            np.testing.assert_allclose(out.alpha, 0.8 * out.alpha_t + out.w_m * out.alpha_m,
                                       atol=1e-15)
            # the chosen candidate is the arg-max of the scores, at the documented angle
            assert out.best_index == int(np.argmax(out.candidate_sigma2))
            ang = candidate_angles(r_dot[0], r_dot[1], cfg.n_directions)[out.best_index]
            np.testing.assert_allclose(out.alpha_m, norm * np.array([math.cos(ang),
                                                                      math.sin(ang)]))
            # eq. (24): the torque produces the commanded head acceleration
            np.testing.assert_allclose(forward_dynamics(PARAMS, theta, r_dot, out.tau_Nm),
                                       out.alpha, rtol=1e-9, atol=1e-11)
            s2 = manipulability(PARAMS, theta, r_dot, "proposed")[1]
            assert out.sigma2 == pytest.approx(s2, rel=1e-12)
            assert out.status == STATUS_OK and out.rank == 2


def test_search_scores_change_with_the_candidate(rng):
    """The search is not degenerate: at a moving generic state the scores differ."""
    theta, r, r_dot = generic_state(rng)
    for kind in ("proposed", "ordinary"):
        out = make_controller(kind, PARAMS).compute(0.0, theta, r, r_dot)
        s = out.candidate_sigma2
        assert s.shape == (16,) and np.all(np.isfinite(s))
        assert (s.max() - s.min()) > 1e-3 * s.max()


def test_none_has_no_manipulability_term(rng):
    theta, r, r_dot = generic_state(rng)
    out = make_controller("none", PARAMS).compute(0.0, theta, r, r_dot)
    np.testing.assert_array_equal(out.alpha_m, [0.0, 0.0])
    np.testing.assert_allclose(out.alpha, out.alpha_t)
    assert out.candidate_sigma2.size == 0 and out.best_index == -1
    assert out.sigma2_measure == "proposed"


@pytest.mark.parametrize("n", [4, 10])
@pytest.mark.parametrize("measure", ["proposed", "ordinary"])
def test_compiled_step_equals_dense_reference(rng, n, measure):
    params = SnakeParams(n_links=n)
    cfg = ControllerConfig(measure=measure, tau_max_Nm=None)
    fast = make_controller(measure, params, cfg)
    slow = DenseReferenceController(params, cfg)
    for _ in range(2):
        theta, r, r_dot = generic_state(rng, n)
        a = fast.compute(0.0, theta, r, r_dot)
        b = slow.compute(0.0, theta, r, r_dot)
        assert a.best_index == b.best_index
        np.testing.assert_allclose(a.candidate_sigma2, b.candidate_sigma2, rtol=1e-9)
        np.testing.assert_allclose(a.tau_Nm, b.tau_Nm, rtol=1e-9, atol=1e-12)
        assert a.sigma2 == pytest.approx(b.sigma2, rel=1e-9)


def test_rollout_matches_fine_rk4(rng):
    """theta(H) of the compiled rollout vs an independent 2000-step RK4, and RK4's order."""
    H = 0.5
    for _ in range(3):
        theta, _, r_dot = generic_state(rng)
        a = rng.normal(0.0, 1.0, 2)
        ref = fine_rk4_theta(PARAMS, theta, r_dot, a, H, 2000)
        errs = []
        for steps in (5, 10, 20):
            th = rollout_kernel(theta, r_dot[0], r_dot[1], a[0], a[1], H, steps, PARAMS.l)
            errs.append(np.max(np.abs(th - ref)))
        # the default 5 steps: error below 0.5 % of the posture change over the horizon
        assert errs[0] < 5e-3 * np.max(np.abs(ref - theta))
        # fourth order: halving h divides the error by about 16
        assert 8.0 < errs[0] / errs[1] < 32.0 and 8.0 < errs[1] / errs[2] < 32.0
        # and the dense reference rollout computes the same thing
        np.testing.assert_allclose(
            rollout_kernel(theta, r_dot[0], r_dot[1], a[0], a[1], H, 5, PARAMS.l),
            dense_rollout(PARAMS, theta, r_dot, a, H, 5), atol=1e-12)


def test_default_rollout_steps_pick_the_same_candidate_as_a_fine_rollout(rng):
    coarse = make_controller("proposed", PARAMS)
    fine = make_controller("proposed", PARAMS, ControllerConfig(rollout_steps=40))
    for _ in range(10):
        theta, r, r_dot = generic_state(rng)
        a = coarse.compute(0.0, theta, r, r_dot)
        b = fine.compute(0.0, theta, r, r_dot)
        assert a.best_index == b.best_index
        np.testing.assert_allclose(a.candidate_sigma2, b.candidate_sigma2, rtol=1e-3)


def test_torque_limit_saturates_and_counts(rng):
    theta, r, r_dot = generic_state(rng)
    free = make_controller("proposed", PARAMS).compute(0.0, theta, r, r_dot)
    tau_max = 0.5 * np.max(np.abs(free.tau_Nm))
    cfg = ControllerConfig(tau_max_Nm=tau_max)
    for kind in ("proposed", "serpenoid"):
        ctl = make_controller(kind, PARAMS, cfg)
        unlimited = make_controller(kind, PARAMS).compute(0.0, theta, r, r_dot).tau_Nm
        out = ctl.compute(0.0, theta, r, r_dot)
        expect = int(np.count_nonzero(np.abs(unlimited) > tau_max))
        assert np.max(np.abs(out.tau_Nm)) <= tau_max
        np.testing.assert_allclose(out.tau_Nm, np.clip(unlimited, -tau_max, tau_max))
        assert out.n_saturated == expect
        assert out.status == (STATUS_SATURATED if expect else STATUS_OK)
    assert make_controller("proposed", PARAMS, cfg).compute(0.0, theta, r, r_dot).n_saturated > 0


@pytest.mark.parametrize("kind", ["proposed", "ordinary", "none", "serpenoid"])
@pytest.mark.parametrize("r_dot", [(0.0, 0.0), (0.3, 0.0), (0.0, 0.2), (-0.1, 0.1)])
def test_straight_posture_gives_finite_output(kind, r_dot):
    ctl = make_controller(kind, PARAMS)
    for theta in (np.zeros(10), np.full(10, 0.7), 1e-9 * np.arange(10)):
        out = ctl.compute(0.0, theta, np.zeros(2), np.array(r_dot))
        for name in ("tau_Nm", "alpha_t", "alpha_m", "alpha", "v_t", "candidate_sigma2"):
            arr = getattr(out, name)
            assert not np.any(np.isnan(arr)), name
            assert np.all(np.isfinite(arr[arr != -np.inf])), name
        assert math.isfinite(out.sigma2) and out.sigma2 >= 0.0
        if kind != "serpenoid":
            assert out.rank == 1 and out.status == STATUS_SINGULAR  # F^T E has rank 1
            assert out.sigma2 < 1e-6


def test_search_guard_scores_non_finite_rollouts_as_minus_inf():
    """Called below the validation layer: a NaN posture must not leak into alpha_m."""
    p = PARAMS
    theta = np.full(10, np.nan)
    scores = np.empty(16)
    idx, amx, amy = search_kernel(theta, 0.2, 0.0, 0.1, 0.0, 0.3, 1.0, 16, 0.5, 5, p.m, p.l,
                                  p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max, 1e-10, 1e-8, True,
                                  scores)
    assert idx == -1 and (amx, amy) == (0.0, 0.0)
    assert np.all(scores == -np.inf)


def test_bad_inputs_raise(rng):
    ctl = make_controller("proposed", PARAMS)
    theta, r, r_dot = generic_state(rng)
    bad_theta = theta.copy()
    bad_theta[3] = np.nan
    with pytest.raises(StateError, match="theta holds NaN or inf"):
        ctl.compute(0.0, bad_theta, r, r_dot)
    with pytest.raises(StateError, match=r"theta must have shape \(10,\)"):
        ctl.compute(0.0, theta[:9], r, r_dot)
    with pytest.raises(StateError, match="r_dot holds NaN or inf"):
        ctl.compute(0.0, theta, r, np.array([np.inf, 0.0]))
    with pytest.raises(StateError, match=r"r must have shape \(2,\)"):
        ctl.compute(0.0, theta, np.zeros(3), r_dot)
    with pytest.raises(StateError, match="t_s must be a finite number"):
        ctl.compute(float("nan"), theta, r, r_dot)
    with pytest.raises(StateError, match="theta holds NaN"):
        make_controller("serpenoid", PARAMS).compute(0.0, bad_theta, r, r_dot)
    with pytest.raises(ControllerConfigError, match=r"controller kind must be one of .*'pid'"):
        make_controller("pid", PARAMS)
    with pytest.raises(ControllerConfigError, match="params must be a SnakeParams"):
        make_controller("proposed", {"n_links": 10})


def test_make_controller_kinds():
    for kind in ("proposed", "ordinary", "none"):
        ctl = make_controller(kind, PARAMS, ControllerConfig(measure="proposed"))
        assert isinstance(ctl, HeadTrackingController) and ctl.config.measure == kind
    assert isinstance(make_controller("serpenoid", PARAMS), SerpenoidController)


def test_serpenoid_law(rng):
    cfg = ControllerConfig(serpenoid=SerpenoidConfig(a_rad=0.4, T_waves=1.2, omega_radps=-0.5,
                                                     kp_Nm_per_rad=3.0, kd_Nms_per_rad=0.7,
                                                     phase0_rad=0.3))
    ctl = make_controller("serpenoid", PARAMS, cfg)
    theta, r_dot, _ = random_state(rng, 10)
    t = 2.7
    phi_ref = serpenoid_angles(10, 0.4, 1.2, -0.5 * t + 0.3)  # eq. (21)
    eps = 1e-6
    phi_ref_dot = (serpenoid_angles(10, 0.4, 1.2, -0.5 * (t + eps) + 0.3)
                   - serpenoid_angles(10, 0.4, 1.2, -0.5 * (t - eps) + 0.3)) / (2 * eps)
    ref, ref_dot = ctl.reference(t)
    np.testing.assert_allclose(ref, phi_ref, atol=1e-15)
    np.testing.assert_allclose(ref_dot, phi_ref_dot, atol=1e-8)
    out = ctl.compute(t, theta, np.zeros(2), r_dot)
    phi_dot = np.diff(link_angle_rates(PARAMS, theta, r_dot))
    np.testing.assert_allclose(
        out.tau_Nm, 3.0 * (phi_ref - np.diff(theta)) + 0.7 * (ref_dot - phi_dot), atol=1e-12)


# ----------------------------------------------------------------------------- closed loop


def test_closed_loop_converges_onto_the_line():
    """From 1.5 m beside the x axis: the cross-track error shrinks and the head moves +x."""
    init = InitialCondition(head_xy_m=(0.0, 1.5), head_velocity_mps=(0.1, 0.0))
    # The proposed run converges more slowly and keeps its winding (peak-to-peak ~0.6 m) around
    # the line; alpha_m also brakes a little, so its speed settles near 0.65-0.75 v.
    for kind, v_lo, v_hi, cte_max, cte_mean in (("none", 0.95, 1.01, 0.05, 0.02),
                                                  ("proposed", 0.55, 1.0, 0.8, 0.35)):
        _, reps, outs = closed_loop(kind, 30.0, initial=init)
        cte = np.abs([o.cross_track_m for o in outs])
        assert cte[0] == pytest.approx(1.5, abs=0.05)
        assert cte[-1000:].max() < cte_max, kind  # last 10 s
        assert cte[-1000:].mean() < cte_mean * cte[0], kind
        _, _, _, vx = window_metrics(reps, 2000, 3000)
        assert v_lo * 0.35 < vx < v_hi * 0.35, (kind, vx)
        assert not any(r.slip for r in reps)


@pytest.mark.parametrize(
    "path",
    [CirclePath((0.0, 5.0), 5.0, ccw=True), CirclePath((0.0, -5.0), 5.0, ccw=False),
     PolylinePath([(0, 0), (5, 0), (10, 3), (15, 3)])],
    ids=["circle-ccw", "circle-cw", "waypoints"],
)
def test_closed_loop_follows_circle_and_waypoints(path):
    _, reps, outs = closed_loop("proposed", 30.0, path=path)
    cte = np.abs([o.cross_track_m for o in outs])
    assert cte[1000:].max() < 1.0  # bounded after a 10 s transient (winding included)
    # progress along the path: the closest point advances by at least 4 m
    s = [path.closest(reps[k].r).s_m for k in (0, -1)]
    progress = s[1] - s[0]
    if isinstance(path, CirclePath):  # arc length wraps at 2 pi R
        half = math.pi * path.radius
        progress = (progress + half) % (2 * half) - half
    assert progress > 4.0


def test_serpenoid_baseline_moves_forward():
    _, reps, _ = closed_loop("serpenoid", 15.0)
    assert reps[-1].r[0] - reps[0].r[0] > 2.5
    assert not any(r.slip for r in reps)


@pytest.mark.parametrize("kind", ["proposed", "serpenoid"])
def test_closed_loop_energy_balance(kind):
    rep0, reps, _ = closed_loop(kind, 10.0)
    end = reps[-1]
    lhs = end.joint_work_J
    rhs = end.kinetic_energy_J - rep0.kinetic_energy_J + end.dissipated_J
    assert lhs > 0.01  # the controller does work
    # RK4 truncation only: tight for the smooth head-tracking loop, looser for the PD gait
    rel = 1e-9 if kind == "proposed" else 1e-3
    assert abs(lhs - rhs) <= rel * abs(lhs)


@pytest.fixture(scope="module")
def contrast_runs():
    """The paper's scenario (n = 10, x axis, default start), 60 s: proposed, ordinary, none."""
    return {kind: closed_loop(kind, 60.0)[1:] for kind in ("proposed", "ordinary", "none")}


def test_proposed_winds_more_than_ordinary(contrast_runs):
    prop, ordi = contrast_runs["proposed"][0], contrast_runs["ordinary"][0]
    # shortened run: second half of the first 15 s
    p_short, o_short = window_metrics(prop, 750, 1500), window_metrics(ordi, 750, 1500)
    assert p_short[0] > 2.0 * o_short[0]
    # full run: second half of 60 s
    p, o = window_metrics(prop, 3000, 6000), window_metrics(ordi, 3000, 6000)
    assert p[0] > 4.0 * o[0]


def test_proposed_saves_side_force_in_the_long_run(contrast_runs):
    """Second half of 60 s: much smaller mean |f| with the proposed measure, similar |tau|.

    (In the first 15 s the proposed run still has the LARGER mean |f|: the
    contrast of the paper's Fig. 11 only appears after ~25-30 s here.)
    """
    p = window_metrics(contrast_runs["proposed"][0], 3000, 6000)
    o = window_metrics(contrast_runs["ordinary"][0], 3000, 6000)
    assert p[1] < 0.75 * o[1]
    assert 0.5 < p[2] / o[2] < 2.0


def test_tracking_without_the_manipulability_term_ends_in_the_singular_posture(contrast_runs):
    """Measure "none": the body straightens (sigma2 -> 0) while the proposed run keeps it high."""
    s2 = {k: np.array([o.sigma2 for o in v[1]]) for k, v in contrast_runs.items()}
    assert s2["none"][:500].mean() > 10.0  # it starts from the same winding posture
    assert s2["none"][4000:].mean() < 0.02 * s2["proposed"][4000:].mean()
    assert s2["proposed"][4000:].min() > 10.0


# ----------------------------------------------------------- open choices as parameters


def test_alpha_m_frame_world_fixes_the_candidates_and_velocity_is_the_default(rng):
    """world: candidate c at 2 pi c / K whatever r_dot; velocity (the default): from r_dot."""
    assert ControllerConfig().alpha_m_frame == "velocity"
    with pytest.raises(ControllerConfigError, match="controller.alpha_m_frame"):
        ControllerConfig(alpha_m_frame="body")
    K = 16
    np.testing.assert_array_equal(candidate_angles(0.1, 0.2, K, True),
                                  2.0 * math.pi * np.arange(K) / K)
    np.testing.assert_array_equal(candidate_angles(0.1, 0.2, K),
                                  math.atan2(0.2, 0.1) + 2.0 * math.pi * np.arange(K) / K)
    world = make_controller("proposed", PARAMS, ControllerConfig(alpha_m_frame="world"))
    default = make_controller("proposed", PARAMS)
    explicit = make_controller("proposed", PARAMS, ControllerConfig(alpha_m_frame="velocity"))
    for _ in range(3):
        theta, r, r_dot = generic_state(rng)
        out_w = world.compute(0.0, theta, r, r_dot)
        ang = 2.0 * math.pi * out_w.best_index / K
        np.testing.assert_allclose(out_w.alpha_m, [math.cos(ang), math.sin(ang)], atol=1e-15)
        a, b = default.compute(0.0, theta, r, r_dot), explicit.compute(0.0, theta, r, r_dot)
        np.testing.assert_array_equal(a.tau_Nm, b.tau_Nm)
        np.testing.assert_array_equal(a.candidate_sigma2, b.candidate_sigma2)
        # with r_dot exactly along +x both frames give the same candidates, bit for bit
        rx = np.array([np.linalg.norm(r_dot), 0.0])
        np.testing.assert_array_equal(world.compute(0.0, theta, r, rx).tau_Nm,
                                      default.compute(0.0, theta, r, rx).tau_Nm)


def test_near_straight_start_is_the_serpenoid_with_a_eps_and_one_wave():
    """phi_i = eps sin(2 pi (i-1)/n) (the open choice 'the start') is serpenoid a = eps, T = 1;
    the head at rest is head_velocity_mps = (0, 0)."""
    n, eps = 10, 0.1
    ic = InitialCondition(serpenoid_a_rad=eps, head_velocity_mps=(0.0, 0.0))
    i = np.arange(1, n)
    np.testing.assert_allclose(ic.joint_angles(n), eps * np.sin(2.0 * math.pi * (i - 1) / n),
                               atol=1e-15)
    np.testing.assert_array_equal(ic.state(n)[-2:], [0.0, 0.0])
