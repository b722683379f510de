"""The simulator's real-time accounting (snake_sim.timing): pure functions, no DDS timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_sim.timing import (
    ProgressWindow,
    deadline_missed,
    peers_matched,
    periods_in,
    recorder_allows,
    tick_lateness_s,
    window_stats_ms,
)

PERIOD_NS = 10_000_000


def test_peers_matched_needs_every_wanted_count():
    wanted = {"js subscribers": 3, "cmd publishers": 1}
    assert not peers_matched({}, wanted)
    assert not peers_matched({"js subscribers": 3, "cmd publishers": 0}, wanted)
    assert not peers_matched({"js subscribers": 2, "cmd publishers": 1}, wanted)
    assert peers_matched({"js subscribers": 3, "cmd publishers": 1}, wanted)
    assert peers_matched({"js subscribers": 5, "cmd publishers": 2}, wanted)
    assert peers_matched({}, {"js subscribers": 0, "cmd publishers": 0})  # wait for nobody


def test_peers_matched_rejects_a_negative_count():
    with pytest.raises(ValueError, match="'cmd publishers' must be >= 0"):
        peers_matched({}, {"cmd publishers": -1})


@pytest.mark.parametrize(
    "stamp, latest, latency_s, missed",
    [
        (5 * PERIOD_NS, 5 * PERIOD_NS, 0.002, False),   # in time, next state not out yet
        (5 * PERIOD_NS, 5 * PERIOD_NS, 0.010, False),   # exactly at the deadline
        (5 * PERIOD_NS, 5 * PERIOD_NS, 0.0101, True),   # after the next state was due
        (5 * PERIOD_NS, 6 * PERIOD_NS, 0.002, True),    # the next state was published first
        (5 * PERIOD_NS, 9 * PERIOD_NS, 0.050, True),
    ],
)
def test_deadline_missed(stamp, latest, latency_s, missed):
    assert deadline_missed(stamp, latest, latency_s, 0.010) is missed


def test_deadline_scales_with_the_real_time_factor():
    # rtf 2: the next state is due after half a control period of wall time
    assert deadline_missed(0, 0, 0.006, 0.010 / 2.0)
    assert not deadline_missed(0, 0, 0.004, 0.010 / 2.0)


def test_deadline_rejects_a_non_positive_period():
    with pytest.raises(ValueError, match="period_wall_s must be > 0"):
        deadline_missed(0, 0, 0.001, 0.0)


def test_tick_lateness_is_the_distance_to_the_next_due_period():
    anchor, period = 100.0, 0.01
    # period 1 due at 100.01: a tick 0.3 ms late
    assert tick_lateness_s(100.0103, anchor, 0, period) == pytest.approx(3e-4)
    # on time after 41 periods
    assert tick_lateness_s(100.42, anchor, 41, period) == pytest.approx(0.0, abs=1e-12)
    # a stall shows in full: three periods late
    assert tick_lateness_s(100.04, anchor, 0, period) == pytest.approx(0.03)
    # an early tick counts by its distance too
    assert tick_lateness_s(100.0095, anchor, 0, period) == pytest.approx(5e-4)


def test_window_stats_ms():
    s = window_stats_ms([0.001] * 98 + [0.010, 0.020])
    assert s["samples"] == 100
    assert s["median_ms"] == pytest.approx(1.0)
    assert s["max_ms"] == pytest.approx(20.0)
    assert s["p99_ms"] == pytest.approx(np.percentile([1.0] * 98 + [10.0, 20.0], 99.0))
    empty = window_stats_ms([])
    assert empty["samples"] == 0 and all(math.isnan(empty[k])
                                         for k in ("median_ms", "p99_ms", "max_ms"))


def test_recorder_window_allows_stepping_while_the_bag_is_close_enough():
    p = 10_000_000
    assert recorder_allows(50 * p, -1, 0)  # no recorder to wait for
    assert recorder_allows(3 * p, 0, 3 * p)  # 3 states not yet in the bag: allowed
    assert not recorder_allows(4 * p, 0, 3 * p)  # a 4th would be one too many
    assert recorder_allows(2 * p, -1, 3 * p) and not recorder_allows(3 * p, -1, 3 * p)


def test_progress_window_waits_for_the_reader_then_steps_on_after_the_timeout():
    p = PERIOD_NS
    w = ProgressWindow(2 * p, timeout_s=1.0)  # the monitor: 2 states unanswered at most
    assert w.verdict(0, 0.0) == w.GO and w.verdict(p, 0.0) == w.GO  # states 0, 1 unanswered
    assert w.verdict(2 * p, 10.0) == w.WAIT and w.waits == 1  # stepping past 2: one too many
    assert w.verdict(2 * p, 10.9) == w.WAIT and w.waits == 1  # the same wait
    assert w.report(0) and not w.report(0) and not w.report(-1)  # only newer stamps count
    assert w.progress_ns == 0
    assert w.verdict(2 * p, 11.0) == w.GO  # state 0 answered: 1, 2 unanswered
    assert w.verdict(3 * p, 20.0) == w.WAIT and w.waits == 2  # a new wait, timed anew
    assert w.verdict(3 * p, 20.99) == w.WAIT
    assert w.verdict(3 * p, 21.0) == w.EXPIRED and w.expired == 1  # no progress for 1 s
    assert w.verdict(4 * p, 21.0) == w.GO and w.verdict(9 * p, 30.0) == w.GO  # steps on
    assert w.expired == 1 and w.waits == 2  # one warning per wait given up
    w.report(8 * p)  # the reader is back within the window: it is waited for again
    assert w.verdict(10 * p, 30.0) == w.GO
    assert w.verdict(11 * p, 30.0) == w.WAIT and w.waits == 3
    off = ProgressWindow(0, timeout_s=1.0)  # no reader to wait for
    assert all(off.verdict(k * p, 0.0) == off.GO for k in range(100)) and off.waits == 0


@pytest.mark.parametrize("duration_s, period_s, periods", [
    (30.0, 0.01, 3000),  # make demo: 3001 states, the last at 30.00 s
    (0.5, 0.01, 50), (0.3, 0.1, 3), (0.255, 0.01, 25), (0.009, 0.01, 0), (1.0, 0.001, 1000),
])
def test_periods_in_a_duration_end_at_or_before_it(duration_s, period_s, periods):
    assert periods_in(duration_s, period_s) == periods
    assert periods * period_s <= duration_s * (1 + 1e-9)
    assert (periods + 1) * period_s > duration_s


def test_periods_in_refuses_a_period_that_is_not_positive():
    with pytest.raises(ValueError, match="period_s must be > 0, got -0.01"):
        periods_in(1.0, -0.01)
