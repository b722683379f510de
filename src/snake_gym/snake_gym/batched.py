"""The batched vector environment: B wheeled snakes stepped in one compiled call per step.

:class:`WheeledSnakeVectorEnv` is a :class:`gymnasium.vector.VectorEnv` of ``num_envs``
robots with the layouts of :mod:`snake_gym.layout` and the episode rules of
:class:`snake_gym.env.WheeledSnakeEnv` (made with ``gymnasium.make``: the TimeLimit of the
registration included). One :meth:`~WheeledSnakeVectorEnv.step` is one call of
:func:`snake_gym.batch_lanes.step_batch`: every robot's control period (the exact mode's
RK4 of :func:`snake_sim.integrator.rk4_hold`, or the coulomb mode of
:func:`snake_sim.contact.coulomb_hold`, chosen per robot), then its observation, reward and
episode end, with no Python per robot. Registered as the vector entry point of
``snake_suite/WheeledSnake-v0``::

    envs = gymnasium.make_vec("snake_suite/WheeledSnake-v0", num_envs=256,
                              vectorization_mode="vector_entry_point",
                              contact_models=("exact", "coulomb"), mu_range=(0.3, 2.0))

Robot b of the batch is the single env seeded ``seed + b`` (``reset(seed=seed)``; a list
gives each robot its own seed; None draws fresh entropy the first time and continues the
streams after), driven by Gymnasium's :class:`~gymnasium.vector.SyncVectorEnv`: each robot
draws its episodes (:func:`snake_gym.layout.draw_episode`: contact model, mu, goal heading)
from its own generator, ``gymnasium.utils.seeding.np_random(seed + b)`` as the env's
``np_random``, so the same seed gives bit-identical results, and the batch equals B single
envs (test/test_gym_batched.py).

Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium 1.x's default, that of SyncVectorEnv). A
robot whose episode ended (terminated or truncated) in step t is reset in step t+1: its
action there is ignored, it returns the first observation of its next episode with reward 0
and ``terminated = truncated = False``.

Sines and cosines: by default a vectorized polynomial (``libm_trig=False``, within one ulp of
libm): over 100 steps within 1e-12 of the single env in the exact mode and 1e-11 in the
coulomb mode (a robot that slides on and off amplifies the last bits at its transitions);
``libm_trig=True`` uses libm as the single env does and is bit-equal to it (state and
observation; the reward's costs are numpy's mean, as :func:`snake_gym.layout.reward` takes
it, which the single env's compiled sum equals to rounding), at about half the speed
(:mod:`snake_gym.batch_kernels`, docs/learning_speed.md).

``info`` of reset and step: the reward terms per robot (``progress_m``,
``side_force_cost_m``, ``torque_cost_m``, ``divergence_penalty_m``, each with its ``_`` mask
of Gymnasium's vector info) and ``divergence_code`` (0 while the episode runs; else
:data:`DIVERGENCE_REASONS`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from snake_sim.core import InitialCondition

from . import batch_kernels as bk
from .batch_lanes import step_batch
from .env import env_config
from .layout import (
    EnvConfig,
    EnvConfigError,
    Episode,
    action_size,
    draw_episode,
    friction_limit_N,
    observation_size,
)

__all__ = ["DIVERGENCE_REASONS", "WheeledSnakeVectorEnv"]

#: What ``info["divergence_code"]`` means (the reasons of :func:`snake_gym.layout.divergence`
#: and the env's refused period).
DIVERGENCE_REASONS = {
    bk.DIV_NONE: "",
    bk.DIV_NONFINITE: "non-finite state",
    bk.DIV_SPEED: "head speed above max_head_speed_mps",
    bk.DIV_JOINT: "joint angle beyond max_joint_angle_rad",
    bk.DIV_REFUSED: "the physics refused the period (the state became non-finite)",
}

_TERM_KEYS = ("progress_m", "side_force_cost_m", "torque_cost_m", "divergence_penalty_m")
_G_MPS2 = 9.81  # ContactConfig's default g, as the env's simulator and friction_limit_N take it


class WheeledSnakeVectorEnv(VectorEnv):
    """``num_envs`` wheeled snakes in one compiled call per step (module docstring).

    Args:
        num_envs: B, the robots of the batch (>= 1).
        config: the environment's settings (default ``EnvConfig()``), as for the single env.
        initial: the start of every episode (default ``InitialCondition()``).
        max_episode_steps: the registration's step limit (``gymnasium.make``'s TimeLimit); a
            robot is truncated at it or at ``config.max_episode_steps``, whichever comes first.
        libm_trig: sines and cosines from libm (bit-equal to the single env) instead of the
            vectorized polynomial (module docstring).
        render_mode: only None.
        **overrides: fields of :class:`snake_gym.layout.EnvConfig` replacing those of
            ``config``.

    Raises:
        EnvConfigError: a bad setting (named).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *,
                 initial: InitialCondition | None = None, max_episode_steps: int | None = None,
                 libm_trig: bool = False, render_mode: str | None = None,
                 **overrides: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) \
                or num_envs < 1:
            raise EnvConfigError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise EnvConfigError(f"render_mode must be None, got {render_mode!r}")
        cfg = env_config(config, **overrides)
        self.initial = InitialCondition() if initial is None else initial
        if not isinstance(self.initial, InitialCondition):
            raise EnvConfigError(f"initial must be an InitialCondition, got {initial!r}")
        self._time_limit = _limit(max_episode_steps)
        self.config = cfg
        self.num_envs = B = int(num_envs)
        self.render_mode = None
        n = cfg.n_links
        self.single_action_space = spaces.Box(-cfg.tau_max_Nm, cfg.tau_max_Nm,
                                              (action_size(n),), np.float64)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (observation_size(n),),
                                                   np.float64)
        self.action_space = batch_space(self.single_action_space, B)
        self.observation_space = batch_space(self.single_observation_space, B)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / cfg.control_period_s))
        self._poly = not bool(libm_trig)
        self._alloc(B, n)
        self._rngs: list[np.random.Generator | None] = [None] * B
        self._episodes: list[Episode | None] = [None] * B
        self._started = False

    def _alloc(self, B: int, n: int) -> None:
        """The batch's state and output arrays, and the constants of the kernel."""
        nz = n + 6
        cfg, p = self.config, self.config.robot
        self._Z = np.zeros((B, nz))
        self._ZD = np.zeros((B, nz))
        self._F = np.zeros((B, n))
        self._THD = np.zeros((B, n))
        self._SL = np.zeros((B, n), dtype=np.bool_)
        self._LAM = np.zeros((B, n))
        self._U = np.zeros((B, n))
        self._SAVE = np.zeros((B, 2 * nz + n))
        self._tau = np.zeros((B, n - 1))
        self._robot = np.zeros((B, bk.N_ROBOT_PARAMS))
        self._steps = np.zeros(B, dtype=np.int64)
        self._s_prev = np.zeros(B)
        self._obs = np.zeros((B, observation_size(n)))
        self._terms = np.zeros((B, bk.N_TERMS))
        self._term = np.zeros(B, dtype=np.bool_)
        self._trunc = np.zeros(B, dtype=np.bool_)
        self._code = np.zeros(B, dtype=np.int64)
        self._autoreset = np.zeros(B, dtype=np.bool_)
        self._z0 = np.concatenate((self.initial.state(n), np.zeros(2)))
        self._prm = np.array([p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max])
        values = {"dt_s": cfg.dt_s, "control_period_s": cfg.control_period_s,
                  "lookahead_m": cfg.lookahead_m, "w_side_force_mps": cfg.w_side_force_mps,
                  "w_torque_mps": cfg.w_torque_mps, "tau_max_Nm": cfg.tau_max_Nm,
                  "divergence_penalty_m": cfg.divergence_penalty_m,
                  "max_head_speed_mps": cfg.max_head_speed_mps,
                  "max_joint_angle_rad": cfg.max_joint_angle_rad, "g_mps2": _G_MPS2}
        self._setting = np.array([values[k] for k in bk.SETTINGS])

    # ------------------------------------------------------------------ access
    @property
    def episodes(self) -> list[Episode]:
        """Each robot's current episode draw (contact model, mu, goal heading)."""
        self._check_reset()
        return list(self._episodes)

    @property
    def steps(self) -> np.ndarray:
        """(B,) steps of each robot's current episode (a copy)."""
        return self._steps.copy()

    @property
    def state(self) -> np.ndarray:
        """(B, n + 4) each robot's state [theta, r, r_dot] (a copy)."""
        return self._Z[:, : self.config.n_links + 4].copy()

    @property
    def side_force_N(self) -> np.ndarray:
        """(B, n) each robot's side forces at its state [N] (a copy)."""
        return self._F.copy()

    def _check_reset(self) -> None:
        if not self._started:
            raise RuntimeError("call reset() before using the environment")

    # ---------------------------------------------------------------- episodes
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Every robot starts an episode (module docstring for the seeds). ``options`` is
        not supported (ValueError naming it)."""
        if options:
            raise ValueError(f"reset options are not supported by the batched env, got "
                             f"{sorted(options)}")
        super().reset(seed=seed if isinstance(seed, int) else None)
        self._seed_robots(seed)
        self._started = True
        self._autoreset[:] = True
        self._run()
        return self._obs.copy(), self._info()

    def _seed_robots(self, seed) -> None:
        """Each robot's generator: seeding.np_random(seed + b), or of seed[b]; None keeps a
        robot's stream (a fresh one the first time)."""
        B = self.num_envs
        if seed is None:
            seeds = [None] * B
        elif isinstance(seed, int) and not isinstance(seed, bool):
            seeds = [seed + b for b in range(B)]
        else:
            seeds = list(seed)
            if len(seeds) != B:
                raise ValueError(f"seed must be an int, None or {B} seeds, got {seed!r}")
        for b, s in enumerate(seeds):
            if s is not None or self._rngs[b] is None:
                self._rngs[b], _ = seeding.np_random(s)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                     dict[str, Any]]:
        """One control period of every robot (robots whose episode ended are reset instead).

        Raises:
            ValueError: actions of the wrong shape or with NaN/inf (the robot named; nothing
                is stepped).
            RuntimeError: before reset().
        """
        self._check_reset()
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._tau.shape:
            raise ValueError(f"actions must have shape {self._tau.shape}, got {a.shape}")
        bad = ~np.isfinite(a).all(axis=1) & ~self._autoreset
        if bad.any():
            b = int(np.flatnonzero(bad)[0])
            raise ValueError(f"actions of robot {b} hold NaN or inf: {a[b].tolist()}")
        np.clip(a, -self.config.tau_max_Nm, self.config.tau_max_Nm, out=self._tau)
        if self._autoreset.any():
            self._tau[self._autoreset] = 0.0  # ignored by the kernel (NaN allowed there)
        self._run()
        return (self._obs.copy(), self._terms[:, 0].copy(), self._term.copy(),
                self._trunc.copy(), self._info())

    def _run(self) -> None:
        """Draw the episodes of the robots being reset, then the compiled step."""
        reset = self._autoreset
        robot = self._robot
        for b in np.flatnonzero(reset) if reset.any() else ():
            ep = draw_episode(self.config, self._rngs[b])
            self._episodes[b] = ep
            robot[b, bk.R_COULOMB] = 1.0 if ep.contact_model == "coulomb" else 0.0
            robot[b, bk.R_MU] = ep.mu
            robot[b, bk.R_FREF] = friction_limit_N(self.config.robot, ep.mu)
            robot[b, bk.R_UX] = math.cos(ep.heading_rad)
            robot[b, bk.R_UY] = math.sin(ep.heading_rad)
        step_batch(self._Z, self._ZD, self._F, self._THD, self._SL, self._LAM, self._U,
                      self._SAVE, self._tau, reset, self._z0, robot, self._steps,
                      self._s_prev, self._prm, self._setting, self.config.steps_per_period,
                      self.config.max_episode_steps, self._time_limit, self._poly, self._obs,
                      self._terms, self._term, self._trunc, self._code)
        np.logical_or(self._term, self._trunc, out=self._autoreset)

    def _info(self) -> dict[str, Any]:
        mask = np.ones(self.num_envs, dtype=np.bool_)
        info: dict[str, Any] = {}
        for k, key in enumerate(_TERM_KEYS, start=1):
            info[key] = self._terms[:, k].copy()
            info["_" + key] = mask
        info["divergence_code"] = self._code.copy()
        info["_divergence_code"] = mask
        return info

    def render(self) -> None:
        """Nothing to render."""
        return None

    def close_extras(self, **kwargs: Any) -> None:
        self._started = False


def _limit(max_episode_steps) -> int:
    """The TimeLimit's steps (a very large number when None)."""
    if max_episode_steps is None:
        return np.iinfo(np.int64).max
    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps,
                                                             int | np.integer) \
            or max_episode_steps < 1:
        raise EnvConfigError(f"max_episode_steps must be an integer >= 1 or None, got "
                             f"{max_episode_steps!r}")
    return int(max_episode_steps)
