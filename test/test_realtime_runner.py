"""The paced real-time runner (snake_sim.realtime) without processes or DDS: its records, goals,
reset, a full queue, and with a fake clock its pacing, lateness counting and real-time factor."""

from __future__ import annotations

import queue

import numpy as np
import pytest

from snake_controller.factory import ControllerFactory
from snake_model import SnakeParams
from snake_sim.core import SimConfig
from snake_sim.loop import FREE_RUNNING, LOCKSTEP, LoopSettings
from snake_sim.period import STATUS_CODES, PeriodLayout, layout_for
from snake_sim.realtime import LoopSpec, run_loop
from snake_study.run import run_experiment
from snake_study.scenario import ExperimentSetup


class Inbox:
    """The loop's inbox: events the test puts in, handed over on the first poll after
    ``at_period`` records went out."""

    def __init__(self, out, events=(), at_period: int = 0) -> None:
        self.out = out
        self.events = list(events)
        self.at = at_period

    def get_many_nowait(self):
        if self.events and self.out.records >= self.at:
            events, self.events = self.events, []
            return events
        raise queue.Empty


class Out:
    """The loop's output queue: records and events, with an optional capacity."""

    def __init__(self, capacity: int | None = None) -> None:
        self.items: list = []
        self.records = 0
        self.capacity = capacity

    def put(self, item, block=True, timeout=None):
        self.items.append(item)
        if isinstance(item, bytes):
            self.records += 1

    def put_nowait(self, item):
        if self.capacity is not None and isinstance(item, bytes) and \
                self.records >= self.capacity:
            raise queue.Full
        self.put(item)

    def events(self, what: str) -> list:
        return [i for i in self.items if isinstance(i, tuple) and i[0] == what]

    def matrix(self, layout: PeriodLayout) -> np.ndarray:
        return np.array([layout.unpack(i).values for i in self.items if isinstance(i, bytes)])


def spec(duration_s: float, mode: str = LOCKSTEP, **loop) -> LoopSpec:
    params = SnakeParams()
    return LoopSpec(params=params, sim=SimConfig(),
                    controller=ControllerFactory("proposed", params),
                    loop=LoopSettings(mode=mode, **loop), rt_priority=0, duration_s=duration_s)


def lockstep_spec(duration_s: float) -> LoopSpec:
    return spec(duration_s)


def test_lockstep_records_equal_the_offline_experiment_bit_for_bit():
    out = Out()
    final = run_loop(lockstep_spec(2.0), out, Inbox(out))
    lay = layout_for(10)
    m = out.matrix(lay)
    run = run_experiment("proposed", ExperimentSetup(), 2.0)
    assert final["steps"] == 200 and m.shape[0] == 200  # one record per period stepped
    v = {k: m[:, s] for k, s in lay.slices.items()}
    np.testing.assert_array_equal(v["theta"], run.theta[:-1])
    np.testing.assert_array_equal(v["r"], run.r[:-1])
    np.testing.assert_array_equal(v["r_dot"], run.r_dot[:-1])
    np.testing.assert_array_equal(v["tau_Nm"], run.tau[:-1])
    np.testing.assert_array_equal(v["cross_track_m"][:, 0], run.cross_track_m[:-1])
    np.testing.assert_array_equal(v["stamp_ns"][:, 0], np.arange(200) * 10_000_000)
    # the state's effort is the torque of the period that ended there
    np.testing.assert_array_equal(v["effort_Nm"][1:], run.tau[:-2])
    assert not v["effort_Nm"][0].any()
    np.testing.assert_array_equal(v["phi"], np.diff(run.theta[:-1], axis=1))
    # the period's own slip steps, as the offline run counts them
    np.testing.assert_array_equal(v["slip_steps"][:, 0], run.slip_steps[:-1])
    assert set(v["status"][:, 0]) <= {STATUS_CODES[s] for s in run.status}
    assert out.events("started") and out.events("stopped")


def test_a_goal_is_taken_at_a_period_boundary_and_answered():
    out = Out()
    goal = np.array([[0.0, 1.0], [5.0, 1.0]])  # the line y = 1
    inbox = Inbox(out, [("goal", 123, goal), ("goal", 124, np.zeros((2, 2)))], at_period=50)
    run_loop(lockstep_spec(1.0), out, inbox)
    taken = out.events("goal_taken")
    assert taken[0][:3] == ("goal_taken", 123, True)
    assert taken[1][:3] == ("goal_taken", 124, False)  # degenerate: the old path stays
    lay = layout_for(10)
    cte = out.matrix(lay)[:, lay.slices["cross_track_m"]][:, 0]
    # before the goal the x axis (head near y = 0), after it y = 1: about 1 m to the right
    assert abs(cte[49]) < 0.2 and cte[51] < -0.8


def test_reset_reaches_the_loop():
    out = Out()
    inbox = Inbox(out, [("reset",)], at_period=30)
    final = run_loop(lockstep_spec(0.6), out, inbox)
    lay = layout_for(10)
    m = out.matrix(lay)
    r = m[:, lay.slices["r"]]
    stamps = m[:, lay.slices["stamp_ns"]][:, 0]
    assert final["resets"] == 1
    k = int(np.argmax(stamps > 30 * 10_000_000))  # first record after the reset
    np.testing.assert_array_equal(r[k], r[0])  # back at the initial condition
    # sim time never jumps back: the state the reset replaced (never stepped) has no record
    steps = np.diff(stamps) / 10_000_000
    assert sorted(set(steps)) == [1.0, 2.0] and list(steps).count(2.0) == 1
    assert steps[k - 1] == 2.0


def test_free_running_counts_records_a_full_queue_drops():
    out = Out(capacity=20)
    final = run_loop(spec(0.3, FREE_RUNNING, real_time_factor=20.0), out, Inbox(out))
    assert final["steps"] == 30
    assert out.records == 20 and final["record_overflows"] == 10


def test_the_record_layout_refuses_a_record_of_another_robot():
    with pytest.raises(ValueError, match="10 links"):
        layout_for(10).unpack(np.zeros(layout_for(4).size).tobytes())


# ------------------------------------------------------------ pacing with a fake clock
class FakeClock:
    """Monotonic seconds that move only when slept through, plus 1 us per reading (so a spin
    to a deadline ends); ``stalls`` maps a wall time to an extra jump taken there once."""

    def __init__(self, stalls: dict[float, float] | None = None) -> None:
        self.t = 0.0
        self.stalls = dict(stalls or {})

    def __call__(self) -> float:
        self.t += 1e-6
        return self.t

    def sleep(self, dt_s: float) -> None:
        self.t += max(0.0, dt_s)
        for at in [a for a in self.stalls if self.t >= a]:
            self.t += self.stalls.pop(at)


def paced(duration_s: float, clock: FakeClock, inbox=None, **kw) -> tuple[dict, Out]:
    out = Out()
    final = run_loop(spec(duration_s, FREE_RUNNING), out, inbox or Inbox(out), clock=clock,
                     sleep=clock.sleep, **kw)
    return final, out


def test_free_running_is_paced_to_the_deadlines_in_real_time():
    clock = FakeClock()
    final, out = paced(1.0, clock)
    lay = layout_for(10)
    m = out.matrix(lay)
    assert final["steps"] == 100 and final["late"] == 0 and final["late_periods"] == 0
    # each period's work started at its deadline k P (anchor 0 + a few fake microseconds),
    # less than the spin margin late
    wall = m[:, lay.slices["wall_s"]][:, 0]
    lateness = m[:, lay.slices["lateness_s"]][:, 0]
    np.testing.assert_allclose(wall, 0.01 * np.arange(1, 101), atol=1e-4)
    assert (lateness >= 0.0).all() and (lateness < 1e-4).all()
    assert final["sim_time_s"] / final["wall_s"] == pytest.approx(1.0, rel=2e-3)


def test_a_stall_is_caught_up_and_every_late_period_of_the_burst_counts():
    # 35 ms lost before the period due at 0.21 s: it and the next three are stepped at once
    # at about 0.245 s; a period is late when its state is ready after the next one was due,
    # so the periods due at 0.21 s (next 0.22) and 0.22 s (next 0.23) are late, 0.23 s (next
    # 0.24) too, 0.24 s (next 0.25) is not
    clock = FakeClock({0.2099: 0.035})
    final, out = paced(1.0, clock)
    assert final["steps"] == 100 and final["late_periods"] == 0
    assert final["late"] == 3
    lay = layout_for(10)
    lateness = out.matrix(lay)[:, lay.slices["lateness_s"]][:, 0]
    assert lateness.max() == pytest.approx(0.035, abs=2e-4)
    assert final["sim_time_s"] / final["wall_s"] == pytest.approx(1.0, rel=2e-3)


def test_a_lag_beyond_max_lag_is_dropped_and_counted_not_caught_up():
    # 200 ms lost: at most 1 + ceil(max_lag_s / P) = 6 periods are stepped at once, the rest
    # of the lag (15 periods) is dropped: the real-time factor falls below 1
    clock = FakeClock({0.2099: 0.2})
    final, _ = paced(1.0, clock)
    assert final["late_periods"] == 15
    assert final["steps"] == 100
    assert final["sim_time_s"] / final["wall_s"] == pytest.approx(1.0 / 1.15, rel=5e-3)


class TimedInbox:
    """Events handed over at fake wall times."""

    def __init__(self, clock: FakeClock, events: list[tuple[float, tuple]]) -> None:
        self.clock = clock
        self.events = sorted(events, key=lambda e: e[0])

    def get_many_nowait(self):
        due = [e for at, e in self.events if self.clock.t >= at]
        if not due:
            raise queue.Empty
        self.events = [(at, e) for at, e in self.events if self.clock.t < at]
        return due


def test_a_pause_holds_the_loop_and_the_restart_is_not_caught_up():
    clock = FakeClock()
    inbox = TimedInbox(clock, [(0.3, ("pause", True)), (0.8, ("pause", False))])
    final, out = paced(1.0, clock, inbox=inbox)
    lay = layout_for(10)
    stamps = out.matrix(lay)[:, lay.slices["stamp_ns"]][:, 0]
    assert final["steps"] == 100 and final["late"] == 0 and final["late_periods"] == 0
    np.testing.assert_array_equal(stamps, np.arange(100) * 10_000_000)  # no jump in sim time
    # 0.5 s paused; the restart is anchored anew: its first period is due one period later
    assert final["wall_s"] == pytest.approx(1.51, abs=1e-3)


def test_the_loop_ends_when_its_parent_is_gone():
    clock = FakeClock()
    final, out = paced(0.0, clock, parent_alive=lambda: clock.t < 1.0)  # 0: until told
    # checked every STATS_PERIOD_S (0.5 s): gone at 1.0 s, noticed by 1.5 s
    assert 100 <= final["steps"] <= 151
    assert out.events("stopped")
