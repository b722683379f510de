#!/usr/bin/env python3
"""Speed of the snake_model fast path against the dense reference, in one process.

For each number of links n it times, per call,

* ``fd``       forward dynamics r_ddot (eq. 5),
* ``sf``       side forces f = Y + X tau (eq. 16),
* ``ordinary`` the ordinary manipulability (sigma1, sigma2) (eq. 13, erratum 6),
* ``proposed`` the proposed manipulability (sigma1, sigma2) (eqs. 17-20),
* ``combined`` forward dynamics + side forces + proposed sigma2 for one state
  (fast: ``dynamics_with_side_forces`` + ``manipulability``, which is what a
  controller calls; dense: ``dense.forward_dynamics`` + ``dense.side_forces`` +
  ``dense.manipulability``),

three ways:

* ``fast``   the public, validated functions of :mod:`snake_model` (each
  argument goes through ``as_vector``: a contiguous copy and a finiteness check,
  about a microsecond per argument),
* ``kernel`` the numba kernels they call, with no validation
  (``forward_dynamics_kernel``, ``dynamics_kernel``, ``sigma_kernel``), so that
  ``fast - kernel`` shows the cost of the Python wrapper,
* ``dense``  :mod:`snake_model.dense`, the paper's matrices M, C, D, F, A_theta
  built and multiplied as printed (the baseline of the ratios).

Method. States are serpenoid postures (eq. 21) with a forward head velocity and
random joint torques, from a seeded generator. Every path is warmed up first
(numba compilation excluded; the first call including JIT compilation is
measured once, in a fresh interpreter, and reported separately). The three
paths are timed in alternating blocks within the same loop (the block order
rotates every round) so that machine noise hits all of them; a fast block is
many calls averaged with ``time.perf_counter_ns``, a dense block is one call,
and when the dense call is slow a round holds several fast and kernel blocks
(at least 60 of each per cell). The garbage collector is off while timing (as
in ``timeit``). Reported are the median and the 90th percentile over the
blocks: steady-state times with warm caches (a call right after a large dense
call, or after an idle period, is slower). The dense results of the timed
calls are kept and compared with the fast results of the same states: the run
stops with exit code 1 if they disagree.

Noise indicators, per cell: "on-CPU" is the timing thread's CPU time over the
wall time of the fast and of the dense blocks (about 1.00 on a quiet machine,
lower when the core was taken away); "dense process/thread CPU" is the whole
process's CPU time over the timing thread's in the dense blocks (1.00 without
BLAS worker threads; about 2 when an OpenBLAS worker runs, or spins, beside it).

Run (from the repository root)::

    PYTHONPATH=src/snake_model .venv/bin/python bench/bench_model.py
    OPENBLAS_NUM_THREADS=1 PYTHONPATH=src/snake_model .venv/bin/python bench/bench_model.py
    ... bench/bench_model.py --sizes 4 10 30 --quick --json out.json --markdown out.md

No timing is asserted anywhere; targets are printed as PASS/FAIL with the
measured value.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import datetime as _dt
import gc
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

import snake_model as sm
from snake_model import dense
from snake_model import kernels as K
from snake_model.manipulability import DEFAULT_PINV_RCOND, FAST_PATH_TOL

__all__ = [
    "BenchState",
    "DEFAULT_SIZES",
    "OPS",
    "Op",
    "agreement_errors",
    "environment_info",
    "main",
    "make_states",
    "measure_op",
]

DEFAULT_SIZES = (4, 10, 30, 100, 300)
DEFAULT_SEED = 20240611
#: Largest relative difference accepted between the fast and the dense results
#: (per output group, relative to the group's largest magnitude).
RTOL = 1e-6
#: Looser tolerance for sigma1 of the proposed measure. sigma1 is the huge
#: semi-axis (~1e6 m/s^2 at n >= 100, along the head acceleration that needs
#: almost no side force); the O(n) form in ``proposed_matrix`` carries a
#: relative noise of ~1e-4 there at n = 300 (perturbing theta by 1e-13 rad moves
#: it by up to ~5e-4, the dense pinv form by ~1e-7), while sigma2 (the measure)
#: agrees to ~1e-9.
RTOL_PROPOSED_SIGMA1 = 1e-3


def tolerance(op: str, group: str) -> float:
    """Relative tolerance of output ``group`` of operation ``op`` (fast vs dense)."""
    if group == "sigma1" and op in ("proposed", "combined"):
        return RTOL_PROPOSED_SIGMA1
    return RTOL

#: Dense numpy timings quoted in the issue (another machine, another dense code) [us].
ISSUE_REFERENCE_US = {
    10: {"fd": 270.0, "sf": 430.0, "proposed": 560.0},
    100: {"fd": 1300.0, "sf": 1600.0, "proposed": 4300.0},
}

OP_LABELS = {
    "fd": "forward dynamics",
    "sf": "side forces",
    "ordinary": "manipulability (ordinary)",
    "proposed": "manipulability (proposed)",
    "combined": "fd + side forces + proposed sigma2",
}


# ---------------------------------------------------------------------------
# states
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class BenchState:
    """One robot state: theta (n,) [rad], r_dot (2,) [m/s], tau (n-1,) [N m]."""

    theta: np.ndarray
    r_dot: np.ndarray
    tau: np.ndarray


def make_states(n: int, count: int, seed: int = DEFAULT_SEED) -> list[BenchState]:
    """``count`` seeded serpenoid states of an n-link robot.

    Posture: eq. (21) with T ~ U(0.75, 1.5) body waves, a random phase and
    heading, and the joint amplitude a chosen so that the link angles swing
    about A ~ U(0.4, 0.9) rad around the heading (a = A 2 pi T / n, at most
    1.2 rad), i.e. the same body shape whatever n. Head velocity: 0.1-0.5 m/s
    along the head link, direction spread 0.2 rad. Torques: N(0, 1 N m).
    The generator is seeded with (seed, n), so each n has its own fixed set.
    """
    rng = np.random.default_rng([seed, n])
    states = []
    for _ in range(count):
        T = rng.uniform(0.75, 1.5)
        swing_rad = rng.uniform(0.4, 0.9)
        a = min(swing_rad * 2.0 * math.pi * T / n, 1.2)
        theta = sm.serpenoid_theta(
            n, a, T, rng.uniform(0.0, 2.0 * math.pi), heading_rad=rng.uniform(-math.pi, math.pi)
        )
        speed = rng.uniform(0.1, 0.5)
        direction = theta[0] + rng.normal(0.0, 0.2)
        r_dot = speed * np.array([math.cos(direction), math.sin(direction)])
        tau = rng.normal(0.0, 1.0, n - 1)
        states.append(BenchState(theta=theta, r_dot=r_dot, tau=tau))
    return states


# ---------------------------------------------------------------------------
# the operations, three ways each
# ---------------------------------------------------------------------------


def _kargs(p: sm.SnakeParams) -> tuple[float, ...]:
    return (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi)


def _sigma_args(p: sm.SnakeParams, st: BenchState, proposed: bool) -> tuple:
    return (st.theta, st.r_dot[0], st.r_dot[1], *_kargs(p), p.f_max, DEFAULT_PINV_RCOND,
            FAST_PATH_TOL, proposed)


def _fast_combined(p, theta, r_dot, tau):
    rdd, f = sm.dynamics_with_side_forces(p, theta, r_dot, tau)
    s1, s2 = sm.manipulability(p, theta, r_dot, "proposed")
    return rdd, f, s1, s2


def _kernel_combined(dyn_args, sigma_args):
    rdd, f, _ = K.dynamics_kernel(*dyn_args)
    s1, s2, _, _, _, _ = K.sigma_kernel(*sigma_args)
    return rdd, f, s1, s2


def _dense_combined(p, theta, r_dot, tau):
    rdd = dense.forward_dynamics(p, theta, r_dot, tau)
    f = dense.side_forces(p, theta, r_dot, tau)
    s1, s2 = dense.manipulability(p, theta, r_dot, "proposed")
    return rdd, f, s1, s2


def _groups_sigma(out) -> list[np.ndarray]:
    return [np.array([out[0]]), np.array([out[1]])]


def _groups_combined(out) -> list[np.ndarray]:
    return [np.asarray(out[0]), np.asarray(out[1]), np.array([out[2]]), np.array([out[3]])]


@dataclass(frozen=True)
class Op:
    """One timed operation.

    ``*_call(params, state)`` returns ``(function, args)``, so the timing loop
    only does ``function(*args)``; ``*_groups(result)`` turns the result into
    comparable arrays (e.g. ``[sigma1], [sigma2]``), identical in number and
    meaning for the three paths.
    """

    name: str
    fast_call: Callable
    kernel_call: Callable
    dense_call: Callable
    fast_groups: Callable
    kernel_groups: Callable
    dense_groups: Callable
    group_names: tuple[str, ...]


OPS: dict[str, Op] = {
    "fd": Op(
        "fd",
        lambda p, st: (sm.forward_dynamics, (p, st.theta, st.r_dot, st.tau)),
        lambda p, st: (K.forward_dynamics_kernel,
                       (st.theta, st.r_dot[0], st.r_dot[1], st.tau, *_kargs(p))),
        lambda p, st: (dense.forward_dynamics, (p, st.theta, st.r_dot, st.tau)),
        lambda out: [np.asarray(out)],
        lambda out: [np.asarray(out)],
        lambda out: [np.asarray(out)],
        ("r_ddot",),
    ),
    "sf": Op(
        "sf",
        lambda p, st: (sm.side_forces, (p, st.theta, st.r_dot, st.tau)),
        lambda p, st: (K.dynamics_kernel,
                       (st.theta, st.r_dot[0], st.r_dot[1], st.tau, *_kargs(p))),
        lambda p, st: (dense.side_forces, (p, st.theta, st.r_dot, st.tau)),
        lambda out: [np.asarray(out)],
        lambda out: [np.asarray(out[1])],
        lambda out: [np.asarray(out)],
        ("f",),
    ),
    "ordinary": Op(
        "ordinary",
        lambda p, st: (sm.manipulability, (p, st.theta, st.r_dot, "ordinary")),
        lambda p, st: (K.sigma_kernel, _sigma_args(p, st, False)),
        lambda p, st: (dense.manipulability, (p, st.theta, st.r_dot, "ordinary")),
        _groups_sigma,
        _groups_sigma,
        _groups_sigma,
        ("sigma1", "sigma2"),
    ),
    "proposed": Op(
        "proposed",
        lambda p, st: (sm.manipulability, (p, st.theta, st.r_dot, "proposed")),
        lambda p, st: (K.sigma_kernel, _sigma_args(p, st, True)),
        lambda p, st: (dense.manipulability, (p, st.theta, st.r_dot, "proposed")),
        _groups_sigma,
        _groups_sigma,
        _groups_sigma,
        ("sigma1", "sigma2"),
    ),
    "combined": Op(
        "combined",
        lambda p, st: (_fast_combined, (p, st.theta, st.r_dot, st.tau)),
        lambda p, st: (_kernel_combined,
                       ((st.theta, st.r_dot[0], st.r_dot[1], st.tau, *_kargs(p)),
                        _sigma_args(p, st, True))),
        lambda p, st: (_dense_combined, (p, st.theta, st.r_dot, st.tau)),
        _groups_combined,
        _groups_combined,
        _groups_combined,
        ("r_ddot", "f", "sigma1", "sigma2"),
    ),
}


def _rel_errors(got: list[np.ndarray], ref: list[np.ndarray]) -> list[float]:
    """max |got - ref| / max |ref| per group (0 when both are 0)."""
    errs = []
    for g, r in zip(got, ref, strict=True):
        scale = float(np.max(np.abs(r))) if r.size else 0.0
        diff = float(np.max(np.abs(g - r))) if r.size else 0.0
        errs.append(diff / scale if scale > 0.0 else diff)
    return errs


def agreement_errors(
    op: Op, params: sm.SnakeParams, states: Sequence[BenchState],
    dense_results: dict[int, object] | None = None,
) -> dict[str, float]:
    """Largest relative difference per output group: kernel vs fast and dense vs fast.

    ``dense_results`` maps state index -> result of the dense call (as kept
    by :func:`measure_op`); without it the dense path is called on every
    state. Returns ``{"kernel/<group>": err, "dense/<group>": err, ...}``.
    """
    worst: dict[str, float] = {}

    def note(kind: str, errs: list[float]) -> None:
        for name, e in zip(op.group_names, errs, strict=True):
            key = f"{kind}/{name}"
            worst[key] = max(worst.get(key, 0.0), e)

    if dense_results is None:
        dense_results = {}
        for i, st in enumerate(states):
            fn, args = op.dense_call(params, st)
            dense_results[i] = fn(*args)
    for i, st in enumerate(states):
        fn, args = op.fast_call(params, st)
        fast = op.fast_groups(fn(*args))
        fn, args = op.kernel_call(params, st)
        note("kernel", _rel_errors(op.kernel_groups(fn(*args)), fast))
        if i in dense_results:
            note("dense", _rel_errors(fast, op.dense_groups(dense_results[i])))
    return worst


# ---------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------


@dataclass
class OpResult:
    """Timings of one operation at one n [us per call] and the agreement check."""

    n: int
    op: str
    fast_us: list[float] = field(default_factory=list)
    kernel_us: list[float] = field(default_factory=list)
    dense_us: list[float] = field(default_factory=list)
    k_fast: int = 1
    k_kernel: int = 1
    errors: dict[str, float] = field(default_factory=dict)
    dense_states_checked: int = 0
    # CPU time of the timing thread over wall time of the fast and dense
    # blocks ("on-CPU share"): ~1 on a quiet machine, < 1 when the core was
    # taken away (other processes, or this process's own BLAS threads); and the
    # CPU time of the whole process in the dense blocks, whose ratio to the
    # thread's shows BLAS worker threads at work (1 = none). The kernel accounts
    # other threads' CPU time at scheduler ticks, so short blocks are noisy;
    # the sums over a cell are what is reported.
    thread_fast_s: float = 0.0
    wall_fast_s: float = 0.0
    thread_dense_s: float = 0.0
    process_dense_s: float = 0.0
    wall_dense_s: float = 0.0
    loadavg_1min: float = 0.0

    @staticmethod
    def _stats(samples: list[float]) -> dict[str, float]:
        return {"median": float(np.median(samples)), "p90": float(np.percentile(samples, 90)),
                "min": float(np.min(samples))}

    def summary(self) -> dict:
        fast = self._stats(self.fast_us)
        kern = self._stats(self.kernel_us)
        dns = self._stats(self.dense_us)
        return {
            "n": self.n,
            "op": self.op,
            "label": OP_LABELS[self.op],
            "fast_us": fast,
            "kernel_us": kern,
            "dense_us": dns,
            "validation_us": fast["median"] - kern["median"],
            "ratio_dense_fast": dns["median"] / fast["median"],
            "ratio_dense_kernel": dns["median"] / kern["median"],
            "rounds": len(self.dense_us),
            "fast_blocks": len(self.fast_us),
            "calls_per_fast_block": self.k_fast,
            "calls_per_kernel_block": self.k_kernel,
            "max_rel_err": self.errors,
            "dense_states_checked": self.dense_states_checked,
            "agree": all(e <= tolerance(self.op, key.split("/")[1])
                         for key, e in self.errors.items()),
            "on_cpu_share": {"fast": self.thread_fast_s / max(self.wall_fast_s, 1e-12),
                             "dense": self.thread_dense_s / max(self.wall_dense_s, 1e-12)},
            "dense_process_over_thread_cpu": self.process_dense_s
            / max(self.thread_dense_s, 1e-12),
            "loadavg_1min": self.loadavg_1min,
        }


def _block_us(fn: Callable, calls: list[tuple], start: int, k: int) -> float:
    """Mean time of k calls fn(*calls[j % len]) [us], one perf_counter_ns pair."""
    m = len(calls)
    t0 = time.perf_counter_ns()
    for j in range(start, start + k):
        fn(*calls[j % m])
    return (time.perf_counter_ns() - t0) / (1000.0 * k)


def _prepare(call: Callable, params, states) -> tuple[Callable, list[tuple]]:
    fns_args = [call(params, st) for st in states]
    return fns_args[0][0], [a for _, a in fns_args]


@dataclass(frozen=True)
class TimingPlan:
    """How long to time each (n, operation) cell."""

    cell_budget_s: float = 2.0
    min_rounds: int = 5
    max_rounds: int = 300
    block_target_s: float = 2e-4
    max_block_calls: int = 400
    min_fast_blocks: int = 60


def measure_op(
    op: Op, params: sm.SnakeParams, states: Sequence[BenchState], plan: TimingPlan
) -> OpResult:
    """Time ``op`` fast / kernel / dense in alternating blocks; check agreement.

    The number of rounds fits ``plan.cell_budget_s`` from a warm-up estimate,
    within ``[min_rounds, max_rounds]``. A round times one dense block and as
    many fast and kernel blocks as needed to reach ``plan.min_fast_blocks``
    samples in all (one each when there are enough rounds), in an order
    rotated every round; the dense block is one call on state r mod S and its
    result is kept for :func:`agreement_errors`.
    """
    fast_fn, fast_calls = _prepare(op.fast_call, params, states)
    kern_fn, kern_calls = _prepare(op.kernel_call, params, states)
    dense_fn, dense_calls = _prepare(op.dense_call, params, states)
    S = len(states)

    # warm-up (the kernels are compiled by now; this fills caches) and estimates
    _block_us(fast_fn, fast_calls, 0, 2 * S)
    _block_us(kern_fn, kern_calls, 0, 2 * S)
    t_fast = _block_us(fast_fn, fast_calls, 0, S) * 1e-6
    t_kern = _block_us(kern_fn, kern_calls, 0, S) * 1e-6
    t0 = time.perf_counter()
    dense_fn(*dense_calls[0])
    t_dense = time.perf_counter() - t0

    k_fast = int(min(plan.max_block_calls, max(1, plan.block_target_s / t_fast)))
    k_kern = int(min(plan.max_block_calls, max(1, plan.block_target_s / t_kern)))
    round_s = k_fast * t_fast + k_kern * t_kern + t_dense
    rounds = int(min(plan.max_rounds, max(plan.min_rounds, plan.cell_budget_s / round_s)))

    # when the dense call is slow (few rounds), time several fast and kernel
    # blocks per round so that their medians still rest on enough samples
    sub = max(1, -(-plan.min_fast_blocks // rounds))
    schedule = [0, 1] * sub + [2]
    res = OpResult(n=params.n_links, op=op.name, k_fast=k_fast, k_kernel=k_kern,
                   loadavg_1min=os.getloadavg()[0])
    dense_results: dict[int, object] = {}
    thread_ns, process_ns = time.thread_time_ns, time.process_time_ns
    gc.collect()
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for r in range(rounds):
            # rotate the block order every round
            shift = r % len(schedule)
            for which in schedule[shift:] + schedule[:shift]:
                if which == 0:
                    c0 = thread_ns()
                    us = _block_us(fast_fn, fast_calls, len(res.fast_us) * k_fast, k_fast)
                    res.thread_fast_s += (thread_ns() - c0) * 1e-9
                    res.wall_fast_s += us * k_fast * 1e-6
                    res.fast_us.append(us)
                elif which == 1:
                    res.kernel_us.append(_block_us(kern_fn, kern_calls,
                                                   len(res.kernel_us) * k_kern, k_kern))
                else:
                    i = r % S
                    p0, c0 = process_ns(), thread_ns()
                    t0n = time.perf_counter_ns()
                    out = dense_fn(*dense_calls[i])
                    t1n = time.perf_counter_ns()
                    res.thread_dense_s += (thread_ns() - c0) * 1e-9
                    res.process_dense_s += (process_ns() - p0) * 1e-9
                    res.wall_dense_s += (t1n - t0n) * 1e-9
                    res.dense_us.append((t1n - t0n) / 1000.0)
                    dense_results[i] = out
    finally:
        if gc_was_enabled:
            gc.enable()
    res.errors = agreement_errors(op, params, states, dense_results)
    res.dense_states_checked = len(dense_results)
    return res


# ---------------------------------------------------------------------------
# environment, JIT, dense anatomy
# ---------------------------------------------------------------------------


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _openblas_threads_ctypes() -> str:
    """OpenBLAS's own thread count, asked through ctypes (threadpoolctl's way, minimal)."""
    try:
        libs = sorted({line.split()[-1] for line in Path("/proc/self/maps").read_text().splitlines()
                       if "openblas" in line.lower() and line.split()[-1].startswith("/")})
    except OSError:
        return "unknown (no /proc/self/maps)"
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_",
                    "openblas_get_num_threads"):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn.restype = ctypes.c_int
                return f"{fn()} (via ctypes {sym} in {Path(path).name})"
    return "unknown (no OpenBLAS library found)"


def environment_info() -> dict:
    """Machine, library versions and the BLAS thread setting of this process."""
    blas: dict = {}
    try:
        cfg = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        blas = {"name": cfg.get("name"), "version": cfg.get("version")}
    except Exception as exc:  # numpy < 1.25 or an unusual build: report, do not fail
        blas = {"error": repr(exc)}
    try:
        from threadpoolctl import threadpool_info

        pools = [{k: d.get(k) for k in ("user_api", "internal_api", "num_threads", "version")}
                 for d in threadpool_info()]
        threadpoolctl = pools
    except ImportError:
        threadpoolctl = "not installed"
    command = " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv])
    if "OPENBLAS_NUM_THREADS" in os.environ:
        blas_env = shlex.quote(os.environ["OPENBLAS_NUM_THREADS"])
        command = f"OPENBLAS_NUM_THREADS={blas_env} {command}"
    try:
        n_affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        n_affinity = None
    return {
        "date_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": n_affinity,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "blas": blas,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "unset"),
        "threadpoolctl": threadpoolctl,
        "openblas_threads": _openblas_threads_ctypes(),
        "loadavg_start": list(os.getloadavg()),
    }


_JIT_CHILD = r"""
import json, time
t0 = time.perf_counter()
import numpy as np
import snake_model as sm
from snake_model import kernels as K
t_import = time.perf_counter() - t0
p = sm.SnakeParams(n_links=10)
th = sm.serpenoid_theta(10, 0.5, 1.0, 0.3)
rd = np.array([0.3, 0.05])
tau = np.linspace(-1.0, 1.0, 9)
out = {"import_ms": 1e3 * t_import, "first_call_ms": {}}
for name, fn in (
    ("fd", lambda: sm.forward_dynamics(p, th, rd, tau)),
    ("sf", lambda: sm.side_forces(p, th, rd, tau)),
    ("ordinary", lambda: sm.manipulability(p, th, rd, "ordinary")),
    ("proposed", lambda: sm.manipulability(p, th, rd, "proposed")),
):
    t0 = time.perf_counter()
    fn()
    out["first_call_ms"][name] = 1e3 * (time.perf_counter() - t0)
hits = misses = 0
for kname in ("forward_dynamics_kernel", "dynamics_kernel", "sigma_kernel"):
    st = getattr(K, kname).stats
    hits += sum(st.cache_hits.values())
    misses += sum(st.cache_misses.values())
out["numba_cache_hits"] = hits
out["numba_cache_misses"] = misses
print(json.dumps(out))
"""


def measure_jit(cold: bool) -> dict:
    """First calls of the public functions (n = 10) in a fresh interpreter.

    ``cold=False`` uses numba's on-disk cache as installed (``cache=True``:
    the first call loads the compiled kernels, or compiles them if the cache is
    stale); ``cold=True`` points NUMBA_CACHE_DIR at an empty directory, so
    the first calls include the full compilation. The kernel ``sigma_kernel``
    compiles both measures on its first call (ordinary, timed first).
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    with tempfile.TemporaryDirectory(prefix="bench_numba_") as tmp:
        if cold:
            env["NUMBA_CACHE_DIR"] = tmp
        try:
            proc = subprocess.run([sys.executable, "-c", _JIT_CHILD], env=env,
                                  capture_output=True, text=True, timeout=600, check=False)
        except subprocess.TimeoutExpired:
            return {"error": "timed out after 600 s"}
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def dense_anatomy(params: sm.SnakeParams, state: BenchState, repeats: int = 3) -> dict:
    """Median times [us] of the pieces of ``dense.manipulability(..., "proposed")``.

    It calls ``reduced_terms`` and ``side_force_terms`` (which builds M, C, D
    and calls ``reduced_terms`` again), then ``pinv(X)`` of the (n, n-1) X
    (an SVD), the products and a final SVD of the (2, n) matrix.
    """
    Y, X = dense.side_force_terms(params, state.theta, state.r_dot)
    pieces = {
        "reduced_terms": lambda: dense.reduced_terms(params, state.theta, state.r_dot),
        "side_force_terms": lambda: dense.side_force_terms(params, state.theta, state.r_dot),
        "pinv_X": lambda: np.linalg.pinv(X, rcond=DEFAULT_PINV_RCOND),
        "manipulability_proposed": lambda: dense.manipulability(
            params, state.theta, state.r_dot, "proposed"),
    }
    out = {}
    for name, fn in pieces.items():
        samples = []
        for _ in range(repeats):
            t0 = time.perf_counter_ns()
            fn()
            samples.append((time.perf_counter_ns() - t0) / 1000.0)
        out[name] = float(np.median(samples))
    out["X_shape"] = list(X.shape)
    return out


# ---------------------------------------------------------------------------
# targets and output
# ---------------------------------------------------------------------------


def _find(summaries: list[dict], n: int, op: str) -> dict | None:
    for s in summaries:
        if s["n"] == n and s["op"] == op:
            return s
    return None


def evaluate_targets(summaries: list[dict]) -> list[dict]:
    """The issue's targets, each with its measured value and PASS/FAIL/SKIP."""
    targets = []
    for n in (10, 100):
        s = _find(summaries, n, "combined")
        t = {"name": f"combined call at n={n}: dense/fast >= 10", "threshold": 10.0,
             "kind": ">="}
        if s is None:
            t.update(measured=None, status="SKIP", note=f"n={n} not measured")
        else:
            t.update(measured=s["ratio_dense_fast"],
                     status="PASS" if s["ratio_dense_fast"] >= 10.0 else "FAIL",
                     kernel=s["ratio_dense_kernel"])
            ref = sum(ISSUE_REFERENCE_US[n].values())
            t["issue_reference_over_fast"] = ref / s["fast_us"]["median"]
        targets.append(t)
    for op, limit, order in (("fd", 10.0, "O(n)"), ("sf", 10.0, "O(n)"),
                             ("proposed", 100.0, "O(n^2)")):
        a, b = _find(summaries, 30, op), _find(summaries, 300, op)
        t = {"name": f"{op} growth t(300)/t(30) <= {limit:g} ({order})", "threshold": limit,
             "kind": "<="}
        if a is None or b is None:
            t.update(measured=None, status="SKIP", note="needs n=30 and n=300")
        else:
            ratio = b["fast_us"]["median"] / a["fast_us"]["median"]
            t.update(measured=ratio, status="PASS" if ratio <= limit else "FAIL",
                     kernel=b["kernel_us"]["median"] / a["kernel_us"]["median"])
        targets.append(t)
    return targets


def _fmt_us(v: float) -> str:
    if v >= 100.0:
        return f"{v:,.0f}"
    if v >= 10.0:
        return f"{v:.1f}"
    return f"{v:.2f}"


def _fmt_ratio(v: float) -> str:
    return f"{v:,.0f}x" if v >= 100.0 else f"{v:.1f}x"


def target_lines(targets: list[dict]) -> list[str]:
    lines = []
    for t in targets:
        if t["status"] == "SKIP":
            lines.append(f"SKIP  {t['name']}  ({t['note']})")
            continue
        extra = f"; kernel only: {t['kernel']:.1f}"
        if "issue_reference_over_fast" in t:
            extra += (f"; issue's reference dense timings / fast: "
                      f"{t['issue_reference_over_fast']:.0f}x (other machine)")
        lines.append(f"{t['status']}  {t['name']}: measured {t['measured']:.1f}{extra}")
    return lines


_HEADER = ("n", "operation", "fast us (p90)", "kernel us (p90)", "dense us (p90)",
           "dense/fast", "dense/kernel", "blocks fast, dense", "on-CPU fast, dense",
           "dense process/thread CPU")


def _row(s: dict) -> tuple[str, ...]:
    return (
        str(s["n"]),
        s["label"],
        f"{_fmt_us(s['fast_us']['median'])} ({_fmt_us(s['fast_us']['p90'])})",
        f"{_fmt_us(s['kernel_us']['median'])} ({_fmt_us(s['kernel_us']['p90'])})",
        f"{_fmt_us(s['dense_us']['median'])} ({_fmt_us(s['dense_us']['p90'])})",
        _fmt_ratio(s["ratio_dense_fast"]),
        _fmt_ratio(s["ratio_dense_kernel"]),
        f"{s['fast_blocks']}, {s['rounds']}",
        f"{s['on_cpu_share']['fast']:.2f}, {s['on_cpu_share']['dense']:.2f}",
        f"{s['dense_process_over_thread_cpu']:.2f}",
    )


def text_table(summaries: list[dict]) -> str:
    rows = [_HEADER] + [_row(s) for s in summaries]
    widths = [max(len(r[c]) for r in rows) for c in range(len(_HEADER))]
    lines = []
    for k, r in enumerate(rows):
        cells = [r[c].ljust(widths[c]) if c < 2 else r[c].rjust(widths[c])
                 for c in range(len(r))]
        lines.append("  ".join(cells))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _env_line(env: dict) -> str:
    tp = env["threadpoolctl"]
    tp_text = tp if isinstance(tp, str) else "; ".join(
        f"{d['internal_api']} {d['num_threads']} threads" for d in tp)
    blas = env["blas"]
    return (f"{env['cpu_model']}, {env['cpu_count']} CPUs ({env['cpus_usable']} usable), "
            f"Python {env['python']}, numpy {env['numpy']} ({blas.get('name')} "
            f"{blas.get('version')}), numba {env['numba']}; "
            f"OPENBLAS_NUM_THREADS={env['OPENBLAS_NUM_THREADS']}, OpenBLAS threads: "
            f"{env['openblas_threads'].split(' (')[0]}, threadpoolctl: {tp_text}; "
            f"load average {env['loadavg_start'][0]:.2f} at start, "
            f"{env['loadavg_end'][0]:.2f} at end")


def _jit_line(jit: dict) -> list[str]:
    lines = []
    for kind, label in (("cached", "numba on-disk cache as installed"),
                        ("cold", "empty NUMBA_CACHE_DIR, full compile")):
        j = jit.get(kind)
        if j is None:
            lines.append(f"first call incl. JIT compile ({label}): skipped")
        elif "error" in j:
            lines.append(f"first call incl. JIT compile ({label}): failed: {j['error']}")
        else:
            calls = ", ".join(f"{k} {v:,.0f} ms" for k, v in j["first_call_ms"].items())
            lines.append(f"first call incl. JIT compile ({label}), n=10: {calls} "
                         f"(import {j['import_ms']:,.0f} ms; numba cache hits "
                         f"{j['numba_cache_hits']}, misses {j['numba_cache_misses']})")
    return lines


def note_lines(report: dict) -> list[str]:
    """JIT, dense anatomy, dense vs the issue's reference, fallbacks, agreement."""
    lines = _jit_line(report["jit"])
    if report.get("dense_anatomy"):
        lines.append(_anatomy_line(report["dense_anatomy"]))
    ref = []
    for n, ops in ISSUE_REFERENCE_US.items():
        for op, ref_us in ops.items():
            s = _find(report["results"], n, op)
            if s is not None:
                ref.append(f"{op} n={n}: {s['dense_us']['median'] / ref_us:.1f}x")
    if ref:
        lines.append("snake_model.dense here / the issue's dense reference timings: "
                     + ", ".join(ref))
    fb = report["fast_path_pinv_fallbacks"]
    lines.append(f"fast proposed measure used its pinv fallback (near rank loss of X) on "
                 f"{sum(fb.values())} of {report['states_per_n'] * len(fb)} states")
    worst = report["worst_rel_err"]
    dense_errs = ", ".join(f"{k.replace(' dense/', ' ')} {v:.1e}" for k, v in worst.items()
                           if " dense/" in k)
    kern = max((v for k, v in worst.items() if " kernel/" in k), default=0.0)
    lines.append(f"agreement on the timed states, largest relative difference fast vs dense "
                 f"(tolerance {report['rtol']:g}, {report['rtol_proposed_sigma1']:g} for the "
                 f"proposed sigma1): {dense_errs}; kernel vs fast: {kern:.1e}")
    return lines


def markdown(report: dict) -> str:
    env = report["environment"]
    out = [f"Measured {env['date_utc']}: `{env['command']}`", "",
           f"Machine: {_env_line(env)}", ""]
    out.append("| " + " | ".join(_HEADER) + " |")
    out.append("|" + "|".join(["---"] * 2 + ["---:"] * (len(_HEADER) - 2)) + "|")
    for s in report["results"]:
        out.append("| " + " | ".join(_row(s)) + " |")
    out.append("")
    out.extend(f"- {line}" for line in target_lines(report["targets"]) + note_lines(report))
    return "\n".join(out) + "\n"


def _anatomy_line(an: dict) -> str:
    return (f"dense proposed measure at n={an['n']}: {_fmt_us(an['manipulability_proposed'])} us "
            f"= reduced_terms {_fmt_us(an['reduced_terms'])} + side_force_terms "
            f"{_fmt_us(an['side_force_terms'])} (builds M, C, D and calls reduced_terms again) "
            f"+ pinv of the {an['X_shape'][0]}x{an['X_shape'][1]} X {_fmt_us(an['pinv_X'])} us "
            f"+ products and SVD")


# ---------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES),
                    help="numbers of links n (default: %(default)s)")
    ap.add_argument("--quick", action="store_true",
                    help="few repeats and states, no cold-compile measurement (smoke runs)")
    ap.add_argument("--states", type=int, default=None,
                    help="states per n (default 16, 3 with --quick)")
    ap.add_argument("--budget", type=float, default=None,
                    help="seconds of timing per (n, operation) cell (default 2, 0.02 --quick)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--json", type=Path, default=None, metavar="PATH",
                    help="write the results as JSON")
    ap.add_argument("--markdown", type=Path, default=None, metavar="PATH",
                    help="write the table as Markdown")
    args = ap.parse_args(argv)
    bad = [n for n in args.sizes if n < 3]
    if bad:
        ap.error(f"--sizes: the model needs n >= 3 links, got {bad}")
    if args.states is not None and args.states < 1:
        ap.error(f"--states must be >= 1, got {args.states}")
    if args.budget is not None and not args.budget > 0.0:
        ap.error(f"--budget must be > 0, got {args.budget}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; 0 on success, 1 if the fast and dense results disagree."""
    args = _parse(argv)
    quick = args.quick
    n_states = args.states or (3 if quick else 16)
    plan = TimingPlan(cell_budget_s=args.budget or (0.02 if quick else 2.0),
                      min_rounds=3 if quick else 5, max_rounds=10 if quick else 300,
                      min_fast_blocks=3 if quick else 60)
    env = environment_info()
    print("snake_model speed benchmark: fast (validated API) vs kernel (numba, no validation) "
          "vs dense (snake_model.dense)")
    print("medians over rounds of alternating blocks, p90 in parentheses, microseconds per call")
    print("note: the public functions validate their inputs (shape and finiteness, ~1 us per "
          "argument); 'kernel' is the raw numba kernel, so fast - kernel = validation + wrapper")

    jit = {"cached": measure_jit(cold=False), "cold": None if quick else measure_jit(cold=True)}
    for line in _jit_line(jit):
        print(line)

    results: list[OpResult] = []
    fallbacks: dict[int, int] = {}
    sizes = sorted(set(args.sizes))
    t_start = time.perf_counter()
    for n in sizes:
        params = sm.SnakeParams(n_links=n)
        states = make_states(n, n_states, args.seed)
        fallbacks[n] = sum(
            sm.manipulability_ellipse(params, st.theta, st.r_dot).near_x_rank_loss
            for st in states)
        for name, op in OPS.items():
            res = measure_op(op, params, states, plan)
            results.append(res)
            s = res.summary()
            print(f"  n={n:<4d} {name:<9s} fast {_fmt_us(s['fast_us']['median']):>8s} us  "
                  f"kernel {_fmt_us(s['kernel_us']['median']):>8s} us  "
                  f"dense {_fmt_us(s['dense_us']['median']):>10s} us  "
                  f"dense/fast {_fmt_ratio(s['ratio_dense_fast']):>8s}  "
                  f"load {s['loadavg_1min']:.2f}", flush=True)

    summaries = [r.summary() for r in results]
    anatomy = None
    if not quick and max(sizes) >= 30:
        n = max(sizes)
        params = sm.SnakeParams(n_links=n)
        anatomy = {"n": n, **dense_anatomy(params, make_states(n, 1, args.seed)[0])}
    env["loadavg_end"] = list(os.getloadavg())
    report = {
        "environment": env,
        "jit": jit,
        "results": summaries,
        "targets": evaluate_targets(summaries),
        "fast_path_pinv_fallbacks": {str(n): c for n, c in fallbacks.items()},
        "states_per_n": n_states,
        "timing_plan": dataclasses.asdict(plan),
        "rtol": RTOL,
        "rtol_proposed_sigma1": RTOL_PROPOSED_SIGMA1,
        "dense_anatomy": anatomy,
        "elapsed_s": time.perf_counter() - t_start,
    }

    worst: dict[str, float] = {}
    for s in summaries:
        for key, e in s["max_rel_err"].items():
            label = f"{s['op']} {key}"
            worst[label] = max(worst.get(label, 0.0), e)
    report["worst_rel_err"] = worst

    print()
    print(f"Machine: {_env_line(env)}")
    print(text_table(summaries))
    print()
    for line in target_lines(report["targets"]) + note_lines(report):
        print(line)
    print(f"timing took {report['elapsed_s']:.0f} s")

    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    if args.markdown:
        args.markdown.write_text(markdown(report))
    disagree = [s for s in summaries if not s["agree"]]
    if disagree:
        for s in disagree:
            print(f"ERROR: fast and dense disagree at n={s['n']} {s['op']}: {s['max_rel_err']}",
                  file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
