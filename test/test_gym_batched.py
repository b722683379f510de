"""The batched vector env (snake_gym.batched, kernels in snake_gym.batch_kernels).

* Each robot of a batch with mixed contact models and mu equals, step for step, its own
  :class:`snake_sim.core.Simulator` (whose periods are ``rk4_hold`` / ``coulomb_hold``) fed the
  same clipped torques, with the observation, reward and divergence of snake_gym.layout's
  functions on that simulator's reports: bit-equal with libm's sines (``libm_trig=True``);
  with the default polynomial ones within 1e-12 of max(|x|, 1) per entry over 100 steps in
  the exact mode, 1e-11 for coulomb robots that slide on and off. The batch holds sliding
  coulomb robots (the hand-over to ``coulomb_hold``) and sticking ones, in a group of lanes
  and one by one.
* The batch equals Gymnasium's SyncVectorEnv of the single env (``make_vec`` sync) across
  autoresets: NEXT_STEP, robot b seeded seed + b; same seed, bit-identical results.
* Gymnasium's vector-env expectations (batched spaces, autoreset metadata, make_vec's
  vector entry point) and the errors (bad actions named, step before reset).
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import snake_gym
from snake_gym import layout as L
from snake_gym.batched import WheeledSnakeVectorEnv
from snake_sim.core import ContactConfig, InitialCondition, SimConfig, Simulator

#: Mixed episodes: both contact modes, mu from sliding-prone to sticking.
MIXED = dict(contact_models=("exact", "coulomb"), mu_range=(0.2, 2.5),
             heading_range_rad=(-1.0, 1.0))


def _reference(cfg: L.EnvConfig, ep: L.Episode):
    """A robot's own simulator and goal line (as the single env makes them at reset)."""
    sim = Simulator(cfg.robot, SimConfig(dt_s=cfg.dt_s, control_period_s=cfg.control_period_s,
                                         initial=InitialCondition(),
                                         contact=ContactConfig(model=ep.contact_model,
                                                               mu=ep.mu)))
    rep = sim.last_report
    goal = L.GoalLine((float(rep.r[0]), float(rep.r[1])), ep.heading_rad)
    return sim, goal


def _run_against_simulators(libm_trig: bool, n_steps: int = 100, B: int = 19):
    """Step a batch and B simulators side by side; returns the largest differences (B = 19:
    a group of 16 lanes and 3 robots stepped one by one, the kernel's two paths)."""
    venv = WheeledSnakeVectorEnv(B, libm_trig=libm_trig, episode_s=n_steps * 0.01, **MIXED)
    cfg = venv.config
    obs, _ = venv.reset(seed=3)
    eps = venv.episodes
    assert {e.contact_model for e in eps} == {"exact", "coulomb"}
    refs = [_reference(cfg, ep) for ep in eps]
    f_ref = [L.friction_limit_N(cfg.robot, ep.mu) for ep in eps]
    s_prev = [g.progress_m(sim.last_report.r) for sim, g in refs]
    worst = {"state": 0.0, "obs": 0.0, "reward": 0.0}
    worst_by_mode = {"exact": 0.0, "coulomb": 0.0}  # of state and observation
    for b, (sim, goal) in enumerate(refs):
        rep = sim.last_report
        want = L.observe(rep.theta, rep.phi_dot, rep.r, rep.r_dot, goal, cfg.lookahead_m)
        worst["obs"] = max(worst["obs"], float(np.max(np.abs(obs[b] - want))))
    rng = np.random.default_rng(11)
    for k in range(n_steps):
        actions = rng.uniform(-1.0, 1.0, (B, cfg.n_links - 1))
        obs, rew, term, trunc, info = venv.step(actions)
        assert not term.any(), f"step {k}: a robot diverged: {info['divergence_code']}"
        assert trunc.all() == (k == n_steps - 1) and trunc.any() == trunc.all()
        state = venv.state
        for b, (sim, goal) in enumerate(refs):
            rep = sim.step(actions[b])
            x = rep.x
            scale = np.maximum(np.abs(x), 1.0)
            e_state = float(np.max(np.abs(state[b] - x) / scale))
            want = L.observe(rep.theta, rep.phi_dot, rep.r, rep.r_dot, goal, cfg.lookahead_m)
            e_obs = float(np.max(np.abs(obs[b] - want) / np.maximum(np.abs(want), 1.0)))
            worst["state"] = max(worst["state"], e_state)
            worst["obs"] = max(worst["obs"], e_obs)
            mode = eps[b].contact_model
            worst_by_mode[mode] = max(worst_by_mode[mode], e_state, e_obs)
            assert L.divergence(rep.theta, rep.r, rep.r_dot, cfg) == ""
            s = goal.progress_m(rep.r)
            terms = L.reward(s - s_prev[b], rep.side_force_N, actions[b], f_ref[b], cfg)
            s_prev[b] = s
            got = (rew[b], info["progress_m"][b], info["side_force_cost_m"][b],
                   info["torque_cost_m"][b], info["divergence_penalty_m"][b])
            worst["reward"] = max(worst["reward"],
                                  max(abs(g - w) for g, w in zip(got, terms, strict=True)))
    sliding = [sim.last_report.sliding_steps_total for sim, _ in refs]
    return worst, eps, sliding, worst_by_mode


def test_libm_batch_is_bit_equal_to_each_robots_simulator_and_the_layout():
    worst, eps, sliding, _ = _run_against_simulators(libm_trig=True)
    assert worst == {"state": 0.0, "obs": 0.0, "reward": 0.0}
    coulomb = [s for s, e in zip(sliding, eps, strict=True) if e.contact_model == "coulomb"]
    assert max(coulomb) > 0, "no coulomb robot slid: the hand-over to coulomb_hold untested"
    assert min(coulomb) < 100 * 10, "every coulomb robot slid all the time: lanes untested"


def test_polynomial_batch_is_within_1e_12_of_each_robots_simulator_but_sliding_robots():
    """The polynomial sines differ from libm's in the last bit (a seventh of them): the exact
    mode and the sticking coulomb robots stay within 1e-12 of max(|x|, 1) over 100 steps; a
    coulomb robot that goes in and out of sliding amplifies those bits at its transitions
    (measured 1.2e-12 here), so it is held to 1e-11."""
    worst, _, _, by_mode = _run_against_simulators(libm_trig=False)
    assert by_mode["exact"] <= 1e-12 and worst["reward"] <= 1e-12
    assert by_mode["coulomb"] <= 1e-11
    assert by_mode["exact"] > 0.0  # the polynomial is not libm: the test does compare


def _rollout(venv, seed, actions):
    out = [venv.reset(seed=seed)[0]]
    for a in actions:
        obs, rew, term, trunc, _ = venv.step(a)
        out.append((obs, rew, term, trunc))
    return out


def test_batch_equals_sync_vector_env_of_the_single_env_across_autoresets():
    B, kw = 4, dict(MIXED, episode_s=0.12)
    batched = gymnasium.make_vec(snake_gym.ENV_ID, num_envs=B,
                                 vectorization_mode="vector_entry_point", libm_trig=True, **kw)
    sync = gymnasium.make_vec(snake_gym.ENV_ID, num_envs=B, vectorization_mode="sync", **kw)
    actions = np.random.default_rng(5).uniform(-3.5, 3.5, (40, B, 9))  # some clipped
    got, want = _rollout(batched, 8, actions), _rollout(sync, 8, actions)
    assert np.array_equal(got[0], want[0])
    ends = 0
    for k, (g, w) in enumerate(zip(got[1:], want[1:], strict=True)):
        assert np.array_equal(g[0], w[0]), f"step {k}: observations differ"
        assert np.array_equal(g[2], w[2]) and np.array_equal(g[3], w[3]), f"step {k}: ends"
        # the single env sums the costs in order, the layout (and the batch) as np.mean
        np.testing.assert_allclose(g[1], w[1], rtol=0, atol=1e-15)
        ends += int(g[3].sum())
    assert ends >= 3 * B  # episodes of 12 steps: every robot restarted at least three times
    draws = [e.contact_model for e in batched.unwrapped.episodes]
    assert draws == [e.unwrapped.episode.contact_model for e in sync.envs]


def test_same_seed_gives_bit_identical_batches_and_other_seeds_other_episodes():
    actions = np.random.default_rng(1).uniform(-3, 3, (30, 3, 9))
    runs = []
    for seed in (4, 4, 5):
        venv = WheeledSnakeVectorEnv(3, episode_s=0.1, **MIXED)
        runs.append((_rollout(venv, seed, actions), venv.episodes))
    (a, ep_a), (b, ep_b), (_, ep_c) = runs
    for x, y in zip(a[1:], b[1:], strict=True):
        assert all(np.array_equal(u, v) for u, v in zip(x, y, strict=True))
    assert ep_a == ep_b and ep_a != ep_c
    assert len({e.mu for e in ep_a}) == 3  # each robot its own stream


def test_vector_env_expectations_and_errors():
    B = 5
    venv = gymnasium.make_vec(snake_gym.ENV_ID, num_envs=B, vectorization_mode="vector_entry_point")
    assert isinstance(venv, WheeledSnakeVectorEnv) and venv.num_envs == B
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.observation_space.shape == (B, 22) and venv.action_space.shape == (B, 9)
    assert venv.single_observation_space == venv.unwrapped.single_observation_space
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((B, 9)))
    obs, info = venv.reset(seed=0)
    assert obs in venv.observation_space and set(info) >= {"progress_m", "_progress_m"}
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert obs in venv.observation_space and rew.shape == term.shape == (B,)
    bad = np.zeros((B, 9))
    bad[3, 2] = math.nan
    with pytest.raises(ValueError, match="robot 3"):
        venv.step(bad)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((B, 8)))
    with pytest.raises(L.EnvConfigError, match="num_envs"):
        WheeledSnakeVectorEnv(0)
    with pytest.raises(L.EnvConfigError, match="max_episode_steps"):
        WheeledSnakeVectorEnv(2, max_episode_steps=0)
    with pytest.raises(ValueError, match="options"):
        venv.reset(options={"mu": 1.0})
