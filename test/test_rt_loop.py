"""The real-time loop runner (snake_bringup.rt_loop) without processes or DDS."""

from __future__ import annotations

import queue

import numpy as np
import pytest

from snake_bringup.rt_loop import STATUS_CODES, LoopSpec, RecordLayout, run_loop
from snake_model import SnakeParams
from snake_sim.core import SimConfig
from snake_sim.loop import FREE_RUNNING, LOCKSTEP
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

    def matrix(self, layout: RecordLayout) -> np.ndarray:
        return np.array([layout.unpack(i) for i in self.items if isinstance(i, bytes)])


def lockstep_spec(duration_s: float, **kw) -> LoopSpec:
    return LoopSpec(params=SnakeParams(), sim=SimConfig(), mode=LOCKSTEP, rt_priority=0,
                    duration_s=duration_s, **kw)


def test_lockstep_records_equal_the_offline_experiment_bit_for_bit():
    out = Out()
    final = run_loop(lockstep_spec(2.0), out, Inbox(out))
    lay = RecordLayout(10)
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
    np.testing.assert_array_equal(v["effort"][1:], run.tau[:-2])
    assert not v["effort"][0].any()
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
    lay = RecordLayout(10)
    cte = out.matrix(lay)[:, lay.slices["cross_track_m"]][:, 0]
    # before the goal the x axis (head near y = 0), after it y = 1: about 1 m to the right
    assert abs(cte[49]) < 0.2 and cte[51] < -0.8


def test_reset_reaches_the_loop():
    out = Out()
    inbox = Inbox(out, [("reset",)], at_period=30)
    final = run_loop(lockstep_spec(0.6), out, inbox)
    lay = RecordLayout(10)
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
    spec = LoopSpec(params=SnakeParams(), sim=SimConfig(), mode=FREE_RUNNING, rt_priority=0,
                    duration_s=0.3, real_time_factor=20.0)
    final = run_loop(spec, out, Inbox(out))
    assert final["steps"] == 30
    assert out.records == 20 and final["record_overflows"] == 10


def test_the_record_layout_refuses_a_record_of_another_robot():
    with pytest.raises(ValueError, match="10 links"):
        RecordLayout(10).unpack(RecordLayout(4).empty().tobytes())
