#!/usr/bin/env python3
"""Speed of the snake_sim integrator on the serpenoid gait, and a MuJoCo comparison.

Workload. The open-loop serpenoid gait: joint PD torques at 100 Hz (zero-order
hold over the 10 ms control period) tracking eq. (21),

    phi_ref_i(t) = a sin(omega t + 2 pi T (i-1)/n),    a = 0.5 rad, T = 1, omega = 2 rad/s,
    tau_i = K_P (phi_ref_i - phi_i) + K_D (phi_ref_dot_i - phi_dot_i),
    K_P = 5 N m/rad, K_D = 0.5 N m s/rad,

from the default initial condition of :class:`snake_sim.core.InitialCondition`
but with the posture phi_ref(0) (head at the origin, 0.05 m/s along +x),
robot parameters of Section 4 (config/robot.yaml defaults), physics step 1 ms.
With these gains the gait is stable at every n benchmarked and no wheel slips
(f_max = 500 N). The robot has only two degrees of freedom (the head
velocity; theta_dot = F r_dot), so the joints cannot follow nine independent
references: tracking is loose and the head drifts slowly (tail first for
omega > 0: the body wave of eq. 21 travels toward the head).

What is timed, per n:

* ``kernel``: :func:`snake_sim.integrator.rk4_hold`, the compiled RK4 loop, one
  call per control period (10 physics steps with the torque held, side forces
  and the slip check at every step, energy accumulators), replaying the torque
  sequence recorded from the closed loop; reported per physics step.
* ``step()``: :meth:`snake_sim.core.Simulator.step` in the closed loop (PD law
  in Python included), per control period: what a ROS node pays.
* ``mujoco`` (when the ``mujoco`` package is importable): ``mujoco.mj_step`` with
  ``nstep=10`` per control period on a comparison model (below), the same PD
  law and gains, per physics step. Its wheels are real contacts, so they can
  slip sideways; the lateral wheel velocity is measured (velocimeter sensor
  at each wheel centre, in the link frame) and printed next to ours (ours is
  exact by construction: theta_dot = F r_dot).

MuJoCo comparison model (an approximation, built for timing): a planar chain
of n links (root: slide x, slide y, slide z, hinge z; links joined by z-hinges
with a motor each, gear 1), each link of mass m - m_w and yaw inertia J, with a
spherical wheel of radius 5 cm and mass m_w = 10 g on a free axle (hinge along
the link's lateral axis) under its centre. Gravity 9.81 m/s^2 presses the
wheels on a plane with isotropic Coulomb friction mu = 5 (soft contacts,
condim 3, elliptic cones): the wheel rolls freely along the link and resists
lateral motion up to mu N ~ 33 N per wheel. D_xy is modelled by axle damping
D_xy rho^2, D_phi by joint damping; D_theta only on the root yaw (a world-frame
link rotational friction has no MuJoCo joint equivalent). Options: timestep
1 ms, integrator implicitfast, default solver (Newton).

Method. Everything is warmed up first (numba compilation and MuJoCo model
compilation excluded). Each repeat runs ``--duration`` seconds of simulated
time from the initial state; the timed calls are summed with
``time.perf_counter_ns`` with the garbage collector off. The median (and the
minimum) over ``--repeats`` repeats is reported. No timing is asserted.

Run (from the repository root)::

    PYTHONPATH=src/snake_model:src/snake_sim .venv/bin/python bench/bench_sim.py
    ... bench/bench_sim.py --sizes 4 10 --duration 1 --repeats 3 --json out.json

MuJoCo is not a dependency of the suite. Without it the comparison is skipped
with a message; ``pip install mujoco`` (into a separate venv, run this script
with that venv's python and the same PYTHONPATH) enables it.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field

import numba
import numpy as np

from snake_model import SnakeParams, constraint_matrices
from snake_sim.core import InitialCondition, SimConfig, Simulator
from snake_sim.integrator import rk4_hold

DEFAULT_SIZES = (4, 10, 30, 100)

# gait (eq. 21) and PD law
GAIT_A_RAD = 0.5
GAIT_T = 1.0
GAIT_OMEGA_RADPS = 2.0
K_P = 5.0  # N m / rad
K_D = 0.5  # N m s / rad

DT_S = 1e-3
CONTROL_PERIOD_S = 1e-2

# MuJoCo comparison model
MJ_WHEEL_RADIUS_M = 0.05
MJ_WHEEL_MASS_KG = 0.01
MJ_FRICTION = 5.0
MJ_GRAVITY = 9.81

#: Targets from the issue (MuJoCo timings measured elsewhere): per 1 ms physics step.
TARGET_US = {10: 30.0, 100: 200.0}


def gait_reference(n: int, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """phi_ref (n-1,) [rad] and phi_ref_dot (n-1,) [rad/s] of eq. (21) at time t_s."""
    i = np.arange(n - 1)
    phase = GAIT_OMEGA_RADPS * t_s + 2.0 * math.pi * GAIT_T * i / n
    return GAIT_A_RAD * np.sin(phase), GAIT_A_RAD * GAIT_OMEGA_RADPS * np.cos(phase)


def pd_torque(n: int, t_s: float, phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
    """Joint PD torques (n-1,) [N m] tracking the gait."""
    ref, ref_dot = gait_reference(n, t_s)
    return K_P * (ref - phi) + K_D * (ref_dot - phi_dot)


@dataclass
class Result:
    n: int
    kernel_us_per_step: float = math.nan
    kernel_us_per_step_min: float = math.nan
    step_us_per_period: float = math.nan
    head_displacement_m: float = math.nan
    max_abs_side_force_N: float = math.nan
    slip_steps: int = 0
    constraint_residual_mps: float = math.nan
    mujoco_us_per_step: float = math.nan
    mujoco_us_per_step_min: float = math.nan
    mujoco_head_displacement_m: float = math.nan
    mujoco_lateral_rms_mps: float = math.nan
    mujoco_lateral_max_mps: float = math.nan
    mujoco_along_rms_mps: float = math.nan
    mujoco_error: str = ""
    notes: list[str] = field(default_factory=list)


def _sim(n: int) -> Simulator:
    params = SnakeParams(n_links=n)
    phi0, _ = gait_reference(n, 0.0)
    cfg = SimConfig(
        dt_s=DT_S, control_period_s=CONTROL_PERIOD_S,
        initial=InitialCondition(phi_rad=tuple(phi0)),
    )
    return Simulator(params, cfg)


def bench_ours(n: int, duration_s: float, repeats: int, res: Result) -> None:
    sim = _sim(n)
    p = sim.params
    periods = round(duration_s / CONTROL_PERIOD_S)
    # closed loop: record the torques, time step() (with the PD law)
    step_times = []
    taus: list[np.ndarray] = []
    worst_residual = 0.0
    for rep_i in range(repeats + 1):  # first round = warm-up
        rep = sim.reset()
        taus = []
        gc.disable()
        t0 = time.perf_counter_ns()
        for _ in range(periods):
            tau = pd_torque(n, rep.t_s, rep.phi, rep.phi_dot)
            rep = sim.step(tau)
            taus.append(tau)
        t1 = time.perf_counter_ns()
        gc.enable()
        if rep_i > 0:
            step_times.append((t1 - t0) / periods / 1e3)
    res.step_us_per_period = statistics.median(step_times)
    res.head_displacement_m = float(np.linalg.norm(rep.r - sim.config.initial.head_xy_m))
    res.slip_steps = rep.slip_steps_total
    # side forces and the no-sideslip residual along one run (untimed)
    rep = sim.reset()
    max_f = 0.0
    for tau in taus:
        rep = sim.step(tau)
        max_f = max(max_f, rep.max_abs_side_force_N)
        A, B = constraint_matrices(p, rep.theta)
        theta_dot = rep.yaw_rate_radps + np.concatenate(([0.0], np.cumsum(rep.phi_dot)))
        # A theta_dot + B r_dot = -(lateral wheel velocity) / 1: units m/s
        worst_residual = max(worst_residual, float(np.abs(A @ theta_dot + B @ rep.r_dot).max()))
    res.max_abs_side_force_N = max_f
    res.constraint_residual_mps = worst_residual
    # the compiled kernel alone, replaying the torques
    z0 = np.concatenate((sim.config.initial.state(n), [0.0, 0.0]))
    args = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max)
    f = np.empty(n)
    zd = np.empty(n + 6)
    k = sim.steps_per_period
    kernel_times = []
    for rep_i in range(repeats + 1):
        z = z0.copy()
        gc.disable()
        t0 = time.perf_counter_ns()
        for tau in taus:
            rk4_hold(z, tau, k, DT_S, *args, f, zd)
        t1 = time.perf_counter_ns()
        gc.enable()
        if rep_i > 0:
            kernel_times.append((t1 - t0) / (periods * k) / 1e3)
    if not np.allclose(z[: n + 4], rep.x, rtol=0.0, atol=0.0):
        raise SystemExit(f"n={n}: kernel replay differs from Simulator.step (not deterministic)")
    res.kernel_us_per_step = statistics.median(kernel_times)
    res.kernel_us_per_step_min = min(kernel_times)


# ----------------------------------------------------------------- MuJoCo


def mujoco_xml(p: SnakeParams, friction: float = MJ_FRICTION) -> str:
    """MJCF of the comparison model (see the module docstring)."""
    n, l, rho = p.n_links, p.l, MJ_WHEEL_RADIUS_M
    m_link = p.m - MJ_WHEEL_MASS_KG
    i_wheel = 0.4 * MJ_WHEEL_MASS_KG * rho * rho
    i_side = max(p.J, 1e-4)
    fr = f"{friction} 0.005 0.0001"

    def link(i: int) -> str:
        return (
            f'<inertial pos="0 0 0" mass="{m_link}" diaginertia="{i_side} {i_side} {p.J}"/>'
            f'<geom type="capsule" fromto="{l} 0 0 {-l} 0 0" size="0.02" rgba=".2 .6 .3 1"/>'
            f'<site name="c{i}" pos="0 0 0"/>'
            f'<body name="w{i}" pos="0 0 0">'
            f'<joint name="axle{i}" type="hinge" axis="0 1 0" damping="{p.D_xy * rho * rho}"/>'
            f'<inertial pos="0 0 0" mass="{MJ_WHEEL_MASS_KG}" '
            f'diaginertia="{i_wheel} {i_wheel} {i_wheel}"/>'
            f'<geom type="sphere" size="{rho}" contype="1" conaffinity="0" condim="3" '
            f'friction="{fr}"/>'
            "</body>"
        )

    body = (
        f'<body name="link1" pos="0 0 {rho}">'
        '<joint name="root_x" type="slide" axis="1 0 0"/>'
        '<joint name="root_y" type="slide" axis="0 1 0"/>'
        '<joint name="root_z" type="slide" axis="0 0 1"/>'
        f'<joint name="root_yaw" type="hinge" axis="0 0 1" damping="{p.D_theta}"/>'
        + link(1)
    )
    for i in range(2, n + 1):
        body += (
            f'<body name="link{i}" pos="{-2.0 * l} 0 0">'
            f'<joint name="j{i - 1}" type="hinge" axis="0 0 1" pos="{l} 0 0" '
            f'damping="{p.D_phi}"/>' + link(i)
        )
    body += "</body>" * n
    motors = "".join(f'<motor joint="j{j}" gear="1"/>' for j in range(1, n))
    sensors = "".join(f'<velocimeter site="c{i}"/>' for i in range(1, n + 1))
    return (
        '<mujoco model="wheeled_snake">'
        f'<option timestep="{DT_S}" gravity="0 0 {-MJ_GRAVITY}" integrator="implicitfast" '
        'cone="elliptic"/>'
        '<default><geom contype="0" conaffinity="0"/></default>'
        "<worldbody>"
        f'<geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="1" '
        f'friction="{fr}"/>'
        + body
        + "</worldbody>"
        + f"<actuator>{motors}</actuator><sensor>{sensors}</sensor></mujoco>"
    )


def _mj_initial_state(mujoco, model, sim: Simulator):
    """qpos, qvel matching the simulator's initial state (wheel 1 centre, rates, wheel spin)."""
    from snake_model import link_angle_rates, wheel_positions, wheel_velocities

    p = sim.params
    n = p.n_links
    theta, r, r_dot = sim.theta, sim.r, sim.r_dot
    pw = wheel_positions(p, theta, r)
    vw = wheel_velocities(p, theta, r_dot)
    thd = link_angle_rates(p, theta, r_dot)
    qpos = np.zeros(model.nq)
    qvel = np.zeros(model.nv)

    def adr(name):
        j = model.joint(name)
        return int(j.qposadr[0]), int(j.dofadr[0])

    for name, q, v in (
        ("root_x", pw[0, 0], vw[0, 0]),
        ("root_y", pw[0, 1], vw[0, 1]),
        ("root_yaw", theta[0], thd[0]),
    ):
        a_q, a_v = adr(name)
        qpos[a_q], qvel[a_v] = q, v
    for j in range(1, n):
        a_q, a_v = adr(f"j{j}")
        qpos[a_q], qvel[a_v] = theta[j] - theta[j - 1], thd[j] - thd[j - 1]
    for i in range(1, n + 1):
        speed = float(vw[i - 1] @ np.array([math.cos(theta[i - 1]), math.sin(theta[i - 1])]))
        _, a_v = adr(f"axle{i}")
        qvel[a_v] = speed / MJ_WHEEL_RADIUS_M
    return qpos, qvel


def bench_mujoco(
    mujoco, n: int, duration_s: float, repeats: int, res: Result, friction: float = MJ_FRICTION
) -> None:
    sim = _sim(n)
    model = mujoco.MjModel.from_xml_string(mujoco_xml(sim.params, friction))
    data = mujoco.MjData(model)
    qpos0, qvel0 = _mj_initial_state(mujoco, model, sim)
    jq = np.array([int(model.joint(f"j{j}").qposadr[0]) for j in range(1, n)])
    jv = np.array([int(model.joint(f"j{j}").dofadr[0]) for j in range(1, n)])
    k = round(CONTROL_PERIOD_S / DT_S)
    periods = round(duration_s / CONTROL_PERIOD_S)
    times = []
    lateral: list[np.ndarray] = []
    along: list[np.ndarray] = []
    for rep_i in range(repeats + 1):
        mujoco.mj_resetData(model, data)
        data.qpos[:] = qpos0
        data.qvel[:] = qvel0
        mujoco.mj_forward(model, data)
        start_xy = data.xpos[1, :2].copy()
        lateral, along = [], []
        elapsed = 0
        gc.disable()
        for _ in range(periods):
            data.ctrl[:] = pd_torque(n, data.time, data.qpos[jq], data.qvel[jv])
            t0 = time.perf_counter_ns()
            mujoco.mj_step(model, data, nstep=k)
            elapsed += time.perf_counter_ns() - t0
            v = data.sensordata.reshape(n, 3)
            lateral.append(v[:, 1].copy())
            along.append(v[:, 0].copy())
        gc.enable()
        if rep_i > 0:
            times.append(elapsed / (periods * k) / 1e3)
        if not np.isfinite(data.qpos).all():
            raise RuntimeError("MuJoCo state became non-finite")
    lat = np.array(lateral)
    alo = np.array(along)
    res.mujoco_us_per_step = statistics.median(times)
    res.mujoco_us_per_step_min = min(times)
    res.mujoco_head_displacement_m = float(np.linalg.norm(data.xpos[1, :2] - start_xy))
    res.mujoco_lateral_rms_mps = float(np.sqrt(np.mean(lat**2)))
    res.mujoco_lateral_max_mps = float(np.abs(lat).max())
    res.mujoco_along_rms_mps = float(np.sqrt(np.mean(alo**2)))


# ----------------------------------------------------------------- main


def environment() -> dict:
    import os

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "numba": numba.__version__,
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES))
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo comparison")
    ap.add_argument("--mj-friction", type=float, default=MJ_FRICTION,
                    help="Coulomb friction coefficient of the MuJoCo wheels")
    ap.add_argument("--json", help="write the results to this file")
    args = ap.parse_args(argv)

    env = environment()
    mujoco = None
    if not args.no_mujoco:
        try:
            import mujoco  # noqa: F811
        except ImportError as exc:
            print(
                f"MuJoCo comparison skipped: the 'mujoco' package is not importable ({exc}).\n"
                "  Install it into a separate venv (pip install mujoco) and run this script "
                "with that python and the same PYTHONPATH."
            )
            mujoco = None
    if mujoco is not None:
        env["mujoco"] = mujoco.__version__
    print("environment:", ", ".join(f"{k}={v}" for k, v in env.items()))
    print(
        f"workload: serpenoid PD gait a={GAIT_A_RAD} rad, T={GAIT_T}, omega={GAIT_OMEGA_RADPS} "
        f"rad/s, K_P={K_P} N m/rad, K_D={K_D} N m s/rad, dt={DT_S * 1e3:g} ms, control period "
        f"{CONTROL_PERIOD_S * 1e3:g} ms, {args.duration:g} s simulated x {args.repeats} repeats"
    )
    t0 = time.perf_counter()
    _sim(4).step(np.zeros(3))
    print(f"first Simulator + step in this process: {time.perf_counter() - t0:.2f} s "
          "(numba cache load or compile)")

    results = []
    for n in args.sizes:
        res = Result(n=n)
        bench_ours(n, args.duration, args.repeats, res)
        if mujoco is not None:
            try:
                bench_mujoco(mujoco, n, args.duration, args.repeats, res, args.mj_friction)
            except Exception as exc:  # report and go on with the other sizes
                res.mujoco_error = f"{type(exc).__name__}: {exc}"
        results.append(res)
        print(
            f"n={n:4d}  kernel {res.kernel_us_per_step:8.2f} us/step (min "
            f"{res.kernel_us_per_step_min:.2f})  step() {res.step_us_per_period:8.1f} us/period  "
            f"head moved {res.head_displacement_m:.3f} m  max|f| {res.max_abs_side_force_N:.2f} N  "
            f"|f| > f_max steps {res.slip_steps}  "
            f"constraint residual {res.constraint_residual_mps:.1e} m/s"
        )
        if mujoco is not None:
            if res.mujoco_error:
                print(f"        mujoco failed: {res.mujoco_error}")
            else:
                print(
                    f"        mujoco {res.mujoco_us_per_step:8.2f} us/step (min "
                    f"{res.mujoco_us_per_step_min:.2f})  ratio mujoco/kernel "
                    f"{res.mujoco_us_per_step / res.kernel_us_per_step:6.1f}x  head moved "
                    f"{res.mujoco_head_displacement_m:.3f} m  wheel lateral velocity rms "
                    f"{res.mujoco_lateral_rms_mps:.2e} max {res.mujoco_lateral_max_mps:.2e} m/s "
                    f"(along-link rms {res.mujoco_along_rms_mps:.2e} m/s)"
                )
    print()
    for n, target in TARGET_US.items():
        for res in results:
            if res.n == n:
                ok = res.kernel_us_per_step < target
                print(
                    f"target n={n}: kernel < {target:g} us/step: "
                    f"{'PASS' if ok else 'FAIL'} ({res.kernel_us_per_step:.2f} us)"
                )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"environment": env, "results": [asdict(r) for r in results]}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
