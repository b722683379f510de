#!/usr/bin/env python3
"""Fast enough to learn on: env steps per second of the wheeled snake beside MuJoCo (issue 24).

Times, for 10 links and a 10 ms control period (10 RK4 steps of 1 ms), the exact and the
coulomb contact mode side by side in one process, rounds interleaved (every case once per
round, in the same order), medians over the rounds:

(a) ``env``: the single env, ``gymnasium.make("snake_suite/WheeledSnake-v0")`` (its wrappers:
    TimeLimit, OrderEnforcing, PassiveEnvChecker), ``env.step`` with observation and reward;
(b) ``Swimmer-v5``: Gymnasium's MuJoCo swimmer, ``gymnasium.make("Swimmer-v5")``, ``env.step``;
(c) ``MuJoCo model``: the MuJoCo model of this robot of ``bench/bench_slip.py`` (sphere wheels,
    Coulomb friction mu = 2), one control step = ``data.ctrl`` set and 10 ``mj_step`` of 1 ms;
(d) ``Simulator.step``: the physics alone (:class:`snake_sim.core.Simulator`);
(e) ``batched B``: :class:`snake_gym.batched.WheeledSnakeVectorEnv` at B = 1, 64, 256, 1024,
    one ``step`` of the batch per call, reported per robot-step; and at B = 256 with
    ``libm_trig=True`` (libm's sines, bit-equal to the single env).

Workload: the snake cases hold the torque of a travelling wave, tau_j = 0.5 sin(2 pi t / 1 s
+ 2 pi j / n) [N m], with mu = 2 (the default: in the coulomb mode the wheels stick, every
physics step checks the friction limit); an episode that ends is reset (counted in the
round). The swimmer and the MuJoCo model take seeded uniform actions in their boxes / the
same torques. Swimmer and the MuJoCo model have no contact modes: they are timed once per
round and shown in both columns.

Per core: every number is the process's CPU time (``time.thread_time``) per step on one thread
(``OPENBLAS_NUM_THREADS=1``, numba's threads 1; MuJoCo is single-threaded), which is what a
step costs a core on this shared machine; the wall time is in the JSON. The load
(``os.getloadavg``) is printed at the start and the end.

Ratios (the issue's goals): env / Swimmer-v5 >= 1 and env / MuJoCo model >= 2 (speed ratios,
steps per second of the env over the other), batched per robot-step / env >= 10.

Run::

    .venv/bin/python bench/bench_gym.py                       # about 2-3 min
    .venv/bin/python bench/bench_gym.py --rounds 3 --quick    # about 30 s
    .venv/bin/python bench/bench_gym.py --json runs/bench_gym.json --markdown runs/bench_gym.md
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

N_LINKS = 10
MODES = ("exact", "coulomb")
BATCHES = (1, 64, 256, 1024)
WAVE_AMPLITUDE_NM = 0.5
WAVE_PERIOD_S = 1.0
#: Target CPU time of one case in one round [s].
ROUND_BUDGET_S = 0.25


def wave_torques(n_steps: int, n: int = N_LINKS, period_s: float = 0.01,
                 phase0: float = 0.0) -> np.ndarray:
    """(n_steps, n-1) tau_j(t_k) of the travelling wave (module docstring) [N m]."""
    t = np.arange(n_steps)[:, None] * period_s
    j = np.arange(n - 1)[None, :]
    return WAVE_AMPLITUDE_NM * np.sin(2 * math.pi * t / WAVE_PERIOD_S
                                      + 2 * math.pi * j / n + phase0)


class Case:
    """A timed thing: ``step(k)`` does one step (k counts from 0); ``per`` robots per step."""

    def __init__(self, name: str, mode: str, step: Callable[[int], None], per: int = 1):
        self.name, self.mode, self.step, self.per = name, mode, step, per
        self.cpu_us: list[float] = []
        self.wall_us: list[float] = []
        self.k = 0
        self.chunk = 8

    def run_round(self, budget_s: float) -> None:
        """Steps for about ``budget_s`` of CPU; records us per robot-step (CPU and wall)."""
        step = self.step
        c0, w0 = time.thread_time(), time.perf_counter()
        k0 = self.k
        while True:
            for _ in range(self.chunk):
                step(self.k)
                self.k += 1
            c1 = time.thread_time()
            if c1 - c0 >= budget_s:
                break
        w1 = time.perf_counter()
        done = (self.k - k0) * self.per
        self.cpu_us.append((c1 - c0) / done * 1e6)
        self.wall_us.append((w1 - w0) / done * 1e6)

    def warm(self) -> None:
        for _ in range(self.chunk):
            self.step(self.k)
            self.k += 1

    @property
    def us(self) -> float:
        return statistics.median(self.cpu_us)


def single_env_case(mode: str) -> Case:
    import gymnasium

    import snake_gym

    env = gymnasium.make(snake_gym.ENV_ID, contact_models=(mode,))
    env.reset(seed=0)
    taus = wave_torques(4000)

    def step(k: int) -> None:
        _, _, term, trunc, _ = env.step(taus[k % len(taus)])
        if term or trunc:
            env.reset()

    return Case("env (gymnasium.make)", mode, step)


def simulator_case(mode: str) -> Case:
    from snake_model import SnakeParams
    from snake_sim.core import ContactConfig, SimConfig, Simulator

    sim = Simulator(SnakeParams(n_links=N_LINKS), SimConfig(contact=ContactConfig(model=mode)))
    taus = wave_torques(1000)

    def step(k: int) -> None:
        if k % len(taus) == 0:
            sim.reset()
        sim.step(taus[k % len(taus)])

    return Case("Simulator.step alone", mode, step)


def batched_case(mode: str, B: int, libm_trig: bool = False) -> Case:
    from snake_gym.batched import WheeledSnakeVectorEnv

    venv = WheeledSnakeVectorEnv(B, contact_models=(mode,), libm_trig=libm_trig,
                                 max_episode_steps=1000)
    venv.reset(seed=0)
    phases = np.linspace(0.0, 2 * math.pi, B, endpoint=False)
    waves = np.stack([wave_torques(400, phase0=ph) for ph in phases], axis=1)  # (400, B, 9)

    def step(k: int) -> None:
        venv.step(waves[k % len(waves)])

    name = f"batched B={B}" + (" (libm sines)" if libm_trig else "")
    case = Case(name, mode, step, per=B)
    case.chunk = max(1, 64 // B)
    return case


def swimmer_case() -> Case:
    import gymnasium

    env = gymnasium.make("Swimmer-v5")
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]

    def step(k: int) -> None:
        _, _, term, trunc, _ = env.step(actions[k % len(actions)])
        if term or trunc:
            env.reset()

    return Case("Swimmer-v5 (gymnasium.make)", "-", step)


def mujoco_model_case() -> Case:
    import mujoco

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_slip import DT_S, mujoco_initial_state, mujoco_xml

    from snake_model import SnakeParams
    from snake_sim.core import InitialCondition

    p = SnakeParams(n_links=N_LINKS)
    model = mujoco.MjModel.from_xml_string(mujoco_xml(p, 2.0))
    data = mujoco.MjData(model)
    qpos0 = mujoco_initial_state(model, p, InitialCondition().theta(N_LINKS), np.zeros(2))
    data.qpos[:] = qpos0
    mujoco.mj_forward(model, data)
    inner = round(0.01 / DT_S)
    taus = wave_torques(1000)

    def step(k: int) -> None:
        if k % len(taus) == 0:
            mujoco.mj_resetData(model, data)
            data.qpos[:] = qpos0
            mujoco.mj_forward(model, data)
        data.ctrl[:] = taus[k % len(taus)]
        for _ in range(inner):
            mujoco.mj_step(model, data)

    return Case(f"MuJoCo model of the robot ({inner} x mj_step of 1 ms)", "-", step)


def build_cases(batches, with_mujoco: bool) -> tuple[list[Case], list[str]]:
    cases, skipped = [], []
    for mode in MODES:
        cases.append(single_env_case(mode))
        cases.append(simulator_case(mode))
        for B in batches:
            cases.append(batched_case(mode, B))
        cases.append(batched_case(mode, 256 if 256 in batches else batches[-1], libm_trig=True))
    if with_mujoco:
        try:
            cases.append(swimmer_case())
            cases.append(mujoco_model_case())
        except ImportError as exc:
            skipped.append(f"MuJoCo cases skipped: {exc}")
    return cases, skipped


def _find(cases, name_start: str, mode: str) -> Case | None:
    for c in cases:
        if c.name.startswith(name_start) and c.mode in (mode, "-"):
            return c
    return None


def _fmt_us(c: Case | None) -> str:
    if c is None:
        return "-"
    return f"{c.us:.2f} µs ({1e6 / c.us / 1000:.1f} k/s)"


def report(cases: list[Case], meta: dict) -> str:
    """The markdown tables: times, then the ratios against the goals."""
    lines = [f"Machine: {meta['machine']}; {meta['date']}; load (1/5/15 min) "
             f"{meta['load_start']} at the start, {meta['load_end']} at the end; "
             f"{meta['rounds']} rounds interleaved, medians of CPU time per step, one thread.",
             "", "| what was timed | exact mode, per step | coulomb mode, per step |",
             "|---|---|---|"]
    names = []
    for c in cases:
        if c.name not in names:
            names.append(c.name)
    for name in names:
        lines.append(f"| {name} | {_fmt_us(_find(cases, name, 'exact'))} | "
                     f"{_fmt_us(_find(cases, name, 'coulomb'))} |")
    lines += ["", "| ratio (steps per second, per core) | goal | exact | coulomb |",
              "|---|---|---|---|"]
    rows = [("env / Swimmer-v5", "Swimmer-v5", 1.0), ("env / MuJoCo model", "MuJoCo model", 2.0)]
    for label, other, goal in rows:
        cells = []
        for mode in MODES:
            env, o = _find(cases, "env", mode), _find(cases, other, mode)
            cells.append(_ratio(o, env, goal))
        lines.append(f"| {label} | >= {goal:g} | {cells[0]} | {cells[1]} |")
    for name in names:
        if name.startswith("batched"):
            cells = [_ratio(_find(cases, "env", m), _find(cases, name, m), 10.0) for m in MODES]
            lines.append(f"| {name} per robot-step / env | >= 10 | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def _ratio(slow: Case | None, fast: Case | None, goal: float) -> str:
    if slow is None or fast is None:
        return "-"
    r = slow.us / fast.us
    return f"{r:.2f} ({'met' if r >= goal else 'NOT met'})"


def _machine() -> str:
    """``N-core <CPU model>`` from /proc/cpuinfo (the platform's name elsewhere)."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()}-core {model}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="B = 1, 64 only; shorter rounds")
    ap.add_argument("--no-mujoco", action="store_true", help="skip Swimmer-v5 and the model")
    ap.add_argument("--machine", help="how the machine is named in the report")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args(argv)
    import numba

    numba.set_num_threads(1)
    batches = (1, 64) if args.quick else BATCHES
    budget = ROUND_BUDGET_S / (3 if args.quick else 1)
    load_start = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    cases, skipped = build_cases(batches, not args.no_mujoco)
    for c in cases:
        c.warm()
    for r in range(args.rounds):
        for c in cases:
            c.run_round(budget)
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    meta = {"machine": args.machine or _machine(),
            "date": datetime.date.today().isoformat(), "load_start": load_start,
            "load_end": " / ".join(f"{x:.2f}" for x in os.getloadavg()),
            "rounds": args.rounds, "skipped": skipped}
    text = report(cases, meta)
    print(text)
    for s in skipped:
        print(s)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text + "\n")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        rows = [{"name": c.name, "mode": c.mode, "robots_per_step": c.per,
                 "cpu_us_per_robot_step": c.cpu_us, "wall_us_per_robot_step": c.wall_us,
                 "median_cpu_us": c.us} for c in cases]
        args.json.write_text(json.dumps({"meta": meta, "cases": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
