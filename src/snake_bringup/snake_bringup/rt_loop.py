"""The loop process of the real-time mode: physics and controller in one thread, no rclpy.

:func:`run_loop` runs a :class:`snake_sim.loop.ControlLoop` with the controller inside the
period (a controller of one's own plugs into the separate simulator node instead) and
hands every period's data to the edge process (:mod:`snake_bringup.rt_edge`) through a bounded
queue; nothing in this process imports rclpy, so no DDS thread competes with the loop for the
GIL. The edge writes the bag from those records and publishes the topics.

Pacing (free running): the period k is due at ``anchor + k P`` (wall, P = control period /
real-time factor). The loop sleeps until ``SPIN_S`` before the deadline, spins to it, then
steps what is due (:meth:`ControlLoop.service`); a period is *late* when its state is ready
only after the next period was due (every period of a catch-up burst after a stall counts).
Lockstep runs as fast as the loop and the edge allow: a full queue blocks the loop (nothing is
dropped); in free running a full queue drops the record, counted (``record_overflows``) and
reported to the edge, which writes it into the bag's metadata.

Real-time priority: with ``rt_priority`` > 0 the loop thread asks for ``SCHED_FIFO`` at that
priority (as ros2_control's controller manager does); where the OS refuses, it says so once
(the ``started`` event) and runs at normal priority. ``gc.freeze()`` moves everything built at
start-up out of the collector's sight, so collections stay short. With ``cpu_latency_qos``
the process holds ``/dev/cpu_dma_latency`` at 0 us while it runs (the Linux PM QoS request that
cyclictest makes): idle CPUs poll instead of halting, so a wake-up is not delayed by a halted
(virtual) CPU, at the price of idle CPUs spinning. Where the file cannot be opened it says so.

Records (:class:`RecordLayout`): one float64 vector per period, the state k, the command
applied over [t_k, t_{k+1}), the controller's sigma2, alpha_m, cross-track error and status,
and the period's timing. Events (tuples) go both ways: ``("goal", stamp_ns, points)``,
``("pause", bool)``, ``("reset",)``,
``("stop",)`` to the loop; ``("started", info)``, ``("goal_taken", stamp_ns, ok, text)``,
``("stats", values)``, ``("stopped", values)`` from it.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import queue
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from snake_controller.config import ControllerConfig
from snake_controller.contract import (
    STATUS_INVALID_TORQUE,
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_SEARCH_FAILED,
    STATUS_SINGULAR,
)
from snake_controller.errors import PathError
from snake_controller.factory import make_controller
from snake_controller.paths import path_from_points
from snake_model import SnakeParams
from snake_sim.core import SimConfig, Simulator
from snake_sim.loop import FREE_RUNNING, LOCKSTEP, ControlLoop
from snake_sim.timing import periods_in

__all__ = ["LoopSpec", "RecordLayout", "STATUS_CODES", "run_loop", "loop_process_main"]

#: Spin (busy-wait) this long before a deadline instead of sleeping through it [s].
SPIN_S = 150e-6
#: Send the counters to the edge this often [s of wall time].
STATS_PERIOD_S = 0.5
#: Controller status <-> the code stored in a record.
STATUS_CODES = {s: i for i, s in enumerate(
    ("none", STATUS_OK, STATUS_SATURATED, STATUS_SINGULAR, STATUS_SEARCH_FAILED,
     STATUS_INVALID_TORQUE))}


@dataclasses.dataclass(frozen=True)
class LoopSpec:
    """What the loop process is to run (picklable: it crosses into the spawned process).

    ``duration_s`` > 0 stops the loop after that much sim time (0: until told).
    """

    params: SnakeParams
    sim: SimConfig
    controller_kind: str = "proposed"
    controller: ControllerConfig = ControllerConfig()
    mode: str = FREE_RUNNING
    real_time_factor: float = 1.0
    command_timeout_s: float = 0.05
    lockstep_timeout_s: float = 1.0
    max_lag_s: float = 0.05
    rt_priority: int = 50
    duration_s: float = 0.0
    cpu_latency_qos: bool = False


class RecordLayout:
    """Where each value sits in a period's record (float64 vector) for ``n_links`` links."""

    def __init__(self, n_links: int) -> None:
        n = int(n_links)
        self.n = n
        fields = [("stamp_ns", 1), ("wall_s", 1), ("lateness_s", 1), ("work_s", 1),
                  ("theta", n), ("r", 2), ("r_dot", 2), ("yaw_rate_radps", 1),
                  ("phi_dot", n - 1), ("effort", n - 1),
                  ("side_force_N", n), ("lateral_velocity_mps", n), ("sliding", n),
                  ("tau_Nm", n - 1), ("sigma2", 1), ("alpha_m", 2),
                  ("cross_track_m", 1), ("status", 1), ("slip_steps", 1)]
        self.slices: dict[str, slice] = {}
        at = 0
        for name, size in fields:
            self.slices[name] = slice(at, at + size)
            at += size
        self.size = at

    def empty(self) -> np.ndarray:
        return np.zeros(self.size)

    def unpack(self, data: bytes) -> np.ndarray:
        rec = np.frombuffer(data, dtype=np.float64)
        if rec.size != self.size:
            raise ValueError(f"a record of {self.n} links has {self.size} values, got {rec.size}")
        return rec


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
    import struct

    try:
        fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
        os.write(fd, struct.pack("i", 0))
    except OSError as exc:
        return None, f"no CPU latency request (/dev/cpu_dma_latency: {exc.strerror or exc})"
    return fd, "CPU latency request 0 us"


def _sleep_until(deadline: float, clock: Callable[[], float]) -> None:
    """Sleep to SPIN_S before ``deadline`` (clock seconds), then spin to it."""
    rest = deadline - clock() - SPIN_S
    if rest > 0.0:
        time.sleep(rest)
    while clock() < deadline:
        pass


def run_loop(spec: LoopSpec, out: Any, inbox: Any, *,
             clock: Callable[[], float] = time.monotonic,
             parent_alive: Callable[[], bool] = lambda: True) -> dict[str, Any]:
    """Run the loop of ``spec`` until ``("stop",)`` arrives in ``inbox`` or ``duration_s``.

    ``out`` takes records (bytes) and events with ``put(x, block, timeout)`` /
    ``put_nowait(x)``; ``inbox`` gives events with ``get_many_nowait()`` (faster_fifo queues, or
    anything with those methods). Returns the final values (also sent as ``("stopped", ...)``).
    """
    sched = _try_sched_fifo(spec.rt_priority)
    qos_fd = None
    if spec.cpu_latency_qos:
        qos_fd, text = _hold_cpu_latency_qos()
        sched = f"{sched}, {text}"
    params = spec.params
    layout = RecordLayout(params.n_links)
    sim = Simulator(params, spec.sim)
    kind = spec.controller_kind
    controller = make_controller(kind, params, spec.controller)
    loop = ControlLoop(sim, mode=spec.mode, controller=controller, clock=clock,
                       real_time_factor=spec.real_time_factor,
                       command_timeout_s=spec.command_timeout_s,
                       lockstep_timeout_s=spec.lockstep_timeout_s, max_lag_s=spec.max_lag_s)
    rec = layout.empty()
    sl = layout.slices
    lockstep = spec.mode == LOCKSTEP
    stats = dict(record_overflows=0, late=0, periods=0, goals=0, rejected_goals=0)
    timing = {"start": 0.0, "lateness": 0.0, "cpu": 0.0, "handed": 0.0, "stepping": False}
    cpu = dict(control_cpu_s=0.0, handoff_cpu_s=0.0, physics_cpu_s=0.0)
    thread_time = time.thread_time

    def on_command(stamp_ns: int, tau: np.ndarray, output: Any) -> None:
        c1 = thread_time()
        cpu["control_cpu_s"] += c1 - timing["cpu"]
        rep = loop.report
        rec[sl["stamp_ns"]] = stamp_ns
        rec[sl["wall_s"]] = timing["start"]
        rec[sl["lateness_s"]] = timing["lateness"]
        rec[sl["work_s"]] = clock() - timing["start"]
        rec[sl["theta"]] = rep.theta
        rec[sl["r"]] = rep.r
        rec[sl["r_dot"]] = rep.r_dot
        rec[sl["yaw_rate_radps"]] = rep.yaw_rate_radps
        rec[sl["phi_dot"]] = rep.phi_dot
        rec[sl["effort"]] = rep.tau_Nm
        rec[sl["side_force_N"]] = rep.side_force_N
        rec[sl["lateral_velocity_mps"]] = rep.lateral_velocity_mps
        rec[sl["sliding"]] = rep.sliding
        rec[sl["tau_Nm"]] = tau
        rec[sl["slip_steps"]] = rep.slip_steps_in_period
        if output is None:
            rec[sl["sigma2"]] = np.nan
            rec[sl["alpha_m"]] = 0.0
            rec[sl["cross_track_m"]] = np.nan
            rec[sl["status"]] = 0
        else:
            rec[sl["sigma2"]] = output.sigma2
            rec[sl["alpha_m"]] = output.alpha_m
            rec[sl["cross_track_m"]] = output.cross_track_m
            rec[sl["status"]] = STATUS_CODES.get(output.status, 0)
        data = rec.tobytes()
        if lockstep:
            out.put(data, block=True, timeout=3600.0)  # lockstep waits: nothing is dropped
        else:
            try:
                out.put_nowait(data)
            except queue.Full:
                stats["record_overflows"] += 1
        timing["handed"] = thread_time()
        timing["stepping"] = True
        cpu["handoff_cpu_s"] += timing["handed"] - c1

    def on_state(_loop: ControlLoop) -> None:
        timing["cpu"] = thread_time()
        if not timing["stepping"]:
            return  # a reset: no period was stepped
        timing["stepping"] = False
        cpu["physics_cpu_s"] += timing["cpu"] - timing["handed"]
        # free running: the period was due at deadline_s(1); late if its state came after the
        # next one was due (each period of a catch-up burst counts)
        if not lockstep and clock() > loop.deadline_s(2):
            stats["late"] += 1

    loop.on_command = on_command
    loop.on_state = on_state

    def handle(event: tuple) -> bool:
        """Apply one event from the edge; False for stop."""
        what = event[0]
        if what == "stop":
            return False
        if what == "goal":
            _, stamp_ns, points = event
            try:
                path = path_from_points(np.asarray(points, dtype=np.float64))
            except (PathError, ValueError) as exc:
                stats["rejected_goals"] += 1
                out.put(("goal_taken", stamp_ns, False, str(exc)), block=True, timeout=1.0)
                return True
            if kind != "serpenoid":
                loop.set_controller(make_controller(kind, params, spec.controller, path))
            stats["goals"] += 1
            out.put(("goal_taken", stamp_ns, True, type(path).__name__), block=True,
                    timeout=1.0)
        elif what == "pause":
            loop.pause(bool(event[1]))
        elif what == "reset":
            loop.reset()
        return True

    def values() -> dict[str, Any]:
        return loop.values() | stats | cpu | {
            "scheduling": sched, "pid": os.getpid(), "wall_s": clock() - timing["t0"],
            "process_cpu_s": time.process_time() - timing["p0"]}

    # warm-up: the compiled kernels load before the clock starts (output discarded)
    rep = loop.report
    make_controller(kind, params, spec.controller).compute(0.0, rep.theta, rep.r, rep.r_dot)
    end_periods = (periods_in(spec.duration_s, spec.sim.control_period_s)
                   if spec.duration_s > 0.0 else -1)
    gc.collect()
    gc.freeze()
    out.put(("started", {"scheduling": sched, "pid": os.getpid(),
                         "rclpy_loaded": "rclpy" in sys.modules}),
            block=True, timeout=5.0)
    loop.start()
    timing["t0"] = clock()
    timing["p0"] = time.process_time()
    next_stats = clock() + STATS_PERIOD_S
    running = True
    while running:
        if not lockstep and not loop.paused:
            deadline = loop.deadline_s()
            _sleep_until(deadline, clock)
        elif loop.paused:
            time.sleep(0.0005)
            deadline = clock()
        else:
            deadline = clock()
        start = clock()
        timing["start"] = start
        timing["cpu"] = thread_time()
        timing["lateness"] = start - deadline
        try:
            events = inbox.get_many_nowait()
        except queue.Empty:
            events = ()
        for event in events:
            if not handle(event):
                running = False
        if not running:
            break
        stepped = loop.service(None if end_periods < 0 else end_periods - loop.periods)
        end = clock()
        stats["periods"] += stepped
        if 0 <= end_periods <= loop.periods:
            running = False
        if end >= next_stats:
            next_stats = end + STATS_PERIOD_S
            try:
                out.put_nowait(("stats", values()))
            except queue.Full:
                pass
            if not parent_alive():
                running = False
    final = values()
    if qos_fd is not None:
        os.close(qos_fd)
    out.put(("stopped", final), block=True, timeout=60.0)
    return final


def loop_process_main(spec: LoopSpec, out: Any, inbox: Any, parent_pid: int) -> None:
    """Entry of the spawned loop process (``multiprocessing`` spawn context)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the edge decides when to stop
    run_loop(spec, out, inbox, parent_alive=lambda: os.getppid() == parent_pid)
