#!/usr/bin/env python3
"""Which Foxglove WebSocket server library serves which clients, and at what cost.

The two maintained Python options for the bridge (docs/foxglove.md, "Why this server"):

* ``sdk``: foxglove-sdk's ``start_server`` (Rust), fed with ``Channel.log``;
* ``ws``: foxglove-websocket's ``FoxgloveServer`` (asyncio) as the bridge runs it
  (:class:`snake_tools.foxglove_ws.FoxgloveWsServer`, both subprotocol names accepted).

For each: the handshake a client gets when it offers only ``foxglove.websocket.v1``, only
``foxglove.sdk.v1``, both, or an unrelated name (the accepted subprotocol, or the HTTP status
of the refusal); then one client in a child process (offering a name the server accepts)
subscribes to one channel, the server sends ``--rate`` messages a second of ``--size`` bytes
for ``--seconds``, and the report gives the server process's CPU time (user + system) per
message and as a share of a core, and what the client received. Nothing is asserted.

    make venv && .venv/bin/python bench/bench_foxglove_servers.py [--seconds 5 --rate 900]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import textwrap
import time

OFFERS = {
    "v1 only": ["foxglove.websocket.v1"],
    "sdk.v1 only": ["foxglove.sdk.v1"],
    "both": ["foxglove.websocket.v1", "foxglove.sdk.v1"],
    "other": ["example.v1"],
}

_CLIENT = textwrap.dedent("""
    import asyncio, json, struct, sys, time
    import websockets
    async def main(port, proto, seconds):
        n = nbytes = 0
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[proto],
                                      max_size=None) as ws:
            chan = None
            while chan is None:
                msg = json.loads(await ws.recv())
                if msg.get("op") == "advertise" and msg["channels"]:
                    chan = msg["channels"][0]["id"]
            await ws.send(json.dumps({"op": "subscribe",
                                      "subscriptions": [{"id": 1, "channelId": chan}]}))
            print("subscribed", flush=True)
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    frame = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == 1:
                    n += 1
                    nbytes += len(frame) - 13
        print(json.dumps({"received": n, "bytes": nbytes}), flush=True)
    asyncio.run(main(int(sys.argv[1]), sys.argv[2], float(sys.argv[3])))
""")


async def _handshake(port: int, offer: list[str]) -> str:
    import websockets

    try:
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=offer,
                                      open_timeout=5) as ws:
            return f"accepted ({ws.subprotocol})" if ws.subprotocol else "no subprotocol"
    except websockets.exceptions.InvalidStatus as exc:
        return f"HTTP {exc.response.status_code}"
    except (websockets.exceptions.InvalidHandshake, OSError) as exc:
        return f"refused ({type(exc).__name__})"


class _SdkServer:
    name = "foxglove-sdk 0.30.3 start_server"

    def __init__(self) -> None:
        import foxglove

        self.ctx = foxglove.Context()
        self.channel = foxglove.Channel(
            "/bench", schema=foxglove.Schema(name="std_msgs/msg/String", encoding="ros2msg",
                                             data=b"string data\n"),
            message_encoding="cdr", context=self.ctx)
        self.server = foxglove.start_server(name="bench", host="127.0.0.1", port=0,
                                            context=self.ctx)
        self.port = int(self.server.port)

    def log(self, data: bytes, t_ns: int) -> None:
        self.channel.log(data, log_time=t_ns)

    def stop(self) -> None:
        self.server.stop()


class _WsServer:
    name = "foxglove-websocket 0.1.4 (snake_tools.foxglove_ws)"

    def __init__(self) -> None:
        from snake_tools.foxglove_ws import ClientInbox, FoxgloveWsServer

        self.server = FoxgloveWsServer("127.0.0.1", 0, "bench", capabilities=[],
                                       supported_encodings=[], inbox=ClientInbox(10))
        self.port = self.server.start()
        self.chan = self.server.add_channel("/bench", encoding="cdr",
                                            schema_name="std_msgs/msg/String",
                                            schema=b"string data\n", schema_encoding="ros2msg")

    def log(self, data: bytes, t_ns: int) -> None:
        self.server.log(self.chan, data, t_ns)

    def stop(self) -> None:
        self.server.stop()


def _run(cls, seconds: float, rate_hz: float, size: int) -> dict:
    server = cls()
    out = {"server": server.name}
    out["handshakes"] = {k: asyncio.run(_handshake(server.port, v)) for k, v in OFFERS.items()}
    proto = next(v[0] for k, v in OFFERS.items() if out["handshakes"][k].startswith("accepted"))
    client = subprocess.Popen([sys.executable, "-c", _CLIENT, str(server.port), proto,
                               str(seconds + 1.0)], stdout=subprocess.PIPE, text=True)
    assert client.stdout.readline().strip() == "subscribed"
    time.sleep(0.3)  # the subscription reaches the server
    payload = b"\x00\x01\x00\x00" + bytes(size - 4)
    period = 1.0 / rate_hz
    sent = 0
    c0, t0 = os.times(), time.monotonic()
    next_t = t0
    while time.monotonic() - t0 < seconds:
        server.log(payload, time.time_ns())
        sent += 1
        next_t += period
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    wall = time.monotonic() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    received = json.loads(client.stdout.readline())
    client.wait(10)
    server.stop()
    out.update(sent=sent, wall_s=round(wall, 2), cpu_share_of_core=round(cpu / wall, 3),
               cpu_us_per_message=round(1e6 * cpu / sent, 1), **received)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rate", type=float, default=900.0, help="messages per second")
    parser.add_argument("--size", type=int, default=300, help="bytes per message")
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; {args.rate:g} msg/s of {args.size} B "
          f"for {args.seconds:g} s")
    for cls in (_SdkServer, _WsServer):
        print(json.dumps(_run(cls, args.seconds, args.rate, args.size)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
