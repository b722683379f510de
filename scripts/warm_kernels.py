"""Compile every numba kernel of the suite once, so that numba's on-disk cache is warm.

Run by ``make venv`` right after the packages are installed: the first process that calls a
kernel otherwise pays the compilation (about 10-30 s in all), and several node processes
started together would each pay it.
"""

from __future__ import annotations

import time

import numpy as np


def main() -> None:
    t0 = time.perf_counter()
    import snake_model as sm

    p = sm.SnakeParams()
    theta = sm.serpenoid_theta(p.n_links, 0.5, 1.0, 0.3)
    r_dot = np.array([0.3, 0.02])
    tau = np.full(p.n_joints, 0.1)
    sm.dynamics_with_side_forces(p, theta, r_dot, tau)
    sm.forward_dynamics(p, theta, r_dot, tau)
    sm.inverse_dynamics(p, theta, r_dot, [0.1, 0.0])
    sm.side_force_terms(p, theta, r_dot)
    sm.F_dot(p, theta, r_dot)
    sm.state_derivative(p, sm.pack_state(p, theta, [0.0, 0.0], r_dot), tau)
    for measure in sm.MEASURES:
        sm.manipulability(p, theta, r_dot, measure)
        sm.manipulability(p, np.zeros(p.n_links), r_dot, measure)  # rank-loss branch

    from snake_sim.core import SimConfig, Simulator

    sim = Simulator(p, SimConfig())
    sim.reset()
    sim.step(tau)
    from snake_sim.core import ContactConfig

    # the coulomb contact mode, with a torque that makes wheels slide (both branches)
    slippy = Simulator(p, SimConfig(contact=ContactConfig(model="coulomb", mu=0.1)))
    slippy.step(np.full(p.n_joints, 5.0))

    from snake_controller.factory import make_controller

    for kind in ("proposed", "ordinary", "none", "serpenoid"):
        make_controller(kind, p).compute(0.0, theta, np.zeros(2), r_dot)

    from snake_gym.env import WheeledSnakeEnv

    env = WheeledSnakeEnv()  # the env's compiled per-step terms (snake_gym.fused)
    env.reset(seed=0)
    env.step(tau)

    from snake_gym.batched import WheeledSnakeVectorEnv

    for libm_trig in (False, True):  # one signature; both contact modes, lanes and one by one
        venv = WheeledSnakeVectorEnv(17, contact_models=("exact", "coulomb"), mu_range=(0.1, 2.0),
                                     libm_trig=libm_trig)
        venv.reset(seed=0)
        venv.step(np.full((17, p.n_joints), 3.0))
    print(f"numba kernels compiled and cached in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
