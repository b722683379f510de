"""``snake-report``: the experiment's summary.json, time series and figures from a recorded bag.

    snake-report BAG [--out DIR] [--config FILE] [--namespace NS] [--snapshots K] [--no-figures]
                     [--allow-gaps] [--allow-damaged]

Reads a rosbag2 MCAP bag recorded from the ROS suite (``snake-record`` / ``snake-bringup``)
with :func:`snake_bag.read_bag` (a killed recording is read up to the last flush),
decodes the messages' CDR bytes with :mod:`snake_msgs_py.cdr_decode` (no rclpy), builds the same
arrays as ``snake-experiment`` (one row per control instant, a
:class:`snake_study.record.RunRecord`: :func:`snake_study.load_bag.load_run`) and
writes, into ``--out`` (default ``<BAG>-report``), what ``snake-experiment`` writes for one
run: ``summary.json`` (:func:`snake_study.metrics.run_summary`), ``timeseries.csv``
(same columns) and the figures of :mod:`snake_study.figures` (head trace with body
snapshots, ||tau||(t), ||f||(t), sigma2(t)).

How the rows, the robot parameters, the path and the controller kind are taken from the
bag: :mod:`snake_study.load_bag`.

Loss is never silent: a bag whose state or command topics (``joint_states``, ``head_pose``,
``head_twist``, ``joint_commands``) have gaps (their header stamps skip control periods, see
``snake-bag info``) is refused, with one line naming the gaps (topic, sim time, length),
unless ``--allow-gaps`` is given; then every gap is a warning line and is listed in
``summary.json`` (``bag.gaps``, ``bag.missing_messages``, ``problems``). A recording cut short
(``snake-bag info``) is reported the same way. A bag whose files were cut short (a recording
killed with ``kill -9``: no summary, no metadata.yaml, a truncated chunk; ``snake-bag info``
says it is damaged and exits 1) is refused with one line saying so and naming
``snake-bag recover``, exit 1, unless ``--allow-damaged`` is given; then each problem is a
warning line and the report is of what was readable (``bag.damaged`` in summary.json).

Exit codes: 0 written; 1 the bag's files were cut short (without ``--allow-damaged``; as
``snake-bag info``); 2 bad input (no bag, not a ROS 2 bag, no complete state, gaps without
``--allow-gaps``): one line on stderr, no traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import snake_model as sm
from snake_node_kit.cli import print_error, print_warning

from .errors import BagCutShortError, ReportError
from .load_bag import load_run
from .metrics import run_summary, slip_text
from .record import RunRecord
from .writers import write_run

__all__ = ["PROG", "ReportError", "build_parser", "load_run", "main", "report_summary",
           "write_report"]

PROG = "snake-report"


def report_summary(run: RunRecord) -> dict[str, Any]:
    """summary.json of a bag: :func:`snake_study.metrics.run_summary` (the experiment's keys
    plus ``bag``, where each array came from, and ``problems``)."""
    return run_summary(run)


def write_report(run: RunRecord, out_dir: str | Path, *, figures: bool = True,
                 n_snapshots: int = 3) -> dict[str, Any]:
    """Write summary.json, timeseries.csv and (optionally) the figures; returns the summary."""
    return write_run(run, out_dir, figures=figures, n_snapshots=n_snapshots)


# ------------------------------------------------------------------------------ CLI


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``snake-report``."""
    ap = argparse.ArgumentParser(
        prog=PROG,
        description="Write the experiment's summary.json, timeseries.csv and figures from a "
                    "bag recorded from the ROS suite.",
    )
    ap.add_argument("bag", help="bag folder (NAME/ with NAME_k.mcap) or one .mcap file")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="output directory (default: <BAG>-report next to the bag)")
    ap.add_argument("--config", type=Path, default=None, metavar="FILE",
                    help="robot parameters: ROS parameter file (config/snake.yaml) or robot.yaml "
                         "(default: those stored in the bag, else the defaults)")
    ap.add_argument("--namespace", default=None, metavar="NS",
                    help="namespace of the suite's topics when the bag holds several")
    ap.add_argument("--snapshots", type=int, default=3, metavar="K",
                    help="body snapshots in the head-trace figure (default 3)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument("--allow-gaps", action="store_true",
                    help="report a bag whose state/command topics have gaps (named as "
                         "warnings and in summary.json) instead of refusing it")
    ap.add_argument("--allow-damaged", action="store_true",
                    help="report what is readable of a bag whose files were cut short (a "
                         "killed recording; named as warnings) instead of refusing it with "
                         "exit 1 ('snake-bag recover BAG' repairs it)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``snake-report``; returns the exit code (0 written, 1 the bag was cut
    short, 2 bad input)."""
    args = build_parser().parse_args(argv)
    if args.snapshots < 1:
        print_error(PROG, f"--snapshots must be >= 1, got {args.snapshots}")
        return 2
    from snake_bag import BagError

    bag = Path(args.bag)
    out = args.out if args.out is not None else bag.parent / f"{bag.name}-report"
    try:
        run = load_run(bag, config=args.config, namespace=args.namespace,
                       allow_gaps=args.allow_gaps, allow_damaged=args.allow_damaged)
        for problem in run.problems:
            print_warning(PROG, problem)
        summary = write_report(run, out, figures=not args.no_figures,
                               n_snapshots=args.snapshots)
    except BagCutShortError as exc:
        print_error(PROG, str(exc))
        return 1
    except (BagError, ReportError, sm.SnakeModelError) as exc:
        print_error(PROG, str(exc))
        return 2
    except OSError as exc:
        print_error(PROG, f"{exc.filename or args.bag}: {exc.strerror or exc}")
        return 2
    rtf = summary["real_time_factor"]
    print(f"{run.kind or 'recorded run'}: {summary['n_samples']} rows over "
          f"{summary['simulated_s']:.2f} s, winding {summary['winding_amplitude_m']:.3f} m, "
          f"mean |f| {summary['mean_side_force_N']:.3f} N, mean |tau| "
          f"{summary['mean_torque_Nm']:.3f} N m, x {summary['distance_x_m']:.2f} m"
          + slip_text(summary)
          + (f", {rtf:.1f}x real time" if rtf is not None and math.isfinite(rtf) else "")
          + f" -> {out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
