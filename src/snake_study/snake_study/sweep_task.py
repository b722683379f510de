"""One run of a sweep, as a Dask task: :func:`run_point` (runs on a worker).

A task gets a --config document (:func:`snake_study.sweep_spec.point_document`), a
controller kind and a duration, builds the setup exactly as ``snake-experiment --config``
does (:func:`snake_study.scenario.setup_from_mapping`), runs
:func:`snake_study.run.run_experiment` and returns the numeric keys of the run's
summary.json (:func:`snake_study.metrics.run_summary`), so that a row of results.csv holds
the numbers ``snake-experiment --controller K --duration D --config <that point>`` writes.

It adds the claims' windows: for each window length W [s] in ``windows_s`` that the run
covers, ``run<W>s.<metric>`` is the second-half metric of the run's first W seconds, i.e.
what a run of duration W reports (the closed loop is causal and deterministic: the first rows
of a longer run are the rows of the shorter one). With W = 30 and 60 these are the paper's
windows 15-30 s and 30-60 s.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

from snake_controller.errors import ControllerError
from snake_model import StateError

from .metrics import run_summary, summarize
from .record import RunRecord
from .run import control_periods, run_experiment
from .scenario import setup_from_mapping

__all__ = [
    "BLAS_VARIABLES",
    "WINDOW_METRICS",
    "numeric_keys",
    "run_point",
    "warm_up",
    "window_column",
    "window_metrics",
]

#: Second-half metrics of summary.json that a window reports.
WINDOW_METRICS = ("winding_amplitude_m", "mean_side_force_N", "mean_torque_Nm",
                  "rms_cross_track_m", "mean_speed_mps")
#: Thread-count variables of the BLAS libraries; a worker runs with each set to 1.
BLAS_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def window_column(window_s: float, metric: str) -> str:
    """Column name of ``metric`` over the window of a ``window_s`` run: ``run30s.<metric>``."""
    return f"run{window_s:g}s.{metric}"


def numeric_keys(summary: Mapping[str, Any]) -> list[str]:
    """The top-level keys of a summary whose values are numbers (not bool), in order."""
    return [k for k, v in summary.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)]


def window_metrics(record: RunRecord, window_s: float) -> dict[str, float] | None:
    """The :data:`WINDOW_METRICS` of the first ``window_s`` seconds of ``record`` (as a run of
    duration ``window_s`` reports them), or None when the run is shorter than the window.

    Uses rows k = 0 .. floor(window_s / P) (P = control period), like
    :func:`snake_study.run.run_experiment` with that duration.
    """
    setup = record.setup
    period = setup.sim.control_period_s
    rows = control_periods(window_s, period) + 1
    if rows < 2 or rows > len(record.t):
        return None
    s = slice(0, rows)
    m = summarize(record.t[s], record.r[s], record.r_dot[s], record.tau[s], record.f[s],
                  path=record.path)
    return {window_column(window_s, k): m[k] for k in WINDOW_METRICS}


def run_point(document: Mapping[str, Any], kind: str, duration_s: float,
              windows_s: Sequence[float] = ()) -> dict[str, Any]:
    """Run controller ``kind`` for ``duration_s`` [s] at the point ``document``.

    Returns a dict with ``values`` (numeric summary keys, then the window columns that the
    run covers), ``error`` ("" or why the run failed: the state diverged, or a controller plugin did
    not build or broke the contract),
    ``task_s`` (wall time of the whole task [s]), ``run_s`` (the run's own ``wall_s``) and
    ``blas_threads`` (the BLAS variables as the worker sees them). A bad document raises the
    loaders' errors (the sweep checks every point before it submits any).
    """
    t0 = time.perf_counter()
    setup = setup_from_mapping(document, source="sweep point")
    blas = {v: os.environ.get(v) for v in BLAS_VARIABLES}
    try:
        record = run_experiment(kind, setup, duration_s)
    except ControllerError as exc:  # a plugin that does not build or breaks the contract
        return {"values": {}, "error": f"the controller failed: {exc}",
                "task_s": time.perf_counter() - t0, "run_s": None, "blas_threads": blas}
    except StateError as exc:
        return {"values": {}, "error": f"the simulation failed: {exc}",
                "task_s": time.perf_counter() - t0, "run_s": None, "blas_threads": blas}
    summary = run_summary(record)
    values = {k: summary[k] for k in numeric_keys(summary)}
    for w in windows_s:
        wm = window_metrics(record, w)
        if wm is not None:
            values.update(wm)
    return {"values": values, "error": "", "task_s": time.perf_counter() - t0,
            "run_s": record.wall_s, "blas_threads": blas}


def warm_up(document: Mapping[str, Any], kinds: Sequence[str]) -> dict[str, list[str]]:
    """Run every kind for two control periods at ``document``: numba's on-disk cache is then
    warm (compiled once here, loaded by the workers), and the summary keys are known.

    Returns kind -> the numeric keys of its summary.
    """
    setup = setup_from_mapping(document, source="sweep point")
    out = {}
    for kind in kinds:
        record = run_experiment(kind, setup, 2.0 * setup.sim.control_period_s)
        out[kind] = numeric_keys(run_summary(record))
    return out
