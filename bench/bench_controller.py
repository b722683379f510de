"""Benchmark of the controller core: median time per control step, and the closed loop's speed.

Measures, in one process:

* the median wall time [us] of one ``compute()`` of the head-tracking
  controller (guidance, alpha_m search over K candidates with the RK4
  rollout, eq. 24, current sigma2), measure "proposed" and "ordinary", at
  n = 4, 10, 30, 100, with the default configuration (K = 16, H = 0.5 s,
  5 RK4 steps), and the same for the compiled kernel alone (no Python
  wrapper);
* the same step by the straightforward dense implementation
  (:class:`snake_controller.reference.DenseReferenceController`: dense F, M, C,
  D, X matrices of :mod:`snake_model.dense` at every RK4 stage, SVD for sigma2,
  ``pinv`` for eq. 24), and the ratio dense / compiled;
* the real-time factor of the paper's scenario (n = 10, 30 s, physics 1 ms
  RK4, control 100 Hz, proposed measure) through :class:`snake_sim.core.Simulator`.

Targets (PASS/FAIL): <= 1 ms per step at n = 10, <= 10 ms at n = 100, >= 10x
real time for the 30 s scenario. Run from the repository root:

    PYTHONPATH=src/snake_model:src/snake_sim:src/snake_controller .venv/bin/python \\
        bench/bench_controller.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

# Single-threaded BLAS for the dense baseline: on a shared 2-core machine its multi-threaded
# pinv/SVD otherwise fights other processes and its time varies by 10x between runs.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402

from snake_controller.core import ControllerConfig  # noqa: E402
from snake_controller.factory import make_controller  # noqa: E402
from snake_controller.reference import DenseReferenceController  # noqa: E402
from snake_controller.search import FAST_PATH_TOL, control_step_kernel  # noqa: E402
from snake_model import SnakeParams, serpenoid_theta  # noqa: E402

TARGET_US = {10: 1000.0, 100: 10000.0}
TARGET_RTF = 10.0


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def state(n: int):
    """A moving, winding state of the kind the controller sees in the paper's run."""
    theta = serpenoid_theta(n, 0.4, 1.0, 0.7)
    return theta, np.array([0.1, 0.2]), np.array([0.25, 0.04])


def median_us(fn, reps: int) -> float:
    fn()  # warm-up (JIT compilation is cached on disk, this also fills caches)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def kernel_call(ctl, theta, r_dot, alpha_t, w_m):
    cfg = ctl.config
    p = ctl.params
    sig = np.empty(cfg.n_directions)
    code = {"none": 0, "ordinary": 1, "proposed": 2}[cfg.measure]
    return lambda: control_step_kernel(
        theta, r_dot[0], r_dot[1], alpha_t[0], alpha_t[1], cfg.w_t, w_m,
        cfg.alpha_m_norm_mps2, cfg.n_directions, cfg.horizon_s, cfg.rollout_steps,
        p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max, cfg.rcond, cfg.pinv_rcond,
        FAST_PATH_TOL, code, math.inf, sig)


def bench_steps(quick: bool) -> bool:
    ok = True
    print("\nControl step (default config: K = 16 candidates, H = 0.5 s, 5 RK4 steps)")
    print(f"{'n':>4} {'measure':>9} {'compute us':>11} {'kernel us':>10} {'dense us':>12} "
          f"{'dense/compute':>14}  target")
    dense_reps = {4: 20, 10: 10, 30: 5, 100: 3}
    for n in (4, 10, 30, 100):
        params = SnakeParams(n_links=n)
        theta, r, r_dot = state(n)
        for measure in ("proposed", "ordinary"):
            cfg = ControllerConfig(measure=measure)
            ctl = make_controller(measure, params, cfg)
            fast = median_us(lambda c=ctl, th=theta, r=r, rd=r_dot: c.compute(0.0, th, r, rd),
                             200 if quick else 1000)
            _, alpha_t = ctl.tracking(r, r_dot)
            w_m = cfg.c_wm * np.linalg.norm(r_dot) / cfg.v_mps
            kern = median_us(kernel_call(ctl, theta, r_dot, alpha_t, w_m), 200 if quick else 1000)
            reps = 1 if (quick and n >= 30) else dense_reps[n]
            dense_ctl = DenseReferenceController(params, cfg)
            slow = median_us(lambda d=dense_ctl, th=theta, r=r, rd=r_dot: d.compute(0.0, th, r, rd),
                             reps)
            verdict = ""
            if n in TARGET_US and measure == "proposed":
                passed = fast <= TARGET_US[n]
                ok &= passed
                verdict = f"{'PASS' if passed else 'FAIL'} (<= {TARGET_US[n]:.0f} us)"
            print(f"{n:>4} {measure:>9} {fast:>11.1f} {kern:>10.1f} {slow:>12.0f} "
                  f"{slow / fast:>13.0f}x  {verdict}", flush=True)
    return ok


def bench_scenario() -> bool:
    try:
        from snake_sim.core import InitialCondition, SimConfig, Simulator
    except ImportError as exc:
        print(f"\n30 s scenario: skipped, snake_sim.core not importable ({exc})")
        return True
    params = SnakeParams()
    ctl = make_controller("proposed", params)
    sim = Simulator(params, SimConfig(dt_s=1e-3, control_period_s=0.01,
                                      initial=InitialCondition()))
    # warm-up of both (compilation from the on-disk cache)
    rep = sim.reset()
    sim.step(ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot).tau_Nm)
    rep = sim.reset()
    t_ctl = 0.0
    t0 = time.perf_counter()
    for _ in range(3000):
        t1 = time.perf_counter()
        out = ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
        t_ctl += time.perf_counter() - t1
        rep = sim.step(out.tau_Nm)
    wall = time.perf_counter() - t0
    rtf = 30.0 / wall
    passed = rtf >= TARGET_RTF
    print("\n30 s paper scenario (n = 10, x axis, proposed, physics 1 ms RK4, control 100 Hz)")
    print(f"  wall {wall:.2f} s (controller {t_ctl:.2f} s, simulator + loop {wall - t_ctl:.2f} s)"
          f", real-time factor {rtf:.1f}x  {'PASS' if passed else 'FAIL'} (>= {TARGET_RTF:.0f}x)")
    print(f"  end: head at x = {rep.r[0]:.2f} m, y = {rep.r[1]:.3f} m, "
          f"|f| > f_max in {rep.slip_steps_total} physics steps")
    return passed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (about 10 s)")
    args = ap.parse_args(argv)
    print(f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs, {platform.system()} "
          f"{platform.release()}; python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__}; single thread, medians of repeated calls")
    ok = bench_steps(args.quick)
    ok &= bench_scenario()
    print(f"\noverall: {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
