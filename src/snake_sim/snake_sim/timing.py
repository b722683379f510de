"""Real-time accounting of the simulator node, as pure functions (no rclpy, no clock reads).

* :func:`peers_matched`: whether the matched counts of the simulator's endpoints reach the
  counts it waits for before it starts (``start_*`` parameters).
* :func:`deadline_missed`: whether the first command answering a state came too late: after a
  newer state was published, or more than one control period (wall) after its state.
* :func:`tick_lateness_s`: |actual - scheduled| of one tick of the free-running stepping timer.
* :func:`window_stats_ms`: median (p50), p99 and maximum of a window of durations, in ms.
* :func:`periods_in`: the control periods of a run of a given duration (``stop_at_s``).
* :func:`recorder_allows` and :class:`ProgressWindow`: lockstep flow control on a reader's
  reported progress (the recorder's ``record_progress``, the monitor's ``alpha_m`` stamps).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["PERIODS_RTOL", "ProgressWindow", "peers_matched", "deadline_missed", "periods_in",
           "recorder_allows", "tick_lateness_s", "window_stats_ms"]

#: Relative tolerance of duration / period (a duration of 0.3 s at 0.1 s is 3 periods, not 2).
PERIODS_RTOL = 1e-9


def periods_in(duration_s: float, period_s: float) -> int:
    """N = floor(duration / period) (with :data:`PERIODS_RTOL`): a run of ``duration_s`` is
    the states at t = 0, P, ..., N P, N + 1 of them, the last at or before ``duration_s``
    (30 s at P = 0.01 s: 3000 periods, 3001 states, the last at 30.00 s)."""
    if not period_s > 0.0:
        raise ValueError(f"period_s must be > 0, got {period_s!r}")
    return math.floor(duration_s / period_s * (1.0 + PERIODS_RTOL))



def peers_matched(matched: dict[str, int], wanted: dict[str, int]) -> bool:
    """True when ``matched[k] >= wanted[k]`` for every key of ``wanted``.

    ``matched``: endpoint name -> matched count now (a missing key counts as 0);
    ``wanted``: endpoint name -> count to wait for (0 = do not wait). Raises ValueError for a
    negative wanted count (names the key).
    """
    for key, n in wanted.items():
        if n < 0:
            raise ValueError(f"wanted count of {key!r} must be >= 0, got {n}")
        if matched.get(key, 0) < n:
            return False
    return True


def deadline_missed(stamp_ns: int, latest_state_ns: int, latency_s: float,
                    period_wall_s: float) -> bool:
    """Whether the first command answering the state ``stamp_ns`` missed its deadline.

    The deadline of a state's answer is the next state: the command misses it when a newer
    state had been published already when it arrived (``stamp_ns < latest_state_ns``), or when
    it arrived more than one control period of wall time (``period_wall_s`` = control period /
    real-time factor) after its state was published (``latency_s``), i.e. after the next state
    was due. Raises ValueError for a period <= 0.
    """
    if not period_wall_s > 0.0:
        raise ValueError(f"period_wall_s must be > 0, got {period_wall_s!r}")
    return stamp_ns < latest_state_ns or latency_s > period_wall_s


def recorder_allows(state_ns: int, recorded_ns: int, window_ns: int) -> bool:
    """Whether a lockstep simulator may step past the state ``state_ns`` [ns].

    ``recorded_ns``: the newest state the recorder reports written (-1: none yet);
    ``window_ns``: how far past it the simulator may run (0: no recorder to wait for). The state
    ``state_ns`` is already published; stepping past it makes it one more unrecorded state, so it
    is allowed while ``state_ns - recorded_ns <= window_ns``.
    """
    if window_ns <= 0:
        return True
    return state_ns - recorded_ns <= window_ns


class ProgressWindow:
    """Lockstep flow control on one reader's reported progress (no clock reads: ``now_s`` is
    passed in).

    The simulator steps past the state ``state_ns`` only while at most ``window_ns`` of states
    are past the newest one the reader reports done (:func:`recorder_allows`); when the reader
    reports nothing for ``timeout_s`` (wall) of waiting, it steps on (the reader may then miss
    states) until the reader is within the window again. ``window_ns`` 0: never waits.

    Attributes:
        progress_ns: the newest state reported done (-1: none yet).
        waits: waits begun (the window was full); ``expired``: waits given up on.
    """

    GO, WAIT, EXPIRED = "go", "wait", "expired"

    def __init__(self, window_ns: int, timeout_s: float) -> None:
        self.window_ns = int(window_ns)
        self.timeout_s = float(timeout_s)
        self.progress_ns = -1
        self.waits = 0
        self.expired = 0
        self._since: float | None = None
        self._gave_up = False

    def report(self, stamp_ns: int) -> bool:
        """The reader is done with the state ``stamp_ns``; True when that is progress."""
        if stamp_ns <= self.progress_ns:
            return False
        self.progress_ns = stamp_ns
        return True

    def verdict(self, state_ns: int, now_s: float) -> str:
        """Whether stepping past ``state_ns`` at wall time ``now_s`` may go on: ``GO``;
        ``WAIT`` (the window is full); ``EXPIRED`` (full, but nothing was reported for
        ``timeout_s``: step on; returned once per wait, ``GO`` after it until the reader is
        within the window again and a new wait can begin)."""
        if recorder_allows(state_ns, self.progress_ns, self.window_ns):
            self._since = None
            self._gave_up = False
            return self.GO
        if self._since is None:
            self._since = now_s
            self.waits += 1
        if now_s - self._since < self.timeout_s:
            return self.WAIT
        if self._gave_up:
            return self.GO
        self._gave_up = True
        self.expired += 1
        return self.EXPIRED


def tick_lateness_s(now_s: float, anchor_s: float, periods_done: int,
                    period_wall_s: float) -> float:
    """|actual - scheduled| time [s] of a free-running stepping tick.

    Period ``k`` (1, 2, ...) of free running is due at ``anchor_s + k * period_wall_s``; a tick
    at ``now_s`` after ``periods_done`` periods is scheduled for the next one,
    ``anchor_s + (periods_done + 1) * period_wall_s``. A stall shows in full (a tick three
    periods late gives 3 x period), an early tick as a positive value too.
    """
    return abs(now_s - (anchor_s + (periods_done + 1) * period_wall_s))


def window_stats_ms(samples_s: Iterable[float]) -> dict[str, float]:
    """``samples`` (count), ``median_ms`` (p50), ``p99_ms``, ``max_ms`` of durations [s].

    NaN statistics without samples.
    """
    a = np.asarray(list(samples_s), dtype=np.float64) * 1e3
    if a.size == 0:
        nan = float("nan")
        return dict(samples=0, median_ms=nan, p99_ms=nan, max_ms=nan)
    return dict(samples=int(a.size), median_ms=float(np.median(a)),
                p99_ms=float(np.percentile(a, 99.0)), max_ms=float(a.max()))
