"""``snake-maps``: manipulability maps sigma2(a, T) of serpenoid postures (Figs. 3-6).

    snake-maps --out DIR [--links N ...] [--a-min A] [--a-max A] [--a-steps K] [--T-min T]
               [--T-max T] [--T-steps K] [--phases K] [--aggregate mean|median]
               [--speed V] [--config FILE] [--no-plots]

Computes the maps with :mod:`snake_model.maps`, writes maps.csv (columns
:data:`snake_model.maps.CSV_COLUMNS`, every grid cell and phase), the PNG heat maps
(:mod:`snake_study.map_plots`) and prints the peaks. Bad arguments exit 2 with argparse's
``snake-maps: error: ...`` line naming the value.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from snake_model import ParameterError, SnakeParams, load_params
from snake_model.maps import (
    AGGREGATES,
    CSV_COLUMNS,
    DEFAULT_SPEED_MPS,
    PHASE_AGGREGATE,
    UNITS_TEXT,
    ProgressFn,
    evaluate_map,
    peak_T,
    phase_aggregate,
    phase_values,
    self_crossing,
)
from snake_node_kit.cli import finite_float, int_at_least

from .map_plots import MEASURES_ORDER, MapResult

__all__ = ["MapsProgress", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``snake-maps`` argument parser (defaults: the demo grid)."""
    p = argparse.ArgumentParser(
        prog="snake-maps",
        description="Manipulability maps sigma2(a, T) of serpenoid postures (paper Figs. 3-6): "
        "ordinary and proposed measures; writes maps.csv and PNG heat maps, prints the peaks.",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--links", type=int_at_least(3), nargs="+", default=[4, 10],
                   help="numbers of links (default: 4 10)")
    p.add_argument("--a-min", type=finite_float, default=0.05,
                   help="min amplitude a [rad] (default 0.05)")
    p.add_argument("--a-max", type=finite_float, default=1.5,
                   help="max amplitude a [rad] (default 1.5)")
    p.add_argument("--a-steps", type=int_at_least(2), default=59,
                   help="amplitude grid points (default 59: step 0.025 rad)")
    p.add_argument("--T-min", type=finite_float, default=0.1, help="min period T (default 0.1)")
    p.add_argument("--T-max", type=finite_float, default=3.0, help="max period T (default 3)")
    p.add_argument("--T-steps", type=int_at_least(2), default=117,
                   help="period grid points (default 117: step 0.025)")
    p.add_argument("--phases", type=int_at_least(1), default=9,
                   help="number K of phases omega t = 2 pi k / K [rad] (default 9; an odd K "
                   "samples the cycle like 2K, since omega t + pi is the mirror posture)")
    p.add_argument("--aggregate", choices=AGGREGATES, default=PHASE_AGGREGATE,
                   help="phase aggregate shown in the heat maps (default mean)")
    p.add_argument("--speed", type=finite_float, default=DEFAULT_SPEED_MPS,
                   help="head speed [m/s] along the head link e_1, used for Y (eqs. 16, 18); "
                   "default 0.35")
    p.add_argument("--config", type=Path, default=None,
                   help="robot YAML (key robot:); its n_links is overridden by --links")
    p.add_argument("--no-plots", action="store_true", help="write only maps.csv")
    return p


def _check_args(parser: argparse.ArgumentParser, args) -> None:
    if args.a_min < 0:
        parser.error(f"--a-min must be >= 0 rad, got {args.a_min!r}")
    if not args.a_min < args.a_max:
        parser.error(f"--a-min ({args.a_min!r}) must be < --a-max ({args.a_max!r})")
    if args.T_min < 0:
        parser.error(f"--T-min must be >= 0, got {args.T_min!r}")
    if not args.T_min < args.T_max:
        parser.error(f"--T-min ({args.T_min!r}) must be < --T-max ({args.T_max!r})")
    if args.speed < 0:
        parser.error(f"--speed must be >= 0 m/s, got {args.speed!r}")
    if len(set(args.links)) != len(args.links):
        dup = sorted({n for n in args.links if args.links.count(n) > 1})
        parser.error(f"--links: value(s) {dup} given more than once")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a folder")


class MapsProgress:
    """A one-line progress report on stderr, refreshed at most every 0.5 s.

    ``start(label)`` gives the progress callback of one map (:data:`snake_model.maps.ProgressFn`);
    ``finish()`` ends the line.
    """

    def __init__(self, total_rows: int, stream=None):
        self.total = total_rows
        self.done = 0
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def start(self, label: str) -> ProgressFn:
        base = self.done

        def report(done: int, total: int) -> None:
            self.done = base + done
            now = time.perf_counter() - self.t0
            if now - self.last >= 0.5 or self.done == self.total:
                self.last = now
                pct = 100.0 * self.done / self.total
                self.stream.write(f"\r[snake-maps] {label:<22s} {pct:5.1f}% of all maps, "
                                  f"{now:6.1f} s ")
                self.stream.flush()

        return report

    def finish(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def _write_csv(path: Path, rows: list[np.ndarray]) -> None:
    data = np.concatenate(rows, axis=0)
    fmt = ["%d"] + ["%.10g"] * (len(CSV_COLUMNS) - 1)
    with open(path, "w", encoding="ascii") as fh:
        np.savetxt(fh, data, delimiter=",", fmt=fmt, header=",".join(CSV_COLUMNS), comments="")


def _indent(text: str, prefix: str) -> str:
    return prefix + text.replace("\n", "\n" + prefix)


def main(argv: Sequence[str] | None = None) -> int:
    """``snake-maps``: compute, write and summarise the maps. Returns 0 on success.

    Bad arguments end in ``SystemExit(2)`` with an argparse message naming the value.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _check_args(parser, args)
    try:
        base = load_params(args.config) if args.config is not None else SnakeParams()
        params_by_n = {n: base.replace(n_links=n) for n in args.links}
    except ParameterError as exc:
        parser.error(str(exc))
    if not args.no_plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            parser.error("matplotlib is needed for the PNG maps; install it or pass --no-plots")

    a = np.linspace(args.a_min, args.a_max, args.a_steps)
    T = np.linspace(args.T_min, args.T_max, args.T_steps)
    w = phase_values(args.phases)
    args.out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    progress = MapsProgress(len(args.links) * len(MEASURES_ORDER) * a.size)
    values = {}
    for n in args.links:
        for measure in MEASURES_ORDER:
            report = progress.start(f"{n} links, {measure}")
            values[(n, measure)] = evaluate_map(params_by_n[n], a, T, w, measure, args.speed,
                                                progress=report)
    progress.finish()
    t_compute = time.perf_counter() - t0

    grid_a, grid_T, grid_w = np.meshgrid(a, T, w, indexing="ij")
    rows = [np.column_stack((
        np.full(grid_a.size, n), grid_a.ravel(), grid_T.ravel(), grid_w.ravel(),
        values[(n, "ordinary")].sigma2.ravel(), values[(n, "proposed")].sigma2.ravel(),
    )) for n in args.links]
    csv_path = args.out / "maps.csv"
    _write_csv(csv_path, rows)

    print(f"snake-maps: a in [{a[0]:g}, {a[-1]:g}] rad ({a.size} points), T in [{T[0]:g}, "
          f"{T[-1]:g}] ({T.size} points), {w.size} phases omega t = 2 pi k/{w.size}; head "
          f"velocity {args.speed:g} m/s along e_1; {t_compute:.1f} s for "
          f"{len(values) * grid_a.size} evaluations")
    print(f"heat-map value S(a, T) = {args.aggregate} of sigma2 over the phases. Peaks: grid max "
          "of S; the T maximising the a-average of S(a, T)/max_T S(a, T); the best T per a.")
    results = {}
    for n in args.links:
        crossing = self_crossing(n, a, T, w).any(axis=-1)
        # T and n - T give mirror-image posture sets over a cycle: search T <= n/2 only.
        in_T = np.broadcast_to(T[None, :] <= n / 2 + 1e-12, crossing.shape)
        window = f"T <= {n / 2:g} (n/2)" if T[-1] > n / 2 else "the whole T range"
        for measure in MEASURES_ORDER:
            mv = values[(n, measure)]
            S = phase_aggregate(mv.sigma2, args.aggregate)
            units = UNITS_TEXT[measure]
            peak = peak_T(S, a, T, valid=in_T)
            print(f"\n[{n} links, {measure}] peaks searched in {window}")
            print(_indent(peak.describe(units), "  "))
            n_cross = int((crossing & in_T).sum())
            if n_cross and (~crossing & in_T).any():
                pk = peak_T(S, a, T, valid=in_T & ~crossing)
                print(f"  leaving out the {n_cross} cells whose body crosses itself at some "
                      "phase:")
                print(_indent(pk.describe(units), "    "))
            flags = []
            if mv.near_x_rank_loss.any():
                flags.append(f"{int(mv.near_x_rank_loss.sum())} of {mv.sigma2.size} postures "
                             "near rank loss of X (pinv used)")
            if mv.n_clamped.any():
                flags.append(f"{int((mv.n_clamped > 0).sum())} postures with a margin "
                             "f_max - |Y_i| <= 0 clamped at 0")
            if flags:
                print("  note: " + "; ".join(flags))
            results[(n, measure)] = MapResult(S, crossing, peak)

    written = [csv_path]
    if not args.no_plots:
        info = {"aggregate": args.aggregate, "n_phases": w.size, "speed": args.speed}
        from .map_plots import write_plots

        written += write_plots(args.out, results, a, T, info)
    print("\nwrote " + ", ".join(str(p) for p in written))
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
