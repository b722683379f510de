"""The record of one run, simulated or recorded: :class:`RunRecord`.

Two sources produce it: the offline closed loop (:func:`snake_study.run.run_experiment`) and
a rosbag2 bag of the ROS suite (:func:`snake_study.load_bag.load_run`). The summary
(:func:`snake_study.metrics.run_summary`), the time-series writer
(:func:`snake_study.writers.write_timeseries_csv`), the figures
(:mod:`snake_study.figures`) and the report all take a RunRecord, so the two sources give
files of one format.

Rows are control instants (the convention of :mod:`snake_study.run`): the state at t_k,
the torque computed from it and held over [t_k, t_{k+1}), the side forces eq. (16) at the
state under that torque, and sigma2 of both measures at the state.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from snake_controller.paths import DesiredPath
from snake_model import SnakeParams

if TYPE_CHECKING:  # the setup's module imports the simulator; a bag's record does not need it
    from .scenario import ExperimentSetup

__all__ = ["RunRecord", "goal_in_force"]


def goal_in_force(t_s: np.ndarray, starts_s) -> np.ndarray:
    """(N,) index of the goal in force at each time of ``t_s`` [s].

    ``starts_s``: the times the goals took effect [s], non-decreasing. Goal i is in force from
    ``starts_s[i]`` until the next one takes effect; times before the first goal take the
    first one (a head-tracking controller sends nothing before it has a goal, so such rows
    only occur in a bag without commands).
    """
    starts = np.asarray(starts_s, dtype=np.float64)
    if starts.ndim != 1 or starts.size == 0:
        raise ValueError(f"starts_s must be a non-empty 1-D sequence, got {starts_s!r}")
    if np.any(np.diff(starts) < 0.0):
        raise ValueError(f"starts_s must be non-decreasing, got {starts_s!r}")
    idx = np.searchsorted(starts, np.asarray(t_s, dtype=np.float64), side="right") - 1
    return np.clip(idx, 0, starts.size - 1)


@dataclass(frozen=True, eq=False)
class RunRecord:
    """Arrays of one run, N rows, one per control instant, and what the run's source knows.

    Arrays (every source):
        t: (N,) time [s], strictly increasing.
        theta: (N, n) absolute link angles [rad].
        r: (N, 2) head (front tip of link 1) position [m].
        r_dot: (N, 2) head velocity [m/s].
        tau: (N, n-1) joint torques held over [t_k, t_{k+1}) [N m].
        f: (N, n) side forces f(theta_k, r_dot_k, tau_k), eq. (16), physical sign [N].
        sigma2: (N,) sigma2 of the proposed measure (eqs. 18-20) at the state [m/s^2].
        sigma2_ordinary: (N,) sigma2 of the ordinary measure (eq. 13) [m/s^2 per N m].
        cross_track_m: (N,) signed cross-track error of the head from the goal in force at
            each row (:meth:`goal_schedule`) [m], left positive.

    Identity (every source):
        kind: the controller kind; None when a bag does not say (no controller
            ``/diagnostics`` recorded).
        params: the robot parameters the arrays were computed with.
        path: the desired path (a bag's last ``goal_path``, else the x axis).
        goals: ((t_s, path), ...): each goal and the time [s] it took effect, in order (a
            bag's ``goal_path`` messages); empty: ``path`` was in force all the run (a
            simulated run). :meth:`goal_schedule` gives both cases as one sequence.
        duration_s: the requested duration [s] of a simulated run (t[-1] <= duration_s);
            for a bag, t[-1] - t[0].
        max_abs_side_force_physics_N: largest |f_i| the run saw [N]: over every physics step
            of a simulated run; over the rows and the recorded ``side_forces`` of a bag.
        kinetic_energy_J: (start, end) kinetic energy [J] at the first and last row.
        wall_s: wall-clock time of the run [s]; None when unknown.
        parameters: the ``parameters`` entry of summary.json (JSON-ready): the whole setup
            of a simulated run, the robot and where it came from for a bag.
        conventions: the ``conventions`` entry of summary.json: how the rows were formed.

    Fields only one source has (None: the source cannot give it):
        slip_steps: (N,) int, slipping physics steps in [t_k, t_{k+1}) (0 in the last row);
            simulated runs only (a bag has no per-period counts).
        slip_steps_counter: the simulator's slip counter from its last ``/diagnostics``
            message; bags only (published once per wall second, so it may miss the last
            steps). For a simulated run the total is ``slip_steps.sum()``.
        status: (N,) the controller's status string of each row; simulated runs only.
        joint_work_J, dissipated_J: the simulator's energy bookkeeping at the end (work of
            the joint torques W, friction loss Q) [J]; simulated runs only.
        setup: the :class:`snake_study.scenario.ExperimentSetup` of a simulated run.
        source: the bag (folder or .mcap file) of a recorded run; None for a simulated one.
        provenance: the ``bag`` entry of a report's summary.json (where each array came
            from, topic counts, damage); None for a simulated run.
        problems: what a bag's reader skipped or doubted (one line each); empty otherwise.

    Wheel contact (coulomb mode; None when the run's wheels cannot slide or the bag has no
    ``wheel_slip``):
        sliding: (M, n) bool, the wheels sliding sideways at each sample.
        lateral_velocity_mps: (M, n) the wheels' lateral velocities [m/s].
        sliding_t: (M,) the sample times [s] when they are not the rows (a bag's
            ``wheel_slip`` messages, decimated like ``side_forces``); None: M = N, the rows.
    """

    kind: str | None
    params: SnakeParams
    path: DesiredPath
    duration_s: float
    t: np.ndarray
    theta: np.ndarray
    r: np.ndarray
    r_dot: np.ndarray
    tau: np.ndarray
    f: np.ndarray
    sigma2: np.ndarray
    sigma2_ordinary: np.ndarray
    cross_track_m: np.ndarray
    max_abs_side_force_physics_N: float
    kinetic_energy_J: tuple[float, float]
    wall_s: float | None
    parameters: Mapping[str, Any]
    conventions: Mapping[str, str]
    slip_steps: np.ndarray | None = None
    slip_steps_counter: int | None = None
    status: tuple[str, ...] | None = None
    joint_work_J: float | None = None
    dissipated_J: float | None = None
    setup: ExperimentSetup | None = None
    source: Path | None = None
    provenance: Mapping[str, Any] | None = None
    problems: tuple[str, ...] = field(default_factory=tuple)
    goals: tuple[tuple[float, DesiredPath], ...] = ()
    sliding: np.ndarray | None = None
    lateral_velocity_mps: np.ndarray | None = None
    sliding_t: np.ndarray | None = None

    @property
    def n_links(self) -> int:
        """Number of links n."""
        return self.theta.shape[1]

    @property
    def phi(self) -> np.ndarray:
        """(N, n-1) joint angles phi_j = theta_{j+1} - theta_j [rad]."""
        return np.diff(self.theta, axis=1)

    @property
    def label(self) -> str:
        """The controller kind, or ``"recorded"`` when the source does not say."""
        return self.kind or "recorded"

    @property
    def total_slip_steps(self) -> int | None:
        """Slipping physics steps of the whole run (per-row sum, else the counter, else None)."""
        if self.slip_steps is not None:
            return int(np.asarray(self.slip_steps).sum())
        return self.slip_steps_counter

    def goal_schedule(self) -> tuple[tuple[float, DesiredPath], ...]:
        """((t_s, path), ...): the goals and when they took effect; ``((t[0], path),)`` for a
        run with one fixed path."""
        return self.goals or ((float(self.t[0]), self.path),)

    def goal_rows(self) -> np.ndarray:
        """(N,) index into :meth:`goal_schedule` of the goal in force at each row."""
        return goal_in_force(self.t, [t for t, _ in self.goal_schedule()])

    def snapshot_indices(self, count: int = 2) -> np.ndarray:
        """Row indices of ``count`` body snapshots evenly spread over the run (first and last)."""
        return np.unique(np.linspace(0, len(self.t) - 1, max(count, 1)).round().astype(int))
