"""The paced real-time runner: a :class:`ControlLoop` with its controller inside the period,
handing every period record to another process (no rclpy).

:func:`run_loop` runs the loop of a :class:`LoopSpec` in the calling thread and hands each
:class:`snake_sim.period.PeriodRecord` (its flat bytes, unchanged) to the host through a
bounded queue; nothing here imports rclpy, so in the loop process of ``snake-realtime`` no DDS
thread competes with the loop for the GIL. The controller comes from a picklable factory
(:class:`ControllerFactory`: ``snake_controller.factory.ControllerFactory`` or your own), which
also owns the goal rule; a controller plugin's kind travels as a string and is resolved in the
loop process. A controller step that raises a :class:`snake_model.StateError` (a controller
plugin's broken contract is one) is a zero-torque period, counted (``control_errors``); the
newest such message of a contract-checked controller is in the values (``controller_error``).

Pacing (free running): the period k is due at ``anchor + k P`` (wall, P = control period /
real-time factor). The runner sleeps until ``SPIN_S`` before the deadline, spins to it, then
steps what is due (:meth:`ControlLoop.service`); a period is *late* when its state is ready
only after the next period was due (every period of a catch-up burst after a stall counts).
Lockstep runs as fast as the loop and the host allow: a full queue blocks the loop (nothing is
dropped); in free running a full queue drops the record, counted (``record_overflows``) and
reported to the host.

Real-time priority: with ``rt_priority`` > 0 the loop thread asks for ``SCHED_FIFO`` at that
priority (as ros2_control's controller manager does); where the OS refuses, it says so once
(the ``started`` event) and runs at normal priority. ``gc.freeze()`` moves everything built at
start-up out of the collector's sight, so collections stay short. With ``cpu_latency_qos``
the process holds ``/dev/cpu_dma_latency`` at 0 us while it runs (the Linux PM QoS request that
cyclictest makes): idle CPUs poll instead of halting, so a wake-up is not delayed by a halted
(virtual) CPU, at the price of idle CPUs spinning. Where the file cannot be opened it says so.

Events (tuples) go both ways: ``("goal", stamp_ns, points)``, ``("pause", bool)``,
``("reset",)``, ``("stop",)`` to the loop; ``("started", info)``, ``("goal_taken", stamp_ns,
ok, text)``, ``("stats", values)``, ``("stopped", values)`` from it. The runner also stops
when ``parent_alive()`` turns False (checked every ``STATS_PERIOD_S``).
"""

from __future__ import annotations

import dataclasses
import gc
import os
import queue
import struct
import sys
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from snake_model import SnakeParams, StateError

from .core import SimConfig, Simulator
from .loop import LOCKSTEP, ControlLoop, InProcessController, LoopSettings
from .period import PeriodRecord
from .timing import periods_in

__all__ = ["ControllerFactory", "LoopSpec", "PacedRunner", "loop_process_main", "run_loop"]

#: Spin (busy-wait) this long before a deadline instead of sleeping through it [s].
SPIN_S = 150e-6
#: Send the counters to the host this often [s of wall time].
STATS_PERIOD_S = 0.5


class ControllerFactory(Protocol):
    """What the runner needs to build its controller and take goals (picklable)."""

    def __call__(self) -> InProcessController:
        ...  # pragma: no cover

    def take_goal(self, controller: InProcessController, points_xy_m: np.ndarray) -> Any:
        """Put a goal in force (the goal rule) or raise ValueError (PathError) naming why not;
        returns what was put in force (its type name is reported)."""
        ...  # pragma: no cover


@dataclasses.dataclass(frozen=True)
class LoopSpec:
    """What the loop process is to run (picklable: it crosses into the spawned process).

    ``duration_s`` > 0 stops the loop after that much sim time (0: until told); the stepping
    settings are a :class:`snake_sim.loop.LoopSettings` (its defaults are every host's).
    """

    params: SnakeParams
    sim: SimConfig
    controller: ControllerFactory
    loop: LoopSettings = LoopSettings(mode="free_running")
    rt_priority: int = 50
    duration_s: float = 0.0
    cpu_latency_qos: bool = False


def _try_sched_fifo(priority: int) -> str:
    """Ask for SCHED_FIFO at ``priority`` for the calling thread; a sentence saying what came."""
    if priority <= 0:
        return "normal priority (rt_priority 0)"
    if not hasattr(os, "sched_setscheduler"):
        return "normal priority (SCHED_FIFO is not available on this OS)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        return f"normal priority (SCHED_FIFO {priority} refused: {exc.strerror or exc})"
    return f"SCHED_FIFO {priority}"


def _hold_cpu_latency_qos() -> tuple[int | None, str]:
    """Open /dev/cpu_dma_latency with a 0 us request (held while the fd is open)."""
    try:
        fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
        os.write(fd, struct.pack("i", 0))
    except OSError as exc:
        return None, f"no CPU latency request (/dev/cpu_dma_latency: {exc.strerror or exc})"
    return fd, "CPU latency request 0 us"


def sleep_until(deadline: float, clock: Callable[[], float],
                sleep: Callable[[float], None] = time.sleep) -> None:
    """Sleep to SPIN_S before ``deadline`` (clock seconds), then spin to it."""
    rest = deadline - clock() - SPIN_S
    if rest > 0.0:
        sleep(rest)
    while clock() < deadline:
        pass


class PacedRunner:
    """One run of a :class:`LoopSpec` (module docstring); :func:`run_loop` is the usual entry.

    ``out`` takes records (bytes) and events with ``put(x, block, timeout)`` /
    ``put_nowait(x)``; ``inbox`` gives events with ``get_many_nowait()`` (faster_fifo queues, or
    anything with those methods); ``clock`` [s, monotonic] and ``sleep`` are injected (tests
    drive the pacing with a fake clock).
    """

    def __init__(self, spec: LoopSpec, out: Any, inbox: Any, *,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 parent_alive: Callable[[], bool] = lambda: True) -> None:
        self.spec = spec
        self._out = out
        self._inbox = inbox
        self._clock = clock
        self._sleep = sleep
        self._parent_alive = parent_alive
        self._lockstep = spec.loop.mode == LOCKSTEP
        self.controller = spec.controller()
        self.loop = ControlLoop(Simulator(spec.params, spec.sim), controller=self.controller,
                                clock=clock, **spec.loop.as_kwargs())
        self.loop.on_command = self._on_command
        self.loop.on_state = self._on_state
        self.loop.on_period = self._on_period
        self.stats = dict(record_overflows=0, late=0, periods=0, goals=0, rejected_goals=0)
        self.cpu = dict(control_cpu_s=0.0, handoff_cpu_s=0.0, physics_cpu_s=0.0)
        self._cpu_mark = 0.0  # thread time at the last boundary (start of control, physics)
        self._stepping = False
        self.scheduling = ""
        self._t0 = self._p0 = 0.0

    # ------------------------------------------------------------ loop hooks
    def _on_command(self, stamp_ns: int, tau: np.ndarray, output: Any) -> None:
        now = time.thread_time()
        self.cpu["control_cpu_s"] += now - self._cpu_mark
        self._cpu_mark = now
        self._stepping = True

    def _on_state(self, loop: ControlLoop) -> None:
        if not self._stepping:
            return  # a reset: no period was stepped
        # free running: the period was due at deadline_s(1); late if its state came after the
        # next one was due (each period of a catch-up burst counts)
        if not self._lockstep and self._clock() > loop.deadline_s(2):
            self.stats["late"] += 1

    def _on_period(self, record: PeriodRecord) -> None:
        c0 = time.thread_time()
        self.cpu["physics_cpu_s"] += c0 - self._cpu_mark
        self._stepping = False
        data = record.to_bytes()
        if self._lockstep:
            self._out.put(data, block=True, timeout=3600.0)  # lockstep waits: nothing dropped
        else:
            try:
                self._out.put_nowait(data)
            except queue.Full:
                self.stats["record_overflows"] += 1
        self._cpu_mark = time.thread_time()
        self.cpu["handoff_cpu_s"] += self._cpu_mark - c0

    # ------------------------------------------------------------ events
    def handle(self, event: tuple) -> bool:
        """Apply one event from the host; False for stop."""
        what = event[0]
        if what == "stop":
            return False
        if what == "goal":
            self._take_goal(event[1], event[2])
        elif what == "pause":
            self.loop.pause(bool(event[1]))
        elif what == "reset":
            self.loop.reset()
        return True

    def _take_goal(self, stamp_ns: int, points) -> None:
        try:
            taken = self.spec.controller.take_goal(self.controller, np.asarray(points))
        except ValueError as exc:  # PathError is a ValueError
            self.stats["rejected_goals"] += 1
            self._out.put(("goal_taken", stamp_ns, False, str(exc)), block=True, timeout=1.0)
            return
        self.stats["goals"] += 1
        self._out.put(("goal_taken", stamp_ns, True, type(taken).__name__), block=True,
                      timeout=1.0)

    def values(self) -> dict[str, Any]:
        """The loop's counters and clock, the runner's, the CPU split, the scheduling."""
        return self.loop.values() | self.stats | self.cpu | {
            "scheduling": self.scheduling, "pid": os.getpid(),
            # a contract-checked controller's newest failure (snake_controller.plugins)
            "controller_error": str(getattr(self.controller, "last_violation", "")),
            "wall_s": self._clock() - self._t0, "process_cpu_s": time.process_time() - self._p0}

    # ------------------------------------------------------------ the run
    def _warm_up(self) -> None:
        """Load the compiled kernels before the clock starts (a throwaway controller's output
        is discarded; a failing one fails again in the loop, which counts it)."""
        rep = self.loop.report
        try:
            self.spec.controller().compute(0.0, rep.theta, rep.r, rep.r_dot)
        except StateError:
            pass

    def _next_tick(self) -> float:
        """Wait for the next tick; its deadline [s] (lockstep and paused: now)."""
        loop = self.loop
        if loop.paused:
            self._sleep(0.0005)
            return self._clock()
        if self._lockstep:
            return self._clock()
        deadline = loop.deadline_s()
        sleep_until(deadline, self._clock, self._sleep)
        return deadline

    def _tick(self, end_periods: int) -> bool:
        """One tick: events, then the periods due; False once the run is over."""
        deadline = self._next_tick()
        start = self._clock()
        self.loop.mark_tick(start, start - deadline)
        self._cpu_mark = time.thread_time()
        try:
            events = self._inbox.get_many_nowait()
        except queue.Empty:
            events = ()
        for event in events:
            if not self.handle(event):
                return False
        loop = self.loop
        self.stats["periods"] += loop.service(
            None if end_periods < 0 else end_periods - loop.periods)
        return not 0 <= end_periods <= loop.periods

    def run(self) -> dict[str, Any]:
        """Run until ``("stop",)``, ``duration_s`` or the parent's end; the final values (also
        sent as ``("stopped", ...)``)."""
        spec = self.spec
        self.scheduling = _try_sched_fifo(spec.rt_priority)
        qos_fd = None
        if spec.cpu_latency_qos:
            qos_fd, text = _hold_cpu_latency_qos()
            self.scheduling = f"{self.scheduling}, {text}"
        self._warm_up()
        end_periods = (periods_in(spec.duration_s, spec.sim.control_period_s)
                       if spec.duration_s > 0.0 else -1)
        gc.collect()
        gc.freeze()
        self._out.put(("started", {"scheduling": self.scheduling, "pid": os.getpid(),
                                   "rclpy_loaded": "rclpy" in sys.modules}),
                      block=True, timeout=5.0)
        self.loop.start()
        self._t0 = self._clock()
        self._p0 = time.process_time()
        next_stats = self._t0 + STATS_PERIOD_S
        while self._tick(end_periods):
            now = self._clock()
            if now >= next_stats:
                next_stats = now + STATS_PERIOD_S
                try:
                    self._out.put_nowait(("stats", self.values()))
                except queue.Full:
                    pass
                if not self._parent_alive():
                    break
        final = self.values()
        if qos_fd is not None:
            os.close(qos_fd)
        self._out.put(("stopped", final), block=True, timeout=60.0)
        return final


def run_loop(spec: LoopSpec, out: Any, inbox: Any, *,
             clock: Callable[[], float] = time.monotonic,
             sleep: Callable[[float], None] = time.sleep,
             parent_alive: Callable[[], bool] = lambda: True) -> dict[str, Any]:
    """Run the loop of ``spec`` until ``("stop",)`` arrives in ``inbox``, ``duration_s`` or
    ``parent_alive()`` turns False (:class:`PacedRunner`); the final values."""
    return PacedRunner(spec, out, inbox, clock=clock, sleep=sleep,
                       parent_alive=parent_alive).run()


def loop_process_main(spec: LoopSpec, out: Any, inbox: Any, parent_pid: int) -> None:
    """Entry of the spawned loop process (``multiprocessing`` spawn context): it ignores
    SIGINT (the host decides when to stop) and ends when its parent is gone."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    run_loop(spec, out, inbox, parent_alive=lambda: os.getppid() == parent_pid)
