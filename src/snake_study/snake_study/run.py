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

from snake_controller.errors import ControllerPluginError
from snake_controller.factory import check_kind, make_controller
from snake_model import manipulability
from snake_model import side_forces as model_side_forces
from snake_sim.core import Simulator
from snake_sim.loop import LOCKSTEP, ControlLoop
from snake_sim.period import PeriodRecord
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

    ``kind`` is a built-in kind or an installed controller plugin's ``<package>/<name>``
    (docs/plugins.md).

    Raises :class:`ExperimentError` for an unknown kind or a duration shorter
    than one control period, :class:`snake_model.StateError` when the state
    diverges, :class:`snake_controller.errors.ControllerPluginError` for a plugin that does
    not load or build and :class:`snake_controller.errors.ControllerContractError` (also a
    StateError) for a plugin step that breaks the contract.
    """
    try:
        check_kind(kind)
    except ControllerPluginError as exc:
        raise ExperimentError(str(exc)) from None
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
    sim = Simulator(setup.params, setup.sim)
    rep = sim.reset()
    ke0 = rep.kinetic_energy_J
    ctl = make_controller(kind, setup.params, setup.controller)
    # Warm-up: load the compiled kernels before the clock starts (the output is discarded).
    ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
    manipulability(setup.params, rep.theta, rep.r_dot, "proposed",
                   rcond=setup.controller.pinv_rcond)
    rows = RunRows(setup, n_periods + 1)
    # the suite's control loop, lockstep with the controller in the period; strict: a
    # diverging state raises instead of falling back to zero torque. Every period's record
    # goes to the run's rows (on_period); the last state's command is computed, not applied.
    loop = ControlLoop(sim, mode=LOCKSTEP, controller=ctl, strict=True, on_period=rows.add)
    every = max(1, round(progress_every_s / period))
    max_f_physics = 0.0
    wall0 = time.perf_counter()
    for k in range(n_periods):
        rep = loop.advance(loop.compute().tau_Nm)
        max_f_physics = max(max_f_physics, rep.max_abs_side_force_N)
        if progress is not None and (k + 1) % every == 0 and k + 1 < n_periods:
            progress(kind, rep.t_s, rows.t0 + n_periods * period, time.perf_counter() - wall0)
    out = loop.compute()
    rows.add(loop.period_record(out.tau_Nm, out))
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(kind, float(rows.t[-1]), float(rows.t[-1]), wall)
    end = sim.last_report
    return RunRecord(
        kind=kind, params=setup.params, path=setup.controller.path.build(), duration_s=d,
        **rows.arrays(),
        max_abs_side_force_physics_N=max(max_f_physics, float(np.abs(rows.f).max())),
        kinetic_energy_J=(ke0, end.kinetic_energy_J), wall_s=wall,
        parameters=setup.as_dict(), conventions=dict(CONVENTIONS),
        joint_work_J=end.joint_work_J, dissipated_J=end.dissipated_J, setup=setup,
    )


class RunRows:
    """The run record's consumer of period records: row k of the time series from the record
    of period k (module docstring): the state, the torque held over the period, the
    controller's cross-track error and status, the period's slip steps; and, computed here for
    every kind, the side forces of eq. (16) under the row's torque and sigma2 of both
    measures at the row's state."""

    def __init__(self, setup: ExperimentSetup, rows: int) -> None:
        n = setup.params.n_links
        self._params = setup.params
        self._rcond = setup.controller.pinv_rcond
        self._k = 0
        self.t = np.empty(rows)
        self.theta = np.empty((rows, n))
        self.r = np.empty((rows, 2))
        self.r_dot = np.empty((rows, 2))
        self.tau = np.empty((rows, n - 1))
        self.f = np.empty((rows, n))
        self.sigma2 = np.empty(rows)
        self.sigma2_ordinary = np.empty(rows)
        self.cross_track_m = np.empty(rows)
        self.slip_steps = np.zeros(rows, dtype=np.int64)
        coulomb = setup.sim.contact.model == "coulomb"
        self.sliding = np.zeros((rows, n), dtype=bool) if coulomb else None
        self.lateral_velocity_mps = np.zeros((rows, n)) if coulomb else None
        self.status: list[str] = []

    @property
    def t0(self) -> float:
        return float(self.t[0])

    def add(self, rec: PeriodRecord) -> None:
        """Row k from the record of period k."""
        k = self._k
        params, rcond = self._params, self._rcond
        self.t[k] = rec.t_s
        self.theta[k] = rec.theta
        self.r[k] = rec.r
        self.r_dot[k] = rec.r_dot
        self.tau[k] = rec.tau_Nm
        self.f[k] = model_side_forces(params, rec.theta, rec.r_dot, rec.tau_Nm)
        self.sigma2[k] = manipulability(params, rec.theta, rec.r_dot, "proposed",
                                        rcond=rcond)[1]
        self.sigma2_ordinary[k] = manipulability(params, rec.theta, rec.r_dot, "ordinary",
                                                 rcond=rcond)[1]
        self.cross_track_m[k] = rec.cross_track_m
        self.slip_steps[k] = rec.slip_steps
        if self.sliding is not None:
            self.sliding[k] = rec.sliding
            self.lateral_velocity_mps[k] = rec.lateral_velocity_mps
        self.status.append(rec.status)
        self._k += 1

    def arrays(self) -> dict[str, Any]:
        """The rows as the RunRecord's fields."""
        return dict(t=self.t, theta=self.theta, r=self.r, r_dot=self.r_dot, tau=self.tau,
                    f=self.f, sigma2=self.sigma2, sigma2_ordinary=self.sigma2_ordinary,
                    cross_track_m=self.cross_track_m, slip_steps=self.slip_steps,
                    status=tuple(self.status), sliding=self.sliding,
                    lateral_velocity_mps=self.lateral_velocity_mps)


def check_duration(value: Any) -> float:
    """``value`` as a float duration [s]; ExperimentError unless a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ExperimentError(f"duration_s must be a number [s], got {value!r}")
    d = float(value)
    if not math.isfinite(d) or d <= 0.0:
        raise ExperimentError(f"duration_s must be a finite number > 0 [s], got {value!r}")
    return d
