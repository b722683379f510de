"""Pure simulator core of the wheeled snake (no ROS).

The simulator integrates the constrained dynamics of :mod:`snake_model` in the
state layout of :mod:`snake_model.state`,

    x = [theta (n), r (2), r_dot (2)],   theta_dot = F(theta) r_dot,
    r_ddot = M~^-1 (F^T E tau - (C~ + D~) r_dot)                     (eq. 5),

so the no-sideslip constraint holds exactly at every step (the link rates are
never integrated on their own). Time stepping is classic fixed-step RK4 with
physics step ``dt_s`` (default 1 ms); the joint torques are held constant over
each control period of ``control_period_s`` (default 10 ms, an integer multiple
of ``dt_s``: zero-order hold). One call of the compiled kernel
:func:`snake_sim.integrator.rk4_hold` advances a whole control period, so Python
overhead is paid once per period.

At every physics step the side forces f (n,) [N] (eq. 16, physical sign) are
evaluated at the end state with the held torque; a step *slips* when some
|f_i| > f_max, i.e. the no-slip assumption of the model is violated there. The
simulator never hides this: it counts the slipping steps per period and in
total, and reports the flag at every period end.

Energy bookkeeping: the joint work W = int tau . phi_dot dt and the friction
loss Q = int P_diss dt are integrated with the same RK4 stages as the state
(augmented state, see :mod:`snake_sim.integrator`), so a test can check
T(t) - T(0) = W(t) - Q(t).

Public API::

    SimConfigError, InitialCondition, SimConfig, load_sim_config,
    sim_config_from_mapping, SimReport, Simulator, rk4_hold, advance_state
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snake_model import SnakeParams, StateError, serpenoid_angles
from snake_model import schema as sc

from .contact import N_STATS, coulomb_hold
from .integrator import AUG, rk4_hold

__all__ = [
    "CONTACT_MODELS",
    "ContactConfig",
    "DEFAULT_HEAD_SPEED_MPS",
    "DEFAULT_SERPENOID_A_RAD",
    "DEFAULT_SERPENOID_OMEGA_T_RAD",
    "DEFAULT_SERPENOID_T",
    "InitialCondition",
    "SimConfig",
    "SimConfigError",
    "SimReport",
    "Simulator",
    "advance_state",
    "load_sim_config",
    "rk4_hold",
    "sim_config_from_mapping",
]

#: Default initial head speed along +x [m/s]. The manipulability weight
#: w_m = 0.3 |r_dot| / v of the controller vanishes at rest, so the default
#: start is slowly moving. Any r_dot is consistent with no sideslip.
DEFAULT_HEAD_SPEED_MPS = 0.05
#: Default initial posture: serpenoid (eq. 21) with these amplitude, waves, phase.
DEFAULT_SERPENOID_A_RAD = 0.3
DEFAULT_SERPENOID_T = 1.0
DEFAULT_SERPENOID_OMEGA_T_RAD = 0.0

#: Relative tolerance of "control_period_s is an integer multiple of dt_s".
_MULTIPLE_RTOL = 1e-9


class SimConfigError(ValueError):
    """A simulator setting breaks its rule; the message names the field and the value."""


# --------------------------------------------------------------------------- checks


def _number(name: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SimConfigError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise SimConfigError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise SimConfigError(f"{name} must be > 0, got {value!r}")
    return v


# ------------------------------------------------------------- initial condition


@sc.config(key="sim.initial", error=SimConfigError, title="sim config")
@dataclass(frozen=True)
class InitialCondition:
    """Initial state of the simulation (at t = 0).

    Posture, in order of precedence:

    * ``theta_rad`` (n,) absolute link angles [rad], used as given (then
      ``heading_rad`` must stay 0.0: the angles fix the heading);
    * else ``phi_rad`` (n-1,) joint angles [rad];
    * else (``None``, the default) the serpenoid joint angles of eq. (21),
      phi_i = a sin(omega t + 2 pi T (i-1)/n) with a = ``serpenoid_a_rad``
      (0.3 rad), T = ``serpenoid_T`` (1.0) and omega t = ``serpenoid_omega_t_rad``
      (0.0). The straight posture is singular (sigma2 = 0); this one is not.

    From joint angles, theta_1 = c, theta_{j+1} = theta_j + phi_j with c chosen so
    that the MEAN link angle equals ``heading_rad`` [rad] (the body as a whole
    points along the heading; the head link's own angle theta_1 generally
    differs), as :func:`snake_model.serpenoid_theta` does.

    ``head_xy_m`` (2,) is r, the front tip of link 1 [m] (default the origin);
    ``head_velocity_mps`` (2,) is r_dot [m/s] in the world frame (default
    0.05 m/s along +x). Every r_dot is consistent with the no-sideslip
    constraint, because the link rates are theta_dot = F(theta) r_dot.

    The lengths of ``phi_rad``/``theta_rad`` are checked against n_links by
    :meth:`theta` (and so by :class:`Simulator`). Raises :class:`SimConfigError`.
    """

    phi_rad: tuple[float, ...] | None = sc.field(
        None, kind="floats", unit="rad", nullable=True, ros_none=(0.0,),
        none_means="the serpenoid posture of eq. (21) (a = 0.3 rad, T = 1)",
        description="joint angles phi_1..phi_{n-1} (n_links - 1 entries)")
    heading_rad: float = sc.field(0.0, unit="rad", low=-10.0, high=10.0,
                                  description="mean link angle (0.0 = body along +x)")
    head_xy_m: tuple[float, float] = sc.field((0.0, 0.0), kind="floats", length=2, unit="m",
                                              description="head r = front tip of link 1 (x, y)")
    head_velocity_mps: tuple[float, float] = sc.field(
        (DEFAULT_HEAD_SPEED_MPS, 0.0), kind="floats", length=2, unit="m/s",
        description="head velocity r_dot (x, y), world frame; small but not zero: "
                    "w_m = c |r_dot| / v vanishes at rest")
    theta_rad: tuple[float, ...] | None = sc.field(
        None, kind="floats", unit="rad", nullable=True, ros=False,
        none_means="use phi_rad", description="absolute link angles (n_links entries)")
    serpenoid_a_rad: float = sc.field(DEFAULT_SERPENOID_A_RAD, unit="rad", ros=False,
                                      description="joint amplitude a of the default posture")
    serpenoid_T: float = sc.field(DEFAULT_SERPENOID_T, unit="-", ros=False,
                                  description="body waves T of the default posture")
    serpenoid_omega_t_rad: float = sc.field(DEFAULT_SERPENOID_OMEGA_T_RAD, unit="rad",
                                            ros=False,
                                            description="phase omega t of the default posture")

    def __post_init__(self) -> None:
        sc.check_fields(self)
        if self.theta_rad is not None and self.phi_rad is not None:
            raise SimConfigError(
                "initial.phi_rad and initial.theta_rad are both set; give one of them "
                f"(phi_rad={self.phi_rad!r}, theta_rad={self.theta_rad!r})"
            )
        if self.theta_rad is not None and self.heading_rad != 0.0:
            raise SimConfigError(
                "initial.heading_rad must be 0.0 when initial.theta_rad is given (the link "
                f"angles fix the heading), got {self.heading_rad!r}"
            )

    @classmethod
    def default(cls, n_links: int, **changes: Any) -> InitialCondition:
        """The default start for ``n_links`` links with the joint angles written out.

        Same state as ``InitialCondition()``; ``changes`` override fields.
        """
        base = cls(**changes) if changes else cls()
        if base.phi_rad is None and base.theta_rad is None:
            base = dataclasses.replace(base, phi_rad=tuple(base.joint_angles(n_links)))
        return base

    def joint_angles(self, n_links: int) -> np.ndarray:
        """phi (n_links - 1,) [rad] of this initial posture."""
        return np.diff(self.theta(n_links))

    def theta(self, n_links: int) -> np.ndarray:
        """Absolute link angles theta (n_links,) [rad] at t = 0."""
        if self.theta_rad is not None:
            if len(self.theta_rad) != n_links:
                raise SimConfigError(
                    f"initial.theta_rad must have n_links = {n_links} entries, "
                    f"got {len(self.theta_rad)}: {self.theta_rad!r}"
                )
            return np.array(self.theta_rad, dtype=np.float64)
        if self.phi_rad is not None:
            if len(self.phi_rad) != n_links - 1:
                raise SimConfigError(
                    f"initial.phi_rad must have n_links - 1 = {n_links - 1} entries, "
                    f"got {len(self.phi_rad)}: {self.phi_rad!r}"
                )
            phi = np.array(self.phi_rad, dtype=np.float64)
        else:
            phi = serpenoid_angles(
                n_links, self.serpenoid_a_rad, self.serpenoid_T, self.serpenoid_omega_t_rad
            )
        theta = np.concatenate(([0.0], np.cumsum(phi)))
        return theta - theta.mean() + self.heading_rad

    def state(self, n_links: int) -> np.ndarray:
        """x0 = [theta (n), r (2), r_dot (2)] (n + 4,) at t = 0."""
        return np.concatenate(
            (self.theta(n_links), self.head_xy_m, self.head_velocity_mps)
        ).astype(np.float64)


# -------------------------------------------------------------------- contact

#: Contact models of the wheels: ``exact`` keeps no sideslip at any force (the paper's model),
#: ``coulomb`` lets a wheel slide when the side force it needs exceeds mu m g.
CONTACT_MODELS = ("exact", "coulomb")


@sc.config(key="sim.contact", error=SimConfigError, title="sim config")
@dataclass(frozen=True)
class ContactConfig:
    """How the wheels hold the ground (``docs/model.md``, "Wheels that can slip").

    ``model: exact`` (the default): no wheel ever slips sideways, at any force; the steps where
    some |f_i| > f_max are only counted. ``model: coulomb``: each wheel carries its link's
    weight N = m g and

    * sticks (nu_i . p_dot_i = 0) while the side force it needs obeys |f_i| <= mu m g,
    * else slides sideways against the kinetic friction -mu_k m g sign(u_i) (u_i its lateral
      velocity) plus the viscous -D_xy p_dot_i,
    * and sticks again when u_i reaches zero with the force it then needs within mu m g.

    ``mu_kinetic`` None means mu_kinetic = mu; it must not exceed mu.
    """

    model: str = sc.field("exact", choices=CONTACT_MODELS,
                          description="exact: no sideslip at any force; coulomb: wheels slide "
                                      "when |f_i| > mu m g")
    mu: float = sc.field(2.0, unit="-", low=0.0, low_open=True,
                         description="coulomb: static lateral friction coefficient")
    mu_kinetic: float | None = sc.field(None, unit="-", kind="float", low=0.0, low_open=True,
                                        nullable=True, ros_none=0.0, none_means="mu",
                                        description="coulomb: kinetic lateral friction "
                                                    "coefficient (<= mu)")
    g_mps2: float = sc.field(9.81, unit="m/s^2", low=0.0, low_open=True,
                             description="coulomb: gravity; the normal load of a wheel is m g")

    def __post_init__(self) -> None:
        sc.check_fields(self)
        if self.mu_kinetic is not None and self.mu_kinetic > self.mu:
            raise SimConfigError(
                f"contact.mu_kinetic must be <= contact.mu, got mu_kinetic={self.mu_kinetic!r}, "
                f"mu={self.mu!r}"
            )

    @property
    def mu_k(self) -> float:
        """The kinetic coefficient in force (mu when mu_kinetic is None)."""
        return self.mu if self.mu_kinetic is None else float(self.mu_kinetic)


# -------------------------------------------------------------------- config


@sc.config(key="sim", error=SimConfigError, title="sim config")
@dataclass(frozen=True)
class SimConfig:
    """Simulator settings (validated; raises :class:`SimConfigError`).

    Attributes:
        dt_s: physics step of the RK4 integrator [s], > 0 (default 1 ms).
        control_period_s: period of the torque zero-order hold and of the
            reports [s] (default 10 ms = 100 Hz); an integer multiple
            (>= 1) of ``dt_s`` within a relative 1e-9.
        initial: the state at t = 0 (:class:`InitialCondition`).
        contact: the wheel contact model (:class:`ContactConfig`; default exact).
    """

    dt_s: float = sc.field(1e-3, unit="s", low=0.0, low_open=True, high=1.0,
                           description="physics step of the fixed-step RK4 integrator")
    control_period_s: float = sc.field(
        0.01, unit="s", low=0.0, low_open=True, high=10.0,
        description="torque zero-order hold and report period; an integer multiple of dt_s")
    initial: InitialCondition = sc.section(InitialCondition, description="state at t = 0")
    contact: ContactConfig = sc.section(ContactConfig, description="wheel contact model")

    def __post_init__(self) -> None:
        sc.check_fields(self)
        dt, period = self.dt_s, self.control_period_s
        ratio = period / dt
        k = round(ratio)
        if k < 1 or abs(ratio - k) > _MULTIPLE_RTOL * ratio:
            raise SimConfigError(
                f"control_period_s must be an integer multiple (>= 1) of dt_s, got "
                f"control_period_s={self.control_period_s!r}, dt_s={self.dt_s!r} "
                f"(ratio {ratio!r})"
            )

    @property
    def steps_per_period(self) -> int:
        """Physics steps per control period, control_period_s / dt_s."""
        return round(self.control_period_s / self.dt_s)


def sim_config_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> SimConfig:
    """Build a :class:`SimConfig` from a mapping like the ``sim:`` section of sim.yaml.

    Missing keys take their defaults; unknown keys raise :class:`SimConfigError`.
    """
    return sc.from_mapping(SimConfig, data, source=source)


def load_sim_config(path: str | Path, *, section: str = "sim") -> SimConfig:
    """Load a :class:`SimConfig` from the ``section`` key (default ``sim``) of a YAML file.

    Raises:
        SimConfigError: unreadable file, no such section, unknown key or bad value.
    """
    return sc.load_section(SimConfig, path, section)


# -------------------------------------------------------------------- report


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)  # copy
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class SimReport:
    """What the simulator reports at the end of a control period.

    The arrays are read-only views of private copies (never of the simulator's
    live state), so a report stays valid after later steps.

    Attributes:
        t_s: simulation time at the end of the period [s] (step count x dt_s).
        period_index: control periods completed since reset (0 at reset).
        theta: (n,) absolute link angles [rad] (continuous, not wrapped).
        phi: (n-1,) joint angles theta_{j+1} - theta_j [rad].
        phi_dot: (n-1,) joint rates [rad/s] from theta_dot = F(theta) r_dot.
        r: (2,) head position (front tip of link 1) [m].
        r_dot: (2,) head velocity [m/s].
        r_ddot: (2,) head acceleration [m/s^2] at t_s with ``tau_Nm`` (eq. 5).
        yaw_rad: theta_1, the head link angle [rad] (continuous, not wrapped).
        yaw_rate_radps: theta_1_dot [rad/s].
        tau_Nm: (n-1,) joint torques held during the period that ENDED at t_s
            (zeros in the reset report).
        side_force_N: (n,) side forces f [N] (eq. 16, physical sign) at t_s with
            ``tau_Nm``, so f is consistent with the torque in the same report.
        slip: any |f_i| > f_max at t_s (the no-slip model is violated there).
        slip_steps_in_period: physics steps of this period whose end state slips.
        slip_steps_total: slipping physics steps since reset.
        max_abs_side_force_N: largest |f_i| over the physics steps of the period
            [N] (at t_s for the reset report).
        joint_work_J: joint work W = int tau . phi_dot dt since reset [J].
        dissipated_J: friction loss Q = int P_diss dt since reset [J].
        kinetic_energy_J: kinetic energy T at t_s [J]; T - T(0) = W - Q (exact mode) and
            W - Q - friction_loss_J (coulomb mode, to the integrator's O(dt) error).
        x: (n+4,) state [theta, r, r_dot] at t_s (snake_model.state layout).
        contact_model: ``exact`` or ``coulomb`` (:class:`ContactConfig`).
        sliding: (n,) bool, wheel i slides sideways at t_s (all False in the exact mode).
        lateral_velocity_mps: (n,) lateral wheel velocities nu_i . p_dot_i at t_s [m/s]
            (zeros in the exact mode and for sticking wheels). In the coulomb mode,
            ``phi_dot`` and ``yaw_rate_radps`` are the actual link rates (not F r_dot) and
            ``side_force_N`` is the lateral ground force: the exact-model f while every wheel
            sticks, the impulse / dt of the last physics step otherwise; ``r_ddot`` is then
            the mean head acceleration of the last physics step.
        sliding_steps_in_period: physics steps of the period that end with a wheel sliding.
        sliding_steps_total: such steps since reset.
        friction_loss_J: energy lost to Coulomb friction of sliding wheels since reset [J]
            (``dissipated_J`` holds the viscous loss).
    """

    t_s: float
    period_index: int
    theta: np.ndarray
    phi: np.ndarray
    phi_dot: np.ndarray
    r: np.ndarray
    r_dot: np.ndarray
    r_ddot: np.ndarray
    yaw_rad: float
    yaw_rate_radps: float
    tau_Nm: np.ndarray
    side_force_N: np.ndarray
    slip: bool
    slip_steps_in_period: int
    slip_steps_total: int
    max_abs_side_force_N: float
    joint_work_J: float
    dissipated_J: float
    kinetic_energy_J: float
    x: np.ndarray
    contact_model: str = "exact"
    sliding: np.ndarray | None = None
    lateral_velocity_mps: np.ndarray | None = None
    sliding_steps_in_period: int = 0
    sliding_steps_total: int = 0
    friction_loss_J: float = 0.0

    @property
    def effort_Nm(self) -> np.ndarray:
        """(n-1,) the torque held over the period that ended at this state [N m] (what
        ``joint_states.effort`` carries; the name a period record gives it)."""
        return self.tau_Nm


# ----------------------------------------------------------------- simulator


def _params_args(p: SnakeParams) -> tuple[float, ...]:
    return (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi)


class Simulator:
    """Fixed-step RK4 simulation of the wheeled snake with zero-order-hold torques.

    ``Simulator(params, config)`` builds the initial state from
    ``config.initial`` (raises :class:`SimConfigError` when it does not fit
    ``params.n_links``) and resets. Deterministic: the same params, config and
    torque sequence give bit-identical reports.
    """

    def __init__(self, params: SnakeParams, config: SimConfig | None = None) -> None:
        if not isinstance(params, SnakeParams):
            raise TypeError(f"params must be a SnakeParams, got {type(params).__name__}")
        if config is None:
            config = SimConfig()
        if not isinstance(config, SimConfig):
            raise TypeError(f"config must be a SimConfig, got {type(config).__name__}")
        self._params = params
        self._config = config
        self._n = params.n_links
        self._k = config.steps_per_period
        self._x0 = config.initial.state(self._n)
        self._args = _params_args(params)
        self._z = np.zeros(self._n + 4 + AUG)
        self._f = np.zeros(self._n)
        self._zd = np.zeros(self._n + 4 + AUG)
        self._steps = 0
        self._periods = 0
        self._slip_total = 0
        self._coulomb = config.contact.model == "coulomb"
        n = self._n
        self._no_slide = np.zeros(n, dtype=bool)
        self._no_slide.flags.writeable = False
        self._zero_u = _frozen(np.zeros(n))
        if self._coulomb:
            c = config.contact
            self._contact_args = (params.f_max, c.mu, c.mu_k, c.g_mps2)
            self._thd = np.zeros(n)
            self._sliding = np.zeros(n, dtype=np.bool_)
            self._lam = np.zeros(n)
            self._u = np.zeros(n)
            self._stats = np.zeros(N_STATS)
        self._sliding_total = 0
        self._friction_loss = 0.0
        self._report: SimReport
        self.reset()

    # ---------------------------------------------------------------- access
    @property
    def params(self) -> SnakeParams:
        return self._params

    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def n_links(self) -> int:
        return self._n

    @property
    def steps_per_period(self) -> int:
        """Physics steps per control period."""
        return self._k

    @property
    def t_s(self) -> float:
        """Simulation time [s] = physics steps done x dt_s (no accumulated rounding)."""
        return self._steps * self._config.dt_s

    @property
    def x(self) -> np.ndarray:
        """Copy of the state [theta (n), r (2), r_dot (2)]."""
        return self._z[: self._n + 4].copy()

    @property
    def theta(self) -> np.ndarray:
        return self._z[: self._n].copy()

    @property
    def r(self) -> np.ndarray:
        return self._z[self._n : self._n + 2].copy()

    @property
    def r_dot(self) -> np.ndarray:
        return self._z[self._n + 2 : self._n + 4].copy()

    @property
    def last_report(self) -> SimReport:
        """The report of the last reset() or step()."""
        return self._report

    # ------------------------------------------------------------- stepping
    def reset(self) -> SimReport:
        """Return to the initial state at t = 0, zero the counters; report it (zero torque)."""
        self._z[: self._n + 4] = self._x0
        self._z[self._n + 4 :] = 0.0
        self._steps = 0
        self._periods = 0
        self._slip_total = 0
        self._sliding_total = 0
        self._friction_loss = 0.0
        tau = np.zeros(self._n - 1)
        if self._coulomb:
            self._sliding[:] = False
            self._lam[:] = 0.0
            _, max_f, T = self._coulomb_hold(tau, 0)
            tau.flags.writeable = False
            self._report = self._make_report(tau, 0, float(max_f), float(T))
            return self._report
        _, max_f, T = rk4_hold(
            self._z, tau, 0, self._config.dt_s, *self._args, self._params.f_max, self._f,
            self._zd,
        )
        tau.flags.writeable = False
        self._report = self._make_report(tau, 0, float(max_f), float(T))
        return self._report

    def step(self, tau_Nm) -> SimReport:
        """Advance exactly one control period with ``tau_Nm`` (n-1,) [N m] held.

        Raises :class:`snake_model.StateError` when tau_Nm has the wrong shape or
        holds NaN/inf (nothing is advanced), or when the state becomes non-finite
        during the period (the state is restored to the start of the period).
        """
        try:
            tau = np.array(tau_Nm, dtype=np.float64)  # private copy: the caller may reuse it
        except (TypeError, ValueError) as exc:
            raise StateError(f"tau_Nm must be an array of numbers, got {tau_Nm!r}") from exc
        if tau.shape != (self._n - 1,):
            raise StateError(f"tau_Nm must have shape ({self._n - 1},), got {tau.shape}")
        if not np.isfinite(tau).all():
            raise StateError(f"tau_Nm holds NaN or inf: {tau}")
        z_start = self._z.copy()
        if self._coulomb:
            saved = (self._thd.copy(), self._sliding.copy(), self._lam.copy(),
                     self._f.copy(), self._u.copy(), self._sliding_total, self._friction_loss)
            slip_steps, max_f, T = self._coulomb_hold(tau, self._k)
        else:
            slip_steps, max_f, T = rk4_hold(
                self._z, tau, self._k, self._config.dt_s, *self._args, self._params.f_max,
                self._f, self._zd,
            )
        if not np.isfinite(self._z).all():
            t0 = self.t_s
            self._z[:] = z_start
            if self._coulomb:
                self._thd[:], self._sliding[:], self._lam[:], self._f[:], self._u[:] = saved[:5]
                self._sliding_total, self._friction_loss = saved[5:]
            raise StateError(
                f"state became non-finite in the control period starting at t = {t0!r} s "
                f"with tau_Nm = {tau}; state restored to the start of the period"
            )
        self._steps += self._k
        self._periods += 1
        self._slip_total += int(slip_steps)
        tau.flags.writeable = False  # the report keeps this private copy
        self._report = self._make_report(tau, int(slip_steps), float(max_f), float(T))
        return self._report

    def run(
        self, controller: Callable[[SimReport], np.ndarray], duration_s: float
    ) -> list[SimReport]:
        """Closed loop: ``tau = controller(last_report)``, ``step(tau)``, repeated.

        Runs floor(duration_s / control_period_s) periods (within a relative 1e-9)
        from the current state (it does not reset) and returns their reports,
        oldest first (the starting report is :attr:`last_report` before the call).
        """
        d = _number("duration_s", duration_s)
        if d < 0.0:
            raise SimConfigError(f"duration_s must be >= 0, got {duration_s!r}")
        n_periods = math.floor(d / self._config.control_period_s * (1.0 + _MULTIPLE_RTOL))
        reports = []
        for _ in range(n_periods):
            reports.append(self.step(controller(self._report)))
        return reports

    # --------------------------------------------------------------- helpers
    def _coulomb_hold(self, tau: np.ndarray, n_steps: int) -> tuple[int, float, float]:
        """Advance the coulomb mode (:func:`snake_sim.contact.coulomb_hold`)."""
        f_max, mu, mu_k, g = self._contact_args
        st = self._stats
        coulomb_hold(
            self._z, self._thd, tau, n_steps, self._config.dt_s, *self._args, f_max, mu, mu_k,
            g, False, self._sliding, self._lam, self._f, self._u, self._zd, st,
        )
        self._slide_in_period = int(st[3])
        self._sliding_total += int(st[3])
        self._friction_loss += float(st[4])
        return int(st[0]), float(st[1]), float(st[2])

    def _make_report(self, tau: np.ndarray, slip_steps: int, max_f: float, T: float) -> SimReport:
        """Report of the current state; ``tau`` is a private read-only copy."""
        n = self._n
        # One private read-only copy per source; the report's arrays are views of it
        # (read-only too), which keeps the per-period Python cost low.
        z = _frozen(self._z)
        zd = self._zd
        thd = zd[:n]
        f = _frozen(self._f)
        x = z[: n + 4]
        theta = z[:n]
        rates = _frozen(np.concatenate((thd[1:] - thd[:-1], zd[n + 2 : n + 4])))
        return SimReport(
            t_s=self.t_s,
            period_index=self._periods,
            theta=theta,
            phi=_frozen(theta[1:] - theta[:-1]),
            phi_dot=rates[: n - 1],
            r=z[n : n + 2],
            r_dot=z[n + 2 : n + 4],
            r_ddot=rates[n - 1 :],
            yaw_rad=float(z[0]),
            yaw_rate_radps=float(thd[0]),
            tau_Nm=tau,
            side_force_N=f,
            slip=bool(np.abs(f).max() > self._params.f_max),
            slip_steps_in_period=slip_steps,
            slip_steps_total=self._slip_total,
            max_abs_side_force_N=max_f,
            joint_work_J=float(z[n + 4]),
            dissipated_J=float(z[n + 5]),
            kinetic_energy_J=T,
            x=x,
            **self._contact_fields(),
        )

    def _contact_fields(self) -> dict:
        if not self._coulomb:
            return {"sliding": self._no_slide, "lateral_velocity_mps": self._zero_u}
        sliding = np.array(self._sliding, dtype=bool)
        sliding.flags.writeable = False
        return {
            "contact_model": "coulomb",
            "sliding": sliding,
            "lateral_velocity_mps": _frozen(self._u),
            "sliding_steps_in_period": self._slide_in_period,
            "sliding_steps_total": self._sliding_total,
            "friction_loss_J": self._friction_loss,
        }


def advance_state(params: SnakeParams, x, tau_Nm, n_steps: int, dt_s: float) -> np.ndarray:
    """x after ``n_steps`` RK4 steps of ``dt_s`` [s] with ``tau_Nm`` held (validated wrapper).

    Same arithmetic as :class:`Simulator` (via :func:`rk4_hold`); returns a new
    (n+4,) state. Raises :class:`snake_model.StateError` / :class:`SimConfigError`.
    """
    n = params.n_links
    x = np.array(x, dtype=np.float64)
    tau = np.array(tau_Nm, dtype=np.float64)
    if x.shape != (n + 4,) or not np.isfinite(x).all():
        raise StateError(f"x must be a finite vector of shape ({n + 4},), got {x!r}")
    if tau.shape != (n - 1,) or not np.isfinite(tau).all():
        raise StateError(f"tau_Nm must be a finite vector of shape ({n - 1},), got {tau!r}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
        raise SimConfigError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    dt = _number("dt_s", dt_s, positive=True)
    z = np.concatenate((x, np.zeros(AUG)))
    rk4_hold(z, tau, int(n_steps), dt, *_params_args(params), params.f_max, np.empty(n),
             np.empty(n + 4 + AUG))
    return z[: n + 4].copy()
