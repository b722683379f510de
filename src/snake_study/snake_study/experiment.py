"""``snake-experiment``: the paper's locomotion experiment, closed loop, without ROS.

    snake-experiment [--controller KIND | --compare] [--duration S] [--links N]
                     [--config FILE] [--out DIR] [--snapshots K] [--no-figures] [--quiet]

Loads the setup (:mod:`snake_study.scenario`), runs the closed loop
(:func:`snake_study.run.run_experiment`) for one controller kind or, with ``--compare``,
for the proposed and the ordinary measure with the same inputs, and writes timeseries.csv,
summary.json and the figures of each run (:mod:`snake_study.writers`); ``--compare`` also
writes compare_summary.json and the compare_*.png figures. A progress line goes to stderr.

``--controller`` takes a built-in kind or an installed controller plugin's ``<package>/<name>``
(docs/plugins.md).

Exit codes: 0 written; 1 the simulation failed (the state diverged); 2 bad arguments or a bad
``--config`` (argparse's usage line and ``snake-experiment: error: ...``), or a controller
plugin that does not build or breaks the contract during the run (``snake-experiment: error:
controller 'pkg/name': ...``, nothing written for that run).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from snake_controller.errors import ControllerError
from snake_controller.factory import CONTROLLER_KINDS, check_kind
from snake_model import ParameterError, StateError
from snake_node_kit.cli import existing_file, int_at_least, positive_float
from snake_sim.core import SimConfigError

from .errors import ExperimentError
from .metrics import compare_summaries, slip_text, steps_over_f_max_text
from .record import RunRecord
from .run import COMPARE_KINDS, DEFAULT_DURATION_S, control_periods, run_experiment
from .scenario import load_experiment_setup
from .writers import write_run, write_summary

__all__ = ["ProgressLine", "build_parser", "controller_kind", "main"]


def controller_kind(value: str) -> str:
    """argparse type of ``--controller``: a built-in kind or an installed plugin's kind."""
    try:
        return check_kind(value)
    except ControllerError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``snake-experiment``."""
    ap = argparse.ArgumentParser(
        prog="snake-experiment",
        description="Run the paper's locomotion experiment (Date, Hoshi, Sampei, Section 4) "
                    "without ROS and write timeseries.csv, summary.json and figures.",
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--controller", type=controller_kind, default=None, metavar="KIND",
                      help=f"controller kind: {', '.join(CONTROLLER_KINDS)}, or an installed "
                           "plugin's PACKAGE/NAME (docs/plugins.md) (default: proposed)")
    mode.add_argument("--compare", action="store_true",
                      help="run proposed and ordinary with the same inputs; write DIR/proposed/, "
                           "DIR/ordinary/, DIR/compare_*.png and DIR/compare_summary.json")
    ap.add_argument("--duration", type=positive_float("s"), default=DEFAULT_DURATION_S,
                    metavar="S",
                    help=f"simulated time [s] (default {DEFAULT_DURATION_S})")
    ap.add_argument("--links", type=int_at_least(3), default=None, metavar="N",
                    help="number of links (default: robot.n_links of --config, else 10)")
    ap.add_argument("--config", type=existing_file, default=None, metavar="FILE",
                    help="YAML with optional sections robot:, sim:, controller: "
                         "(formats of config/robot.yaml, sim.yaml, controller.yaml)")
    ap.add_argument("--out", type=Path, default=Path("experiment_out"), metavar="DIR",
                    help="output directory (default: ./experiment_out)")
    ap.add_argument("--snapshots", type=int_at_least(1), default=2, metavar="K",
                    help="body snapshots in the head-trace figure, evenly spread from t = 0 "
                         "to the end (default 2: start and end)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    return ap


class ProgressLine:
    """A progress line on stderr: rewritten in place on a terminal, every 10 % otherwise.

    Called as ``progress(kind, t_s, total_s, wall_s)`` (:data:`snake_study.run.ProgressCallback`).
    """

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
        if control_periods(args.duration, period) < 1:
            ap.error(f"argument --duration: {args.duration!r} s is shorter than one control "
                     f"period ({period!r} s)")
    except (ExperimentError, ParameterError, SimConfigError, ControllerError) as exc:
        ap.error(f"--config {str(args.config)!r}: {exc}" if args.config else str(exc))
    progress = None if args.quiet else ProgressLine()
    kinds = COMPARE_KINDS if args.compare else (args.controller or "proposed",)
    results: dict[str, RunRecord] = {}
    summaries: dict[str, dict[str, Any]] = {}
    try:
        for kind in kinds:
            res = run_experiment(kind, setup, args.duration, progress=progress)
            out_dir = args.out / kind if args.compare else args.out
            summaries[kind] = write_run(res, out_dir, figures=not args.no_figures,
                                        n_snapshots=args.snapshots)
            results[kind] = res
    except ControllerError as exc:  # a plugin that does not build, or breaks the contract
        print(f"snake-experiment: error: {exc}", file=sys.stderr)
        return 2
    except StateError as exc:
        hint = ""
        if setup.sim.contact.model == "coulomb" and setup.controller.tau_max_Nm is None:
            hint = (" (coulomb contact without a torque limit: the controller's inverse dynamics "
                    "assume no sideslip and answer sliding wheels with ever larger torques; "
                    "set controller.tau_max_Nm, docs/slip.md)")
        print(f"snake-experiment: the simulation failed: {exc}{hint}", file=sys.stderr)
        return 1
    if args.compare:
        write_summary(compare_summaries(summaries), args.out / "compare_summary.json")
        if not args.no_figures:
            from . import figures as fig

            fig.write_compare_record_figures(args.out, [results[k] for k in COMPARE_KINDS],
                                             n_snapshots=args.snapshots)
    for kind, s in summaries.items():
        where = args.out / kind if args.compare else args.out
        rtf = s["real_time_factor"]
        print(f"{kind}: winding {s['winding_amplitude_m']:.3f} m, mean |f| "
              f"{s['mean_side_force_N']:.3f} N, mean |tau| {s['mean_torque_Nm']:.3f} N m, "
              f"x {s['distance_x_m']:.2f} m, {steps_over_f_max_text(s)}{slip_text(s)}, "
              f"{rtf:.1f}x real time -> {where}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
