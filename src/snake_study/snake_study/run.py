"""The paper's locomotion experiment, closed loop, without ROS: :func:`run_experiment`.

Runs a controller of :mod:`snake_controller` against the simulator of
:mod:`snake_sim.core` through the suite's control loop (:class:`snake_sim.loop.ControlLoop`,
lockstep, the controller called inside the period: the loop the ROS nodes and the real-time
mode run, in one process and without DDS) and writes a time series, a summary and the figures
of the paper's Figs. 8-11 (:mod:`snake_study.figures`).

Default scenario (Section 4 of Date, Hoshi and Sampei): n = 10 links with the
Section 4 parameters (``SnakeParams()``), v = 0.35 m/s, desired path the x axis
travelled toward +x, 30 s, RK4 physics step 1 ms, control (torque zero-order
hold) at 100 Hz, and the simulator's default initial condition (serpenoid
posture a = 0.3 rad, T = 1, head at the origin moving at 0.05 m/s along +x).

Time series convention (one row per control instant t_k = k P, k = 0 .. N,
N = floor(duration / P), so N + 1 rows including t = 0 and t = duration):

* the state columns (``t, x, y, vx, vy, theta_*, phi_*``) are the state at t_k;
* ``tau_*`` is the torque the controller computes from that state; the
  simulator holds it over [t_k, t_{k+1}) (zero-order hold), so integrating the
  state of row k with the torque of row k over one period gives row k + 1
  exactly (same RK4 arithmetic: :func:`snake_sim.core.advance_state`). The
  last row's torque is the controller's command at the final state, computed
  but not applied (the run ends there);
* ``f_*`` = f(theta_k, r_dot_k, tau_k) of eq. (16) (:func:`snake_model.side_forces`,
  physical sign): the side forces just after t_k, under the torque of the row.
  (f jumps at each t_k because r_ddot does: the simulator's own period-end
  report pairs the state at t_k with the PREVIOUS period's torque instead.)
* ``sigma2`` is sigma2 of the PROPOSED measure (eqs. 18-20) at the state of the
  row, for every controller kind, so runs are comparable;
  ``sigma2_ordinary`` (eq. 13) follows the required columns, then
  ``cross_track_m`` (signed distance of the head from the path, left
  positive) and ``slip_steps`` (physics steps in [t_k, t_{k+1}) whose end state
  has some |f_i| > f_max; 0 in the last row, after which nothing is simulated).

This module holds the computation (:func:`run_experiment` -> a
:class:`snake_study.record.RunRecord`); the setup (:mod:`snake_study.scenario`), the
metrics (:mod:`snake_study.metrics`, shared with a report from a recorded bag), the
writers (:mod:`snake_study.writers`), the figures and the command line
(:mod:`snake_study.experiment`) are separate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from snake_controller.factory import CONTROLLER_KINDS, make_controller
from snake_model import manipulability
from snake_model import side_forces as model_side_forces
from snake_sim.core import Simulator
from snake_sim.loop import LOCKSTEP, ControlLoop
from snake_sim.timing import PERIODS_RTOL as TIMING_RTOL
from snake_sim.timing import periods_in

from .errors import ExperimentError
from .record import RunRecord
from .scenario import ExperimentSetup

__all__ = [
    "COMPARE_KINDS",
    "CONVENTIONS",
    "DEFAULT_DURATION_S",
    "PERIODS_RTOL",
    "ProgressCallback",
    "check_duration",
    "control_periods",
    "run_experiment",
]

#: Default duration of a run [s] (the paper's figures show 30 s).
DEFAULT_DURATION_S = 30.0
#: Relative tolerance of duration / period (as in snake_sim.core.Simulator.run).
PERIODS_RTOL = TIMING_RTOL
#: Kinds run by ``--compare``, in plotting order (the paper: Fig. 8 ordinary, Fig. 9 proposed).
COMPARE_KINDS = ("ordinary", "proposed")
#: The ``conventions`` entry of a simulated run's summary.json.
CONVENTIONS = {
    "rows": "t_k = k * control_period_s, k = 0..N (t = 0 included)",
    "tau": "torque held over [t_k, t_k+1) (last row: computed, not applied)",
    "f": "side forces eq. (16) at the state of the row under the tau of the row",
    "sigma2": "proposed measure (eqs. 18-20) at the state of the row, every kind",
    "second_half": "rows with t >= t_0 + (t_N - t_0) / 2",
}


def control_periods(duration_s: float, period_s: float) -> int:
    """N = floor(duration / period), with a relative tolerance of PERIODS_RTOL (the same as
    the simulator node's ``stop_at_s``: :func:`snake_sim.timing.periods_in`)."""
    return periods_in(duration_s, period_s)


ProgressCallback = Callable[[str, float, float, float], None]


def run_experiment(kind: str, setup: ExperimentSetup | None = None,
                   duration_s: float = DEFAULT_DURATION_S, *,
                   progress: ProgressCallback | None = None,
                   progress_every_s: float = 1.0) -> RunRecord:
    """Run controller ``kind`` against the simulator for ``duration_s`` [s].

    Closed loop, for k = 0 .. N (N = floor(duration / P), P = control period):
    tau_k = controller(t_k, theta_k, r_k, r_dot_k); record row k; for k < N
    hold tau_k over one period (RK4, ``setup.sim.dt_s``). Deterministic: the
    same arguments give bit-identical arrays.

    ``progress(kind, t_s, duration_s, wall_s)`` is called every
    ``progress_every_s`` of simulated time and at the end.

    Raises :class:`ExperimentError` for an unknown kind or a duration shorter
    than one control period, :class:`snake_model.StateError` when the state
    diverges.
    """
    if kind not in CONTROLLER_KINDS:
        raise ExperimentError(f"controller kind must be one of {CONTROLLER_KINDS}, got {kind!r}")
    setup = ExperimentSetup() if setup is None else setup
    if not isinstance(setup, ExperimentSetup):
        raise ExperimentError(f"setup must be an ExperimentSetup, got {setup!r}")
    d = check_duration(duration_s)
    period = setup.sim.control_period_s
    n_periods = control_periods(d, period)
    if n_periods < 1:
        raise ExperimentError(
            f"duration_s = {duration_s!r} s is shorter than one control period ({period!r} s)"
        )
    params = setup.params
    n = params.n_links
    rcond = setup.controller.pinv_rcond
    rows = n_periods + 1
    t = np.empty(rows)
    theta = np.empty((rows, n))
    r = np.empty((rows, 2))
    r_dot = np.empty((rows, 2))
    tau = np.empty((rows, n - 1))
    f = np.empty((rows, n))
    s2p = np.empty(rows)
    s2o = np.empty(rows)
    cte = np.empty(rows)
    slip = np.zeros(rows, dtype=np.int64)
    coulomb = setup.sim.contact.model == "coulomb"
    sliding = np.zeros((rows, n), dtype=bool) if coulomb else None
    v_lat = np.zeros((rows, n)) if coulomb else None
    status: list[str] = []

    sim = Simulator(params, setup.sim)
    rep = sim.reset()
    ke0 = rep.kinetic_energy_J
    ctl = make_controller(kind, params, setup.controller)
    # Warm-up: load the compiled kernels before the clock starts (the output is discarded).
    ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
    manipulability(params, rep.theta, rep.r_dot, "proposed", rcond=rcond)
    # the suite's control loop, lockstep with the controller in the period; strict: a
    # diverging state raises instead of falling back to zero torque
    loop = ControlLoop(sim, mode=LOCKSTEP, controller=ctl, strict=True)
    every = max(1, round(progress_every_s / period))
    max_f_physics = 0.0
    wall0 = time.perf_counter()
    for k in range(rows):
        rep = loop.report
        out = loop.compute()
        t[k] = loop.t_s
        theta[k] = rep.theta
        r[k] = rep.r
        r_dot[k] = rep.r_dot
        tau[k] = out.tau_Nm
        f[k] = model_side_forces(params, rep.theta, rep.r_dot, out.tau_Nm)
        s2p[k] = manipulability(params, rep.theta, rep.r_dot, "proposed", rcond=rcond)[1]
        s2o[k] = manipulability(params, rep.theta, rep.r_dot, "ordinary", rcond=rcond)[1]
        cte[k] = out.cross_track_m
        if coulomb:
            sliding[k] = rep.sliding
            v_lat[k] = rep.lateral_velocity_mps
        status.append(out.status)
        if k < n_periods:
            rep = loop.advance(out.tau_Nm)
            slip[k] = rep.slip_steps_in_period
            max_f_physics = max(max_f_physics, rep.max_abs_side_force_N)
            if progress is not None and (k + 1) % every == 0 and k + 1 < n_periods:
                progress(kind, rep.t_s, t[0] + n_periods * period, time.perf_counter() - wall0)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(kind, float(t[-1]), float(t[-1]), wall)
    end = sim.last_report
    return RunRecord(
        kind=kind, params=params, path=setup.controller.path.build(), duration_s=d, t=t,
        theta=theta, r=r, r_dot=r_dot, tau=tau, f=f, sigma2=s2p, sigma2_ordinary=s2o,
        cross_track_m=cte,
        max_abs_side_force_physics_N=max(max_f_physics, float(np.abs(f).max())),
        kinetic_energy_J=(ke0, end.kinetic_energy_J), wall_s=wall,
        parameters=setup.as_dict(), conventions=dict(CONVENTIONS), slip_steps=slip,
        status=tuple(status), joint_work_J=end.joint_work_J, dissipated_J=end.dissipated_J,
        setup=setup, sliding=sliding, lateral_velocity_mps=v_lat,
    )


def check_duration(value: Any) -> float:
    """``value`` as a float duration [s]; ExperimentError unless a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ExperimentError(f"duration_s must be a number [s], got {value!r}")
    d = float(value)
    if not math.isfinite(d) or d <= 0.0:
        raise ExperimentError(f"duration_s must be a finite number > 0 [s], got {value!r}")
    return d
