"""The action, observation and reward layouts of the learning environment, in one place.

Every form of the environment (the Gymnasium env :mod:`snake_gym.env`, its batched vector
form, the gait search) computes what an agent sees and earns with the free functions of this
module, or with compiled copies of them that the tests hold equal to these.

Control period. One env step is one control period T_c (``control_period_s``, default 10 ms):
the action is held over it (zero-order hold, ``dt_s`` physics steps of RK4), exactly as the
simulator node holds a controller's torque.

Action (n-1,) [N m]: the joint torques tau_j, bounded |tau_j| <= ``tau_max_Nm``. An action
outside the box is clipped to it (the torque applied is the clipped one); a non-finite action
is refused with a ValueError naming it.

Observation (2(n-1) + 4,) float64, in this order (:func:`observation_names`):

    phi_1 .. phi_{n-1}             joint angles theta_{j+1} - theta_j [rad]
    phi_dot_1 .. phi_dot_{n-1}     joint rates [rad/s] (the actual ones in the coulomb mode)
    v_fwd, v_left                  head velocity R(theta_1)^T r_dot in the head link's frame [m/s]
    g_fwd, g_left                  goal point relative to the head, R(theta_1)^T (g - r) [m]

with R(a) the rotation by a, theta_1 the head link's angle and r the head (front tip of
link 1). The goal is a straight line through ``origin`` (the head at reset) with heading psi
(:class:`GoalLine`); the goal point g is the point of the line ``lookahead_m`` ahead of the
head's projection on it:

    u = (cos psi, sin psi),   s(r) = (r - origin) . u   (progress along the line [m])
    g = origin + (s(r) + L) u

Reward of the step from state k to k+1 [m] (:func:`reward`):

    R_k = [s(r_{k+1}) - s(r_k)]
          - T_c w_f  mean_i (f_i / f_ref)^2          side-force cost, f_ref = mu m g
          - T_c w_tau mean_j (tau_j / tau_max)^2     torque cost
          - P [the step ended the episode by divergence]

f_i the side forces at the end of the period (``SimReport.side_force_N``: eq. 16 of the paper
in the exact mode, the lateral ground force in the coulomb mode) and f_ref = mu m g the most
a wheel's friction can carry (the coulomb mode's limit; the same scale in the exact mode, so
that a gait learned there is told how close it comes to slipping). The weights w_f
(``w_side_force_mps``) and w_tau (``w_torque_mps``) are in m/s, so an episode's return reads
as metres of progress less the costs, each counted in metres.

Episodes end (``terminated``) on divergence (:func:`divergence`): a non-finite state, a head
speed above ``max_head_speed_mps`` or a joint angle beyond ``max_joint_angle_rad``; they are
cut (``truncated``) after ``episode_s``.

Per-episode randomization (:func:`draw_episode`), seeded: the contact model is drawn from
``contact_models`` and mu uniformly from ``mu_range``, then the goal heading uniformly from
``heading_range_rad``, in that order from one ``numpy.random.Generator``; a range of equal ends
draws nothing random (its value is used), so the defaults give the same episode for every seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from snake_model import SnakeParams

__all__ = [
    "CONTACT_MODELS",
    "EnvConfig",
    "EnvConfigError",
    "Episode",
    "GoalLine",
    "RewardTerms",
    "action_size",
    "divergence",
    "draw_episode",
    "friction_limit_N",
    "observation_names",
    "observation_size",
    "observe",
    "reward",
]

#: Contact models an episode may use (those of :class:`snake_sim.core.ContactConfig`).
CONTACT_MODELS = ("exact", "coulomb")


class EnvConfigError(ValueError):
    """A bad setting of the learning environment (the message names it)."""


def _range(name: str, value, low: float | None = None) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise EnvConfigError(f"{name} must be two numbers (low, high), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise EnvConfigError(f"{name} must be finite with low <= high, got {value!r}")
    if low is not None and lo <= low:
        raise EnvConfigError(f"{name} must be > {low:g}, got {value!r}")
    return lo, hi


def _positive(name: str, value) -> float:
    if isinstance(value, bool):
        raise EnvConfigError(f"{name} must be a number > 0, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EnvConfigError(f"{name} must be a number > 0, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise EnvConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the learning environment (validated; raises :class:`EnvConfigError`).

    Attributes:
        n_links: links n of the robot (action n-1, observation 2(n-1)+4).
        params: the robot; None = ``SnakeParams(n_links=n_links)``.
        control_period_s: T_c, one env step [s] (an integer multiple of ``dt_s``).
        dt_s: physics step of the RK4 integrator [s].
        episode_s: episode length before truncation [s].
        tau_max_Nm: action bound |tau_j| <= tau_max [N m].
        contact_models: the contact models drawn per episode (uniformly), from CONTACT_MODELS.
        mu_range: (low, high) of mu drawn per episode [-] (the coulomb mode's friction and
            f_ref = mu m g of the side-force cost in both modes).
        heading_range_rad: (low, high) of the goal line's heading psi drawn per episode [rad].
        lookahead_m: L, the goal point's distance ahead of the head's projection [m].
        w_side_force_mps: w_f of the side-force cost [m/s].
        w_torque_mps: w_tau of the torque cost [m/s].
        divergence_penalty_m: P, subtracted at a step that ends the episode by divergence [m].
        max_head_speed_mps: divergence above this head speed |r_dot| [m/s].
        max_joint_angle_rad: divergence beyond this |phi_j| [rad].
    """

    n_links: int = 10
    params: SnakeParams | None = None
    control_period_s: float = 0.01
    dt_s: float = 0.001
    episode_s: float = 10.0
    tau_max_Nm: float = 3.0
    contact_models: tuple[str, ...] = ("exact",)
    mu_range: tuple[float, float] = (2.0, 2.0)
    heading_range_rad: tuple[float, float] = (0.0, 0.0)
    lookahead_m: float = 0.5
    w_side_force_mps: float = 0.05
    w_torque_mps: float = 0.01
    divergence_penalty_m: float = 1.0
    max_head_speed_mps: float = 5.0
    max_joint_angle_rad: float = 0.5 * math.pi
    _robot: SnakeParams = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.n_links, bool) or not isinstance(self.n_links, int | np.integer) \
                or self.n_links < 3:
            # the robot model's own bound (SnakeParams.n_links >= 3)
            raise EnvConfigError(f"n_links must be an integer >= 3, got {self.n_links!r}")
        robot = SnakeParams(n_links=int(self.n_links)) if self.params is None else self.params
        if not isinstance(robot, SnakeParams):
            raise EnvConfigError(f"params must be a SnakeParams or None, got {robot!r}")
        if robot.n_links != self.n_links:
            raise EnvConfigError(f"params.n_links ({robot.n_links}) must equal n_links "
                                 f"({self.n_links})")
        object.__setattr__(self, "_robot", robot)
        for name in ("control_period_s", "dt_s", "episode_s", "tau_max_Nm", "lookahead_m",
                     "max_head_speed_mps", "max_joint_angle_rad"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        ratio = self.control_period_s / self.dt_s
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise EnvConfigError(
                f"control_period_s must be an integer multiple (>= 1) of dt_s, got "
                f"control_period_s={self.control_period_s!r}, dt_s={self.dt_s!r}")
        for name in ("w_side_force_mps", "w_torque_mps", "divergence_penalty_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0.0:
                raise EnvConfigError(f"{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        models = tuple(self.contact_models) if not isinstance(self.contact_models, str) \
            else (self.contact_models,)
        if not models or any(m not in CONTACT_MODELS for m in models):
            raise EnvConfigError(f"contact_models must be a non-empty list of "
                                 f"{list(CONTACT_MODELS)}, got {self.contact_models!r}")
        object.__setattr__(self, "contact_models", models)
        object.__setattr__(self, "mu_range", _range("mu_range", self.mu_range, low=0.0))
        object.__setattr__(self, "heading_range_rad",
                           _range("heading_range_rad", self.heading_range_rad))

    @property
    def robot(self) -> SnakeParams:
        """The robot's parameters (``params``, or the default robot of ``n_links``)."""
        return self._robot

    @property
    def steps_per_period(self) -> int:
        """Physics steps per env step, control_period_s / dt_s."""
        return round(self.control_period_s / self.dt_s)

    @property
    def max_episode_steps(self) -> int:
        """Env steps before truncation, round(episode_s / control_period_s)."""
        return max(1, round(self.episode_s / self.control_period_s))

    def replace(self, **changes) -> EnvConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


def action_size(n_links: int) -> int:
    """Length of an action: the n-1 joint torques."""
    return n_links - 1


def observation_size(n_links: int) -> int:
    """Length of an observation, 2(n-1) + 4."""
    return 2 * (n_links - 1) + 4


def observation_names(n_links: int) -> list[str]:
    """The observation's entries by name, in order, with their units."""
    joints = range(1, n_links)
    return ([f"phi_{j}_rad" for j in joints] + [f"phi_dot_{j}_radps" for j in joints]
            + ["v_head_fwd_mps", "v_head_left_mps", "goal_fwd_m", "goal_left_m"])


@dataclass(frozen=True)
class GoalLine:
    """The goal: the straight line through ``origin_xy_m`` with heading ``heading_rad``."""

    origin_xy_m: tuple[float, float]
    heading_rad: float

    @property
    def direction(self) -> tuple[float, float]:
        """u = (cos psi, sin psi)."""
        return math.cos(self.heading_rad), math.sin(self.heading_rad)

    def progress_m(self, r: np.ndarray) -> float:
        """s(r) = (r - origin) . u [m]."""
        ux, uy = self.direction
        return (float(r[0]) - self.origin_xy_m[0]) * ux + (float(r[1]) - self.origin_xy_m[1]) * uy

    def point_ahead(self, r: np.ndarray, lookahead_m: float) -> tuple[float, float]:
        """g = origin + (s(r) + L) u [m]."""
        ux, uy = self.direction
        s = self.progress_m(r) + lookahead_m
        return self.origin_xy_m[0] + s * ux, self.origin_xy_m[1] + s * uy


class Episode(NamedTuple):
    """What :func:`draw_episode` drew for one episode."""

    contact_model: str
    mu: float
    heading_rad: float


def draw_episode(config: EnvConfig, rng: np.random.Generator) -> Episode:
    """The contact model, mu and goal heading of one episode, drawn from ``rng`` in that order
    (a choice among one model, or a range of equal ends, draws nothing)."""
    models = config.contact_models
    model = models[int(rng.integers(len(models)))] if len(models) > 1 else models[0]
    lo, hi = config.mu_range
    mu = float(rng.uniform(lo, hi)) if hi > lo else lo
    lo, hi = config.heading_range_rad
    heading = float(rng.uniform(lo, hi)) if hi > lo else lo
    return Episode(model, mu, heading)


def friction_limit_N(params: SnakeParams, mu: float, g_mps2: float = 9.81) -> float:
    """f_ref = mu m g: the most side force a wheel's friction carries [N]."""
    return mu * params.m * g_mps2


def observe(theta: np.ndarray, phi_dot: np.ndarray, r: np.ndarray, r_dot: np.ndarray,
            goal: GoalLine, lookahead_m: float, out: np.ndarray | None = None) -> np.ndarray:
    """The observation (module docstring) of one state, written into ``out`` if given."""
    n = theta.shape[0]
    obs = np.empty(observation_size(n)) if out is None else out
    obs[:n - 1] = np.diff(theta)
    obs[n - 1:2 * (n - 1)] = phi_dot
    c, s = math.cos(theta[0]), math.sin(theta[0])
    vx, vy = float(r_dot[0]), float(r_dot[1])
    gx, gy = goal.point_ahead(r, lookahead_m)
    dx, dy = gx - float(r[0]), gy - float(r[1])
    k = 2 * (n - 1)
    obs[k] = c * vx + s * vy
    obs[k + 1] = -s * vx + c * vy
    obs[k + 2] = c * dx + s * dy
    obs[k + 3] = -s * dx + c * dy
    return obs


class RewardTerms(NamedTuple):
    """One step's reward and its terms [m] (:func:`reward`)."""

    total: float
    progress_m: float
    side_force_cost_m: float
    torque_cost_m: float
    divergence_penalty_m: float


def reward(progress_m: float, side_force_N: np.ndarray, tau_Nm: np.ndarray, f_ref_N: float,
           config: EnvConfig, diverged: bool = False) -> RewardTerms:
    """R_k of the module docstring: ``progress_m`` = s(r_{k+1}) - s(r_k), the side forces at
    the end of the period, the torque applied over it."""
    period = config.control_period_s
    side = period * config.w_side_force_mps * float(np.mean((side_force_N / f_ref_N) ** 2))
    torque = period * config.w_torque_mps * float(np.mean((tau_Nm / config.tau_max_Nm) ** 2))
    penalty = config.divergence_penalty_m if diverged else 0.0
    return RewardTerms(progress_m - side - torque - penalty, progress_m, side, torque, penalty)


def divergence(theta: np.ndarray, r: np.ndarray, r_dot: np.ndarray, config: EnvConfig) -> str:
    """Why the state ends the episode ("" when it does not): a non-finite state, a head speed
    above ``max_head_speed_mps``, a joint angle beyond ``max_joint_angle_rad``."""
    if not (np.isfinite(theta).all() and np.isfinite(r).all() and np.isfinite(r_dot).all()):
        return "non-finite state"
    speed = math.hypot(float(r_dot[0]), float(r_dot[1]))
    if speed > config.max_head_speed_mps:
        return f"head speed {speed:.3g} m/s > max_head_speed_mps {config.max_head_speed_mps:g}"
    phi_max = float(np.max(np.abs(np.diff(theta)))) if theta.shape[0] > 1 else 0.0
    if phi_max > config.max_joint_angle_rad:
        return (f"joint angle {phi_max:.6g} rad beyond max_joint_angle_rad "
                f"{config.max_joint_angle_rad:g}")
    return ""
