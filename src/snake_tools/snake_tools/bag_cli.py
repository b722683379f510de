"""``snake-bag``: look at and repair rosbag2 (Jazzy) MCAP bags without ROS installed.

Usage::

    snake-bag info BAG [--json]    summary of a bag folder or .mcap file (like `ros2 bag info`,
                                   plus per topic the messages expected from the header stamps
                                   and the gaps, the data's duration, and whether it was cut
                                   short: snake_bag.bag_info)
    snake-bag recover BAG          rewrite killed/truncated files so ROS tools open the bag again

Exit codes: 0 fine; 1 ``info`` found a damaged bag (the summary is printed, then a one-line
error naming the problem; ``snake-bag recover`` fixes it); 2 bad input (no bag, not MCAP, not a
ROS 2 bag, unreadable): one line on stderr, no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from snake_bag import BagError, bag_info, format_info, recover_bag
from snake_node_kit.cli import print_error

__all__ = ["main"]

PROG = "snake-bag"


def _error(text: str) -> None:
    print_error(PROG, text)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description="Inspect and recover rosbag2 (Jazzy) MCAP bags."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="print a summary of a bag folder or .mcap file, with "
                                       "the expected messages and the gaps per topic")
    info.add_argument("bag", help="bag folder (with NAME_k.mcap files) or one .mcap file")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    recover = sub.add_parser(
        "recover", help="rewrite truncated or damaged files (originals kept as .orig)"
    )
    recover.add_argument("bag", help="bag folder or one .mcap file")
    return parser


def _info(path: str, as_json: bool) -> int:
    info = bag_info(path)
    if as_json:
        print(json.dumps(info, indent=2))
    else:
        print(format_info(info))
    if info["damaged"]:
        first = info["problems"][0] if info["problems"] else "a file is incomplete"
        more = len(info["problems"]) - 1
        extra = f" (+{more} more)" if more > 0 else ""
        _error(f"{path} is damaged: {first}{extra}; run '{PROG} recover {path}'")
        return 1
    return 0


def _recover(path: str) -> int:
    report = recover_bag(path)
    print(report.summary())
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "info":
            return _info(args.bag, args.json)
        return _recover(args.bag)
    except BagError as err:
        _error(str(err))
        return 2
    except OSError as err:
        _error(f"{args.bag}: {err.strerror or err}")
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
