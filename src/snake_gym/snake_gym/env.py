"""The Gymnasium environment of the wheeled snake: :class:`WheeledSnakeEnv` (no ROS).

One env step is one control period of the suite's control loop. The action (joint torques,
clipped to the box) is held over the period by :meth:`snake_sim.core.Simulator.step`, the call
with which :class:`snake_sim.loop.ControlLoop` steps every period of every host (the simulator
node, ``snake-experiment``, the sweeps, the real-time mode): the env is one more host of that
loop, in its offline, strict form (a non-finite torque or integration raises instead of being
replaced by zero torque; here it ends the episode). The env calls ``Simulator.step`` itself
rather than through ``ControlLoop.advance`` because the loop's bookkeeping for the hosts that
need it (the stamp clock, counters, hooks, timing) costs about 13 us a period here, a quarter
of the physics, and the env needs none of it: the torque, the state and the period record are
the same. The period record (:class:`snake_sim.period.PeriodRecord`, filled as
:meth:`ControlLoop.period_record` fills it: state k, stamp k T_c, the torque held over
[t_k, t_k+1), the period's slip steps) is handed to :attr:`WheeledSnakeEnv.on_period` when
set, which is how :mod:`snake_gym.record` writes an episode to a bag through the suite's
streams and bag consumer. A lockstep ROS run answered with the same torques gives the same
states (:mod:`snake_gym.replay`, test/test_gym_replay.py).

The action, observation and reward layouts, the divergence rule and the per-episode draw are
those of :mod:`snake_gym.layout` (its docstring is the one place they are written down).

Episodes. :meth:`WheeledSnakeEnv.reset` draws the episode (contact model, mu, goal heading,
:func:`snake_gym.layout.draw_episode` from the env's seeded ``np_random``; ``options`` may fix
any of them), builds a new simulator at the configured initial condition
(:class:`snake_sim.core.InitialCondition`, the suite's default start unless ``initial`` is
given) with that contact model and mu, and lays the goal line through the head with the drawn
heading. An episode ends

* ``terminated`` when the new state diverges (:func:`snake_gym.layout.divergence`: non-finite,
  too fast, a joint folded) or the physics refuses the period (a
  :class:`snake_model.StateError` or ``FloatingPointError``: the state stays at the start of
  the period); the step's reward carries the divergence penalty P;
* ``truncated`` after ``episode_s`` (``EnvConfig.max_episode_steps`` steps).

Stepping again after the end raises :class:`RuntimeError` (reset first). A non-finite action
raises :class:`ValueError` naming it (nothing is stepped); a finite one outside the box is
clipped, and the clipped torque is what the physics holds, what the torque cost counts and what
:attr:`WheeledSnakeEnv.last_torque_Nm` gives.

``info`` (reset and step): the episode's draw (``contact_model``, ``mu``, ``heading_rad``), the
time ``t_s`` of the new state, the reward terms of the step (``progress_m``,
``side_force_cost_m``, ``torque_cost_m``, ``divergence_penalty_m``; zeros at reset), the slip
counts of the period (``slip_steps``: physics steps with some |f_i| > f_max; ``sliding_steps``:
steps ending with a wheel sliding, coulomb mode) and since reset (``*_total``), and
``divergence`` (why the episode ended: ``""`` while it runs).

Determinism: the same seed gives the same draws, and the simulator is deterministic, so two
envs given the same seed and actions return bit-identical observations and rewards.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from snake_model import StateError
from snake_sim.core import ContactConfig, InitialCondition, SimConfig, SimReport, Simulator
from snake_sim.period import PeriodRecord, layout_for

from . import ENV_ID
from .fused import clip_action, step_terms
from .layout import (
    EnvConfig,
    EnvConfigError,
    Episode,
    GoalLine,
    action_size,
    divergence,
    draw_episode,
    friction_limit_N,
    observation_size,
    observe,
    reward,
)

__all__ = ["ENV_ID", "RESET_OPTIONS", "WheeledSnakeEnv", "env_config"]

#: Keys ``reset(options=...)`` accepts: the episode's draw, fixed.
RESET_OPTIONS = ("contact_model", "mu", "heading_rad")


def env_config(config: EnvConfig | None = None, **overrides: Any) -> EnvConfig:
    """``config`` (default ``EnvConfig()``) with ``overrides`` of its fields (validated).

    Raises:
        EnvConfigError: not an EnvConfig, an unknown field (named, with the known ones) or a
            bad value.
    """
    base = EnvConfig() if config is None else config
    if not isinstance(base, EnvConfig):
        raise EnvConfigError(f"config must be an EnvConfig, got {config!r}")
    if not overrides:
        return base
    known = [f for f in EnvConfig.__dataclass_fields__ if not f.startswith("_")]
    unknown = sorted(set(overrides) - set(known))
    if unknown:
        raise EnvConfigError(f"unknown EnvConfig field(s) {unknown}; known: {known}")
    return base.replace(**overrides)


class WheeledSnakeEnv(gymnasium.Env):
    """The wheeled snake as a Gymnasium environment (module docstring; layouts:
    :mod:`snake_gym.layout`).

    Args:
        config: the environment's settings (default ``EnvConfig()``).
        initial: the start of every episode (default the simulator's, ``InitialCondition()``).
        render_mode: only None (the env renders nothing; record a bag and view it instead).
        **overrides: fields of :class:`snake_gym.layout.EnvConfig` replacing those of
            ``config`` (``n_links=4``, ``contact_models=("exact", "coulomb")``, ...).

    Raises:
        EnvConfigError: a bad setting (named).
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(self, config: EnvConfig | None = None, *,
                 initial: InitialCondition | None = None, render_mode: str | None = None,
                 **overrides: Any) -> None:
        super().__init__()
        if render_mode is not None:
            raise EnvConfigError(f"render_mode must be None (the env renders nothing), got "
                                 f"{render_mode!r}")
        cfg = env_config(config, **overrides)
        self.config = cfg
        self.initial = InitialCondition() if initial is None else initial
        if not isinstance(self.initial, InitialCondition):
            raise EnvConfigError(f"initial must be an InitialCondition, got {initial!r}")
        n = cfg.n_links
        self.initial.theta(n)  # raises SimConfigError when it does not fit n_links
        self.metadata = dict(self.metadata, render_fps=round(1.0 / cfg.control_period_s))
        self.render_mode = None
        tau_max = cfg.tau_max_Nm
        self.action_space = spaces.Box(-tau_max, tau_max, (action_size(n),), np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, (observation_size(n),),
                                            np.float64)
        self._n = n
        self._tau = np.zeros(action_size(n))  # the clipped action (Simulator.step copies it)
        self._obs = np.zeros(observation_size(n))
        self._sim: Simulator | None = None
        self._report: SimReport | None = None
        self._goal_arr = np.zeros(4)  # origin x, y, direction x, y (fused.step_terms)
        self._consts = np.zeros(7)  # fused.step_terms's constants
        self._k = cfg.steps_per_period
        self._period_ns = int(round(cfg.control_period_s * 1e9))  # the loop's stamp period
        self._record_layout = layout_for(n)
        self._record_blank = PeriodRecord.blank(n).values
        self._episode: Episode | None = None
        self._goal: GoalLine | None = None
        self._f_ref = 1.0
        self._progress = 0.0
        self._steps = 0
        self._ended = ""  # why the episode ended ("" while it runs)
        #: Called with the loop's :class:`snake_sim.period.PeriodRecord` of every period
        #: stepped (state k, the torque held over it), from the next reset on; None: no
        #: records are made.
        self.on_period: Callable[[PeriodRecord], None] | None = None

    # ------------------------------------------------------------------ access
    @property
    def episode(self) -> Episode:
        """The current episode's draw (contact model, mu, goal heading)."""
        self._check_reset()
        return self._episode

    @property
    def goal(self) -> GoalLine:
        """The current episode's goal line."""
        self._check_reset()
        return self._goal

    @property
    def sim(self) -> Simulator:
        """The current episode's simulator."""
        self._check_reset()
        return self._sim

    @property
    def report(self) -> SimReport:
        """The simulator's report of the current state."""
        self._check_reset()
        return self._report

    @property
    def steps(self) -> int:
        """Steps of the current episode."""
        return self._steps

    @property
    def last_torque_Nm(self) -> np.ndarray:
        """(n-1,) the torque held over the last step [N m] (the clipped action; a copy)."""
        return self._tau.copy()

    def sim_config(self, episode: Episode | None = None) -> SimConfig:
        """The simulator's settings for ``episode`` (default the current one): the env's
        periods, its initial condition, the episode's contact model and mu."""
        ep = self.episode if episode is None else episode
        return SimConfig(dt_s=self.config.dt_s, control_period_s=self.config.control_period_s,
                         initial=self.initial,
                         contact=ContactConfig(model=ep.contact_model, mu=ep.mu))

    def _check_reset(self) -> None:
        if self._sim is None:
            raise RuntimeError("call reset() before using the environment")

    # ---------------------------------------------------------------- episodes
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (module docstring); ``options`` may fix ``contact_model``,
        ``mu`` and ``heading_rad`` (drawn all the same, so the random stream does not
        depend on them). Raises :class:`ValueError` naming an unknown option or bad value."""
        super().reset(seed=seed)
        ep = draw_episode(self.config, self.np_random)
        if options:
            ep = self._fixed(ep, options)
        cfg = self.config
        self._sim = Simulator(cfg.robot, self.sim_config(ep))
        self._episode = ep
        rep = self._report = self._sim.last_report
        self._goal = GoalLine((float(rep.r[0]), float(rep.r[1])), ep.heading_rad)
        self._goal_arr[:] = (*self._goal.origin_xy_m, *self._goal.direction)
        self._f_ref = friction_limit_N(cfg.robot, ep.mu)
        period = cfg.control_period_s
        self._consts[:] = (cfg.lookahead_m, self._f_ref, cfg.tau_max_Nm,
                           period * cfg.w_side_force_mps, period * cfg.w_torque_mps,
                           cfg.max_head_speed_mps, cfg.max_joint_angle_rad)
        self._progress = self._goal.progress_m(rep.r)
        self._steps = 0
        self._ended = ""
        self._tau[:] = 0.0
        observe(rep.theta, rep.phi_dot, rep.r, rep.r_dot, self._goal, self.config.lookahead_m,
                out=self._obs)
        return self._obs.copy(), self._info(rep, 0.0, 0.0, 0.0, 0.0, "")

    def _fixed(self, ep: Episode, options: dict[str, Any]) -> Episode:
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; known: {list(RESET_OPTIONS)}")
        fixed = ep._replace(**options)
        check = ContactConfig(model=fixed.contact_model, mu=fixed.mu)  # raises naming it
        heading = fixed.heading_rad
        if isinstance(heading, bool) or not isinstance(heading, int | float) \
                or not math.isfinite(heading):
            raise ValueError(f"reset option heading_rad must be a finite number, got "
                             f"{heading!r}")
        return Episode(check.model, float(check.mu), float(heading))

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control period with ``action`` (n-1,) [N m] held (clipped to the box).

        Returns ``(observation, reward, terminated, truncated, info)`` (module docstring).

        Raises:
            ValueError: an action of the wrong shape or with NaN/inf (named; nothing stepped).
            RuntimeError: before reset() or after the episode ended.
        """
        if self._ended or self._sim is None:
            self._check_reset()
            raise RuntimeError(f"the episode has ended ({self._ended}); call reset()")
        tau = self._take(action)
        cfg = self.config
        before = self._report
        try:
            rep = self._sim.step(tau)  # the loop's call (ControlLoop._apply, strict)
        except (StateError, FloatingPointError) as exc:
            return self._refused(before, tau, exc)
        s, side, torque, code = step_terms(rep.theta, rep.phi_dot, rep.r, rep.r_dot,
                                           rep.side_force_N, tau, self._goal_arr,
                                           self._consts, self._obs)
        self._report = rep
        self._steps += 1
        if self.on_period is not None:
            self._hand_record(before, rep)
        progress = s - self._progress
        self._progress = s
        reason = "" if code == 0 else divergence(rep.theta, rep.r, rep.r_dot, cfg)
        penalty = cfg.divergence_penalty_m if reason else 0.0
        truncated = not reason and self._steps >= cfg.max_episode_steps
        if reason or truncated:
            self._ended = reason or "truncated"
        info = self._info(rep, progress, side, torque, penalty, reason)
        return (self._obs.copy(), progress - side - torque - penalty, bool(reason), truncated,
                info)

    def _refused(self, before: SimReport, tau: np.ndarray, exc: Exception):
        """The step whose period the physics refused: the episode ends as diverged, the state
        is the one at the start of the period (the simulator restored it)."""
        self._steps += 1
        reason = f"the physics refused the period: {exc}"
        self._ended = reason
        terms = reward(0.0, before.side_force_N, tau, self._f_ref, self.config, diverged=True)
        observe(before.theta, before.phi_dot, before.r, before.r_dot, self._goal,
                self.config.lookahead_m, out=self._obs)
        info = self._info(before, 0.0, terms.side_force_cost_m, terms.torque_cost_m,
                          terms.divergence_penalty_m, reason)
        return self._obs.copy(), terms.total, True, False, info

    def _hand_record(self, before: SimReport, rep: SimReport) -> None:
        """The loop's period record of the step (as :meth:`ControlLoop.period_record` fills
        it: state k, the torque held over [t_k, t_k+1), no controller output, the period's
        slip steps), to :attr:`on_period`."""
        k = self._steps - 1
        rec = PeriodRecord(self._record_layout, self._record_blank.copy())
        rec.fill(k * self._period_ns, (k * self._k) * self.config.dt_s, before, rep.tau_Nm,
                 None, slip_steps=int(rep.slip_steps_in_period))
        self.on_period(rec)

    def _take(self, action) -> np.ndarray:
        """The action as the clipped torque (into the env's buffer), or ValueError."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be {self._n - 1} numbers [N m], got "
                             f"{action!r}") from None
        if a.shape != self._tau.shape:
            raise ValueError(f"action must have shape {self._tau.shape}, got {a.shape}: "
                             f"{action!r}")
        if not clip_action(a, self.config.tau_max_Nm, self._tau):
            raise ValueError(f"action holds NaN or inf: {a.tolist()}")
        return self._tau

    def _info(self, rep: SimReport, progress: float, side: float, torque: float,
              penalty: float, reason: str) -> dict[str, Any]:
        ep = self._episode
        return {"contact_model": ep.contact_model, "mu": ep.mu, "heading_rad": ep.heading_rad,
                "t_s": rep.t_s, "progress_m": progress, "side_force_cost_m": side,
                "torque_cost_m": torque, "divergence_penalty_m": penalty,
                "slip_steps": rep.slip_steps_in_period, "sliding_steps":
                rep.sliding_steps_in_period, "slip_steps_total": rep.slip_steps_total,
                "sliding_steps_total": rep.sliding_steps_total, "divergence": reason}

    def render(self) -> None:
        """Nothing to render (``render_mode`` is always None)."""
        return None

    def close(self) -> None:
        self._sim = None
        super().close()
