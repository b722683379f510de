#!/usr/bin/env python3
"""Wheels that can slip: the coulomb contact mode against MuJoCo from rest, and its cost.

Scenario (issue 16). The paper's robot (n = 10, m = 0.68 kg, J = 5.8e-3 kg m^2, l = 0.5 m)
starts AT REST in the posture phi_ref(0) and its joints follow the serpenoid gait

    phi_ref_i(t) = a sin(omega t + 2 pi T (i-1)/n),   a = 0.5 rad, omega = 2 rad/s, T = 1,
    tau = K_P (phi_ref - phi) + K_D (phi_ref_dot - phi_dot),   K_P = 50 N m/rad, K_D = 5 N m s/rad,

the torque recomputed every 1 ms (control period = physics step = 1 ms). In the exact mode
(no sideslip at any force) the wheels would need side forces of hundreds of newtons and the
robot stalls; with lateral friction mu = 2 (mu m g = 13.3 N per wheel) the wheels skid at first
and the robot gets going.

Three runs of 20 s: snake_sim exact, snake_sim coulomb (mu = 2), MuJoCo (the model of
:func:`mujoco_xml`, lateral mu = 2). Measured: the centre of mass (mean of the wheel
positions, equal link masses) travelled in 20 s, its steady speed over 10-20 s (distance
between the centres of mass at 10 s and 20 s / 10 s), the time the robot is in the gait (from
the start of the first 1 s window after which every 1 s window's centre-of-mass speed is
within 10 % of the steady speed; infinite when the steady speed is below 0.2 m/s: stalled),
the end of the skid (the end of the last 0.1 s window in which some wheel moved sideways
faster than 0.25 m/s), the largest lateral wheel speed and its rms over 10-20 s.

MuJoCo model (built here, not a copy of anything): a planar chain of n links (root: slide
x, y, z and a yaw hinge; z-hinges with a motor each between the links), each link of mass
m - m_w with yaw inertia J, and under its centre a sphere wheel of radius rho = 5 cm and mass
m_w = 10 g on a free axle (hinge along the link's lateral axis); gravity 9.81 m/s^2 presses
each wheel with its link's weight m g on a plane with Coulomb friction mu = 2 (condim 3,
elliptic cone): the wheel rolls along the link and resists lateral motion up to mu m g.
D_xy is an axle damping D_xy rho^2 (along-link part; the lateral part, 1e-3 kg/s, is left out),
D_phi a joint damping, D_theta a damping of the root yaw only. Options: timestep 1 ms,
integrator implicitfast, Newton solver, 10 no-slip iterations. What differs from snake_sim:
MuJoCo's contacts are soft (a regularised, slightly compliant constraint: without the no-slip
iterations a "sticking" wheel creeps sideways at up to 0.17 m/s under the gait's forces and
the robot gets going even at mu = 50, 47 m in 20 s, where snake_sim and the exact model stall
at 3.1 m; with them it stalls too, 2.9 m), its wheels have spin inertia
(2/5 m_w rho^2, an extra 4 g of effective mass along each link) and their own mass sits
below the link, and D_theta acts only on the root.

Cost (``--cost``): us per physics step of the compiled kernels, exact
(:func:`snake_sim.integrator.rk4_hold`) and coulomb (:func:`snake_sim.contact.coulomb_hold`),
replaying the torques recorded in the coulomb closed loop, for n = 4, 10, 30, 100 in two
workloads: ``stick`` - the same gait started in motion with gentle gains (K_P = 5, K_D = 0.5,
10 ms period: bench_sim.py's workload) and mu = 50, so that no wheel slides (the coulomb
mode checks the friction limit at every step and takes the exact RK4 step); ``slide`` - the
first 2 s of the scenario above from rest, wheels sliding. Reported beside: the mean number
of sliding wheels per step and the real-time factor of the coulomb kernel. No timing is
asserted anywhere.

Run::

    .venv/bin/python bench/bench_slip.py                 # the MuJoCo comparison (needs mujoco)
    .venv/bin/python bench/bench_slip.py --cost --no-mujoco
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import statistics
import time
from dataclasses import asdict, dataclass

import numpy as np

from snake_model import SnakeParams, wheel_positions
from snake_sim.contact import N_STATS, coulomb_hold
from snake_sim.core import ContactConfig, InitialCondition, SimConfig, Simulator
from snake_sim.integrator import rk4_hold

GAIT_A_RAD = 0.5
GAIT_T = 1.0
GAIT_OMEGA_RADPS = 2.0
K_P = 50.0  # N m / rad
K_D = 5.0  # N m s / rad
DT_S = 1e-3
MU = 2.0
G_MPS2 = 9.81
DURATION_S = 20.0
GAIT_SPEED_RTOL = 0.1
SKID_LATERAL_MPS = 0.25
WINDOW_S = 0.1

MJ_WHEEL_RADIUS_M = 0.05
MJ_WHEEL_MASS_KG = 0.01
#: MuJoCo's no-slip post-solve iterations: without them its soft frictional contacts let a
#: stuck wheel creep sideways, enough for the robot to get going even at mu = 50.
MJ_NOSLIP_ITERATIONS = 10

COST_SIZES = (4, 10, 30, 100)
#: Friction coefficient of the cost benchmark's stick workload: no wheel reaches mu m g there.
STICK_MU = 50.0


def gait_reference(n: int, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """phi_ref (n-1,) [rad] and phi_ref_dot (n-1,) [rad/s] of eq. (21)."""
    i = np.arange(n - 1)
    phase = GAIT_OMEGA_RADPS * t_s + 2.0 * math.pi * GAIT_T * i / n
    return GAIT_A_RAD * np.sin(phase), GAIT_A_RAD * GAIT_OMEGA_RADPS * np.cos(phase)


def pd_torque(n, t_s, phi, phi_dot, kp=K_P, kd=K_D) -> np.ndarray:
    """tau = K_P (phi_ref - phi) + K_D (phi_ref_dot - phi_dot) [N m]."""
    ref, ref_dot = gait_reference(n, t_s)
    return kp * (ref - phi) + kd * (ref_dot - phi_dot)


@dataclass
class Run:
    """Summary of one 20 s run from rest."""

    name: str
    distance_m: float
    steady_speed_mps: float
    gait_time_s: float
    skid_end_s: float
    max_lateral_mps: float
    steady_lateral_rms_mps: float
    max_side_force_N: float = math.nan
    sliding_steps: int = 0
    wall_s: float = math.nan


def _summary(name, com, lateral, dt_s, wall_s, **extra) -> Run:
    """com (k+1, 2) at every control period from t = 0, lateral (k, n) speeds."""
    k_10 = round(10.0 / dt_s)
    k_20 = round(20.0 / dt_s)
    steady = float(np.linalg.norm(com[k_20] - com[k_10]) / 10.0)
    per_win = round(WINDOW_S / dt_s)
    lat = np.abs(lateral).max(axis=1)
    wins = lat[: (len(lat) // per_win) * per_win].reshape(-1, per_win).max(axis=1)
    bad = np.nonzero(wins > SKID_LATERAL_MPS)[0]
    skid_end = 0.0 if len(bad) == 0 else (bad[-1] + 1) * WINDOW_S
    # in the gait from the start of the first 1 s window after which every 1 s window's
    # centre-of-mass speed is within GAIT_SPEED_RTOL of the steady speed
    per_s = round(1.0 / dt_s)
    speeds = np.linalg.norm(com[per_s::per_s] - com[:-per_s:per_s], axis=1)
    off = np.nonzero(np.abs(speeds - steady) > GAIT_SPEED_RTOL * steady)[0]
    gait_time = math.inf if steady <= 0.2 else (0.0 if len(off) == 0 else off[-1] + 1.0)
    return Run(
        name=name,
        distance_m=float(np.linalg.norm(com[k_20] - com[0])),
        steady_speed_mps=steady,
        gait_time_s=float(gait_time),
        skid_end_s=float(skid_end),
        max_lateral_mps=float(lat.max()),
        steady_lateral_rms_mps=float(np.sqrt(np.mean(lateral[k_10:] ** 2))),
        wall_s=wall_s,
        **extra,
    )


def sim_config(n: int, model: str, mu: float = MU, period_s: float = DT_S,
               head_velocity_mps=(0.0, 0.0)) -> SimConfig:
    phi0, _ = gait_reference(n, 0.0)
    return SimConfig(
        dt_s=DT_S, control_period_s=period_s,
        initial=InitialCondition(phi_rad=tuple(phi0), head_velocity_mps=tuple(head_velocity_mps)),
        contact=ContactConfig(model=model, mu=mu, g_mps2=G_MPS2),
    )


def run_ours(model: str, mu: float = MU, n: int = 10, duration_s: float = DURATION_S) -> Run:
    """The scenario in snake_sim (exact or coulomb)."""
    p = SnakeParams(n_links=n)
    sim = Simulator(p, sim_config(n, model, mu))
    rep = sim.last_report
    steps = round(duration_s / DT_S)
    com = np.empty((steps + 1, 2))
    lateral = np.empty((steps, n))
    com[0] = wheel_positions(p, rep.theta, rep.r).mean(axis=0)
    max_f = 0.0
    t0 = time.perf_counter()
    for k in range(steps):
        rep = sim.step(pd_torque(n, rep.t_s, rep.phi, rep.phi_dot))
        com[k + 1] = wheel_positions(p, rep.theta, rep.r).mean(axis=0)
        lateral[k] = rep.lateral_velocity_mps
        max_f = max(max_f, rep.max_abs_side_force_N)
    wall = time.perf_counter() - t0
    return _summary(f"snake_sim {model}" + (f" mu={mu:g}" if model == "coulomb" else ""),
                    com, lateral, DT_S, wall, max_side_force_N=max_f,
                    sliding_steps=rep.sliding_steps_total)


# ----------------------------------------------------------------- MuJoCo


def mujoco_xml(p: SnakeParams, mu: float = MU) -> str:
    """MJCF of the robot with passive sphere wheels (module docstring)."""
    n, l, rho, mw = p.n_links, p.l, MJ_WHEEL_RADIUS_M, MJ_WHEEL_MASS_KG
    i_w = 0.4 * mw * rho * rho
    i_roll = max(p.J, 1e-4)  # roll/pitch inertia: the chain stays planar, any value > 0 works
    fr = f"{mu} 0.005 0.0001"
    parts = []
    for i in range(1, n + 1):
        head = (
            f'<body name="link1" pos="0 0 {rho}">'
            '<joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" axis="0 1 0"/>'
            '<joint name="z" type="slide" axis="0 0 1"/>'
            f'<joint name="yaw" type="hinge" axis="0 0 1" damping="{p.D_theta}"/>'
            if i == 1 else
            f'<body name="link{i}" pos="{-2.0 * l} 0 0">'
            f'<joint name="j{i - 1}" type="hinge" axis="0 0 1" pos="{l} 0 0" damping="{p.D_phi}"/>'
        )
        parts.append(
            head
            + f'<inertial pos="0 0 0" mass="{p.m - mw}" diaginertia="{i_roll} {i_roll} {p.J}"/>'
            + f'<site name="c{i}" pos="0 0 0"/>'
            + f'<body name="wheel{i}"><joint name="axle{i}" type="hinge" axis="0 1 0" '
            f'damping="{p.D_xy * rho * rho}"/>'
            f'<inertial pos="0 0 0" mass="{mw}" diaginertia="{i_w} {i_w} {i_w}"/>'
            f'<geom type="sphere" size="{rho}" condim="3" friction="{fr}" contype="1" '
            'conaffinity="0"/></body>'
        )
    chain = "".join(parts) + "</body>" * n
    motors = "".join(f'<motor joint="j{j}" gear="1"/>' for j in range(1, n))
    sensors = "".join(f'<velocimeter site="c{i}"/>' for i in range(1, n + 1))
    return (
        '<mujoco model="wheeled_snake_slip">'
        f'<option timestep="{DT_S}" gravity="0 0 {-G_MPS2}" integrator="implicitfast" '
        f'cone="elliptic" solver="Newton" noslip_iterations="{MJ_NOSLIP_ITERATIONS}"/>'
        f'<worldbody><geom type="plane" size="0 0 1" friction="{fr}" contype="0" '
        f'conaffinity="1"/>{chain}</worldbody>'
        f"<actuator>{motors}</actuator><sensor>{sensors}</sensor></mujoco>"
    )


def mujoco_initial_state(model, p: SnakeParams, theta, r):
    """qpos (at rest, qvel = 0) putting wheel 1's centre and the link angles at (theta, r)."""
    pw = wheel_positions(p, theta, r)
    qpos = np.zeros(model.nq)
    for name, value in (("x", pw[0, 0]), ("y", pw[0, 1]), ("yaw", theta[0])):
        qpos[model.joint(name).qposadr[0]] = value
    for j in range(1, p.n_links):
        qpos[model.joint(f"j{j}").qposadr[0]] = theta[j] - theta[j - 1]
    return qpos


def run_mujoco(mujoco, mu: float = MU, n: int = 10, duration_s: float = DURATION_S) -> Run:
    """The scenario in MuJoCo (same start, same PD law every 1 ms)."""
    p = SnakeParams(n_links=n)
    cfg = sim_config(n, "exact")
    theta = cfg.initial.theta(n)
    model = mujoco.MjModel.from_xml_string(mujoco_xml(p, mu))
    data = mujoco.MjData(model)
    data.qpos[:] = mujoco_initial_state(model, p, theta, np.zeros(2))
    mujoco.mj_forward(model, data)
    jq = np.array([model.joint(f"j{j}").qposadr[0] for j in range(1, n)])
    jv = np.array([model.joint(f"j{j}").dofadr[0] for j in range(1, n)])
    sites = [model.site(f"c{i}").id for i in range(1, n + 1)]
    steps = round(duration_s / DT_S)
    com = np.empty((steps + 1, 2))
    lateral = np.empty((steps, n))
    com[0] = data.site_xpos[sites, :2].mean(axis=0)
    t0 = time.perf_counter()
    for k in range(steps):
        data.ctrl[:] = pd_torque(n, data.time, data.qpos[jq], data.qvel[jv])
        mujoco.mj_step(model, data)
        com[k + 1] = data.site_xpos[sites, :2].mean(axis=0)
        lateral[k] = data.sensordata.reshape(n, 3)[:, 1]
    wall = time.perf_counter() - t0
    if not np.isfinite(data.qpos).all():
        raise RuntimeError("MuJoCo state became non-finite")
    return _summary(f"MuJoCo mu={mu:g}", com, lateral, DT_S, wall)


# ----------------------------------------------------------------- cost


@dataclass
class Cost:
    n: int
    workload: str
    exact_us_per_step: float
    coulomb_us_per_step: float
    ratio: float
    mean_sliding_wheels: float
    steps_sliding_fraction: float
    coulomb_real_time_factor: float


def _record(n: int, workload: str, duration_s: float):
    """Torques of the coulomb closed loop, the period, and the start state."""
    if workload == "stick":
        cfg = sim_config(n, "coulomb", mu=STICK_MU, period_s=1e-2,
                         head_velocity_mps=(0.05, 0.0))
        kp, kd = 5.0, 0.5
    else:
        cfg = sim_config(n, "coulomb")
        kp, kd = K_P, K_D
    sim = Simulator(SnakeParams(n_links=n), cfg)
    rep = sim.last_report
    taus = []
    for _ in range(round(duration_s / cfg.control_period_s)):
        tau = pd_torque(n, rep.t_s, rep.phi, rep.phi_dot, kp, kd)
        taus.append(tau)
        rep = sim.step(tau)
    return taus, cfg, sim


def bench_cost(n: int, workload: str, duration_s: float, repeats: int) -> Cost:
    taus, cfg, sim = _record(n, workload, duration_s)
    p = sim.params
    k = cfg.steps_per_period
    steps = len(taus) * k
    x0 = cfg.initial.state(n)
    args = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi)
    c = cfg.contact
    times_e, times_c = [], []
    sliding_wheels = 0
    sliding_steps = 0
    for rep_i in range(repeats + 1):  # first round: warm-up
        z = np.concatenate((x0, [0.0, 0.0]))
        f, zd = np.empty(n), np.empty(n + 6)
        gc.disable()
        t0 = time.perf_counter_ns()
        for tau in taus:
            rk4_hold(z, tau, k, DT_S, *args, p.f_max, f, zd)
        t1 = time.perf_counter_ns()
        gc.enable()
        z = np.concatenate((x0, [0.0, 0.0]))
        thd, lam, u = np.zeros(n), np.zeros(n), np.zeros(n)
        sliding = np.zeros(n, dtype=np.bool_)
        st = np.zeros(N_STATS)
        coulomb_hold(z, thd, taus[0], 0, DT_S, *args, p.f_max, c.mu, c.mu_k, c.g_mps2, False,
                     sliding, lam, f, u, zd, st)
        count_w = 0
        count_s = 0
        gc.disable()
        t2 = time.perf_counter_ns()
        for tau in taus:
            coulomb_hold(z, thd, tau, k, DT_S, *args, p.f_max, c.mu, c.mu_k, c.g_mps2, False,
                         sliding, lam, f, u, zd, st)
            count_w += int(sliding.sum())
            count_s += int(st[3])
        t3 = time.perf_counter_ns()
        gc.enable()
        if rep_i > 0:
            times_e.append((t1 - t0) / steps / 1e3)
            times_c.append((t3 - t2) / steps / 1e3)
        sliding_wheels, sliding_steps = count_w, count_s
    if not np.array_equal(z[: n + 4], sim.x):
        raise SystemExit(f"n={n} {workload}: kernel replay differs from Simulator.step")
    e = statistics.median(times_e)
    cu = statistics.median(times_c)
    return Cost(n=n, workload=workload, exact_us_per_step=e, coulomb_us_per_step=cu,
                ratio=cu / e, mean_sliding_wheels=sliding_wheels / len(taus),
                steps_sliding_fraction=sliding_steps / steps,
                coulomb_real_time_factor=DT_S / (cu * 1e-6))


# ----------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo run")
    ap.add_argument("--no-compare", action="store_true", help="skip the 20 s comparison runs")
    ap.add_argument("--cost", action="store_true", help="time the kernels (exact vs coulomb)")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(COST_SIZES))
    ap.add_argument("--cost-duration", type=float, default=2.0, help="simulated s per workload")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write the results to this file")
    args = ap.parse_args(argv)
    out: dict = {"runs": [], "cost": []}
    if not args.no_compare:
        runs = [run_ours("exact"), run_ours("coulomb")]
        if not args.no_mujoco:
            try:
                import mujoco
            except ImportError as exc:
                print(f"MuJoCo run skipped: 'mujoco' is not importable ({exc}); "
                      "pip install mujoco to enable it")
            else:
                runs.append(run_mujoco(mujoco))
        print(f"from rest, PD gait K_P={K_P:g} K_D={K_D:g} every {DT_S * 1e3:g} ms, "
              f"{DURATION_S:g} s, lateral mu={MU:g} (mu m g = {MU * 0.68 * G_MPS2:.1f} N)")
        for r in runs:
            print(f"  {r.name:26s} distance {r.distance_m:7.2f} m  steady speed "
                  f"{r.steady_speed_mps:6.3f} m/s  in the gait after {r.gait_time_s:5.2f} s  skid "
                  f"ends {r.skid_end_s:5.2f} s  lateral max {r.max_lateral_mps:6.3f}, steady rms "
                  f"{r.steady_lateral_rms_mps:6.3f} m/s  max |f| {r.max_side_force_N:7.1f} N"
                  f"  sliding steps {r.sliding_steps:6d}  wall {r.wall_s:5.2f} s")
        out["runs"] = [asdict(r) for r in runs]
    if args.cost:
        print("cost: us per 1 ms physics step, kernels replaying the coulomb closed loop's torques")
        for n in args.sizes:
            for workload in ("stick", "slide"):
                c = bench_cost(n, workload, args.cost_duration, args.repeats)
                out["cost"].append(asdict(c))
                print(f"  n={n:4d} {workload:5s} exact {c.exact_us_per_step:9.2f}  coulomb "
                      f"{c.coulomb_us_per_step:9.2f} us/step  ratio {c.ratio:6.2f}  sliding "
                      f"wheels {c.mean_sliding_wheels:5.2f} (steps with one: "
                      f"{100 * c.steps_sliding_fraction:5.1f} %)  coulomb "
                      f"{c.coulomb_real_time_factor:8.1f}x real time")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
