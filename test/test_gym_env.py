"""The Gymnasium environment (snake_gym.env): the checker, the layouts, seeding, endings.

* ``gymnasium.utils.env_checker.check_env`` passes on the registered env; the spaces are the
  layout's.
* The observation and the reward are those of snake_gym.layout's formulas, checked against
  the simulator's own state from outside (the head velocity rotated back, the goal point on
  the line L ahead, the progress summed over an episode equal to the head's displacement
  along the line), and the compiled copy (snake_gym.fused) equals the layout's functions.
* Same seed, same actions: bit-identical episodes with the contact model and mu randomized;
  other seeds draw other episodes. ``make_vec`` sync and async give the same results.
* Actions: clipped to the box (the clipped torque is what the physics holds), a non-finite
  one refused naming it. Endings: divergence (terminated, with the penalty), a physics error
  (terminated, not raised), truncation after episode_s.
"""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import snake_gym
from snake_gym import layout as L
from snake_gym.env import WheeledSnakeEnv
from snake_gym.fused import step_terms
from snake_model import StateError

RANDOM = dict(contact_models=("exact", "coulomb"), mu_range=(0.3, 2.0),
              heading_range_rad=(-1.0, 1.0))


def _actions(rng, n_steps: int, n: int = 10, scale: float = 0.3) -> np.ndarray:
    return rng.uniform(-scale, scale, (n_steps, n - 1))


def _rollout(env, seed: int, actions: np.ndarray):
    obs, info = env.reset(seed=seed)
    out_obs, rewards, draws = [obs], [], [(info["contact_model"], info["mu"],
                                           info["heading_rad"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out_obs.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out_obs), np.array(rewards), draws


def test_the_checker_passes_and_the_spaces_are_the_layouts():
    env = gymnasium.make(snake_gym.ENV_ID, **RANDOM)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice on unbounded / unnormalized boxes
        check_env(env.unwrapped)
    n = 10
    assert env.action_space.shape == (n - 1,) and env.action_space.dtype == np.float64
    assert np.all(env.action_space.high == 3.0) and np.all(env.action_space.low == -3.0)
    assert env.observation_space.shape == (2 * (n - 1) + 4,)
    assert env.spec.max_episode_steps == L.EnvConfig().max_episode_steps
    small = gymnasium.make(snake_gym.ENV_ID, n_links=4, tau_max_Nm=1.5)
    assert small.action_space.shape == (3,) and small.observation_space.shape == (10,)
    assert np.all(small.action_space.high == 1.5)


def test_observation_and_reward_follow_the_state(rng):
    env = WheeledSnakeEnv(heading_range_rad=(0.3, 0.3), lookahead_m=0.7)
    obs, _ = env.reset(seed=3)
    goal = env.goal
    u = np.array(goal.direction)
    origin = np.array(goal.origin_xy_m)
    r0 = env.report.r.copy()
    np.testing.assert_array_equal(origin, r0)  # the line goes through the head at reset
    total = 0.0
    for a in _actions(rng, 40):
        obs, reward, term, trunc, info = env.step(a)
        assert not (term or trunc)
        rep = env.report
        c, s = math.cos(rep.theta[0]), math.sin(rep.theta[0])
        rot = np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(obs[:9], np.diff(rep.theta), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(obs[9:18], rep.phi_dot)
        np.testing.assert_allclose(rot @ obs[18:20], rep.r_dot, rtol=0, atol=1e-15)
        g = rep.r + rot @ obs[20:22]
        along, across = (g - origin) @ u, (g - origin) @ np.array([-u[1], u[0]])
        assert across == pytest.approx(0.0, abs=1e-14)
        assert along == pytest.approx((rep.r - origin) @ u + 0.7, abs=1e-14)
        terms = L.reward(info["progress_m"], rep.side_force_N, env.last_torque_Nm,
                         L.friction_limit_N(env.config.robot, info["mu"]), env.config)
        assert reward == pytest.approx(terms.total, rel=1e-12, abs=1e-18)
        assert info["side_force_cost_m"] == pytest.approx(terms.side_force_cost_m, rel=1e-12)
        assert info["torque_cost_m"] > 0.0 and info["divergence"] == ""
        total += info["progress_m"]
    assert total == pytest.approx((env.report.r - r0) @ u, abs=1e-13)
    assert abs(total) > 1e-3  # it moved


def test_the_compiled_terms_equal_the_layouts_functions(rng):
    cfg = L.EnvConfig(n_links=6)
    goal = L.GoalLine((0.2, -0.1), 0.4)
    consts = np.array([cfg.lookahead_m, 7.0, cfg.tau_max_Nm,
                       cfg.control_period_s * cfg.w_side_force_mps,
                       cfg.control_period_s * cfg.w_torque_mps, cfg.max_head_speed_mps,
                       cfg.max_joint_angle_rad])
    g = np.array([*goal.origin_xy_m, *goal.direction])
    for case in range(30):
        theta = rng.normal(0.0, 0.6 if case % 3 else 2.0, 6)
        r, r_dot = rng.normal(0.0, 1.0, 2), rng.normal(0.0, 4.0 if case % 2 else 1.0, 2)
        phi_dot, f, tau = rng.normal(size=5), rng.normal(0, 5, 6), rng.normal(0, 2, 5)
        if case == 7:
            r_dot[1] = math.nan
        obs = np.empty(14)
        s, side, torque, code = step_terms(theta, phi_dot, r, r_dot, f, tau, g, consts, obs)
        if code != 1:
            np.testing.assert_array_equal(obs, L.observe(theta, phi_dot, r, r_dot, goal,
                                                         cfg.lookahead_m))
            assert s == goal.progress_m(r)
        terms = L.reward(0.0, f, tau, 7.0, cfg)
        assert side == pytest.approx(terms.side_force_cost_m, rel=1e-14)
        assert torque == pytest.approx(terms.torque_cost_m, rel=1e-14)
        reason = L.divergence(theta, r, r_dot, cfg)
        assert (code != 0) == bool(reason)
        assert code == (1 if "non-finite" in reason else 2 if "speed" in reason
                        else 3 if "joint" in reason else 0)


def test_same_seed_same_episode_bit_for_bit(rng):
    actions = _actions(rng, 60)
    a, b = (WheeledSnakeEnv(**RANDOM) for _ in range(2))
    draws = set()
    for seed in (11, 12, 13, 14):
        obs_a, rew_a, draw_a = _rollout(a, seed, actions)
        obs_b, rew_b, draw_b = _rollout(b, seed, actions)
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b)
        assert draw_a == draw_b and len(rew_a) == 60
        draws.add(draw_a[0])
    models = {d[0] for d in draws}
    assert len(draws) == 4 and models == {"exact", "coulomb"}, draws
    # the reset without a seed goes on from the seeded stream: also the same in both
    _, info_a = a.reset()
    _, info_b = b.reset()
    assert info_a == info_b


def test_reset_options_fix_the_draw_and_bad_ones_are_named():
    env = WheeledSnakeEnv(**RANDOM)
    _, info = env.reset(seed=5, options={"contact_model": "coulomb", "mu": 0.5})
    assert (info["contact_model"], info["mu"]) == ("coulomb", 0.5)
    assert env.sim.config.contact.model == "coulomb" and env.sim.config.contact.mu == 0.5
    _, drawn = env.reset(seed=5)
    assert drawn["heading_rad"] == info["heading_rad"]  # the same stream, options or not
    with pytest.raises(ValueError, match="unknown reset option.*'friction'"):
        env.reset(options={"friction": 1.0})
    with pytest.raises(ValueError, match="model"):
        env.reset(options={"contact_model": "sticky"})
    with pytest.raises(L.EnvConfigError, match=r"unknown EnvConfig field.*'n_link'"):
        WheeledSnakeEnv(n_link=4)
    with pytest.raises(L.EnvConfigError, match="mu_range"):
        gymnasium.make(snake_gym.ENV_ID, mu_range=(2.0, 1.0))


def test_actions_are_clipped_and_non_finite_ones_refused():
    a, b = WheeledSnakeEnv(), WheeledSnakeEnv()
    a.reset(seed=0)
    b.reset(seed=0)
    wild = np.array([10.0, -10.0, 0.5, 3.5, -0.2, 0.0, 1.0, -4.0, 2.9])
    obs_a, r_a, *_ = a.step(wild)
    obs_b, r_b, *_ = b.step(np.clip(wild, -3.0, 3.0))
    assert np.array_equal(obs_a, obs_b) and r_a == r_b
    np.testing.assert_array_equal(a.report.tau_Nm, np.clip(wild, -3.0, 3.0))
    before = a.report
    for bad, name in ((np.r_[wild[:-1], math.nan], "nan"), (np.r_[math.inf, wild[1:]], "inf")):
        with pytest.raises(ValueError, match=f"NaN or inf.*{name}"):
            a.step(bad)
    with pytest.raises(ValueError, match=r"shape \(9,\)"):
        a.step(np.zeros(8))
    assert a.report is before  # nothing was stepped


def test_divergence_ends_the_episode_with_the_penalty():
    env = WheeledSnakeEnv(max_joint_angle_rad=0.6)
    env.reset(seed=0)
    push = np.array([3.0, -3.0] * 4 + [3.0])
    for _ in range(500):
        obs, reward, term, trunc, info = env.step(push)
        if term:
            break
    assert term and not trunc and env.steps > 1
    assert "joint angle" in info["divergence"] and info["divergence_penalty_m"] == 1.0
    assert reward == pytest.approx(info["progress_m"] - info["side_force_cost_m"]
                                   - info["torque_cost_m"] - 1.0)
    assert np.isfinite(obs).all()
    with pytest.raises(RuntimeError, match="ended.*reset"):
        env.step(push)
    env.reset()
    env.step(np.zeros(9))  # a new episode runs


@pytest.mark.parametrize("error", [StateError("state became non-finite"),
                                   FloatingPointError("overflow")])
def test_a_physics_error_ends_the_episode_instead_of_raising(monkeypatch, error):
    env = WheeledSnakeEnv()
    obs0, _ = env.reset(seed=0)

    def refuse(tau):
        raise error

    monkeypatch.setattr(env.sim, "step", refuse)
    obs, reward, term, trunc, info = env.step(np.zeros(9))
    assert term and not trunc and str(error) in info["divergence"]
    assert reward < -0.99 and np.array_equal(obs, obs0) and info["t_s"] == 0.0


def test_truncated_after_episode_s():
    env = snake_gym.make(episode_s=0.05)
    assert env.spec.max_episode_steps == 5
    env.reset(seed=0)
    ends = [env.step(np.zeros(9))[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]
    raw = WheeledSnakeEnv(episode_s=0.03)
    raw.reset(seed=0)
    assert [raw.step(np.zeros(9))[3] for _ in range(3)] == [False, False, True]


def test_make_vec_sync_and_async_agree(rng):
    actions = _actions(rng, 8)
    results = {}
    for mode in ("sync", "async"):
        venv = gymnasium.make_vec(snake_gym.ENV_ID, num_envs=2, vectorization_mode=mode,
                                  **RANDOM)
        try:
            obs, info = venv.reset(seed=21)
            seen, rewards = [obs], []
            for a in actions:
                obs, r, term, trunc, info = venv.step(np.stack([a, -a]))
                seen.append(obs)
                rewards.append(r)
            results[mode] = (np.array(seen), np.array(rewards), list(info["mu"]))
        finally:
            venv.close()
    (o1, r1, mu1), (o2, r2, mu2) = results["sync"], results["async"]
    assert o1.shape == (9, 2, 22) and np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert mu1 == mu2 and mu1[0] != mu1[1]  # two envs, two draws
    assert not np.array_equal(o1[:, 0], o1[:, 1])
