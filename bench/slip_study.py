#!/usr/bin/env python3
"""Wheels that can slip: the paper's Section 4 with both measures at realistic friction.

The study of issue 16, item 5 (docs/slip.md). Grid:

    mu in {0.3, 0.5, 1, 2}  x  controller {proposed, ordinary}
       x  point {defaults (the shipped settings),
                 claims (config/experiments/section4_paper_claims.yaml: the point
                         docs/robustness.md names as reproducing all three claims)}

in the coulomb contact mode (``sim.contact.model: coulomb``, ``sim.contact.mu``), beside the exact
mode (no sideslip at any force) of each point and controller as the reference, every run
``--duration`` (60 s) long through :func:`snake_study.run.run_experiment` (the suite's
ControlLoop, lockstep, the same arithmetic as ``snake-experiment``). Every run of a grid has
the same joint torque limit ``controller.tau_max_Nm`` (``--tau-max``, both controllers alike;
"none" = no limit, the shipped default); ``--sensitivity`` repeats the grid for more limits
and ``--dt-check`` for a smaller physics step.

Windows (closed intervals of row times, D = duration): start [0, D/4], paper [D/4, D/2]
(15-30 s of a 60 s run: the second half of the paper's 30 s, which a 30 s run's summary uses),
late [D/2, D] (30-60 s: the second half of summary.json), gait [D/4, D] (both). Per run, from
the RunRecord:

    sliding fraction   sum_k sum_i s_ki / (N n) over a window's rows  (s_ki: wheel i slides)
    slip distance      sum_i sum_k |u_ki| (t_{k+1} - t_k)  [m]        (u: lateral velocity)
    first / last slide the first / last row time with some s_ki        [s]
    lock-in            snake_study.metrics.sliding_metrics           [s]
    winding            max c - min c over a window (c: cross-track)    [m]
    distance           x(D) - x(0)                                     [m]
    mean |f|           mean ||f||_2, eq. (16), over the window's rows where every wheel sticks
                       (there f is the force the ground supplies, <= mu m g per wheel; on a
                       sliding row eq. (16) assumes a constraint that does not hold)   [N]
    mean |tau|         mean ||tau||_2 over a window                    [N m]
    saturated          fraction of rows with some |tau_j| at tau_max

and per (point, mu) the paper's three claims (docs/robustness.md): W_p/W_o >= 5,
F_o/F_p >= 2, 1/2 <= T_p/T_o <= 2, in the paper and the late window. A run whose state
diverges (snake_model.StateError) is a row with ``status = diverged`` and the time it reached.

``--phases K`` repeats the study's grid from K start postures, the start's serpenoid at the
phases omega t = pi j / K (``sim.initial.serpenoid_omega_t_rad``; j = 0 is the shipped start;
pi + x would mirror x),
and tabulates the spread and in how many phases the proposed controller slid less.

Outputs: OUT/slip_study.csv (one row per run), OUT/slip_study.json (rows, claims, the
command, the machine), the figure (``--figure``, default docs/img/slip_study.png) and the
tables in Markdown on stdout (``--tables-from JSON`` prints them again without running). One
process; about 1.3 s of wall time per 60 s run here. The pure core (documents, metrics, claims)
is bench/slip_study_core.py, the tables and the figure bench/slip_study_tables.py.

Run::

    .venv/bin/python bench/slip_study.py --out runs/slip_study \\
        --sensitivity none 0.5 2 8 --dt-check 0.0005 --phases 5
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from slip_study_core import (  # noqa: E402
    CLAIMS_CONFIG,
    DURATION_S,
    KINDS,
    MUS,
    POINTS,
    ROOT,
    TAU_MAX_NM,
    claims_table,
    point_document,
    run_metrics,
    start_phases,
    window_bounds,
)
from slip_study_tables import fmt, mu_label, print_tables, write_csv, write_figure  # noqa: E402

from snake_model import StateError  # noqa: E402
from snake_study.run import run_experiment  # noqa: E402
from snake_study.scenario import setup_from_mapping  # noqa: E402


def one_run(point: str, kind: str, mu: float | None, tau_max_Nm: float | None,
            claims_doc: Mapping[str, Any], duration_s: float,
            dt_s: float | None = None, phase_rad: float = 0.0) -> dict[str, Any]:
    """Run one grid cell; its row (identity, status, metrics)."""
    doc = point_document(point, claims_doc, mu=mu, tau_max_Nm=tau_max_Nm, dt_s=dt_s,
                         phase_rad=phase_rad)
    setup = setup_from_mapping(doc, source=f"slip_study:{point}")
    reached = [0.0]

    def progress(_kind, t_s, _total, _wall):
        reached[0] = t_s

    row: dict[str, Any] = {"point": point, "kind": kind,
                           "contact": "exact" if mu is None else "coulomb", "mu": mu,
                           "tau_max_Nm": tau_max_Nm, "dt_s": setup.sim.dt_s,
                           "phase_rad": float(phase_rad), "duration_s": float(duration_s)}
    wall0 = time.perf_counter()
    try:
        record = run_experiment(kind, setup, duration_s, progress=progress,
                                progress_every_s=setup.sim.control_period_s)
    except StateError as exc:
        row.update(status="diverged", reached_s=reached[0],
                   wall_s=time.perf_counter() - wall0, error=str(exc).splitlines()[0][:160])
        return row
    row.update(status="ok", reached_s=float(record.t[-1]), wall_s=record.wall_s)
    row.update(run_metrics(record, duration_s, tau_max_Nm))
    return row


def run_grid(mus: Sequence[float], tau_max_Nm: float | None, claims_doc: Mapping[str, Any],
             duration_s: float, *, points: Sequence[str] = POINTS,
             kinds: Sequence[str] = KINDS, dt_s: float | None = None,
             exact: bool = True, phase_rad: float = 0.0, log=None) -> list[dict[str, Any]]:
    """Rows of the grid: for each point and kind the exact reference (``exact``) and each mu."""
    rows = []
    for point in points:
        for kind in kinds:
            for mu in ([None] if exact else []) + [float(m) for m in mus]:
                row = one_run(point, kind, mu, tau_max_Nm, claims_doc, duration_s, dt_s,
                              phase_rad)
                rows.append(row)
                if log is not None:
                    log(row)
    return rows


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
            "cpus": os.cpu_count(), "load_average": load, "python": platform.python_version(),
            "numpy": np.__version__, "machine": platform.machine()}


def tau_arg(text: str) -> float | None:
    """A torque limit from the command line: 'none' or a number > 0 [N m]."""
    if text.lower() == "none":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be 'none' or a number > 0 [N m], got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"must be 'none' or a number > 0 [N m], got {text!r}")
    return v


def positive(text: str) -> float:
    """A finite number > 0 from the command line."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mu", type=positive, nargs="+", default=list(MUS), metavar="MU")
    ap.add_argument("--tau-max", type=tau_arg, default=TAU_MAX_NM, metavar="NM",
                    help=f"torque limit of the study [N m] or 'none' (default {TAU_MAX_NM})")
    ap.add_argument("--sensitivity", type=tau_arg, nargs="*", default=[], metavar="NM",
                    help="more torque limits: the grid again with each (table only)")
    ap.add_argument("--phases", type=int, default=1, metavar="K",
                    help="run the study's grid from K start phases pi j / K of the start "
                         "posture (default 1: the shipped start only)")
    ap.add_argument("--dt-check", type=positive, default=None, metavar="S",
                    help="the study's coulomb grid again with this physics step [s]")
    ap.add_argument("--duration", type=positive, default=DURATION_S, metavar="S")
    ap.add_argument("--points", nargs="+", choices=POINTS, default=list(POINTS))
    ap.add_argument("--claims-config", type=Path, default=CLAIMS_CONFIG, metavar="FILE")
    ap.add_argument("--out", type=Path, default=Path("runs/slip_study"), metavar="DIR")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "img" / "slip_study.png")
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument("--tables-from", type=Path, default=None, metavar="JSON",
                    help="run nothing: print the tables (and draw the figure) of a "
                         "slip_study.json written before")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.tables_from is not None:
        saved = json.loads(args.tables_from.read_text())
        print_tables(saved["rows"], saved["claims"], saved["meta"])
        if not args.no_figure:
            write_figure(saved["rows"], saved["meta"]["tau_max_Nm"], saved["rows"][0]["dt_s"],
                         args.figure)
        return 0
    claims_doc = yaml.safe_load(args.claims_config.read_text()) or {}
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def log(row):
        frac = row.get("sliding_fraction")
        what = (f"diverged at {row['reached_s']:.2f} s" if row["status"] != "ok" else
                f"x {row['distance_x_m']:.2f} m, sliding "
                f"{fmt(None if frac is None else 100 * frac, '.3g')} %")
        print(f"  [{time.perf_counter() - t0:6.1f} s] tau_max {row['tau_max_Nm']} dt "
              f"{row['dt_s']} {row['point']:8s} {row['kind']:8s} mu {mu_label(row['mu']):5s} "
              f"{what} ({row['wall_s']:.1f} s)", file=sys.stderr, flush=True)

    rows = run_grid(args.mu, args.tau_max, claims_doc, args.duration, points=args.points,
                    log=log)
    for extra in args.sensitivity:
        if extra != args.tau_max:
            rows += run_grid(args.mu, extra, claims_doc, args.duration, points=args.points,
                             log=log)
    dt0 = rows[0]["dt_s"]
    for phase in start_phases(args.phases)[1:]:
        rows += run_grid(args.mu, args.tau_max, claims_doc, args.duration, points=args.points,
                         phase_rad=phase, log=log)
    if args.dt_check is not None:
        rows += run_grid(args.mu, args.tau_max, claims_doc, args.duration, points=args.points,
                         dt_s=args.dt_check, log=log)
    table = claims_table(rows)
    total_s = time.perf_counter() - t0
    meta = {"command": " ".join([Path(sys.argv[0]).name] + list(sys.argv[1:] if argv is None
                                                                   else argv)),
            "machine": machine(), "wall_s": total_s, "duration_s": args.duration,
            "tau_max_Nm": args.tau_max, "windows_s": window_bounds(args.duration),
            "claims_config": (str(args.claims_config.resolve().relative_to(ROOT))
                              if args.claims_config.resolve().is_relative_to(ROOT)
                              else str(args.claims_config)), "dt_check_s": args.dt_check,
            "sensitivity_tau_max_Nm": list(args.sensitivity), "phases": args.phases}
    write_csv(rows, args.out / "slip_study.csv")
    (args.out / "slip_study.json").write_text(
        json.dumps({"meta": meta, "rows": rows, "claims": table}, indent=1, allow_nan=False))
    if not args.no_figure:
        write_figure(rows, args.tau_max, dt0, args.figure)
    print_tables(rows, table, meta)
    return 0


if __name__ == "__main__":
    sys.exit(main())
