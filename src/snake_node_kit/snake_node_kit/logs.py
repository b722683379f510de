"""Throttled warnings that cost nothing while they are suppressed.

rclpy's ``logger.warn(msg, throttle_duration_sec=...)`` looks up its caller's source file and
line (``inspect.getframeinfo``, which reads the file) on every call, also when the throttle
then drops the message: about half a millisecond per call on this suite's machines. A node
that warns once per period while it is overloaded (a command timeout at 1 kHz) so spends
half its period on warnings nobody sees, which overloads it further. :class:`ThrottledLogger`
decides first, per call site (code object and line, from the calling frame), and only then
calls rclpy, at most once per period.
"""

from __future__ import annotations

import sys
import time

__all__ = ["ThrottledLogger"]

#: Call-site keys kept before the table is cleared (warn_distinct keys by text too).
_MAX_KEYS = 256


class ThrottledLogger:
    """``warn`` / ``error`` of an rclpy logger, throttled per call site (wall, monotonic)."""

    __slots__ = ("_logger", "_last")

    def __init__(self, logger) -> None:
        self._logger = logger
        self._last: dict[tuple, float] = {}

    def _due(self, throttle_duration_sec: float, text: str | None = None) -> bool:
        frame = sys._getframe(2)  # the caller of warn / error
        key = (frame.f_code, frame.f_lineno, text)
        if len(self._last) > _MAX_KEYS:  # distinct texts: forget old ones rather than grow
            self._last.clear()
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < throttle_duration_sec:
            return False
        self._last[key] = now
        return True

    # rclpy keys a logger's state by the line that calls it and refuses a second severity
    # from one line ("Logger severity cannot be changed between calls"): one line per level
    def warn(self, message: str, throttle_duration_sec: float = 1.0) -> bool:
        """Log ``message`` as a warning unless this call site logged less than
        ``throttle_duration_sec`` ago; returns whether it was logged."""
        if not self._due(throttle_duration_sec):
            return False
        self._logger.warning(message)
        return True

    def warn_distinct(self, message: str, throttle_duration_sec: float = 1.0) -> bool:
        """As :meth:`warn`, throttled per call site *and text*: a different message from the
        same line is logged at once (a rejected goal names its own problem; the next one, with
        another problem, must not be swallowed), only repeats of one text are throttled."""
        if not self._due(throttle_duration_sec, message):
            return False
        self._logger.warning(message)
        return True

    def error(self, message: str, throttle_duration_sec: float = 1.0) -> bool:
        """As :meth:`warn`, at error severity."""
        if not self._due(throttle_duration_sec):
            return False
        self._logger.error(message)
        return True
