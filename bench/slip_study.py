#!/usr/bin/env python3
"""Wheels that can slip: the paper's Section 4 with both measures at realistic friction.

The study of issue 16, item 5 (docs/slip.md). Grid:

    mu in {0.3, 0.5, 1, 2}  x  controller {proposed, ordinary}
       x  point {defaults (the shipped settings),
                 claims (config/experiments/section4_paper_claims.yaml: the point
                         docs/robustness.md names as reproducing all three claims)}

in the coulomb contact mode (``sim.contact.model: coulomb``, ``sim.contact.mu``), beside the exact
mode (no sideslip at any force) of each point and controller as the reference, every run
``--duration`` (60 s) long through :func:`snake_bringup.run.run_experiment` (the suite's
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
    lock-in            snake_bringup.metrics.sliding_metrics           [s]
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

Outputs: OUT/slip_study.csv (one row per run), OUT/slip_study.json (rows, claims, the
command, the machine), the figure (``--figure``, default docs/img/slip_study.png) and the
tables in Markdown on stdout. One process; about 1.3 s of wall time per 60 s run here.

Run::

    .venv/bin/python bench/slip_study.py --out runs/slip_study \\
        --sensitivity none 0.5 2 8 --dt-check 0.0005
"""

from __future__ import annotations

import argparse
import copy
import csv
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

from snake_bringup.metrics import sliding_metrics
from snake_bringup.run import run_experiment
from snake_bringup.scenario import setup_from_mapping
from snake_model import StateError

ROOT = Path(__file__).resolve().parents[1]
#: The point of docs/robustness.md that reproduces all three claims.
CLAIMS_CONFIG = ROOT / "config" / "experiments" / "section4_paper_claims.yaml"
MUS = (0.3, 0.5, 1.0, 2.0)
KINDS = ("proposed", "ordinary")
POINTS = ("defaults", "claims")
DURATION_S = 60.0
#: The torque limit of the study [N m], both controllers alike (docs/slip.md says why).
TAU_MAX_NM = 1.0
#: A row is saturated when some |tau_j| >= (1 - SAT_RTOL) tau_max.
SAT_RTOL = 1e-9
WINDOWS = ("start", "paper", "late")
#: The start-up transient [s]: the largest torque after it is reported on its own.
START_TRANSIENT_S = 1.0
#: The claims of docs/robustness.md: W_p/W_o >= 5, F_o/F_p >= 2, 1/2 <= T_p/T_o <= 2.
WINDING_RATIO_MIN = 5.0
FORCE_RATIO_MIN = 2.0
TORQUE_RATIO_BAND = (0.5, 2.0)


# ------------------------------------------------------------------------------ pure core


def window_bounds(duration_s: float) -> dict[str, tuple[float, float]]:
    """The three windows [a, b] (closed) of a run of ``duration_s`` [s]."""
    d = float(duration_s)
    return {"start": (0.0, d / 4), "paper": (d / 4, d / 2), "late": (d / 2, d),
            "gait": (d / 4, d)}


def merged(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in, nested mappings key by key (neither is changed)."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def point_document(point: str, claims_doc: Mapping[str, Any], *, mu: float | None,
                   tau_max_Nm: float | None, dt_s: float | None = None) -> dict[str, Any]:
    """The ``--config`` document of one run: the point, the contact mode and the torque limit.

    ``mu`` None: the exact contact mode; otherwise coulomb with that (static = kinetic) mu.
    ``tau_max_Nm`` None: no torque limit. ``dt_s`` None: the shipped physics step.
    """
    if point not in POINTS:
        raise ValueError(f"point must be one of {POINTS}, got {point!r}")
    if mu is not None and not (math.isfinite(mu) and mu > 0.0):
        raise ValueError(f"mu must be a finite number > 0, got {mu!r}")
    if tau_max_Nm is not None and not (math.isfinite(tau_max_Nm) and tau_max_Nm > 0.0):
        raise ValueError(f"tau_max_Nm must be a finite number > 0 [N m] or None, "
                         f"got {tau_max_Nm!r}")
    doc = merged(claims_doc, {}) if point == "claims" else {}
    contact = {"model": "exact"} if mu is None else {"model": "coulomb", "mu": float(mu)}
    over: dict[str, Any] = {"sim": {"contact": contact},
                            "controller": {"tau_max_Nm": tau_max_Nm}}
    if dt_s is not None:
        over["sim"]["dt_s"] = float(dt_s)
    return merged(doc, over)


def window_metrics(t, r, cross_track_m, tau, f, sliding, lateral_velocity_mps,
                   bounds: tuple[float, float], weight_N: float = 1.0) -> dict[str, Any]:
    """Metrics of the rows with a <= t <= b (``bounds`` = (a, b) [s]); formulas: module doc.

    ``sliding`` / ``lateral_velocity_mps`` None (the exact mode): no wheel slides, every row
    counts for mean |f|. ``weight_N`` = m g, the normal load of a wheel [N]: the friction
    coefficient a wheel needs on a stuck row is max_i |f_i| / (m g); ``mu_needed_max`` and
    ``mu_needed_p99`` are its maximum and 99th percentile over the stuck rows.
    """
    t = np.asarray(t, dtype=np.float64)
    a, b = bounds
    rows = (t >= a) & (t <= b)
    if not rows.any():
        raise ValueError(f"no row in the window [{a}, {b}] s (rows from {t[0]} to {t[-1]} s)")
    c = np.asarray(cross_track_m, dtype=np.float64)[rows]
    tau_n = np.linalg.norm(np.asarray(tau, dtype=np.float64)[rows], axis=1)
    f_n = np.linalg.norm(np.asarray(f, dtype=np.float64)[rows], axis=1)
    if sliding is None:
        s = np.zeros((int(rows.sum()), np.asarray(f).shape[1]), dtype=bool)
        v = np.zeros(s.shape)
    else:
        s = np.asarray(sliding, dtype=bool)[rows]
        v = np.abs(np.asarray(lateral_velocity_mps, dtype=np.float64)[rows])
    stuck = ~s.any(axis=1)
    need = np.abs(np.asarray(f, dtype=np.float64)[rows][stuck]).max(axis=1) / weight_N
    tw = t[rows]
    dt = np.diff(tw)
    return {
        "sliding_fraction": float(s.mean()),
        "slip_distance_m": float((v[:-1] * dt[:, None]).sum()) if tw.size > 1 else 0.0,
        "winding_m": float(np.ptp(c)),
        "mean_side_force_stuck_N": float(f_n[stuck].mean()) if stuck.any() else None,
        "mu_needed_max": float(need.max()) if need.size else None,
        "mu_needed_p99": float(np.percentile(need, 99.0)) if need.size else None,
        "stuck_rows": int(stuck.sum()),
        "rows": int(rows.sum()),
        "mean_torque_Nm": float(tau_n.mean()),
        "distance_x_m": float(np.asarray(r)[rows][-1, 0] - np.asarray(r)[rows][0, 0]),
    }


def run_metrics(record, duration_s: float, tau_max_Nm: float | None) -> dict[str, Any]:
    """The study's metrics of one :class:`snake_bringup.record.RunRecord` (module doc)."""
    t = record.t
    sliding, v_lat = record.sliding, record.lateral_velocity_mps
    whole = sliding_metrics(t, sliding, v_lat)
    out: dict[str, Any] = {"distance_x_m": float(record.r[-1, 0] - record.r[0, 0])}
    if sliding is None:
        out.update(sliding_fraction=None, slip_distance_m=None, slip_distance_max_m=None,
                   first_slide_s=None, last_slide_s=None, lock_in_s=None,
                   max_lateral_speed_mps=None)
    else:
        any_slide = sliding.any(axis=1)
        slid = np.nonzero(any_slide)[0]
        dist = whole["slip_distance_m"]
        out.update(
            sliding_fraction=whole["sliding_fraction"], slip_distance_m=float(sum(dist)),
            slip_distance_max_m=float(max(dist)),
            first_slide_s=float(t[slid[0]]) if slid.size else None,
            last_slide_s=float(t[slid[-1]]) if slid.size else None,
            lock_in_s=whole["lock_in_s"],
            max_lateral_speed_mps=float(np.abs(v_lat).max()),
        )
    if tau_max_Nm is None:
        out["saturated_fraction"] = 0.0
    else:
        sat = np.abs(record.tau).max(axis=1) >= (1.0 - SAT_RTOL) * tau_max_Nm
        out["saturated_fraction"] = float(sat.mean())
    out["max_abs_torque_Nm"] = float(np.abs(record.tau).max())
    after = t >= t[0] + START_TRANSIENT_S
    out["max_abs_torque_after_start_Nm"] = (float(np.abs(record.tau[after]).max())
                                            if after.any() else None)
    weight_N = record.params.m * record.setup.sim.contact.g_mps2
    for name, bounds in window_bounds(duration_s).items():
        w = window_metrics(t, record.r, record.cross_track_m, record.tau, record.f, sliding,
                           v_lat, bounds, weight_N)
        for key, value in w.items():
            out[f"{name}.{key}"] = value
    return out


def ratio(num: float | None, den: float | None) -> float | None:
    """num / den, or None when either is missing or den is 0."""
    if num is None or den is None or den == 0.0:
        return None
    return float(num) / float(den)


def claims(proposed: Mapping[str, Any], ordinary: Mapping[str, Any],
           window: str) -> dict[str, Any]:
    """The three ratios of docs/robustness.md in ``window`` and whether each claim holds.

    Mean |f| is over the rows where every wheel sticks (module doc).
    """
    w = ratio(proposed.get(f"{window}.winding_m"), ordinary.get(f"{window}.winding_m"))
    f = ratio(ordinary.get(f"{window}.mean_side_force_stuck_N"),
              proposed.get(f"{window}.mean_side_force_stuck_N"))
    t = ratio(proposed.get(f"{window}.mean_torque_Nm"), ordinary.get(f"{window}.mean_torque_Nm"))
    lo, hi = TORQUE_RATIO_BAND
    held = {"winding": w is not None and w >= WINDING_RATIO_MIN,
            "side_force": f is not None and f >= FORCE_RATIO_MIN,
            "torque": t is not None and lo <= t <= hi}
    return {"W_p/W_o": w, "F_o/F_p": f, "T_p/T_o": t, **{f"holds.{k}": v for k, v in held.items()},
            "holds.all": all(held.values())}


def cell_key(row: Mapping[str, Any]) -> tuple:
    """(tau_max, dt, point, mu) of a row: the runs that are compared with each other."""
    return (row["tau_max_Nm"], row["dt_s"], row["point"], row["mu"])


def claims_table(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The claims of every (tau_max, dt, point, mu) with a finished run of both controllers."""
    by: dict[tuple, dict[str, Mapping[str, Any]]] = {}
    for row in rows:
        if row["status"] == "ok":
            by.setdefault(cell_key(row), {})[row["kind"]] = row
    out = []
    for key, runs in by.items():
        if set(KINDS) <= set(runs):
            tau_max, dt, point, mu = key
            for window in ("paper", "late"):
                out.append({"tau_max_Nm": tau_max, "dt_s": dt, "point": point, "mu": mu,
                            "window": window, "duration_s": runs["proposed"]["duration_s"],
                            **claims(runs["proposed"], runs["ordinary"], window)})
    return out


# ------------------------------------------------------------------------------ shell: runs


def one_run(point: str, kind: str, mu: float | None, tau_max_Nm: float | None,
            claims_doc: Mapping[str, Any], duration_s: float,
            dt_s: float | None = None) -> dict[str, Any]:
    """Run one grid cell; its row (identity, status, metrics)."""
    doc = point_document(point, claims_doc, mu=mu, tau_max_Nm=tau_max_Nm, dt_s=dt_s)
    setup = setup_from_mapping(doc, source=f"slip_study:{point}")
    reached = [0.0]

    def progress(_kind, t_s, _total, _wall):
        reached[0] = t_s

    row: dict[str, Any] = {"point": point, "kind": kind,
                           "contact": "exact" if mu is None else "coulomb", "mu": mu,
                           "tau_max_Nm": tau_max_Nm, "dt_s": setup.sim.dt_s,
                           "duration_s": float(duration_s)}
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
             exact: bool = True, log=None) -> list[dict[str, Any]]:
    """Rows of the grid: for each point and kind the exact reference (``exact``) and each mu."""
    rows = []
    for point in points:
        for kind in kinds:
            for mu in ([None] if exact else []) + [float(m) for m in mus]:
                row = one_run(point, kind, mu, tau_max_Nm, claims_doc, duration_s, dt_s)
                rows.append(row)
                if log is not None:
                    log(row)
    return rows


# ------------------------------------------------------------------------------ shell: output


def fmt(value: Any, spec: str = ".3g") -> str:
    """A table cell: '-' for None, numbers with ``spec``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return format(value, spec)
    return str(value)


def mu_label(mu: float | None) -> str:
    """'exact' for the exact contact mode, else the mu."""
    return "exact" if mu is None else f"{mu:g}"


def pick(rows, **match) -> dict[str, Any] | None:
    """The one row whose keys equal ``match``, else None."""
    found = [r for r in rows if all(r.get(k) == v for k, v in match.items())]
    return found[0] if found else None


def window_label(rows, names=WINDOWS) -> str:
    """'0–15 / 15–30 / 30–60 s' for the windows ``names`` of the rows' duration."""
    bounds = window_bounds(rows[0]["duration_s"] if rows else DURATION_S)
    return " / ".join(f"{bounds[w][0]:g}–{bounds[w][1]:g}" for w in names) + " s"


def sliding_table(rows, tau_max_Nm, dt_s) -> str:
    """Markdown: how much and when each controller slides, per point and mu."""
    head = (f"| point | μ | controller | sliding % ({window_label(rows)}) | slip [m] "
            "| first slide [s] | lock-in [s] | last slide [s] | max lateral [m/s] "
            "| τ at limit % |\n|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if r["tau_max_Nm"] != tau_max_Nm or r["dt_s"] != dt_s or r["contact"] != "coulomb":
            continue
        if r["status"] != "ok":
            lines.append(f"| {r['point']} | {mu_label(r['mu'])} | {r['kind']} | diverged at "
                         f"t = {r['reached_s']:.2f} s | | | | | | |")
            continue
        pct = " / ".join(fmt(100 * r[f"{w}.sliding_fraction"], ".3g") for w in WINDOWS)
        lines.append(
            f"| {r['point']} | {mu_label(r['mu'])} | {r['kind']} | {pct} "
            f"| {fmt(r['slip_distance_m'])} | {fmt(r['first_slide_s'], '.2f')} "
            f"| {fmt(r['lock_in_s'], '.2f')} | {fmt(r['last_slide_s'], '.2f')} "
            f"| {fmt(r['max_lateral_speed_mps'])} | {fmt(100 * r['saturated_fraction'], '.1f')} |")
    return "\n".join(lines)


def motion_table(rows, tau_max_Nm, dt_s) -> str:
    """Markdown: winding, progress, side force and torque per point, mu and controller."""
    two = window_label(rows, ("paper", "late"))
    end = rows[0]["duration_s"] if rows else DURATION_S
    head = (f"| point | μ | controller | winding {two} [m] | x({end:g} s) [m] "
            f"| mean ‖f‖ stuck rows {two} [N] | mean ‖τ‖ {two} [N m] |\n"
            "|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if r["tau_max_Nm"] != tau_max_Nm or r["dt_s"] != dt_s or r["status"] != "ok":
            continue
        lines.append(
            f"| {r['point']} | {mu_label(r['mu'])} | {r['kind']} "
            f"| {fmt(r['paper.winding_m'])} / {fmt(r['late.winding_m'])} "
            f"| {fmt(r['distance_x_m'], '.2f')} "
            f"| {fmt(r['paper.mean_side_force_stuck_N'])} / "
            f"{fmt(r['late.mean_side_force_stuck_N'])} "
            f"| {fmt(r['paper.mean_torque_Nm'])} / {fmt(r['late.mean_torque_Nm'])} |")
    return "\n".join(lines)


def needs_md(rows, tau_max_Nm, dt_s) -> str:
    """Markdown: the friction coefficient the no-slip (exact) runs need, max |f_i| / (m g)."""
    two = window_label(rows)
    lines = [f"| point | controller | μ needed, max ({two}) | μ needed, 99th percentile "
             f"({two}) | max \\|τ_j\\| [N m], all / after {START_TRANSIENT_S:g} s |",
             "|---|---|---|---|---|"]
    for r in rows:
        if (r["tau_max_Nm"] != tau_max_Nm or r["dt_s"] != dt_s or r["contact"] != "exact"
                or r["status"] != "ok"):
            continue
        mx = " / ".join(fmt(r[f"{w}.mu_needed_max"]) for w in WINDOWS)
        p99 = " / ".join(fmt(r[f"{w}.mu_needed_p99"]) for w in WINDOWS)
        lines.append(f"| {r['point']} | {r['kind']} | {mx} | {p99} "
                     f"| {fmt(r['max_abs_torque_Nm'])} / "
                     f"{fmt(r['max_abs_torque_after_start_Nm'])} |")
    return "\n".join(lines)


def claims_md(table, tau_max_Nm, dt_s) -> str:
    """Markdown: the three ratios per point and mu, both windows (bold: all three hold)."""
    b = window_bounds(table[0]["duration_s"] if table else DURATION_S)
    p, q = (f"{b[w][0]:g}–{b[w][1]:g} s" for w in ("paper", "late"))
    lines = [f"| point | μ | {p}: W_p/W_o, F_o/F_p, T_p/T_o | {q}: W_p/W_o, F_o/F_p, "
             "T_p/T_o |", "|---|---|---|---|"]
    cells: dict[tuple, dict[str, str]] = {}
    for c in table:
        if c["tau_max_Nm"] != tau_max_Nm or c["dt_s"] != dt_s:
            continue
        text = ", ".join(fmt(c[k]) for k in ("W_p/W_o", "F_o/F_p", "T_p/T_o"))
        cells.setdefault((c["point"], c["mu"]), {})[c["window"]] = (
            f"**{text}**" if c["holds.all"] else text)
    for (point, mu), w in cells.items():
        lines.append(f"| {point} | {mu_label(mu)} | {w.get('paper', '-')} "
                     f"| {w.get('late', '-')} |")
    return "\n".join(lines)


def sensitivity_md(rows, dt_s) -> str:
    """Markdown: sliding % over the run (and the gait window), x(end), late winding and
    divergence for every torque limit."""
    limits = sorted({r["tau_max_Nm"] for r in rows if r["dt_s"] == dt_s},
                    key=lambda v: math.inf if v is None else v)
    lines = ["| point | controller | μ | " + " | ".join(
        f"τ_max = {'none' if v is None else f'{v:g} N m'}" for v in limits) + " |",
        "|---|---|---|" + "---|" * len(limits)]
    combos = []
    for r in rows:
        combo = (r["point"], r["kind"], r["mu"])
        if r["dt_s"] == dt_s and combo not in combos:
            combos.append(combo)
    for point, kind, mu in combos:
        cells = []
        for v in limits:
            r = pick(rows, point=point, kind=kind, mu=mu, tau_max_Nm=v, dt_s=dt_s)
            if r is None:
                cells.append("-")
            elif r["status"] != "ok":
                cells.append(f"diverged at {r['reached_s']:.2f} s")
            elif r["contact"] == "exact":
                cells.append(f"x {r['distance_x_m']:.2f} m, W {fmt(r['late.winding_m'])} m")
            else:
                cells.append(f"{100 * r['sliding_fraction']:.3g} % ("
                             f"{100 * r['gait.sliding_fraction']:.3g} %), x "
                             f"{r['distance_x_m']:.2f} m, W {fmt(r['late.winding_m'])} m")
        lines.append(f"| {point} | {kind} | {mu_label(mu)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """One CSV row per run; the union of the rows' keys as columns, in first-seen order."""
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})


def write_figure(rows, tau_max_Nm, dt_s, path: Path) -> None:
    """Six panels against mu: sliding % (run, gait), slip distance, late winding, x(D), mean |f|.

    The exact mode is drawn at the right, at mu = 'exact'.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sel = [r for r in rows if r["tau_max_Nm"] == tau_max_Nm and r["dt_s"] == dt_s]
    mus = sorted({r["mu"] for r in sel if r["mu"] is not None})
    x_exact = mus[-1] * 2.5 if mus else 1.0
    late = window_label(sel, ("late",))
    gait = window_label(sel, ("gait",))
    panels = [("sliding_fraction", "wheel-rows sliding, whole run [%]", 100.0, False),
              ("slip_distance_m", "slip distance, all wheels [m]", 1.0, False),
              ("gait.sliding_fraction", f"wheel-rows sliding {gait} [%]", 100.0, False),
              ("late.winding_m", f"winding {late} [m]", 1.0, True),
              ("distance_x_m", "x(end) − x(0) [m]", 1.0, True),
              ("late.mean_side_force_stuck_N", f"mean ‖f‖ {late}, stuck rows [N]", 1.0,
               True)]
    fig, axes = plt.subplots(2, 3, figsize=(12.5, 6.6))
    style = {("defaults", "proposed"): ("tab:blue", "o", "-"),
             ("defaults", "ordinary"): ("tab:blue", "s", "--"),
             ("claims", "proposed"): ("tab:red", "o", "-"),
             ("claims", "ordinary"): ("tab:red", "s", "--")}
    for ax, (key, label, scale, with_exact) in zip(axes.flat, panels, strict=True):
        for (point, kind), (color, marker, ls) in style.items():
            xs, ys = [], []
            for mu in mus:
                r = pick(sel, point=point, kind=kind, mu=mu)
                if r is not None and r["status"] == "ok" and r.get(key) is not None:
                    xs.append(mu)
                    ys.append(scale * r[key])
            ax.plot(xs, ys, ls=ls, marker=marker, color=color, label=f"{point}, {kind}")
            r = pick(sel, point=point, kind=kind, mu=None)
            if with_exact and r is not None and r["status"] == "ok":
                ax.plot([x_exact], [scale * r[key]], marker=marker, color=color,
                        fillstyle="none", ls="none")
        ax.set_xscale("log")
        ticks = list(mus) + ([x_exact] if with_exact else [])
        ax.set_xticks(ticks)
        ax.set_xticklabels([f"{m:g}" for m in mus] + (["exact"] if with_exact else []))
        ax.minorticks_off()
        ax.set_xlabel("μ")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    lim = "no torque limit" if tau_max_Nm is None else f"τ_max = {tau_max_Nm:g} N m"
    fig.suptitle(f"Section 4 on wheels that can slip (coulomb contact, {lim}, both measures)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def print_tables(rows, table, meta) -> None:
    """The study's tables in Markdown on stdout (from rows, claims and meta of the JSON)."""
    tau_max, dt0 = meta["tau_max_Nm"], rows[0]["dt_s"]
    lim = "none" if tau_max is None else f"{tau_max:g} N m"
    print(f"## Sliding (τ_max = {lim}, dt = {dt0:g} s)\n\n{sliding_table(rows, tau_max, dt0)}")
    print(f"\n## Winding, progress, force, torque\n\n{motion_table(rows, tau_max, dt0)}")
    print(f"\n## Claims\n\n{claims_md(table, tau_max, dt0)}")
    for lim_v in sorted({r["tau_max_Nm"] for r in rows},
                        key=lambda v: math.inf if v is None else v):
        name = "none" if lim_v is None else f"{lim_v:g} N m"
        print(f"\n## What the exact runs need (τ_max = {name})\n\n"
              f"{needs_md(rows, lim_v, dt0)}")
    if meta.get("sensitivity_tau_max_Nm"):
        print(f"\n## Torque limit (dt = {dt0:g} s)\n\n{sensitivity_md(rows, dt0)}")
    dts = meta.get("dt_check_s")
    if dts is not None:
        print(f"\n## Physics step dt = {dts:g} s\n\n{sliding_table(rows, tau_max, dts)}")
        print(f"\n{motion_table(rows, tau_max, dts)}")
        print(f"\n{claims_md(table, tau_max, dts)}")
    m = meta["machine"]
    print(f"\n{len(rows)} runs in {meta['wall_s']:.0f} s of wall time, {m['utc']} UTC, "
          f"{m['cpus']} CPUs, load average {m['load_average']}: {meta['command']}")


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
            "sensitivity_tau_max_Nm": list(args.sensitivity)}
    write_csv(rows, args.out / "slip_study.csv")
    (args.out / "slip_study.json").write_text(
        json.dumps({"meta": meta, "rows": rows, "claims": table}, indent=1, allow_nan=False))
    if not args.no_figure:
        write_figure(rows, args.tau_max, dt0, args.figure)
    print_tables(rows, table, meta)
    return 0


if __name__ == "__main__":
    sys.exit(main())
