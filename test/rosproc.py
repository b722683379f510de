"""Run the suite's executables as processes, the way a user does, for tests and benchmarks.

* :func:`executable` resolves ``PKG EXE`` exactly like ``ros2 run PKG EXE``:
  ``ament_index_python.get_package_prefix(PKG) / "lib" / PKG / EXE`` (no PATH lookup).
* :class:`DomainLease` hands out a ``ROS_DOMAIN_ID`` that no other user of this module on the
  machine holds (an ``flock`` per id under the temp dir), so concurrent test runs never talk to
  each other; :func:`ros_env` builds the child environment: that domain, loopback-only
  discovery (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; rmw_fastrtps then keeps Fast DDS's
  built-in transports, shared memory and UDPv4 on loopback, whatever FASTDDS_BUILTIN_TRANSPORTS
  says, so a SIGKILLed participant leaves its segment in ``/dev/shm``), unbuffered Python
  output and a per-run token, so :func:`processes_with_token` can find every process a run
  started (orphan checks).
* :class:`RosProcess` starts one executable in its own session with its output in a file, and
  stops it with SIGINT, then SIGKILL after a grace period.
* :class:`Suite` bundles one isolated world for a test module: a leased domain, the processes
  started in it (logs in one folder) and an :class:`Observer`; ``close()`` stops everything and
  returns the pids of anything that was left running (asserted empty by the tests).
* :class:`Observer` is an rclpy node in a private ``Context`` on the leased domain, spun by a
  background thread: it records what the suite publishes (receive wall time + message), and
  sends goals and commands. Waits are bounded polls on a deadline (:meth:`Observer.wait_until`),
  never sleeps for discovery.

Only test and bench code imports this module (it is not installed).
"""

from __future__ import annotations

import fcntl
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "RosUnavailable",
    "ament_prefix",
    "executable",
    "DomainLease",
    "ros_env",
    "RosProcess",
    "processes_with_token",
    "Suite",
    "Observer",
    "Received",
    "diagnostic_values",
    "wait_for",
]

GRACE_S = 10.0
TOKEN_VAR = "SNAKE_ROSPROC_TOKEN"
_DOMAIN_RANGE = range(40, 100)  # below 101 (Fast DDS port formula), above the common 0..30


class RosUnavailable(RuntimeError):
    """The executables or rclpy cannot be found; tests skip with this message."""


# ------------------------------------------------------------------------- resolution


def ament_prefix() -> str:
    """The AMENT_PREFIX_PATH children get: the environment's, else this venv when it is indexed."""
    value = os.environ.get("AMENT_PREFIX_PATH", "")
    if value:
        return value
    marker = Path(sys.prefix) / "share" / "ament_index" / "resource_index" / "packages"
    if (marker / "snake_sim").is_file():
        return sys.prefix
    raise RosUnavailable(
        "AMENT_PREFIX_PATH is unset and this venv holds no ament index of the suite "
        "(run `make venv`, then the tests with `make test`)"
    )


def executable(pkg: str, exe: str) -> Path:
    """The file ``ros2 run PKG EXE`` would run: ``get_package_prefix(PKG)/lib/PKG/EXE``."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError as exc:  # pragma: no cover - ament_index_python ships with rclpy
        raise RosUnavailable(f"ament_index_python is not importable: {exc}") from exc
    prefix_path = ament_prefix()
    old = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = prefix_path
    try:
        prefix = get_package_prefix(pkg)
    except PackageNotFoundError as exc:
        raise RosUnavailable(f"package {pkg!r} is not in the ament index {prefix_path!r}") from exc
    finally:
        if old is None:
            del os.environ["AMENT_PREFIX_PATH"]
        else:
            os.environ["AMENT_PREFIX_PATH"] = old
    path = Path(prefix) / "lib" / pkg / exe
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise RosUnavailable(f"`ros2 run {pkg} {exe}` would not find an executable {path}")
    return path


def require_executables(*pairs: tuple[str, str]) -> None:
    """Skip the calling test (pytest.skip) when ``ros2 run PKG EXE`` would not find one."""
    import pytest

    try:
        for pkg, exe in pairs:
            executable(pkg, exe)
    except RosUnavailable as exc:
        pytest.skip(str(exc))


#: How long Suite.close waits for processes of its token to end after its own have stopped,
#: before it kills and reports them [s].
LEFT_GRACE_S = 2.0


def close_suite(suite: Suite) -> None:
    """Close ``suite`` and fail when it left a process behind."""
    left = suite.close()
    assert not left, f"processes left behind: {left}"


# ------------------------------------------------------------------------- isolation


class DomainLease:
    """Exclusive use of one ROS_DOMAIN_ID on this machine while held (``flock`` per id).

    ``DomainLease(key)`` starts probing at an id derived from ``key`` (e.g. the test module's
    name) so that a module usually gets the same id, and takes the first free one.
    """

    def __init__(self, key: str) -> None:
        ids = list(_DOMAIN_RANGE)
        start = zlib.crc32(key.encode()) % len(ids)
        self._fd = None
        self.domain_id = -1
        for i in ids[start:] + ids[:start]:
            path = Path(tempfile.gettempdir()) / f"snake-rosproc-domain-{i}.lock"
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self._fd = fd
            self.domain_id = i
            break
        if self._fd is None:
            raise RosUnavailable(f"no free ROS_DOMAIN_ID in {_DOMAIN_RANGE}")

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def ros_env(domain_id: int, token: str | None = None, **extra: str) -> dict[str, str]:
    """Environment of a child process: the domain, loopback only, unbuffered, token."""
    env = dict(os.environ)
    env.update(
        AMENT_PREFIX_PATH=ament_prefix(),
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
        RCUTILS_COLORIZED_OUTPUT="0",
    )
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated; would fight the discovery range
    if token is not None:
        env[TOKEN_VAR] = token
    env.update(extra)
    return env


def new_token() -> str:
    return uuid.uuid4().hex


def processes_with_token(token: str) -> list[int]:
    """Pids of live processes (not zombies) whose environment holds ``TOKEN_VAR=token``."""
    needle = f"{TOKEN_VAR}={token}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if needle not in (entry / "environ").read_bytes().split(b"\0"):
                continue
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            found.append(int(entry.name))
    return found


# ------------------------------------------------------------------------- processes


class RosProcess:
    """One executable in its own session (process group), output to ``log_path``.

    ``argv[0]`` is the executable (see :func:`executable`). :meth:`stop` sends SIGINT to the
    group, waits up to ``grace_s``, then SIGKILLs it; it is safe to call twice.
    """

    def __init__(self, argv: Sequence[str | os.PathLike], log_path: Path,
                 env: dict[str, str], name: str | None = None) -> None:
        self.argv = [str(a) for a in argv]
        self.log_path = Path(log_path)
        self.env = env
        self.name = name or Path(self.argv[0]).name
        self.proc: subprocess.Popen | None = None

    def start(self) -> RosProcess:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen(
                self.argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                env=self.env, start_new_session=True,
            )
        return self

    @property
    def pid(self) -> int:
        assert self.proc is not None, "not started"
        return self.proc.pid

    def poll(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def output(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def wait(self, timeout_s: float) -> int:
        """Exit code; raises AssertionError (with the output) if still running after timeout."""
        assert self.proc is not None, "not started"
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"{self.name} still running after {timeout_s:g} s; output:\n{self.output()}"
            ) from None

    def wait_for_output(self, pattern: str, timeout_s: float) -> re.Match:
        """First match of ``pattern`` in the output within ``timeout_s`` (bounded poll)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            m = rx.search(self.output())
            if m:
                return m
            if time.monotonic() > deadline or not self.running:
                m = rx.search(self.output())
                if m:
                    return m
                state = "running" if self.running else f"exited with {self.poll()}"
                raise AssertionError(
                    f"{self.name} ({state}) did not print /{pattern}/ within {timeout_s:g} s; "
                    f"output:\n{self.output()}"
                )
            time.sleep(0.02)

    def signal(self, sig: int) -> None:
        if self.running:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        """SIGKILL the process group and reap."""
        self.signal(signal.SIGKILL)
        if self.proc is not None:
            self.proc.wait()

    def stop(self, grace_s: float = GRACE_S) -> int | None:
        """SIGINT, wait ``grace_s``, then SIGKILL; the exit code (negative = killed by signal)."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                # the suite's executables print their threads' stacks on SIGUSR1 (into the
                # output a failing test shows): where it hung, before it is killed
                self.signal(signal.SIGUSR1)
                try:
                    self.proc.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    self.kill()
        return self.proc.returncode


class Suite:
    """One isolated ROS world: a leased domain, the processes started in it, an observer.

    ``Suite(key, log_dir)`` leases a domain (see :class:`DomainLease`); :meth:`start` runs an
    executable in it (output in ``log_dir/<name>.log``); :attr:`observer` is created on first
    use. :meth:`close` stops every process (SIGINT, then SIGKILL), kills anything else that
    carries the suite's token, closes the observer and releases the domain; it returns the
    pids that were still alive after the stops (orphans), so a test can assert there were none.
    """

    def __init__(self, key: str, log_dir: Path, namespace: str = "") -> None:
        self.lease = DomainLease(key)
        self.domain_id = self.lease.domain_id
        self.log_dir = Path(log_dir)
        self.namespace = namespace
        self.token = new_token()
        self.procs: list[RosProcess] = []
        self._observer: Observer | None = None

    @property
    def observer(self) -> Observer:
        if self._observer is None:
            self._observer = Observer(self.domain_id, namespace=self.namespace)
        return self._observer

    def env(self, **extra: str) -> dict[str, str]:
        return ros_env(self.domain_id, self.token, **extra)

    def process(self, pkg: str, exe: str, *args: str, name: str | None = None,
                **extra_env: str) -> RosProcess:
        """A not yet started process of ``ros2 run pkg exe args...`` in this suite."""
        name = name or exe
        index = sum(1 for p in self.procs if p.name == name)
        log = self.log_dir / (f"{name}.log" if index == 0 else f"{name}-{index}.log")
        p = RosProcess([executable(pkg, exe), *args], log, self.env(**extra_env), name)
        self.procs.append(p)
        return p

    def start(self, pkg: str, exe: str, *args: str, name: str | None = None,
              **extra_env: str) -> RosProcess:
        return self.process(pkg, exe, *args, name=name, **extra_env).start()

    def run(self, pkg: str, exe: str, *args: str, timeout_s: float = 60.0,
            name: str | None = None) -> tuple[int, str]:
        """Run to completion: (exit code, output)."""
        p = self.start(pkg, exe, *args, name=name)
        try:
            rc = p.wait(timeout_s)
        finally:
            p.stop()
        return rc, p.output()

    def close(self) -> list[int]:
        try:
            for p in reversed(self.procs):
                p.stop()
            # a helper that ends with its parent (multiprocessing's resource tracker ends when
            # it reads the end of its pipe) may need a moment after the parent is reaped
            deadline = time.monotonic() + LEFT_GRACE_S
            left = processes_with_token(self.token)
            while left and time.monotonic() < deadline:
                time.sleep(0.05)
                left = processes_with_token(self.token)
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            return left
        finally:
            if self._observer is not None:
                self._observer.close()
                self._observer = None
            self.lease.release()


# ------------------------------------------------------------------------- waiting


def wait_for(predicate: Callable[[], Any], timeout_s: float, what: str,
             poll_s: float = 0.01) -> Any:
    """Poll ``predicate`` until truthy (returned) or raise AssertionError naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)


# ------------------------------------------------------------------------- observer


@dataclass
class Received:
    """Messages of one subscription with their receive wall times (monotonic [s])."""

    topic: str
    msgs: list = field(default_factory=list)
    wall: list = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    subscription: Any = None

    def add(self, msg) -> None:
        with self.lock:
            self.msgs.append(msg)
            self.wall.append(time.monotonic())

    def snapshot(self) -> list:
        with self.lock:
            return list(self.msgs)

    def __len__(self) -> int:
        return len(self.msgs)

    def last(self):
        with self.lock:
            return self.msgs[-1] if self.msgs else None

    def clear(self) -> None:
        with self.lock:
            self.msgs.clear()
            self.wall.clear()


def diagnostic_values(msg, name_contains: str) -> dict[str, str] | None:
    """The key/values of the first DiagnosticStatus whose name contains ``name_contains``."""
    for st in msg.status:
        if name_contains in st.name:
            return {kv.key: kv.value for kv in st.values}
    return None


_OBSERVER_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


class Observer:
    """A test-side rclpy node in a private Context on ``domain_id``, spun in a background thread.

    Subscriptions are reliable with a deep reader queue (``depth``), so a slow Python spin
    loses nothing the suite published while matched.
    """

    def __init__(self, domain_id: int, name: str = "observer", namespace: str = "") -> None:
        # the participant reads these when rclpy.init creates it; restored by close()
        self._saved_env = {k: os.environ.get(k) for k in _OBSERVER_ENV}
        os.environ.update(_OBSERVER_ENV)
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._diagnostics: Received | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=f"{name}-spin", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutting down under the thread
                if self._stop.is_set():
                    return
                raise

    def qos(self, depth: int = 5000, latched: bool = False):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=depth,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def subscribe(self, msg_type, topic: str, qos=None,
                  callback: Callable[[Any], None] | None = None) -> Received:
        rec = Received(topic)

        def on_msg(msg) -> None:
            rec.add(msg)
            if callback is not None:
                callback(msg)

        sub = self.node.create_subscription(msg_type, topic, on_msg,
                                            self.qos() if qos is None else qos)
        rec.subscription = sub
        return rec

    def publisher(self, msg_type, topic: str, qos=None):
        return self.node.create_publisher(msg_type, topic, self.qos(10) if qos is None else qos)

    def diagnostics(self) -> Received:
        """The /diagnostics messages received (subscribed on first call)."""
        if self._diagnostics is None:
            from diagnostic_msgs.msg import DiagnosticArray

            self._diagnostics = self.subscribe(DiagnosticArray, "/diagnostics")
        return self._diagnostics

    def latest_diagnostics(self, name_contains: str,
                           pid: int | None = None) -> dict[str, str] | None:
        """Key/values of the newest status whose name contains ``name_contains``.

        ``pid``: only from that process (the nodes report their ``pid``), so a restarted node
        is not confused with its predecessor.
        """
        for msg in reversed(self.diagnostics().snapshot()):
            values = diagnostic_values(msg, name_contains)
            if values is not None and (pid is None or values.get("pid") == str(pid)):
                return values
        return None

    def counter(self, name_contains: str, key: str, pid: int | None = None) -> float:
        """A numeric value of the newest matching diagnostics (-1 when none yet)."""
        values = self.latest_diagnostics(name_contains, pid)
        return -1.0 if values is None or key not in values else float(values[key])

    def wait_graph(self, predicate: Callable[[Any], bool], what: str,
                   timeout_s: float = 15.0) -> None:
        """Bounded wait on a graph query, e.g. ``lambda n: n.count_subscribers(t) >= 1``."""
        wait_for(lambda: predicate(self.node), timeout_s, what)

    def wait_until(self, predicate: Callable[[], Any], timeout_s: float, what: str) -> Any:
        return wait_for(predicate, timeout_s, what)

    def wait_publishers(self, received: Received, n: int = 1, timeout_s: float = 10.0) -> None:
        """Bounded wait until ``received``'s subscription is matched by >= n publishers."""
        sub = received.subscription
        wait_for(lambda: sub.get_publisher_count() >= n, timeout_s,
                 f"{n} publisher(s) on {sub.topic_name}")

    def wait_subscribers(self, pub, n: int = 1, timeout_s: float = 10.0) -> None:
        wait_for(lambda: pub.get_subscription_count() >= n, timeout_s,
                 f"{n} subscriber(s) on {pub.topic_name}")

    def call(self, srv_type, name: str, request, timeout_s: float = 10.0):
        """Call a service (waits for it, bounded) and return the response."""
        client = self.node.create_client(srv_type, name)
        try:
            wait_for(client.service_is_ready, timeout_s, f"service {name}")
            future = client.call_async(request)
            wait_for(future.done, timeout_s, f"the response of {name}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        for k, v in self._saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
