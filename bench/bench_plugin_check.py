"""What the contract checks of a controller plugin cost per ``compute`` (docs/plugins.md).

A plugin's every step goes through :class:`snake_controller.plugins.CheckedController`: the
input check (:func:`snake_controller.contract.check_state`), the plugin, the output check
(:func:`snake_controller.contract.check_output`). Timed side by side in one process, rounds
alternating, medians of per-call times [us]:

* ``check_output`` alone and ``check_state`` alone, on a serpenoid step's output;
* the serpenoid baseline bare and wrapped in a CheckedController (the wrapper's whole cost is
  the difference), and the same for the proposed controller;
* the example plugin (examples/snake_controller_example) bare and wrapped, when it is
  importable (``PYTHONPATH`` holding an install of it).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_plugin_check.py [--rounds R]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from snake_controller.config import ControllerConfig  # noqa: E402
from snake_controller.contract import check_output, check_state  # noqa: E402
from snake_controller.factory import make_controller  # noqa: E402
from snake_controller.plugins import CheckedController, plugin_kinds  # noqa: E402
from snake_model import SnakeParams, serpenoid_theta  # noqa: E402

EXAMPLE = "snake_controller_example/phase_gait"


def per_call_us(fn, calls: int) -> float:
    """Mean time of one ``fn()`` over ``calls`` calls [us]."""
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e6


def cases(params: SnakeParams) -> dict:
    """Name -> a no-argument callable, every one on the same state."""
    theta = serpenoid_theta(params.n_links, 0.3, 1.0, 0.4)
    r, r_dot = np.zeros(2), np.array([0.05, 0.01])
    serp = make_controller("serpenoid", params)
    prop = make_controller("proposed", params)
    out = serp.compute(0.1, theta, r, r_dot)
    n_j = params.n_joints
    found = {
        "check_output": lambda: check_output(out, n_j, "bench"),
        "check_state": lambda: check_state(params, 0.1, theta, r, r_dot),
        "serpenoid bare": lambda: serp.compute(0.1, theta, r, r_dot),
        "serpenoid checked": (lambda c: lambda: c.compute(0.1, theta, r, r_dot))(
            CheckedController(serp, "bench/serpenoid", params)),
        "proposed bare": lambda: prop.compute(0.1, theta, r, r_dot),
        "proposed checked": (lambda c: lambda: c.compute(0.1, theta, r, r_dot))(
            CheckedController(prop, "bench/proposed", params)),
    }
    if EXAMPLE in plugin_kinds():
        checked = make_controller(EXAMPLE, params, ControllerConfig())
        found["example plugin bare"] = (lambda c: lambda: c.compute(0.1, theta, r, r_dot))(
            checked.controller)
        found["example plugin checked"] = (lambda c: lambda: c.compute(0.1, theta, r, r_dot))(
            checked)
    return found


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args(argv)
    params = SnakeParams()
    found = cases(params)
    for fn in found.values():  # warm: kernels loaded, caches filled
        per_call_us(fn, 200)
    times: dict[str, list[float]] = {name: [] for name in found}
    for _ in range(args.rounds):
        for name, fn in found.items():
            times[name].append(per_call_us(fn, args.calls))
    med = {name: statistics.median(v) for name, v in times.items()}
    print(f"n = {params.n_links}, {args.rounds} rounds x {args.calls} calls, load "
          f"{os.getloadavg()[0]:.2f}; median per call [us]:")
    for name, us in med.items():
        print(f"  {name:24s} {us:8.2f}")
    for base in ("serpenoid", "proposed", "example plugin"):
        if f"{base} bare" in med:
            bare, checked = med[f"{base} bare"], med[f"{base} checked"]
            print(f"  {base}: checks add {checked - bare:.2f} us ({checked / bare:.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
