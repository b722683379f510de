"""The bridge's Foxglove WebSocket listener: one port for every current Foxglove client.

Clients offer one of two names for the same protocol: ``foxglove.websocket.v1`` (Foxglove
Studio 1.x, Lichtblick, ``@foxglove/ws-protocol``'s default) and ``foxglove.sdk.v1`` (the
current Foxglove app and foxglove-sdk servers; Foxglove's stance is that the two are, for now,
the same protocol under a new name). The server is ``foxglove-websocket``'s
:class:`~foxglove_websocket.server.FoxgloveServer` (asyncio, v1 protocol) in a thread of its
own, with the ``websockets`` handshake option ``select_subprotocol`` accepting either name
(:data:`SUBPROTOCOLS`; a client offering neither gets HTTP 400, as from foxglove-sdk);
docs/foxglove.md gives the measurements behind this choice.

Threads: the ROS node calls :meth:`FoxgloveWsServer.log`, :meth:`broadcast_time` and
:meth:`publish_status` from its executor; they only put work on a bounded queue that one
coroutine of the server's event loop sends, in order. Messages of channels no client
subscribes to are dropped before the queue. Client channels and client messages are handed
to the node through :class:`ClientInbox` (under a lock); the node's timer takes them.
"""

from __future__ import annotations

import asyncio
import base64
import logging
import threading
import warnings
from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future
from typing import Any

__all__ = [
    "SUBPROTOCOLS",
    "ClientInbox",
    "FoxgloveWsServer",
    "ServerStartError",
    "select_subprotocol",
]

with warnings.catch_warnings():
    # foxglove-websocket 0.1.4 imports websockets' legacy server (deprecated, still shipped)
    warnings.simplefilter("ignore", DeprecationWarning)
    from foxglove_websocket.server import FoxgloveServer, FoxgloveServerListener
    from foxglove_websocket.types import StatusLevel

#: Subprotocols accepted, in the order of preference when a client offers several.
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
#: Items (messages, times, statuses) waiting to be sent at most; beyond that they are dropped.
SEND_QUEUE = 2000
#: Seconds to wait for the server to bind (or fail to) and to stop.
START_TIMEOUT_S = 10.0

_LEVELS = {"info": StatusLevel.INFO, "warning": StatusLevel.WARNING,
           "error": StatusLevel.ERROR}


class ServerStartError(RuntimeError):
    """The server could not bind its address (the message names host and port)."""


def select_subprotocol(client_offers: Sequence[str], _server_offers: Sequence[str] = ()):
    """The subprotocol for a client offering ``client_offers``: the first of
    :data:`SUBPROTOCOLS` it offers, or None."""
    for name in SUBPROTOCOLS:
        if name in client_offers:
            return name
    return None


def _offered(headers) -> list[str]:
    return [p.strip() for value in headers.get_all("Sec-WebSocket-Protocol")
            for p in value.split(",") if p.strip()]


async def refuse_other_clients(_path: str, request_headers):
    """The handshake's ``process_request``: HTTP 400 to a client offering neither name of
    :data:`SUBPROTOCOLS` (as foxglove-sdk answers), None (go on) otherwise."""
    if select_subprotocol(_offered(request_headers)) is None:
        return (400, [("Content-Type", "text/plain")],
                f"offer one of the subprotocols {', '.join(SUBPROTOCOLS)}\n".encode())
    return None


class ClientInbox(FoxgloveServerListener):
    """What clients advertise and send, kept until the node takes it.

    The server calls these coroutines on its event loop, each within the task of the client's
    connection, which therefore identifies the client (client channel ids are per client).
    """

    def __init__(self, queue_limit: int) -> None:
        self.lock = threading.Lock()
        self.queue_limit = queue_limit
        self.channels: dict[tuple[int, int], tuple[str, str, str]] = {}
        self.messages: deque[tuple[int, int, bytes]] = deque()
        self.overflow = 0
        self.subscribed: set[int] = set()

    @staticmethod
    def _client() -> int:
        return id(asyncio.current_task())

    def on_subscribe(self, server, channel_id: int) -> None:
        self.subscribed.add(channel_id)

    def on_unsubscribe(self, server, channel_id: int) -> None:
        self.subscribed.discard(channel_id)

    async def on_client_advertise(self, server, channel) -> None:
        with self.lock:
            self.channels[(self._client(), channel.get("id"))] = (
                str(channel.get("topic")), str(channel.get("encoding")),
                str(channel.get("schemaName", "")))

    async def on_client_unadvertise(self, server, channel_id: int) -> None:
        with self.lock:
            self.channels.pop((self._client(), channel_id), None)

    async def on_client_message(self, server, channel_id: int, payload: bytes) -> None:
        with self.lock:
            if len(self.messages) >= self.queue_limit:
                self.overflow += 1
                return
            self.messages.append((self._client(), channel_id, bytes(payload)))

    def take(self) -> tuple[list[tuple[tuple[str, str, str] | None, bytes]], int]:
        """The waiting messages with their channel (topic, encoding, schema name; None: not
        advertised) and how many were dropped over the queue limit since the last call."""
        with self.lock:
            out = [(self.channels.get((c, ch)), data) for c, ch, data in self.messages]
            self.messages.clear()
            overflow, self.overflow = self.overflow, 0
        return out, overflow


class FoxgloveWsServer:
    """A Foxglove WebSocket server in its own thread (see the module docstring).

    ``capabilities`` are protocol capability names (``clientPublish``, ``time``).

    Raises (from :meth:`start`):
        ServerStartError: the address cannot be bound.
    """

    def __init__(self, host: str, port: int, name: str, *, capabilities: Sequence[str],
                 supported_encodings: Sequence[str], inbox: ClientInbox) -> None:
        self.host, self.requested_port, self.name = host, int(port), name
        self.inbox = inbox
        self.port: int | None = None
        self.dropped = 0
        self._capabilities = list(capabilities)
        self._encodings = list(supported_encodings)
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever,
                                        name="foxglove-ws", daemon=True)
        self._server: FoxgloveServer | None = None
        self._queue: asyncio.Queue | None = None
        self._pending = 0
        self._pending_lock = threading.Lock()
        self._sender: asyncio.Task | None = None

    # ------------------------------------------------------------------ life cycle

    def start(self) -> int:
        """Bind and serve; the bound port (the requested one, or the one picked for 0)."""
        self._thread.start()
        try:
            self.port = self._call(self._start(), START_TIMEOUT_S)
        except OSError as exc:
            self.stop()
            raise ServerStartError(f"cannot listen on {self.host}:{self.requested_port}: "
                                   f"{exc}") from None
        return self.port

    async def _start(self) -> int:
        logger = logging.getLogger("snake_tools.foxglove_ws")
        logger.setLevel(logging.WARNING)  # the library logs every client message at DEBUG
        server = FoxgloveServer(
            self.host, self.requested_port, self.name, capabilities=self._capabilities,
            supported_encodings=self._encodings, logger=logger,
            server_kwargs={"compression": None, "select_subprotocol": select_subprotocol,
                           "process_request": refuse_other_clients, "max_size": 1 << 21})
        server.set_listener(self.inbox)
        server.start()
        opened = asyncio.ensure_future(server.wait_opened())
        await asyncio.wait([opened, server._task], return_when=asyncio.FIRST_COMPLETED)
        if not opened.done():  # the serving task ended: binding failed
            opened.cancel()
            server._task.result()  # raises the OSError
            raise OSError("the server stopped while starting")
        self._server = server
        self._queue = asyncio.Queue()
        self._sender = asyncio.ensure_future(self._send_loop())
        return int(opened.result().sockets[0].getsockname()[1])

    def _call(self, coro, timeout_s: float):
        fut: Future = asyncio.run_coroutine_threadsafe(coro, self._loop)
        return fut.result(timeout=timeout_s)

    def stop(self) -> None:
        """Close every connection and the listening socket, end the thread (idempotent)."""
        if not self._thread.is_alive():
            return
        if self._server is not None:
            try:
                self._call(self._stop(), START_TIMEOUT_S)
            except (TimeoutError, RuntimeError):
                pass  # the thread is a daemon; the process ends anyway
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(START_TIMEOUT_S)

    async def _stop(self) -> None:
        if self._sender is not None:
            self._sender.cancel()
        server, self._server = self._server, None
        server.close()
        await server.wait_closed()

    # ------------------------------------------------------------------ channels

    def add_channel(self, topic: str, *, encoding: str, schema_name: str, schema: bytes,
                    schema_encoding: str) -> int:
        """Advertise a channel; its id. ``schema`` is text for ``ros2msg`` and binary (sent
        base64, as the protocol says) for ``protobuf``."""
        text = (base64.b64encode(schema).decode("ascii") if schema_encoding == "protobuf"
                else schema.decode("utf-8"))
        channel = {"topic": topic, "encoding": encoding, "schemaName": schema_name,
                   "schema": text, "schemaEncoding": schema_encoding}
        return int(self._call(self._server.add_channel(channel), START_TIMEOUT_S))

    # ------------------------------------------------------------------ sending (any thread)

    def subscribed(self, channel_id: int) -> bool:
        """Whether some client subscribes to the channel."""
        return channel_id in self.inbox.subscribed

    def log(self, channel_id: int, data: bytes, log_time_ns: int) -> bool:
        """Send a message to the channel's subscribers; False if nobody subscribes or the
        queue is full (then it is counted in ``dropped``)."""
        if channel_id not in self.inbox.subscribed:
            return False
        return self._put(("message", channel_id, int(log_time_ns), bytes(data)))

    def broadcast_time(self, t_ns: int) -> None:
        """Announce the server's time (capability ``time``) [ns]."""
        self._put(("time", int(t_ns)))

    def publish_status(self, text: str, level: str, status_id: str | None = None) -> None:
        """Show a status (``info``, ``warning`` or ``error``) to every client."""
        self._put(("status", _LEVELS[level], text, status_id))

    def _put(self, item: tuple) -> bool:
        if self._queue is None or self._server is None:
            return False
        with self._pending_lock:
            if self._pending >= SEND_QUEUE:
                self.dropped += 1
                return False
            self._pending += 1
        try:
            self._loop.call_soon_threadsafe(self._queue.put_nowait, item)
        except RuntimeError:  # the loop is closed: stopping
            return False
        return True

    async def _send_loop(self) -> None:
        while True:
            item = await self._queue.get()
            with self._pending_lock:
                self._pending -= 1
            server = self._server
            if server is None:
                continue
            try:
                await self._send(server, item)
            except Exception:  # noqa: BLE001 - one bad send must not end the sender
                logging.getLogger("snake_tools.foxglove_ws").exception("send failed")

    @staticmethod
    async def _send(server: FoxgloveServer, item: tuple[Any, ...]) -> None:
        kind = item[0]
        if kind == "message":
            await server.send_message(item[1], item[2], item[3])
        elif kind == "time":
            await server.broadcast_time(item[1])
        else:
            await server.send_status(item[1], item[2], item[3])
