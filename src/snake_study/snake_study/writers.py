"""Files of a run: timeseries.csv, summary.json and the figures of a :class:`RunRecord`.

timeseries.csv has one row per record row and the columns of :func:`timeseries_columns`;
floats are written round-trip exact (``%.17g``). The columns follow the convention of
:mod:`snake_study.run`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .jsonutil import jsonable
from .metrics import run_summary
from .record import RunRecord

__all__ = [
    "EXTRA_COLUMNS",
    "timeseries_columns",
    "write_run",
    "write_summary",
    "write_timeseries_csv",
]

#: Columns written after the required ones (:mod:`snake_study.run`).
EXTRA_COLUMNS = ("sigma2_ordinary", "cross_track_m", "slip_steps")


def timeseries_columns(n_links: int) -> list[str]:
    """Column names: t,x,y,vx,vy,theta_1..n,phi_1..n-1,tau_1..n-1,f_1..n,sigma2, then extras."""
    cols = ["t", "x", "y", "vx", "vy"]
    cols += [f"theta_{i}" for i in range(1, n_links + 1)]
    cols += [f"phi_{j}" for j in range(1, n_links)]
    cols += [f"tau_{j}" for j in range(1, n_links)]
    cols += [f"f_{i}" for i in range(1, n_links + 1)]
    cols += ["sigma2", *EXTRA_COLUMNS]
    return cols


def write_timeseries_csv(record: RunRecord, path: str | Path) -> Path:
    """Write the time series of ``record`` (``slip_steps`` 0 where the source has no
    per-row counts, i.e. a bag) with round-trip exact floats (%.17g). Returns the path."""
    path = Path(path)
    cols = timeseries_columns(record.n_links)
    slip = (np.zeros(len(record.t)) if record.slip_steps is None
            else np.asarray(record.slip_steps).astype(np.float64))
    data = np.column_stack((
        record.t, record.r, record.r_dot, record.theta, record.phi, record.tau, record.f,
        record.sigma2, record.sigma2_ordinary, record.cross_track_m, slip,
    ))
    fmt = ["%.17g"] * (len(cols) - 1) + ["%d"]
    with path.open("w", newline="") as fh:
        np.savetxt(fh, data, fmt=fmt, delimiter=",", header=",".join(cols), comments="")
    return path


def write_summary(summary: Mapping[str, Any], path: str | Path) -> Path:
    """Write a summary dict as JSON (non-finite floats as null). Returns the path."""
    path = Path(path)
    with path.open("w") as fh:
        json.dump(jsonable(summary), fh, indent=2, allow_nan=False)
        fh.write("\n")
    return path


def write_run(record: RunRecord, out_dir: str | Path, *, figures: bool = True,
              n_snapshots: int = 2) -> dict[str, Any]:
    """Write timeseries.csv, summary.json and (optionally) the figures of one run into
    ``out_dir`` (created). Returns the summary (:func:`snake_study.metrics.run_summary`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_timeseries_csv(record, out_dir / "timeseries.csv")
    summary = run_summary(record)
    write_summary(summary, out_dir / "summary.json")
    if figures:
        from . import figures as fig

        fig.write_record_figures(out_dir, record, n_snapshots=n_snapshots)
    return summary
