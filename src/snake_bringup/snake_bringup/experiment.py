"""``snake-experiment``: the paper's locomotion experiment, closed loop, without ROS.

Runs a controller of :mod:`snake_controller.core` against the simulator of
:mod:`snake_sim.core` (the same arithmetic the ROS nodes use, but in one
process and without DDS) and writes a time series, a summary and the figures
of the paper's Figs. 8-11 (:mod:`snake_controller.figures`).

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

The computation (:func:`run_experiment` -> :class:`ExperimentResult`), the
metrics (:func:`summarize`, on plain arrays, shared with a report from a
recorded bag), the writers and the figures are separate.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snake_model import ParameterError, SnakeParams, StateError, load_params, manipulability
from snake_model import side_forces as _side_forces
from snake_sim.core import SimConfig, SimConfigError, Simulator, load_sim_config

from .config import ControllerConfig, load_controller_config
from .errors import ControllerError
from .factory import CONTROLLER_KINDS, make_controller
from .paths import DesiredPath, LinePath

__all__ = [
    "COMPARE_KINDS",
    "CONFIG_SECTIONS",
    "DEFAULT_DURATION_S",
    "EXTRA_COLUMNS",
    "ExperimentError",
    "ExperimentResult",
    "ExperimentSetup",
    "build_parser",
    "compare_summaries",
    "load_experiment_setup",
    "main",
    "run_experiment",
    "summarize",
    "timeseries_columns",
    "write_summary",
    "write_run",
    "write_timeseries_csv",
]

#: Default duration of a run [s] (the paper's figures show 30 s).
DEFAULT_DURATION_S = 30.0
#: Top-level sections a ``--config`` file may hold (each optional).
CONFIG_SECTIONS = ("robot", "sim", "controller")
#: Columns written after the required ones (see the module docstring).
EXTRA_COLUMNS = ("sigma2_ordinary", "cross_track_m", "slip_steps")
#: Relative tolerance of "the controller rate matches the simulator's control period".
_RATE_RTOL = 1e-9
#: Relative tolerance of duration / period (as in snake_sim.core.Simulator.run).
_PERIODS_RTOL = 1e-9
#: Kinds run by ``--compare``, in plotting order (the paper: Fig. 8 ordinary, Fig. 9 proposed).
COMPARE_KINDS = ("ordinary", "proposed")


class ExperimentError(ControllerError):
    """An experiment setting is unusable; the message names the setting and the value."""


# ------------------------------------------------------------------------------ setup


@dataclass(frozen=True)
class ExperimentSetup:
    """Everything a run needs besides the controller kind and the duration.

    Attributes:
        params: the robot (``robot:`` section, :func:`snake_model.load_params`).
        sim: the simulator settings (``sim:`` section, :func:`snake_sim.core.load_sim_config`).
        controller: the controller settings (``controller:`` section,
            :func:`snake_controller.config.load_controller_config`); its
            ``measure`` is replaced by the kind of each run.
        source: the config file the setup came from, or None (all defaults).
    """

    params: SnakeParams = dataclasses.field(default_factory=SnakeParams)
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    source: str | None = None

    def __post_init__(self) -> None:
        for name, cls in (("params", SnakeParams), ("sim", SimConfig),
                          ("controller", ControllerConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ExperimentError(
                    f"setup.{name} must be a {cls.__name__}, got {getattr(self, name)!r}"
                )
        period = self.sim.control_period_s
        rate_period = 1.0 / self.controller.control_rate_hz
        if abs(rate_period - period) > _RATE_RTOL * period:
            raise ExperimentError(
                f"controller.control_rate_hz = {self.controller.control_rate_hz!r} Hz does not "
                f"match sim.control_period_s = {period!r} s (the controller runs once per "
                "control period): set control_rate_hz = 1 / control_period_s"
            )

    def as_dict(self) -> dict[str, Any]:
        """The parameters used, JSON-ready (tuples become lists)."""
        return {
            "robot": self.params.as_dict(),
            "sim": _jsonable(dataclasses.asdict(self.sim)),
            "controller": _jsonable(dataclasses.asdict(self.controller)),
            "config_file": self.source,
        }


def load_experiment_setup(path: str | Path | None = None, *,
                          n_links: int | None = None) -> ExperimentSetup:
    """The setup from a YAML file with optional ``robot:``, ``sim:``, ``controller:`` sections.

    Each present section is read by its package's loader (same format as
    config/robot.yaml, config/sim.yaml, config/controller.yaml); a missing
    section takes the defaults. ``n_links`` (when given) overrides
    ``robot.n_links``. Raises :class:`ExperimentError` for an unreadable file or
    an unknown top-level key, and the loaders' errors (ParameterError,
    SimConfigError, ControllerConfigError: all ValueError) for bad values.
    """
    params, sim, ctl, source = SnakeParams(), SimConfig(), ControllerConfig(), None
    if path is not None:
        import yaml  # local import: only needed for files

        source = str(path)
        try:
            data = yaml.safe_load(Path(path).read_text())
        except OSError as exc:
            raise ExperimentError(f"cannot read experiment config {source!r}: {exc}") from exc
        except yaml.YAMLError as exc:
            raise ExperimentError(f"experiment config {source!r} is not valid YAML: {exc}") from exc
        data = {} if data is None else data
        if not isinstance(data, Mapping):
            raise ExperimentError(
                f"experiment config {source!r} must hold a mapping with optional sections "
                f"{list(CONFIG_SECTIONS)}, got {type(data).__name__}"
            )
        unknown = sorted(str(k) for k in set(data) - set(CONFIG_SECTIONS))
        if unknown:
            raise ExperimentError(
                f"unknown top-level key(s) {unknown} in {source!r}; known: {list(CONFIG_SECTIONS)}"
            )
        if "robot" in data:
            params = load_params(path, section="robot")
        if "sim" in data:
            sim = load_sim_config(path, section="sim")
        if "controller" in data:
            ctl = load_controller_config(path, section="controller")
    if n_links is not None:
        params = params.replace(n_links=n_links)
    setup = ExperimentSetup(params, sim, ctl, source)
    setup.sim.initial.theta(params.n_links)  # a posture of the wrong length fails here, clearly
    return setup


# ------------------------------------------------------------------------------ result


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """Arrays of one closed-loop run, one row per control instant (module docstring).

    N + 1 rows, t_k = k P for k = 0 .. N (P the control period).

    Attributes:
        kind: the controller kind.
        setup: the parameters used.
        duration_s: the requested duration [s] (t[-1] = N P <= duration_s).
        t: (N+1,) time [s].
        theta: (N+1, n) absolute link angles [rad].
        r: (N+1, 2) head (front tip of link 1) position [m].
        r_dot: (N+1, 2) head velocity [m/s].
        tau: (N+1, n-1) joint torques held over [t_k, t_{k+1}) [N m].
        f: (N+1, n) side forces f(theta_k, r_dot_k, tau_k), eq. (16) [N].
        sigma2: (N+1,) sigma2 of the proposed measure at the state [m/s^2].
        sigma2_ordinary: (N+1,) sigma2 of the ordinary measure [m/s^2 per N m].
        cross_track_m: (N+1,) signed cross-track error of the head [m] (left positive).
        slip_steps: (N+1,) int, slipping physics steps in [t_k, t_{k+1}) (0 in the last row).
        status: (N+1,) the controller's status string of each row.
        max_abs_side_force_physics_N: largest |f_i| over every physics step [N].
        joint_work_J, dissipated_J, kinetic_energy_J: energy bookkeeping of the
            simulator at the end (W, Q) and T at t = 0 and at the end [J].
        wall_s: wall-clock time of the closed loop [s] (controller, simulator and
            the per-row f and sigma2; not the imports, JIT loading or file writing).
    """

    kind: str
    setup: ExperimentSetup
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
    slip_steps: np.ndarray
    status: tuple[str, ...]
    max_abs_side_force_physics_N: float
    joint_work_J: float
    dissipated_J: float
    kinetic_energy_J: tuple[float, float]
    wall_s: float

    @property
    def n_links(self) -> int:
        return self.theta.shape[1]

    @property
    def phi(self) -> np.ndarray:
        """(N+1, n-1) joint angles phi_j = theta_{j+1} - theta_j [rad]."""
        return np.diff(self.theta, axis=1)

    @property
    def path(self) -> DesiredPath:
        return self.setup.controller.path.build()

    def snapshot_indices(self, count: int = 2) -> np.ndarray:
        """Row indices of ``count`` body snapshots evenly spread over the run (first and last)."""
        return np.unique(np.linspace(0, len(self.t) - 1, max(count, 1)).round().astype(int))

    def summary(self) -> dict[str, Any]:
        """summary.json: :func:`summarize` of the arrays plus the run's identity and parameters."""
        metrics = summarize(
            self.t, self.r, self.r_dot, self.tau, self.f, sigma2=self.sigma2, path=self.path,
            f_max_N=self.setup.params.f_max, slip_steps=self.slip_steps, wall_s=self.wall_s,
        )
        statuses, counts = np.unique(np.array(self.status), return_counts=True)
        out: dict[str, Any] = {
            "controller": self.kind,
            "n_links": self.n_links,
            "duration_s": float(self.duration_s),
            **metrics,
            "max_abs_side_force_physics_N": float(self.max_abs_side_force_physics_N),
            "joint_work_J": float(self.joint_work_J),
            "dissipated_J": float(self.dissipated_J),
            "kinetic_energy_start_J": float(self.kinetic_energy_J[0]),
            "kinetic_energy_end_J": float(self.kinetic_energy_J[1]),
            "controller_status_counts": {str(s): int(c) for s, c in zip(statuses, counts,
                                                                       strict=True)},
            "conventions": {
                "rows": "t_k = k * control_period_s, k = 0..N (t = 0 included)",
                "tau": "torque held over [t_k, t_k+1) (last row: computed, not applied)",
                "f": "side forces eq. (16) at the state of the row under the tau of the row",
                "sigma2": "proposed measure (eqs. 18-20) at the state of the row, every kind",
                "second_half": "rows with t >= t_0 + (t_N - t_0) / 2",
            },
            "parameters": self.setup.as_dict(),
        }
        return _jsonable(out)


ProgressCallback = Callable[[str, float, float, float], None]


def run_experiment(kind: str, setup: ExperimentSetup | None = None,
                   duration_s: float = DEFAULT_DURATION_S, *,
                   progress: ProgressCallback | None = None,
                   progress_every_s: float = 1.0) -> ExperimentResult:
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
    d = _duration(duration_s)
    period = setup.sim.control_period_s
    n_periods = math.floor(d / period * (1.0 + _PERIODS_RTOL))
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
    status: list[str] = []

    sim = Simulator(params, setup.sim)
    rep = sim.reset()
    ke0 = rep.kinetic_energy_J
    ctl = make_controller(kind, params, setup.controller)
    # Warm-up: load the compiled kernels before the clock starts (the output is discarded).
    ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
    manipulability(params, rep.theta, rep.r_dot, "proposed", rcond=rcond)
    every = max(1, round(progress_every_s / period))
    max_f_physics = 0.0
    wall0 = time.perf_counter()
    for k in range(rows):
        out = ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot)
        t[k] = rep.t_s
        theta[k] = rep.theta
        r[k] = rep.r
        r_dot[k] = rep.r_dot
        tau[k] = out.tau_Nm
        f[k] = _side_forces(params, rep.theta, rep.r_dot, out.tau_Nm)
        s2p[k] = manipulability(params, rep.theta, rep.r_dot, "proposed", rcond=rcond)[1]
        s2o[k] = manipulability(params, rep.theta, rep.r_dot, "ordinary", rcond=rcond)[1]
        cte[k] = out.cross_track_m
        status.append(out.status)
        if k < n_periods:
            rep = sim.step(out.tau_Nm)
            slip[k] = rep.slip_steps_in_period
            max_f_physics = max(max_f_physics, rep.max_abs_side_force_N)
            if progress is not None and (k + 1) % every == 0 and k + 1 < n_periods:
                progress(kind, rep.t_s, t[0] + n_periods * period, time.perf_counter() - wall0)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(kind, float(t[-1]), float(t[-1]), wall)
    end = sim.last_report
    return ExperimentResult(
        kind=kind, setup=setup, duration_s=d, t=t, theta=theta, r=r, r_dot=r_dot, tau=tau, f=f,
        sigma2=s2p, sigma2_ordinary=s2o, cross_track_m=cte, slip_steps=slip,
        status=tuple(status),
        max_abs_side_force_physics_N=max(max_f_physics, float(np.abs(f).max())),
        joint_work_J=end.joint_work_J, dissipated_J=end.dissipated_J,
        kinetic_energy_J=(ke0, end.kinetic_energy_J), wall_s=wall,
    )


# ------------------------------------------------------------------------------ metrics


def summarize(t, r, r_dot, tau, f, *, sigma2=None, path: DesiredPath | None = None,
              f_max_N: float | None = None, slip_steps=None,
              wall_s: float | None = None) -> dict[str, Any]:
    """Metrics of a run from plain arrays (the experiment and a bag report share them).

    Args:
        t: (N,) sample times [s], increasing.
        r: (N, 2) head position [m]; r_dot: (N, 2) head velocity [m/s].
        tau: (N, n-1) joint torques [N m]; f: (N, n) side forces [N] (sampled
            together, see the module docstring for the experiment's pairing).
        sigma2: optional (N,) manipulability sigma2 (its mean/min are reported).
        path: the desired path (default the x axis toward +x, the paper's line).
        f_max_N: optional side-force bound [N]; samples with some |f_i| > f_max
            are counted as ``slip_samples``.
        slip_steps: optional slipping physics steps (an int, or per-sample counts
            that are summed); ``None`` gives ``slip_steps = None``.
        wall_s: optional wall-clock time of the run [s].

    "Second half" = the samples with t >= t_0 + (t_end - t_0)/2; "first half" the others.
    With c(t) the signed cross-track error of the head (= y for the x-axis path):

        winding_amplitude_m   = max c - min c over the second half (peak-to-peak)
        mean_side_force_N     = mean ||f||_2 over the second half
        max_abs_side_force_N  = max_{k,i} |f_i(t_k)| over all samples
        mean_torque_Nm        = mean ||tau||_2 over the second half
        distance_x_m          = x(t_end) - x(t_0)
        rms_cross_track_m     = sqrt(mean c^2) over the second half
        mean_speed_mps        = mean ||r_dot|| over the second half
        real_time_factor      = (t_end - t_0) / wall_s
        *_first_half_*        = the same means / peak-to-peak over the first half

    Returns a JSON-ready dict (floats, ints, None). Raises :class:`ExperimentError`
    for mismatched shapes, fewer than 2 samples or non-increasing t.
    """
    t = _array("t", t, 1)
    n_samples = t.shape[0]
    if n_samples < 2:
        raise ExperimentError(f"summarize needs at least 2 samples, got {n_samples}")
    if not np.all(np.diff(t) > 0.0):
        raise ExperimentError("t must be strictly increasing")
    r = _array("r", r, 2, rows=n_samples, cols=2)
    r_dot = _array("r_dot", r_dot, 2, rows=n_samples, cols=2)
    tau = _array("tau", tau, 2, rows=n_samples)
    f = _array("f", f, 2, rows=n_samples)
    path = LinePath((0.0, 0.0), (1.0, 0.0)) if path is None else path
    c = np.array([path.cross_track_error(p) for p in r])
    tau_n = np.linalg.norm(tau, axis=1)
    f_n = np.linalg.norm(f, axis=1)
    speed = np.linalg.norm(r_dot, axis=1)
    t_half = t[0] + 0.5 * (t[-1] - t[0])
    second = t >= t_half
    first = ~second
    span = float(t[-1] - t[0])

    def half_metrics(mask: np.ndarray, suffix: str) -> dict[str, float]:
        return {
            f"winding_amplitude{suffix}_m": float(np.ptp(c[mask])),
            f"mean_side_force{suffix}_N": float(f_n[mask].mean()),
            f"mean_torque{suffix}_Nm": float(tau_n[mask].mean()),
            f"rms_cross_track{suffix}_m": float(np.sqrt(np.mean(c[mask] ** 2))),
            f"mean_speed{suffix}_mps": float(speed[mask].mean()),
        }

    out: dict[str, Any] = {
        **half_metrics(second, ""),
        "max_abs_side_force_N": float(np.abs(f).max()),
        "max_side_force_norm_N": float(f_n.max()),
        "max_abs_torque_Nm": float(np.abs(tau).max()),
        "distance_x_m": float(r[-1, 0] - r[0, 0]),
        "final_head_xy_m": [float(r[-1, 0]), float(r[-1, 1])],
        **half_metrics(first, "_first_half"),
        "second_half_start_s": float(t[second][0]),
        "simulated_s": span,
        "n_samples": int(n_samples),
    }
    if sigma2 is not None:
        s2 = _array("sigma2", sigma2, 1, rows=n_samples)
        out["mean_sigma2"] = float(s2[second].mean())
        out["min_sigma2"] = float(s2[second].min())
        out["mean_sigma2_first_half"] = float(s2[first].mean())
    if slip_steps is None:
        out["slip_steps"] = None
    else:
        steps = np.asarray(slip_steps)
        if steps.ndim not in (0, 1) or (steps.ndim == 1 and steps.shape[0] != n_samples):
            raise ExperimentError(
                f"slip_steps must be an int or ({n_samples},) counts, got shape {steps.shape}"
            )
        out["slip_steps"] = int(steps.sum())
    out["slip_samples"] = (None if f_max_N is None
                           else int(np.count_nonzero(np.abs(f).max(axis=1) > f_max_N)))
    out["wall_s"] = None if wall_s is None else float(wall_s)
    out["real_time_factor"] = (None if not wall_s or wall_s <= 0.0 else span / float(wall_s))
    return out


def compare_summaries(summaries: Mapping[str, Mapping[str, Any]], numerator: str = "proposed",
                      denominator: str = "ordinary") -> dict[str, Any]:
    """Both summaries and the ratios numerator / denominator of their numeric metrics."""
    a, b = summaries[numerator], summaries[denominator]
    ratios = {}
    for key, va in a.items():
        vb = b.get(key)
        if (isinstance(va, (int, float)) and not isinstance(va, bool)
                and isinstance(vb, (int, float)) and not isinstance(vb, bool)):
            ratios[key] = float(va) / float(vb) if vb != 0 else None
    return _jsonable({
        "runs": {k: dict(v) for k, v in summaries.items()},
        f"ratios_{numerator}_over_{denominator}": ratios,
    })


# ------------------------------------------------------------------------------ writers


def timeseries_columns(n_links: int) -> list[str]:
    """Column names: t,x,y,vx,vy,theta_1..n,phi_1..n-1,tau_1..n-1,f_1..n,sigma2, then extras."""
    cols = ["t", "x", "y", "vx", "vy"]
    cols += [f"theta_{i}" for i in range(1, n_links + 1)]
    cols += [f"phi_{j}" for j in range(1, n_links)]
    cols += [f"tau_{j}" for j in range(1, n_links)]
    cols += [f"f_{i}" for i in range(1, n_links + 1)]
    cols += ["sigma2", *EXTRA_COLUMNS]
    return cols


def write_timeseries_csv(result: ExperimentResult, path: str | Path) -> Path:
    """Write the time series (module docstring) with round-trip exact floats (%.17g)."""
    path = Path(path)
    n = result.n_links
    cols = timeseries_columns(n)
    data = np.column_stack((
        result.t, result.r, result.r_dot, result.theta, result.phi, result.tau, result.f,
        result.sigma2, result.sigma2_ordinary, result.cross_track_m,
        result.slip_steps.astype(np.float64),
    ))
    fmt = ["%.17g"] * (len(cols) - 1) + ["%d"]
    with path.open("w", newline="") as fh:
        np.savetxt(fh, data, fmt=fmt, delimiter=",", header=",".join(cols), comments="")
    return path


def write_summary(summary: Mapping[str, Any], path: str | Path) -> Path:
    """Write a summary dict as JSON (non-finite floats as null)."""
    path = Path(path)
    with path.open("w") as fh:
        json.dump(_jsonable(summary), fh, indent=2, allow_nan=False)
        fh.write("\n")
    return path


def write_run(result: ExperimentResult, out_dir: str | Path, *, figures: bool = True,
              n_snapshots: int = 2) -> dict[str, Any]:
    """Write timeseries.csv, summary.json and (optionally) the figures into ``out_dir``.

    Returns the summary.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_timeseries_csv(result, out_dir / "timeseries.csv")
    summary = result.summary()
    write_summary(summary, out_dir / "summary.json")
    if figures:
        from . import figures as fig

        fig.write_run_figures(out_dir, [_trace(result, n_snapshots)],
                              [_series(result)], result.setup.params.l)
    return summary


def _trace(result: ExperimentResult, n_snapshots: int):
    from .figures import HeadTrace

    idx = result.snapshot_indices(n_snapshots)
    return HeadTrace(result.kind, result.r, result.theta[idx], result.r[idx], result.t[idx])


def _series(result: ExperimentResult):
    from .figures import RunSeries

    return RunSeries(result.kind, result.t, np.linalg.norm(result.tau, axis=1),
                     np.linalg.norm(result.f, axis=1), result.sigma2)


# ------------------------------------------------------------------------------ helpers


def _duration(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ExperimentError(f"duration_s must be a number [s], got {value!r}")
    d = float(value)
    if not math.isfinite(d) or d <= 0.0:
        raise ExperimentError(f"duration_s must be a finite number > 0 [s], got {value!r}")
    return d


def _array(name: str, value: Any, ndim: int, *, rows: int | None = None,
           cols: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ExperimentError(f"{name} must be a numeric array, got {value!r}") from exc
    if a.ndim != ndim or (rows is not None and a.shape[0] != rows) or (
            cols is not None and a.shape[1] != cols):
        want = ", ".join(str(x) if x is not None else "?" for x in (rows, cols)[:ndim])
        raise ExperimentError(f"{name} must have shape ({want}), got {a.shape}")
    return a


def _jsonable(obj: Any) -> Any:
    """Tuples -> lists, numpy scalars -> Python, non-finite floats -> None (strict JSON)."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


# ------------------------------------------------------------------------------ CLI


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [s], got {text!r}")
    return v


def _links(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 3, got {text!r}") from None
    if v < 3:
        raise argparse.ArgumentTypeError(f"must be an integer >= 3, got {text!r}")
    return v


def _existing_file(text: str) -> Path:
    p = Path(text)
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text!r}")
    return p


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``snake-experiment``."""
    ap = argparse.ArgumentParser(
        prog="snake-experiment",
        description="Run the paper's locomotion experiment (Date, Hoshi, Sampei, Section 4) "
                    "without ROS and write timeseries.csv, summary.json and figures.",
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--controller", choices=CONTROLLER_KINDS, default=None,
                      help="controller kind (default: proposed)")
    mode.add_argument("--compare", action="store_true",
                      help="run proposed and ordinary with the same inputs; write DIR/proposed/, "
                           "DIR/ordinary/, DIR/compare_*.png and DIR/compare_summary.json")
    ap.add_argument("--duration", type=_positive_float, default=DEFAULT_DURATION_S, metavar="S",
                    help=f"simulated time [s] (default {DEFAULT_DURATION_S})")
    ap.add_argument("--links", type=_links, default=None, metavar="N",
                    help="number of links (default: robot.n_links of --config, else 10)")
    ap.add_argument("--config", type=_existing_file, default=None, metavar="FILE",
                    help="YAML with optional sections robot:, sim:, controller: "
                         "(formats of config/robot.yaml, sim.yaml, controller.yaml)")
    ap.add_argument("--out", type=Path, default=Path("experiment_out"), metavar="DIR",
                    help="output directory (default: ./experiment_out)")
    ap.add_argument("--snapshots", type=int, default=2, metavar="K",
                    help="body snapshots in the head-trace figure, evenly spread from t = 0 "
                         "to the end (default 2: start and end)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    return ap


class _Progress:
    """A progress line on stderr: rewritten in place on a terminal, every 10 % otherwise."""

    def __init__(self, stream=None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def __call__(self, kind: str, t_s: float, total_s: float, wall_s: float) -> None:
        frac = t_s / total_s if total_s > 0 else 1.0
        rtf = t_s / wall_s if wall_s > 0 else float("inf")
        line = (f"[{kind}] t = {t_s:6.1f} / {total_s:.1f} s ({100 * frac:3.0f} %), "
                f"wall {wall_s:5.1f} s, {rtf:5.1f}x real time")
        done = frac >= 1.0
        if self.tty:
            self.stream.write("\r" + line + ("\n" if done else ""))
        else:
            decile = int(10 * frac)
            if decile == self._last_decile and not done:
                return
            self._last_decile = decile
            self.stream.write(line + "\n")
        if done:
            self._last_decile = -1
        self.stream.flush()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``snake-experiment``; returns the exit status (argparse errors exit 2)."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.snapshots < 1:
        ap.error(f"argument --snapshots: must be an integer >= 1, got {args.snapshots!r}")
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"argument --out: {str(args.out)!r} exists and is not a directory")
    if not args.no_figures:
        try:
            from . import figures  # noqa: F401  (fail before the run, not after it)
        except ImportError as exc:
            ap.error(f"the figures need matplotlib ({exc}); install it or pass --no-figures")
    try:
        setup = load_experiment_setup(args.config, n_links=args.links)
        period = setup.sim.control_period_s
        if math.floor(args.duration / period * (1.0 + _PERIODS_RTOL)) < 1:
            ap.error(f"argument --duration: {args.duration!r} s is shorter than one control "
                     f"period ({period!r} s)")
    except (ExperimentError, ParameterError, SimConfigError, ControllerError) as exc:
        ap.error(f"--config {str(args.config)!r}: {exc}" if args.config else str(exc))
    progress = None if args.quiet else _Progress()
    kinds = COMPARE_KINDS if args.compare else (args.controller or "proposed",)
    results: dict[str, ExperimentResult] = {}
    summaries: dict[str, dict[str, Any]] = {}
    try:
        for kind in kinds:
            res = run_experiment(kind, setup, args.duration, progress=progress)
            out_dir = args.out / kind if args.compare else args.out
            summaries[kind] = write_run(res, out_dir, figures=not args.no_figures,
                                        n_snapshots=args.snapshots)
            results[kind] = res
    except StateError as exc:
        print(f"snake-experiment: the simulation failed: {exc}", file=sys.stderr)
        return 1
    if args.compare:
        write_summary(compare_summaries(summaries), args.out / "compare_summary.json")
        if not args.no_figures:
            from . import figures as fig

            order = [results[k] for k in COMPARE_KINDS]
            fig.write_compare_figures(args.out, [_trace(r, args.snapshots) for r in order],
                                      [_series(r) for r in order], setup.params.l)
    for kind, s in summaries.items():
        where = args.out / kind if args.compare else args.out
        rtf = s["real_time_factor"]
        print(f"{kind}: winding {s['winding_amplitude_m']:.3f} m, mean |f| "
              f"{s['mean_side_force_N']:.3f} N, mean |tau| {s['mean_torque_Nm']:.3f} N m, "
              f"x {s['distance_x_m']:.2f} m, slip steps {s['slip_steps']}, "
              f"{rtf:.1f}x real time -> {where}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
