#!/usr/bin/env python3
"""What the live scene holds: a census of the bridge's ``/scene`` over a running suite.

Connects to a running bridge (``snake-bringup --foxglove PORT``) as a Foxglove client
(``foxglove.websocket.v1``), decodes every ``/scene`` for ``--seconds`` with the advertised
protobuf descriptor, and counts the scenes with the manipulability ellipse (a line in entity
``manipulability``), the alpha_m arrow (an arrow there), the side-force scale text and the
n side-force arrows, and the arrows' drawn lengths. Nothing is asserted.

    snake-bringup --foxglove 8791 --mode free_running --duration 40 &
    .venv/bin/python bench/bench_foxglove_scene.py --port 8791 --seconds 20
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import struct
import time

import numpy as np


def _scene_class(descriptor_set: bytes):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.SceneUpdate"))


async def census(port: int, seconds: float) -> dict:
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=["foxglove.websocket.v1"], max_size=None) as ws:
        scene = None
        while scene is None:
            msg = json.loads(await ws.recv())
            if msg.get("op") == "advertise":
                scene = next((c for c in msg["channels"] if c["topic"] == "/scene"), None)
        cls = _scene_class(base64.b64decode(scene["schema"]))
        await ws.send(json.dumps({"op": "subscribe",
                                  "subscriptions": [{"id": 1, "channelId": scene["id"]}]}))
        counts = dict(scenes=0, ellipse=0, alpha_m_arrow=0, force_scale_text=0)
        arrows, labels = [], set()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(frame, str) or frame[0] != 1:
                continue
            sub, _ = struct.unpack_from("<IQ", frame, 1)
            update = cls.FromString(frame[13:])
            counts["scenes"] += 1
            by_id = {e.id: e for e in update.entities}
            m = by_id.get("manipulability")
            counts["ellipse"] += bool(m and m.lines)
            counts["alpha_m_arrow"] += bool(m and m.arrows)
            if "force_scale" in by_id:
                counts["force_scale_text"] += 1
                labels.add(by_id["force_scale"].texts[0].text)
            arrows += [e.arrows[0].shaft_length + e.arrows[0].head_length
                       for i, e in by_id.items() if i.startswith("side_force_")]
    a = np.array(arrows) if arrows else np.zeros(1)
    return counts | {"side_force_arrow_m": {"median": round(float(np.median(a)), 3),
                                            "p90": round(float(np.percentile(a, 90)), 3),
                                            "max": round(float(a.max()), 3)},
                     "scale_labels": sorted(labels)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=8765)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}")
    try:
        result = asyncio.run(census(args.port, args.seconds))
    except OSError as exc:  # nothing to count (make bench runs every bench without a suite)
        print(f"bench_foxglove_scene: no bridge on 127.0.0.1:{args.port} ({exc}); start "
              f"snake-bringup --foxglove {args.port} first")
        return 0
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
