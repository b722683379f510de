"""CPU accounting of a node: its own computation against everything the process spends.

A node wraps its own work (the physics step, the control law, the sigma2 search, the bag
write) in :meth:`CpuMeter.work`; ``/diagnostics`` then carry ``cpu_s`` (CPU time of the
process since the meter was made) and ``work_cpu_s`` (CPU time of the wrapped work, of the
calling thread). Their difference is what the process spent on transport, executor,
message conversion and logging. In a composed process (all nodes in one), ``cpu_s`` is the
process total in every node's report and ``work_cpu_s`` each node's own.
"""

from __future__ import annotations

import time

__all__ = ["CpuMeter"]


class CpuMeter:
    """CPU seconds of the process and of a node's own work (``time.thread_time``)."""

    __slots__ = ("work_s", "_start_s", "_t0")

    def __init__(self) -> None:
        self.work_s = 0.0
        self._start_s = time.process_time()
        self._t0 = 0.0

    def start(self) -> None:
        """Begin a stretch of the node's own work (pair with :meth:`stop`)."""
        self._t0 = time.thread_time()

    def stop(self) -> None:
        """End the stretch begun by :meth:`start` and add its CPU time."""
        self.work_s += time.thread_time() - self._t0

    def values(self) -> dict[str, str]:
        """``cpu_s`` and ``work_cpu_s`` as diagnostics values (microsecond resolution)."""
        return {"cpu_s": f"{time.process_time() - self._start_s:.6f}",
                "work_cpu_s": f"{self.work_s:.6f}"}
