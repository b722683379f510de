#!/usr/bin/env python3
"""What making one published message costs: rclpy message objects vs the byte encoders.

For each message the nodes publish besides the state (``manipulability_detail``,
``side_forces``, ``wheel_slip``, ``/diagnostics``, ``goal_accepted``), two ways side by side in
this one process, alternating, ``--repeats`` times:

* ``objects``: what the nodes did before: fill (or build) the message object with
  :mod:`snake_msgs_py.conversions` and serialize it with rclpy's ``serialize_message`` (the
  conversion to C and the serialization that ``Publisher.publish(msg)`` does);
* ``bytes``: the :mod:`snake_msgs_py.cdr` encoder, whose bytes ``Publisher.publish`` takes as
  they are.

Printed: a Markdown table of the median over the repeats of the mean time per message [us]
(each repeat times ``--calls`` messages in a row). Nothing is asserted. From the repository
root:

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python bench/bench_encode.py
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def cases(n_wheels: int) -> list[tuple[str, object, object]]:
    """(message, objects way, bytes way): functions of the call index."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from snake_msgs_py import cdr
    from snake_msgs_py import conversions as cx

    rng = np.random.default_rng(1)
    detail = rng.normal(size=8).tolist()
    forces = rng.normal(size=n_wheels)
    v_lat, sliding = rng.normal(size=n_wheels), rng.random(n_wheels) < 0.5
    # the simulator's status: its counters and timing values (~30 key/value pairs)
    values = {f"counter_{i}": i * 37 for i in range(12)} | {
        f"value_{i}_ms": f"{0.1234 * i:.4f}" for i in range(14)} | {
        "pid": 12345, "mode": "lockstep", "paused": False, "connected": True}
    diag = ("simulator: simulator", "snake_sim", "ok", "lockstep, t = 12.34 s")

    msg_detail, msg_f, msg_slip = Float64MultiArray(), Float64MultiArray(), Float64MultiArray()
    enc_detail = cdr.LabelledArrayEncoder.labelled("manipulability", 8)
    enc_f = cdr.LabelledArrayEncoder.labelled("wheel", n_wheels)
    enc_slip = cdr.WheelSlipEncoder(n_wheels)
    t0 = 1_700_000_000_000_000_000
    return [
        ("manipulability_detail (8 values)",
         lambda k: serialize_message(cx.fill_labelled_array(msg_detail, detail,
                                                            "manipulability")),
         lambda k: enc_detail.encode(detail)),
        (f"side_forces (n = {n_wheels})",
         lambda k: serialize_message(cx.fill_labelled_array(msg_f, forces, "wheel")),
         lambda k: enc_f.encode(forces)),
        (f"wheel_slip (2 x {n_wheels})",
         lambda k: serialize_message(cx.fill_wheel_slip(msg_slip, v_lat, sliding)),
         lambda k: enc_slip.encode(v_lat, sliding)),
        (f"diagnostics ({len(values)} values)",
         lambda k: serialize_message(cx.diagnostics_msg(cx.time_msg(t0 + k), *diag, values)),
         lambda k: cdr.diagnostics_bytes(t0 + k, *diag, values)),
        ("goal_accepted (Header)",
         lambda k: serialize_message(cx.goal_ack_msg(t0 + k, "/controller")),
         lambda k: cdr.goal_ack_bytes(t0 + k, "/controller")),
    ]


def per_call_us(fn, calls: int) -> float:
    t = time.perf_counter()
    for k in range(calls):
        fn(k)
    return 1e6 * (time.perf_counter() - t) / calls


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--wheels", type=int, default=10)
    args = ap.parse_args(argv)
    rows = []
    for name, objects, raw in cases(args.wheels):
        for fn in (objects, raw):  # warm up
            per_call_us(fn, 200)
        a, b = [], []
        for _ in range(args.repeats):
            a.append(per_call_us(objects, args.calls))
            b.append(per_call_us(raw, args.calls))
        rows.append((name, statistics.median(a), statistics.median(b)))
    print(f"median of {args.repeats} repeats x {args.calls} messages, us per message\n")
    print("| message | objects + serialize_message [us] | byte encoder [us] | ratio |")
    print("|---|---:|---:|---:|")
    for name, a, b in rows:
        print(f"| {name} | {a:.2f} | {b:.2f} | {a / b:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
