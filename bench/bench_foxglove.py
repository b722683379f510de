#!/usr/bin/env python3
"""What the Foxglove bridge (snake-foxglove) costs: its CPU time with the shipped forwarding
rates and with every topic at full rate.

For each setting, real processes on their own ROS_DOMAIN_ID (140, loopback): the
simulator (free_running at real-time factor 1, so the state topics run at the control rate,
100 Hz), the controller and the manipulability node with config/snake.yaml, a latched goal,
and the bridge; a WebSocket client in this process (subprotocol foxglove.sdk.v1) subscribes to
every channel the bridge advertises and counts what it receives. Over ``--seconds`` of wall
time it reports the bridge's CPU time (user + system, from /proc) as a share of one core, the
messages and bytes the client received per second, and the CPU time per forwarded message.
Nothing is asserted; the table is printed (and goes into docs/foxglove.md).

    make venv && AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python bench/bench_foxglove.py   # ~1 min
    ... bench/bench_foxglove.py --seconds 20

It runs the installed packages (their numba caches are warm; a source tree on PYTHONPATH
would compile the kernels first).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import re
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "snake.yaml"
DOMAIN = 140
SUBPROTOCOL = "foxglove.sdk.v1"

_GOAL = textwrap.dedent("""
    import signal, rclpy
    from rclpy.signals import SignalHandlerOptions
    from snake_msgs_py import conventions as cv, conversions as cx
    from nav_msgs.msg import Path
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    n = rclpy.create_node("bench_goal")
    p = n.create_publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    p.publish(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]]))
    while not stop:
        rclpy.spin_once(n, timeout_sec=0.1)
""")


def env_for(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    return env


def start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as out:
        return subprocess.Popen([sys.executable, *args], stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env_for(DOMAIN))


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process [s] (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def client(port: int, seconds: float, pid: int) -> dict:
    """Subscribe to every channel; count messages and bytes over ``seconds`` of wall time."""
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        channels: dict[int, str] = {}
        deadline = time.monotonic() + 20.0
        while len(channels) < 13 and time.monotonic() < deadline:
            frame = await asyncio.wait_for(ws.recv(), timeout=20.0)
            if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                channels.update({c["id"]: c["topic"] for c in json.loads(frame)["channels"]})
        subs = [{"id": i, "channelId": cid} for i, cid in enumerate(channels, start=1)]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        topic_of = {s["id"]: channels[s["channelId"]] for s in subs}
        state = next(s["id"] for s in subs if channels[s["channelId"]] == "/joint_states")
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # until the loop runs
            frame = await asyncio.wait_for(ws.recv(), timeout=60.0)
            if isinstance(frame, bytes) and struct.unpack_from("<I", frame, 1)[0] == state:
                break
        await asyncio.sleep(1.0)
        counts: dict[str, int] = {}
        size = 0
        cpu0, t0 = cpu_s(pid), time.monotonic()
        end = t0 + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=left)
            except TimeoutError:
                break
            if isinstance(frame, bytes) and frame[0] == 0x01:
                topic = topic_of[struct.unpack_from("<I", frame, 1)[0]]
                counts[topic] = counts.get(topic, 0) + 1
                size += len(frame)
        cpu1, t1 = cpu_s(pid), time.monotonic()
    wall = t1 - t0
    n = sum(counts.values())
    return {"wall_s": wall, "cpu_share": (cpu1 - cpu0) / wall, "msgs_per_s": n / wall,
            "kib_per_s": size / 1024 / wall, "cpu_us_per_msg": (cpu1 - cpu0) / max(n, 1) * 1e6,
            "per_topic_hz": {t: c / wall for t, c in sorted(counts.items())}}


def run_setting(tmp: Path, name: str, full_rate: bool, seconds: float) -> dict:
    import yaml

    config = yaml.safe_load(CONFIG.read_text())
    config["simulator"]["ros__parameters"]["mode"] = "free_running"
    fox = config["foxglove"]["ros__parameters"]
    fox["port"] = 0
    if full_rate:
        fox["rate_hz"] = {k: 0.0 for k in fox["rate_hz"]}
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config))
    params = ["--ros-args", "--params-file", str(path)]
    sim_time = ["-p", "use_sim_time:=true"]
    log = tmp / f"{name}-foxglove.log"
    procs = [
        start(["-m", "snake_tools.foxglove_bridge", *params, *sim_time], log),
        start(["-c", _GOAL], tmp / f"{name}-goal.log"),
        start(["-m", "snake_controller.node", *params, *sim_time], tmp / f"{name}-ctl.log"),
        start(["-m", "snake_controller.manipulability_node", *params, *sim_time],
              tmp / f"{name}-man.log"),
        start(["-m", "snake_sim.node", *params], tmp / f"{name}-sim.log"),
    ]
    try:
        deadline = time.monotonic() + 60.0
        while not (m := re.search(r"listening on ws://127\.0\.0\.1:(\d+)",
                                  log.read_text(errors="replace"))):
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise RuntimeError(f"the bridge did not start:\n{log.read_text()}")
            time.sleep(0.05)
        return asyncio.run(client(int(m.group(1)), seconds, procs[0].pid))
    finally:
        for p in reversed(procs):
            stop(p)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="measured wall time per setting")
    args = ap.parse_args(argv)
    print(f"# bench_foxglove on {platform.node()} ({os.cpu_count()} cores), load "
          f"{os.getloadavg()[0]:.2f}; {args.seconds:g} s per setting")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-foxglove-") as tmp:
        for name, full in (("shipped rates", False), ("full rate", True)):
            r = run_setting(Path(tmp), name.replace(" ", "-"), full, args.seconds)
            rows.append((name, r))
    print("| setting | bridge CPU [% of a core] | forwarded [msg/s] | [KiB/s] | "
          "CPU per forwarded message [us] |")
    print("|---|---|---|---|---|")
    for name, r in rows:
        print(f"| {name} | {100 * r['cpu_share']:.1f} | {r['msgs_per_s']:.0f} | "
              f"{r['kib_per_s']:.0f} | {r['cpu_us_per_msg']:.0f} |")
    for name, r in rows:
        rates = ", ".join(f"{t} {hz:.0f}" for t, hz in r["per_topic_hz"].items())
        print(f"# {name}: received per topic [Hz]: {rates}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
