"""The control loop of the suite: one sim clock, the stepping policy, command acceptance (no rclpy).

A :class:`ControlLoop` owns a :class:`snake_sim.core.Simulator` and everything that decides
*when* it steps and *with what torque*; the transports (the simulator node's topics, the
real-time edge, an offline experiment) sit around it and only move data in and out:

* **One sim clock.** Period k of the loop's life has the stamp ``k * period_ns`` [ns] (an
  integer, so stamps compare exactly) and the controller time ``t_s = k K dt_s`` [s] (K physics
  steps per period; the same float as the simulator core's own time until the first reset). A
  reset puts the robot back to its initial condition but sim time goes on: the reset state is
  stamped one period after the state it replaces, so clocks never jump back.
* **Stepping.** ``lockstep``: a period is stepped only when the command answering the current
  state (stamped with its stamp) has arrived, or after ``lockstep_timeout_s`` of wall time with
  zero torque (counted). ``free_running``: periods are due at ``anchor + k P / rtf`` of wall time
  (P = control period, rtf = ``real_time_factor``); :meth:`service` steps those due by ``now``,
  catching up at most ``max_lag_s`` and dropping (and counting) any further lag.
* **Two command sources.** An *in-process controller* (any object with
  ``compute(t_s, theta, r, r_dot) -> ControlOutput``, e.g. from ``snake_controller.factory``)
  is called inside the period; otherwise commands come from the *inbox*
  (:meth:`submit`, the ``joint_commands`` topic of an external controller) with the rules of the
  simulator node: malformed commands are rejected and counted and zero torque is applied in
  their place, stamps after the current state are rejected (``future``), older stamps are
  stale; in free running the newest command is held until it is older than
  ``command_timeout_s`` of sim time, then zero torque is applied (``timeouts``).
* **Bad values never reach the physics.** A non-finite torque from either source becomes zero
  torque (counted); a period whose integration turns non-finite is repeated with zero torque
  (``unstable``) and, if even that diverges, the robot is reset (``diverged``), sim time going on.
  ``strict=True`` (the offline experiment) raises instead.

The wall clock is injected (``clock``, seconds, monotonic), so the policy is tested without DDS
and without waiting. Hooks receive the loop's own data: ``on_state(loop)`` after every new state
(also after a reset), ``on_command(stamp_ns, tau_Nm, output)`` before the period that applies a
command (``output`` is the in-process controller's ControlOutput or None), and
``on_period(record)`` after every stepped period with its :class:`snake_sim.period.PeriodRecord`
(state k, the torque held over [t_k, t_k+1), the controller's output, the period's slip steps,
the timing a paced host marked with :meth:`ControlLoop.mark_tick`): the one shape in which
every host consumes what the loop produces. A record is a new object per period: keep it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from snake_model import StateError

from .core import SimConfigError, SimReport, Simulator
from .period import PeriodLayout, PeriodRecord, layout_for
from .timing import tick_lateness_s

__all__ = [
    "FREE_RUNNING",
    "LOCKSTEP",
    "LOOP_MODES",
    "ControlLoop",
    "InProcessController",
    "LOOP_COUNTERS",
    "LoopSettings",
]

LOCKSTEP = "lockstep"
FREE_RUNNING = "free_running"
LOOP_MODES = (LOCKSTEP, FREE_RUNNING)

#: Counters of a loop, in the order they are reported.
LOOP_COUNTERS = (
    "steps", "commands", "rejected", "future", "stale", "timeouts", "late_periods",
    "unstable", "diverged", "slip_steps", "sliding_steps", "zero_torque_steps", "bad_torques",
    "control_errors", "resets",
)

#: What :meth:`ControlLoop.submit` says of a command.
ACCEPTED, REJECTED, FUTURE, STALE, PENDING = "accepted", "rejected", "future", "stale", "pending"


@dataclasses.dataclass(frozen=True)
class LoopSettings:
    """The stepping settings of a loop, with the one set of defaults every host uses (the
    simulator node's parameters, the real-time mode's spec, :class:`ControlLoop`'s keywords).

    ``ControlLoop(sim, **settings.as_kwargs())``; the fields are those keywords.
    """

    mode: str = LOCKSTEP
    real_time_factor: float = 1.0
    command_timeout_s: float = 0.05
    lockstep_timeout_s: float = 1.0
    max_lag_s: float = 0.05

    def as_kwargs(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The defaults of every loop setting.
DEFAULTS = LoopSettings()


class InProcessController(Protocol):
    """What the loop needs of a controller called inside the period."""

    def compute(self, t_s: float, theta: np.ndarray, r: np.ndarray, r_dot: np.ndarray) -> Any:
        ...  # pragma: no cover


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise SimConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return v


class ControlLoop:
    """The stepping policy around one :class:`Simulator` (see the module docstring).

    Args:
        sim: the simulator (the loop resets it once).
        mode: ``"lockstep"`` or ``"free_running"``.
        controller: an in-process controller, or None for the ``joint_commands`` inbox.
        clock: wall clock [s], monotonic (default ``time.monotonic``).
        real_time_factor: free_running: sim time per wall time.
        command_timeout_s: inbox, free_running: a held command older than this [s of sim
            time] gives zero torque.
        lockstep_timeout_s: inbox, lockstep: wall time to wait for the answer to a state
            before stepping with zero torque (counted as a timeout).
        max_lag_s: free_running: most lag behind the wall clock caught up by stepping several
            periods at once; more is dropped and counted (``late_periods``).
        tick_s: free_running: the caller's wake-up period [s] when it is longer than one
            period (e.g. a 1 ms timer at a 4 kHz rate): those periods are stepped per tick
            too (default: one period).
        strict: raise on a non-finite integration or a failing controller (offline runs)
            instead of falling back to zero torque.
        on_state, on_command, on_period: hooks (module docstring).

    Raises:
        SimConfigError: a bad mode or setting (names it).
    """

    def __init__(self, sim: Simulator, *, mode: str = DEFAULTS.mode,
                 controller: InProcessController | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 real_time_factor: float = DEFAULTS.real_time_factor,
                 command_timeout_s: float = DEFAULTS.command_timeout_s,
                 lockstep_timeout_s: float = DEFAULTS.lockstep_timeout_s,
                 max_lag_s: float = DEFAULTS.max_lag_s,
                 tick_s: float | None = None, strict: bool = False,
                 on_state: Callable[[ControlLoop], None] | None = None,
                 on_command: Callable[[int, np.ndarray, Any], None] | None = None,
                 on_period: Callable[[PeriodRecord], None] | None = None) -> None:
        if not isinstance(sim, Simulator):
            raise TypeError(f"sim must be a Simulator, got {type(sim).__name__}")
        if mode not in LOOP_MODES:
            raise SimConfigError(f"mode must be one of {LOOP_MODES}, got {mode!r}")
        self._sim = sim
        self._mode = mode
        self._controller = controller
        self._clock = clock
        self._rtf = _positive("real_time_factor", real_time_factor)
        cfg = sim.config
        self._dt = cfg.dt_s
        self._k = sim.steps_per_period
        self._period_s = cfg.control_period_s
        self.period_ns = int(round(cfg.control_period_s * 1e9))
        self._command_timeout_ns = int(round(
            _positive("command_timeout_s", command_timeout_s) * 1e9))
        self._lockstep_timeout_s = _positive("lockstep_timeout_s", lockstep_timeout_s)
        if not (math.isfinite(max_lag_s) and max_lag_s >= 0.0):
            raise SimConfigError(f"max_lag_s must be a finite number >= 0, got {max_lag_s!r}")
        self.period_wall_s = self._period_s / (self._rtf if mode == FREE_RUNNING else 1.0)
        per_tick = 1 if tick_s is None else max(1, math.ceil(
            _positive("tick_s", tick_s) / self.period_wall_s - 1e-9))
        self._max_catchup = per_tick + math.ceil(max_lag_s / self.period_wall_s - 1e-9)
        self._strict = strict
        self.on_state = on_state
        self.on_command = on_command
        self.on_period = on_period
        n = sim.n_links
        self._layout = layout_for(n)
        self._blank = PeriodRecord.blank(n).values
        self._tick: tuple[float, float] | None = None  # mark_tick: (wall_s, lateness_s)
        self._zero = np.zeros(n - 1)
        self._zero.flags.writeable = False
        self.counters: dict[str, int] = dict.fromkeys(LOOP_COUNTERS, 0)
        self.paused = False
        self._periods = 0  # periods of the loop's life: the sim clock
        self._report = sim.reset()
        self._output: Any = None
        # inbox
        self._held = self._zero
        self._held_stamp_ns = -1
        self._answer: np.ndarray | None = None  # lockstep: the answer to the current state
        self._answered = False  # lockstep: the first command has come
        self._state_wall = clock()
        # free running
        self._running = False
        self._anchor = 0.0
        self._anchor_periods = 0
        self.last_tick_lateness_s = float("nan")

    # --------------------------------------------------------------- access
    @property
    def sim(self) -> Simulator:
        return self._sim

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def in_process(self) -> bool:
        """Whether commands come from an in-process controller (not the inbox)."""
        return self._controller is not None

    @property
    def report(self) -> SimReport:
        """The current state's report (the simulator's last one)."""
        return self._report

    @property
    def output(self) -> Any:
        """The in-process controller's output for the last period it ran (None before)."""
        return self._output

    @property
    def periods(self) -> int:
        """Periods since the loop started (resets included): the sim clock in periods."""
        return self._periods

    @property
    def stamp_ns(self) -> int:
        """Stamp of the current state [ns] = its sim time."""
        return self._periods * self.period_ns

    @property
    def t_s(self) -> float:
        """Sim time of the current state [s], as the controller gets it (k K dt_s)."""
        return (self._periods * self._k) * self._dt

    @property
    def held_command(self) -> tuple[int, np.ndarray]:
        """Inbox: ``(stamp_ns, tau_Nm)`` of the held command (stamp -1: none yet)."""
        return self._held_stamp_ns, self._held

    # ---------------------------------------------------------------- inbox
    def submit(self, stamp_ns: int, tau_Nm: np.ndarray | None, problem: str | None = None) -> str:
        """Offer a command of the ``joint_commands`` inbox; returns what became of it.

        ``tau_Nm`` None with ``problem`` (a text) is a command that names a stamp but cannot be
        used (wrong length or names, NaN/inf): rejected and counted, zero torque in its place.
        Returns ``"accepted"`` (lockstep: it answers the current state, stepped by the next
        :meth:`service`; free running: now held), ``"rejected"`` (bad command: zero torque is
        applied in its place), ``"future"`` (stamped after the current state: ignored in
        lockstep, zero torque in free running) or ``"stale"`` (older than what it would
        replace: ignored).
        """
        stamp = int(stamp_ns)
        now_ns = self.stamp_ns
        if not self._running:
            self.counters["stale"] += 1  # no state is out yet: it answers none
            return STALE
        if stamp > now_ns:
            self.counters["future"] += 1
            if self._mode == FREE_RUNNING:
                self._hold(now_ns, self._zero)
            return FUTURE
        if self._mode == LOCKSTEP and (stamp != now_ns or self._answer is not None):
            self.counters["stale"] += 1
            return STALE
        if self._mode == FREE_RUNNING and stamp < self._held_stamp_ns:
            self.counters["stale"] += 1
            return STALE
        verdict = ACCEPTED
        tau = None
        if tau_Nm is not None and problem is None:
            tau = np.asarray(tau_Nm, dtype=np.float64)
            if tau.shape != self._zero.shape or not np.isfinite(tau).all():
                problem = (f"tau_Nm must be {self._zero.shape[0]} finite numbers, "
                           f"got {tau.tolist()}")
        if problem is not None or tau is None:
            self.counters["rejected"] += 1
            verdict = REJECTED
            tau = self._zero
        self.counters["commands"] += 1
        if self._mode == LOCKSTEP:
            self._answered = True
            self._answer = tau
        else:
            self._hold(stamp, tau)
        return verdict

    def reject_unreadable(self) -> None:
        """Count a command that could not even be read (no stamp to answer): it is ignored."""
        self.counters["rejected"] += 1

    def _hold(self, stamp_ns: int, tau: np.ndarray) -> None:
        self._held = tau
        self._held_stamp_ns = stamp_ns

    # ------------------------------------------------------------- stepping
    def start(self) -> None:
        """Start stepping (free running: anchor the schedule at the clock's now)."""
        self._running = True
        self._anchor = self._clock()
        self._anchor_periods = 0
        self._state_wall = self._anchor

    def pause(self, paused: bool) -> None:
        """Stop or restart stepping; a free-running restart is anchored anew (no catch-up)."""
        if self.paused and not paused:
            self._anchor = self._clock()
            self._anchor_periods = 0
            self._state_wall = self._anchor
        self.paused = bool(paused)

    def lockstep_waited_s(self) -> float:
        """Lockstep: wall time since the current state came (its answer is awaited)."""
        return self._clock() - self._state_wall

    def service(self, limit: int | None = None) -> int:
        """Step what is due now, at most ``limit`` periods; returns the number stepped.

        Lockstep: one period when the current state's answer is in (inbox) or always one
        (in-process controller); zero torque after ``lockstep_timeout_s`` without an answer once
        the first command came. Free running: the periods due by the clock's now.
        Nothing while paused or before :meth:`start` (or with ``limit`` 0); periods due beyond
        ``limit`` stay due.
        """
        if self.paused or not self._running or (limit is not None and limit <= 0):
            return 0
        if self._mode == LOCKSTEP:
            if self._controller is not None:
                self.control_period()
                return 1
            if self._answer is not None:
                tau, self._answer = self._answer, None
                self._apply(self.stamp_ns, tau, None)
                return 1
            if self._answered and self.lockstep_waited_s() >= self._lockstep_timeout_s:
                self.counters["timeouts"] += 1
                self._apply(self.stamp_ns, self._zero, None)
                return 1
            return 0
        return self._service_free(self._clock(), limit)

    def due_periods(self, now_s: float) -> int:
        """Free running: periods due by ``now_s`` and not stepped yet (may exceed the catch-up)."""
        return round((now_s - self._anchor) / self.period_wall_s) - self._anchor_periods

    def deadline_s(self, periods_ahead: int = 1) -> float:
        """Free running: the wall time [s] at which the next (or a later) period is due."""
        return self._anchor + (self._anchor_periods + periods_ahead) * self.period_wall_s

    def _service_free(self, now: float, limit: int | None = None) -> int:
        self.last_tick_lateness_s = tick_lateness_s(now, self._anchor, self._anchor_periods,
                                                    self.period_wall_s)
        due = self.due_periods(now)
        if due <= 0:
            return 0
        if due > self._max_catchup:
            dropped = due - self._max_catchup
            self.counters["late_periods"] += dropped
            self._anchor += dropped * self.period_wall_s
            due = self._max_catchup
        if limit is not None:
            due = min(due, limit)
        for _ in range(due):
            if self._controller is not None:
                self.control_period()
            else:
                self._apply(self.stamp_ns, self._free_command(), None)
            self._anchor_periods += 1
        return due

    def _free_command(self) -> np.ndarray:
        age = self.stamp_ns - self._held_stamp_ns
        if self._held_stamp_ns < 0:
            return self._zero
        if age > self._command_timeout_ns:
            self.counters["timeouts"] += 1
            return self._zero
        return self._held

    # ----------------------------------------------------- in-process control
    def set_controller(self, controller: InProcessController) -> None:
        """Replace the in-process controller (a new goal), from the next period on."""
        if self._controller is None:
            raise RuntimeError("this loop takes its commands from the inbox, not a controller")
        self._controller = controller

    def compute(self) -> Any:
        """The in-process controller's output at the current state (nothing is stepped).

        A controller that raises gives None (counted as ``control_errors``) unless strict.
        """
        if self._controller is None:
            raise RuntimeError("compute() needs an in-process controller; this loop has none")
        rep = self._report
        try:
            out = self._controller.compute(self.t_s, rep.theta, rep.r, rep.r_dot)
        except StateError:
            if self._strict:
                raise
            self.counters["control_errors"] += 1
            out = None
        self._output = out
        return out

    def control_period(self) -> Any:
        """Compute the in-process command for the current state and step one period with it."""
        out = self.compute()
        tau = self._zero if out is None else out.tau_Nm
        self._apply(self.stamp_ns, tau, out)
        return out

    # ------------------------------------------------------------ the physics
    def advance(self, tau_Nm: np.ndarray) -> SimReport:
        """Step one period with ``tau_Nm`` (from whichever source); returns the new report."""
        self._apply(self.stamp_ns, np.asarray(tau_Nm, dtype=np.float64), self._output)
        return self._report

    def _apply(self, stamp_ns: int, tau: np.ndarray, output: Any) -> None:
        if tau.shape != self._zero.shape or not np.isfinite(tau).all():
            if self._strict:
                raise StateError(f"tau_Nm must be {self._zero.shape[0]} finite numbers, "
                                 f"got {tau.tolist()}")
            self.counters["bad_torques"] += 1
            tau = self._zero
        if self.on_command is not None:
            self.on_command(stamp_ns, tau, output)
        before = self._report
        if self.on_period is not None and self._tick is not None:
            wall_s, lateness_s = self._tick
            timing = (wall_s, lateness_s, self._clock() - wall_s)
        else:
            timing = None
        try:
            rep = self._sim.step(tau)
        except StateError:
            if self._strict:
                raise
            self.counters["unstable"] += 1
            tau = self._zero
            try:
                rep = self._sim.step(tau)
            except StateError:
                self.counters["diverged"] += 1
                rep = self._sim.reset()
        if not np.any(tau):
            self.counters["zero_torque_steps"] += 1
        self.counters["steps"] += 1
        self.counters["slip_steps"] += int(rep.slip_steps_in_period)
        self.counters["sliding_steps"] += int(rep.sliding_steps_in_period)
        self._report = rep
        if self.on_period is not None:
            record = self.period_record(tau, output, state=before, stamp_ns=stamp_ns,
                                        slip_steps=int(rep.slip_steps_in_period),
                                        timing=timing)
            self._new_state()
            self.on_period(record)
        else:
            self._new_state()

    def mark_tick(self, wall_s: float, lateness_s: float) -> None:
        """A paced host: the periods stepped from now on started their work at ``wall_s``
        [s, the loop's clock], ``lateness_s`` after their deadline; their records carry it,
        and the work before the physics (``work_s``)."""
        self._tick = (wall_s, lateness_s)

    def period_record(self, tau_Nm: np.ndarray, output: Any = None, *,
                      state: SimReport | None = None, stamp_ns: int | None = None,
                      slip_steps: int = 0,
                      timing: tuple[float, float, float] | None = None) -> PeriodRecord:
        """The record of a period from the current state (or ``state`` at ``stamp_ns``) with
        ``tau_Nm`` and ``output``: what :attr:`on_period` gets after a step, and what an
        offline run records for its last state, whose command is computed but not applied."""
        rec = PeriodRecord(self._layout, self._blank.copy())
        if state is None:
            state, stamp_ns = self._report, self.stamp_ns
        periods = stamp_ns // self.period_ns
        rec.fill(stamp_ns, (periods * self._k) * self._dt, state, tau_Nm,
                 output, slip_steps=slip_steps, timing=timing)
        return rec

    @property
    def record_layout(self) -> PeriodLayout:
        """The :class:`snake_sim.period.PeriodLayout` of this loop's records."""
        return self._layout

    def _new_state(self) -> None:
        self._periods += 1
        self._state_wall = self._clock()
        if self.on_state is not None:
            self.on_state(self)

    def reset(self) -> SimReport:
        """Back to the initial condition; sim time goes on (the reset state is one period on).

        The held command and a pending answer are dropped; the reset state is reported.
        """
        self._report = self._sim.reset()
        self.counters["resets"] += 1
        self._held = self._zero
        self._held_stamp_ns = -1
        self._answer = None
        self._new_state()
        return self._report

    def values(self) -> dict[str, Any]:
        """Counters and clock, for diagnostics and a bag's metadata."""
        return dict(self.counters, sim_time_s=self.stamp_ns * 1e-9, mode=self._mode,
                    paused=self.paused, in_process=self.in_process)
