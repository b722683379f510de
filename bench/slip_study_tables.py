"""The output of the friction study (bench/slip_study.py, docs/slip.md): Markdown tables,
the CSV and the figure, from the rows of the runs (dicts of bench/slip_study_core.py)."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from slip_study_core import DURATION_S, KINDS, START_TRANSIENT_S, WINDOWS, window_bounds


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


def samples_md(rows, tau_max_Nm, dt_s) -> str:
    """Markdown: over the start phases, per point and mu (exact: the no-slip runs), the median
    [range] of each controller's sliding % over the run and over the gait window and of x(end),
    and in how many phases the proposed controller slid less / as much / more than the
    ordinary one, over the run and in the gait."""
    sel = [r for r in rows if r["tau_max_Nm"] == tau_max_Nm and r["dt_s"] == dt_s]
    lines = ["| point | μ | phases | proposed: sliding %, gait sliding %, x [m] "
             "| ordinary: sliding %, gait sliding %, x [m] "
             "| proposed slid less / as much / more: run; gait | diverged |",
             "|---|---|---|---|---|---|---|"]

    def spread(values, spec):
        v = np.asarray(values, dtype=np.float64)
        return (f"{format(float(np.median(v)), spec)} [{format(float(v.min()), spec)}–"
                f"{format(float(v.max()), spec)}]")

    def order(key, ok):
        p = [v["proposed"][key] for v in ok]
        o = [v["ordinary"][key] for v in ok]
        return "/".join(str(sum(f(a, b) for a, b in zip(p, o, strict=True))) for f in (
            lambda a, b: a < b, lambda a, b: a == b, lambda a, b: a > b))

    cells = []
    for r in sel:
        if (r["point"], r["mu"]) not in cells:
            cells.append((r["point"], r["mu"]))
    for point, mu in cells:
        by = {}
        for r in sel:
            if r["point"] == point and r["mu"] == mu:
                by.setdefault(r["phase_rad"], {})[r["kind"]] = r
        ok = [v for v in by.values() if all(v.get(k, {}).get("status") == "ok" for k in KINDS)]
        diverged = sum(1 for v in by.values() for r in v.values() if r["status"] != "ok")
        text = []
        for kind in KINDS:
            runs = [v[kind] for v in ok]
            x = spread([r["distance_x_m"] for r in runs], ".1f") if runs else "-"
            if mu is None or not runs:
                text.append(f"x {x}")
                continue
            text.append(", ".join((
                spread([100 * r["sliding_fraction"] for r in runs], ".3g") + " %",
                spread([100 * r["gait.sliding_fraction"] for r in runs], ".3g") + " %", x)))
        count = ("-" if mu is None else
                 f"{order('sliding_fraction', ok)}; {order('gait.sliding_fraction', ok)}")
        lines.append(f"| {point} | {mu_label(mu)} | {len(ok)} | {text[0]} | {text[1]} "
                     f"| {count} | {diverged} |")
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

    sel = [r for r in rows if r["tau_max_Nm"] == tau_max_Nm and r["dt_s"] == dt_s
           and r.get("phase_rad", 0.0) == 0.0]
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
    every = rows
    rows = [r for r in rows if r.get("phase_rad", 0.0) == 0.0]
    table = [c for c in table if c.get("phase_rad", 0.0) == 0.0]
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
    if meta.get("phases", 1) > 1:
        print(f"\n## Start phases (τ_max = {lim}, dt = {dt0:g} s)\n\n"
              f"{samples_md(every, tau_max, dt0)}")
    dts = meta.get("dt_check_s")
    if dts is not None:
        print(f"\n## Physics step dt = {dts:g} s\n\n{sliding_table(rows, tau_max, dts)}")
        print(f"\n{motion_table(rows, tau_max, dts)}")
        print(f"\n{claims_md(table, tau_max, dts)}")
    m = meta["machine"]
    print(f"\n{len(every)} runs in {meta['wall_s']:.0f} s of wall time, {m['utc']} UTC, "
          f"{m['cpus']} CPUs, load average {m['load_average']}: {meta['command']}")


