"""Quick timing of one env step: WheeledSnake-v0 (exact and coulomb) beside Swimmer-v5.

    OPENBLAS_NUM_THREADS=1 python bench/bench_env_step.py [--steps 2000] [--repeats 5]

All made with ``gymnasium.make`` in this one process; the same random actions (seeded) in
the box; every ``--steps`` steps timed as one block, the median over ``--repeats`` blocks
(interleaved: each block of each env in turn) in microseconds per ``env.step``; the
simulator's own ``Simulator.step`` alone for reference; and the load average. The proper
throughput table (the batched env too) is ``bench/bench_gym.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium
import numpy as np

import snake_gym


def _block(env, actions: np.ndarray) -> float:
    """Seconds per step over ``actions`` (resets on episode ends, not timed)."""
    total = 0.0
    for a in actions:
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        total += time.perf_counter() - t0
        if term or trunc:
            env.reset()
    return total / len(actions)


def _sim_block(sim, actions: np.ndarray) -> float:
    t0 = time.perf_counter()
    for a in actions:
        sim.step(a)
    return (time.perf_counter() - t0) / len(actions)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    envs = {
        "WheeledSnake-v0 exact": snake_gym.make(contact_models=("exact",)),
        "WheeledSnake-v0 coulomb": snake_gym.make(contact_models=("coulomb",)),
        "Swimmer-v5": gymnasium.make("Swimmer-v5"),
    }
    actions = {}
    for name, env in envs.items():
        env.reset(seed=0)
        env.action_space.seed(0)
        lo, hi = env.action_space.low, env.action_space.high
        # small torques: a random 3 N m gait folds the snake within a second
        scale = 0.1 if name.startswith("Wheeled") else 1.0
        actions[name] = rng.uniform(lo, hi, (args.steps, lo.size)) * scale
        _block(env, actions[name][:100])  # warm-up
    sims = {name.replace("WheeledSnake-v0", "Simulator.step"): env.unwrapped.sim
            for name, env in envs.items() if name.startswith("Wheeled")}
    times: dict[str, list[float]] = {name: [] for name in [*envs, *sims]}
    for _ in range(args.repeats):
        for name, env in envs.items():
            times[name].append(_block(env, actions[name]))
        for name, sim in sims.items():
            sim.reset()
            times[name].append(_sim_block(sim, actions[name.replace("Simulator.step",
                                                                    "WheeledSnake-v0")]))
    swimmer = statistics.median(times["Swimmer-v5"])
    print(f"load average {os.getloadavg()}, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, {args.repeats} x {args.steps}")
    print(f"{'what':32s} {'us/step':>9s} {'steps/s':>9s} {'Swimmer/this':>13s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:32s} {med * 1e6:9.1f} {1.0 / med:9.0f} {swimmer / med:13.2f}")


if __name__ == "__main__":
    main()
