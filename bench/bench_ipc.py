#!/usr/bin/env python3
"""The hand-off from the loop process to its edge: what one record costs the loop.

A producer process paced at ``--rate-hz`` (1 kHz; SCHED_FIFO 50 where allowed, like the
real-time loop) hands one period record (``--values`` float64, n = 10's record by default) per
period to a consumer process that drains every 5 ms, as snake-realtime's edge does. Measured
on the producer, per record: the time of the hand-off call(s) (p50, p99, max, in us), and
records lost. Candidates, one after another in one run, alternating ``--rounds`` times:

* ``faster_fifo``: ``faster_fifo.Queue.put_nowait(bytes)`` (a circular buffer in shared memory
  behind a process-shared mutex; pickles the bytes object);
* ``mp_queue``: ``multiprocessing.Queue.put_nowait`` (a pipe fed by a thread of the producer);
* ``iceoryx2``: ``loan_uninit`` / ``write_payload`` / ``send`` of a ctypes array (lock-free
  shared-memory queues; only when the package is installed: it is not in requirements.txt).

``--hogs 2`` adds two CPU-bound processes beside. Nothing is asserted; a Markdown table is
printed (it goes into docs/ros.md).

    .venv/bin/python bench/bench_ipc.py                 # ~1 min
    .venv/bin/python bench/bench_ipc.py --hogs 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import queue
import time

import numpy as np

SERVICE = "snake/bench_ipc"


def _fifo(priority: int) -> str:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO {priority}"
    except (AttributeError, PermissionError, OSError):
        return "normal"


def _hog() -> None:  # pragma: no cover - a CPU burner
    while True:
        pass


def _consumer(kind: str, q, n_values: int, stop, counts) -> None:
    got = 0
    if kind == "iceoryx2":
        import ctypes

        import iceoryx2 as iox2

        rec_type = ctypes.c_double * n_values
        node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        svc = (node.service_builder(iox2.ServiceName.new(SERVICE))
               .publish_subscribe(rec_type).subscriber_max_buffer_size(8192).open_or_create())
        sub = svc.subscriber_builder().buffer_size(8192).create()
        counts[1] = 1
        while not stop.is_set():
            while (sample := sub.receive()) is not None:
                np.frombuffer(bytes(sample.payload().contents), dtype=np.float64)
                got += 1
            time.sleep(0.005)
        while (sample := sub.receive()) is not None:
            got += 1
    else:
        counts[1] = 1
        while True:
            items = []
            try:
                if kind == "faster_fifo":
                    items = q.get_many_nowait(max_messages_to_get=10000)
                else:
                    while len(items) < 10000:
                        items.append(q.get_nowait())
            except queue.Empty:
                pass
            for item in items:
                np.frombuffer(item, dtype=np.float64)
            got += len(items)
            if stop.is_set() and not items:
                break
            time.sleep(0.005)
    counts[0] = got


def run(kind: str, *, n_values: int, rate_hz: float, seconds: float, hogs: int) -> dict:
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    counts = ctx.Array("q", 2)
    q = None
    if kind == "faster_fifo":
        import faster_fifo

        q = faster_fifo.Queue(max_size_bytes=16 * 1024 * 1024)
    elif kind == "mp_queue":
        q = ctx.Queue()
    send = None
    if kind == "iceoryx2":
        import ctypes

        import iceoryx2 as iox2

        rec_type = ctypes.c_double * n_values
        node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        svc = (node.service_builder(iox2.ServiceName.new(SERVICE))
               .publish_subscribe(rec_type).subscriber_max_buffer_size(8192).open_or_create())
        pub = svc.publisher_builder().create()
        rec_c = rec_type()

        def send(rec: np.ndarray) -> None:
            ctypes.memmove(rec_c, rec.ctypes.data, rec.nbytes)
            pub.loan_uninit().write_payload(rec_c).send()
    consumer = ctx.Process(target=_consumer, args=(kind, q, n_values, stop, counts))
    consumer.start()
    burners = [ctx.Process(target=_hog, daemon=True) for _ in range(hogs)]
    for b in burners:
        b.start()
    while counts[1] == 0:
        time.sleep(0.01)
    time.sleep(0.2)
    sched = _fifo(50)
    rec = np.arange(n_values, dtype=np.float64)
    period = 1.0 / rate_hz
    total = int(seconds * rate_hz)
    cost = np.empty(total)
    lost = 0
    t_next = time.monotonic() + period
    for k in range(total):
        rest = t_next - time.monotonic() - 150e-6
        if rest > 0:
            time.sleep(rest)
        while time.monotonic() < t_next:
            pass
        rec[0] = k
        t0 = time.perf_counter()
        if send is not None:
            send(rec)
        else:
            try:
                q.put_nowait(rec.tobytes())
            except queue.Full:
                lost += 1
        cost[k] = time.perf_counter() - t0
        t_next += period
    if sched != "normal":
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    stop.set()
    consumer.join(timeout=30)
    for b in burners:
        b.terminate()
    us = cost * 1e6
    return dict(kind=kind, sched=sched, hogs=hogs, records=total,
                received=int(counts[0]), lost=lost, p50=float(np.median(us)),
                p99=float(np.percentile(us, 99)), max=float(us.max()))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=8.0)
    p.add_argument("--rate-hz", type=float, default=1000.0)
    p.add_argument("--values", type=int, default=77, help="float64 per record (n = 10: 77)")
    p.add_argument("--hogs", type=int, default=0)
    p.add_argument("--rounds", type=int, default=2)
    args = p.parse_args(argv)
    kinds = ["faster_fifo", "mp_queue"]
    try:
        import iceoryx2  # noqa: F401

        kinds.append("iceoryx2")
    except ImportError:
        pass
    print(f"# bench_ipc ({os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}), {args.values} float64 per record at "
          f"{args.rate_hz:g} Hz, {args.seconds:g} s per run, hogs {args.hogs}\n")
    print("| hand-off | producer | records | received | lost | p50 us | p99 us | max us |")
    print("|---|---|---|---|---|---|---|---|")
    for _ in range(args.rounds):
        for kind in kinds:
            r = run(kind, n_values=args.values, rate_hz=args.rate_hz, seconds=args.seconds,
                    hogs=args.hogs)
            print(f"| {r['kind']} | {r['sched']} | {r['records']} | {r['received']} | "
                  f"{r['lost']} | {r['p50']:.1f} | {r['p99']:.1f} | {r['max']:.0f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
