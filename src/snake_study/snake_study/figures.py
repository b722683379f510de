"""Figures of the locomotion experiment (the paper's Figs. 8-11).

Used by ``snake-experiment`` and by a report from a recorded bag. The drawing functions take
plain arrays (:class:`HeadTrace`, :class:`RunSeries`), never a simulator or a bag;
:func:`write_record_figures` and :func:`write_compare_record_figures` take
:class:`snake_study.record.RunRecord` objects:

* :func:`head_trace_figure`: the head trace with body snapshots (Figs. 8, 9),
  one panel per run, one above the other, all panels with the same limits.
  The y axis is magnified ``y_magnification`` times (default 5, as in the
  paper); the title says so (``y_magnification=1``: equal axes).
* :func:`time_series_figure`: runs overlaid on one axis, e.g. ||tau||(t)
  (Fig. 10), ||f||(t) (Fig. 11) and sigma2(t).
* :func:`write_run_figures` / :func:`write_compare_figures`: the PNG files.

Matplotlib is used through :class:`matplotlib.figure.Figure` and the Agg
canvas only (no pyplot state, no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from .record import RunRecord

__all__ = [
    "HeadTrace",
    "RunSeries",
    "goal_pieces",
    "body_points",
    "head_trace_figure",
    "time_series_figure",
    "save_figure",
    "write_run_figures",
    "write_compare_figures",
    "head_trace",
    "run_series",
    "write_record_figures",
    "write_compare_record_figures",
    "RUN_FIGURES",
    "COMPARE_FIGURES",
]

#: Fixed colours per controller kind (other labels take the default cycle).
KIND_COLORS = {"proposed": "tab:blue", "ordinary": "tab:orange", "none": "tab:green",
               "serpenoid": "tab:red"}
#: File names of a single run (in its directory).
RUN_FIGURES = ("head_trace.png", "torque_norm.png", "side_force_norm.png", "sigma2.png")
#: File names of a comparison (in the comparison directory).
COMPARE_FIGURES = tuple(f"compare_{name}" for name in RUN_FIGURES)
_DPI = 100


class HeadTrace(NamedTuple):
    """One run's head trace and body snapshots.

    Attributes:
        label: legend / panel label (e.g. the controller kind).
        head_xy: (N, 2) head positions [m].
        snapshot_theta: (k, n) link angles of the snapshots [rad].
        snapshot_head_xy: (k, 2) head positions of the snapshots [m].
        snapshot_t_s: (k,) times of the snapshots [s].
        goal_xy: ((m_i, 2) points [m], ...): the part of each goal that was in force, as
            drawn (:func:`goal_pieces`); empty: the x axis is drawn.
    """

    label: str
    head_xy: np.ndarray
    snapshot_theta: np.ndarray
    snapshot_head_xy: np.ndarray
    snapshot_t_s: np.ndarray
    goal_xy: tuple[np.ndarray, ...] = ()


class RunSeries(NamedTuple):
    """One run's scalar time series: t (N,) [s], ||tau|| [N m], ||f|| [N], sigma2 (N,)."""

    label: str
    t: np.ndarray
    tau_norm_Nm: np.ndarray
    f_norm_N: np.ndarray
    sigma2: np.ndarray


def body_points(theta, head_xy, link_half_length_m: float) -> np.ndarray:
    """Head, joints and tail tip (n+1, 2) [m]: p_0 = r, p_i = r - 2 l sum_{k<=i} e_k.

    e_k = (cos theta_k, sin theta_k) points toward the head; l is the HALF link length
    (same as :func:`snake_model.joint_positions`).
    """
    theta = np.asarray(theta, dtype=np.float64)
    r = np.asarray(head_xy, dtype=np.float64)
    e = np.column_stack((np.cos(theta), np.sin(theta)))
    return np.vstack((r, r - 2.0 * link_half_length_m * np.cumsum(e, axis=0)))


def _color(label: str, i: int) -> str:
    return KIND_COLORS.get(label, f"C{i % 10}")


def head_trace_figure(traces: Sequence[HeadTrace], link_half_length_m: float, *,
                      y_magnification: float = 5.0, title: str | None = None,
                      width_in: float = 9.0) -> Figure:
    """Figs. 8/9: head trace (line) and body snapshots (joints as dots, head as a square).

    One panel per trace, stacked, with identical x/y limits so the winding
    amplitudes compare directly. The y axis is drawn ``y_magnification`` times
    the x scale (matplotlib aspect = y_magnification).
    """
    if not traces:
        raise ValueError("head_trace_figure needs at least one trace")
    if not y_magnification > 0:
        raise ValueError(f"y_magnification must be > 0, got {y_magnification!r}")
    bodies = [[body_points(th, r, link_half_length_m)
               for th, r in zip(tr.snapshot_theta, tr.snapshot_head_xy, strict=True)]
              for tr in traces]
    pts = np.vstack([np.asarray(tr.head_xy) for tr in traces]
                    + [b for bs in bodies for b in bs])
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    mx = 0.03 * (x1 - x0) + 0.1
    my = 0.08 * (y1 - y0) + 0.05
    xlim, ylim = (x0 - mx, x1 + mx), (y0 - my, y1 + my)
    panel_h = width_in * 0.85 * y_magnification * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    panel_h = float(np.clip(panel_h, 1.2, 4.0))
    fig = Figure(figsize=(width_in, 0.9 + panel_h * len(traces) + 0.35), dpi=_DPI,
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(traces), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    for i, (ax, tr, bs) in enumerate(zip(axes, traces, bodies, strict=True)):
        col = _color(tr.label, i)
        head = np.asarray(tr.head_xy)
        ax.plot(head[:, 0], head[:, 1], color=col, lw=1.3, label="head trace")
        k = len(bs)
        for j, (b, ts) in enumerate(zip(bs, tr.snapshot_t_s, strict=True)):
            last = j == k - 1  # the latest snapshot solid, the earlier ones light and dashed
            ax.plot(b[:, 0], b[:, 1], "-o" if last else "--o", color="0.15" if last else "0.6",
                    lw=1.1 if last else 0.8, ms=2.5 if last else 1.5, zorder=3 if last else 2,
                    label=f"body at {ts:.0f} s" if last else
                    ("earlier bodies" if j == 0 else None))
            ax.plot(b[0, 0], b[0, 1], "s", color=col, ms=5 if last else 3.5, zorder=4)
            ax.annotate(f"{ts:.0f} s", (b[0, 0], b[0, 1]), textcoords="offset points",
                        xytext=(3, 4), fontsize=7, color="0.2")
        if tr.goal_xy:
            for j, g in enumerate(tr.goal_xy):
                ax.plot(g[:, 0], g[:, 1], color="0.45", lw=0.8, ls="--", zorder=0,
                        label="goal in force" if j == 0 else None)
        else:
            ax.axhline(0.0, color="0.6", lw=0.6, ls="--", zorder=0)
        ax.set_aspect(y_magnification, adjustable="box")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_ylabel("y [m]")
        ax.set_title(tr.label, fontsize=9, loc="left")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[-1].set_xlabel("x [m]")
    axes[0].legend(loc="lower left", fontsize=7, ncols=3)
    scale = ("equal axes" if y_magnification == 1.0
             else f"y axis magnified {y_magnification:g}x")
    fig.suptitle(f"{title or 'Head trace and body snapshots'} ({scale})", fontsize=10)
    return fig


def time_series_figure(series: Sequence[tuple[str, np.ndarray, np.ndarray]], *, ylabel: str,
                       title: str, unit: str = "", log_y: bool = False,
                       transient_s: float = 2.0, width_in: float = 9.0,
                       height_in: float = 3.2) -> Figure:
    """Runs overlaid on one axis: ``series`` = [(label, t (N,) [s], values (N,)), ...].

    The legend gives each run's mean over its second half (t >= t_0 + (t_end - t_0)/2,
    as in summary.json). On a linear axis the start-up transient (the first
    ``transient_s`` seconds, when the run is longer than 4 ``transient_s``) is
    allowed to go off scale when it is more than 1.5 times the later maximum;
    its peak is then written on the plot.
    """
    if not series:
        raise ValueError("time_series_figure needs at least one series")
    fig = Figure(figsize=(width_in, height_in), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    later_max, peaks = [], []
    for i, (label, t, v) in enumerate(series):
        t = np.asarray(t, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        second = t >= t[0] + 0.5 * (t[-1] - t[0])
        mean = float(np.nanmean(v[second]))
        shown = np.where(v > 0.0, v, np.nan) if log_y else v
        ax.plot(t, shown, color=_color(label, i), lw=0.9,
                label=f"{label} (mean of 2nd half {mean:.3g}{unit})")
        if t[-1] - t[0] > 4.0 * transient_s:
            later_max.append(float(np.nanmax(v[t >= t[0] + transient_s])))
        k = int(np.nanargmax(v))
        peaks.append((float(v[k]), float(t[k]), label))
    if log_y:
        ax.set_yscale("log")
        fmt = FuncFormatter(lambda y, _pos: f"{y:g}")
        ax.yaxis.set_major_formatter(fmt)
        ax.yaxis.set_minor_formatter(fmt)
        ax.tick_params(axis="y", which="minor", labelsize=7)
    elif later_max and len(later_max) == len(series):
        top = 1.15 * max(later_max)
        peak = max(peaks)
        if peak[0] > 1.5 * top / 1.15:
            at_peak = [lab for val, _, lab in peaks if val >= peak[0] * (1.0 - 1e-9)]
            peak = (peak[0], peak[1], ", ".join(at_peak))
            lowest = min(float(np.nanmin(np.asarray(v, dtype=np.float64))) for _, _, v in series)
            ax.set_ylim(min(0.0, 1.15 * lowest), top)
            ax.annotate(f"off scale: peak {peak[0]:.3g}{unit} at t = {peak[1]:.2f} s ({peak[2]})",
                        xy=(0.01, 0.97), xycoords="axes fraction", va="top", fontsize=8,
                        color="0.3")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_xlim(min(float(np.min(s[1])) for s in series),
                max(float(np.max(s[1])) for s in series))
    ax.legend(fontsize=8, loc="best" if log_y else "upper right")
    return fig


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG (compact: 100 dpi, palette-free RGBA)."""
    path = Path(path)
    fig.savefig(path, dpi=_DPI)
    return path


def _write_set(out_dir: Path, names: Sequence[str], traces: Sequence[HeadTrace],
               series: Sequence[RunSeries], link_half_length_m: float,
               y_magnification: float, what: str) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = [
        head_trace_figure(traces, link_half_length_m, y_magnification=y_magnification,
                          title=f"Head trace and body snapshots{what} (Figs. 8, 9)"),
        time_series_figure([(s.label, s.t, s.tau_norm_Nm) for s in series],
                           ylabel="||tau|| [N m]", unit=" N m",
                           title=f"Norm of the joint torques{what} (Fig. 10)"),
        time_series_figure([(s.label, s.t, s.f_norm_N) for s in series],
                           ylabel="||f|| [N]", unit=" N",
                           title=f"Norm of the side forces{what} (Fig. 11)"),
        time_series_figure([(s.label, s.t, s.sigma2) for s in series],
                           ylabel="sigma2 (proposed) [m/s^2]", log_y=True,
                           title=f"Proposed manipulability sigma2 of the posture{what}"),
    ]
    return [save_figure(f, out_dir / name) for f, name in zip(figs, names, strict=True)]


def write_run_figures(out_dir: str | Path, traces: Sequence[HeadTrace],
                      series: Sequence[RunSeries], link_half_length_m: float, *,
                      y_magnification: float = 5.0) -> list[Path]:
    """:data:`RUN_FIGURES` of one run into ``out_dir``; returns the paths."""
    label = f" - {traces[0].label}" if traces else ""
    return _write_set(Path(out_dir), RUN_FIGURES, traces, series, link_half_length_m,
                      y_magnification, label)


def write_compare_figures(out_dir: str | Path, traces: Sequence[HeadTrace],
                          series: Sequence[RunSeries], link_half_length_m: float, *,
                          y_magnification: float = 5.0) -> list[Path]:
    """:data:`COMPARE_FIGURES` (runs stacked / overlaid) into ``out_dir``; returns the paths."""
    what = " - " + " vs ".join(t.label for t in traces)
    return _write_set(Path(out_dir), COMPARE_FIGURES, traces, series, link_half_length_m,
                      y_magnification, what)


def goal_pieces(record: RunRecord, n_points: int = 200) -> tuple[np.ndarray, ...]:
    """The part of each goal of ``record`` that was in force, as (m, 2) points [m].

    For goal i (:meth:`RunRecord.goal_schedule`) and the rows it was in force at, the arc
    lengths s of the head's closest points span [s_lo, s_hi]; the piece drawn is the path
    from s_lo - L to s_hi + L (L = one link length, 2 l), so each goal is drawn where the head
    was tracking it. Goals in force at no row are left out.
    """
    schedule = record.goal_schedule()
    rows = record.goal_rows()
    margin = 2.0 * record.params.l
    pieces = []
    for i, (_, path) in enumerate(schedule):
        heads = record.r[rows == i]
        if not len(heads):
            continue
        s = np.array([path.closest(p).s_m for p in heads])
        arc = np.linspace(float(s.min()) - margin, float(s.max()) + margin, n_points)
        pieces.append(np.array([path.point_at(a) for a in arc]))
    return tuple(pieces)


def head_trace(record: RunRecord, n_snapshots: int) -> HeadTrace:
    """The head trace of ``record`` with ``n_snapshots`` body snapshots evenly spread and the
    goals in force (:func:`goal_pieces`)."""
    idx = record.snapshot_indices(n_snapshots)
    return HeadTrace(record.label, record.r, record.theta[idx], record.r[idx], record.t[idx],
                     goal_pieces(record))


def run_series(record: RunRecord) -> RunSeries:
    """||tau||(t), ||f||(t) and sigma2(t) of ``record``."""
    return RunSeries(record.label, record.t, np.linalg.norm(record.tau, axis=1),
                     np.linalg.norm(record.f, axis=1), record.sigma2)


def write_record_figures(out_dir: str | Path, record: RunRecord, *,
                         n_snapshots: int) -> list[Path]:
    """:data:`RUN_FIGURES` of one run into ``out_dir``; returns the paths."""
    return write_run_figures(out_dir, [head_trace(record, n_snapshots)], [run_series(record)],
                             record.params.l)


def write_compare_record_figures(out_dir: str | Path, records: Sequence[RunRecord], *,
                                 n_snapshots: int) -> list[Path]:
    """:data:`COMPARE_FIGURES` of runs with one robot (stacked / overlaid, in the order
    given) into ``out_dir``; returns the paths."""
    return write_compare_figures(out_dir, [head_trace(r, n_snapshots) for r in records],
                                 [run_series(r) for r in records], records[0].params.l)
