"""Argument types and the error format shared by the suite's command-line tools.

Every command (``snake-experiment``, ``snake-report``, ``snake-maps``, ``snake-goal``,
``snake-bringup``, ``snake-replay``, ``snake-bag``) parses its arguments with these types, so
a bad value is reported the same way everywhere: argparse's usage line and
``PROG: error: argument --FLAG: <rule>, got <value>``, exit code 2. Errors a command finds
after parsing are printed with :func:`print_error` in the same ``PROG: error: ...`` format
(one line, whitespace folded), warnings with :func:`print_warning`.

This module imports only the standard library (no rclpy, no numpy): every command, with or
without ROS, can use it.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

__all__ = [
    "NumberArgumentParser",
    "checked",
    "existing_file",
    "with_ros_namespace",
    "finite_float",
    "new_path",
    "format_message",
    "int_at_least",
    "non_negative_float",
    "positive_float",
    "print_error",
    "print_warning",
]


#: A negative number in any notation Python's ``float`` reads: -2, -1.5, -.5, -1e3, -1.5e-3,
#: -2., and -inf / -nan (so that those reach the argument type and its "must be finite").
NEGATIVE_NUMBER = re.compile(
    r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class NumberArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that takes every negative number for a value, never an option.

    argparse (Python 3.11) takes ``-2`` and ``-.5`` for values but ``-1e3`` or ``-1.5e-3`` for
    an unknown option (``expected 2 arguments``). This parser widens that rule to
    :data:`NEGATIVE_NUMBER`; its subparsers (``add_subparsers``) are of this class too. Real
    options still work, as long as none of the parser's own options looks like a number.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # argparse keeps its rule in this attribute (used by _parse_optional); no public hook
        self._negative_number_matcher = NEGATIVE_NUMBER


def _unit_suffix(unit: str | None) -> str:
    return f" [{unit}]" if unit else ""


def finite_float(text: str) -> float:
    """A finite float; ``argparse.ArgumentTypeError`` ("not a number", "must be finite")."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _float_at_least(bound: str, accept: Callable[[float], bool],
                    unit: str | None) -> Callable[[str], float]:
    """An argument type for a finite float with ``accept(value)``; ``bound`` is "> 0" or ">= 0"."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be a number {bound}{_unit_suffix(unit)}, got {text!r}") from None
        if not math.isfinite(value) or not accept(value):
            raise argparse.ArgumentTypeError(
                f"must be a finite number {bound}{_unit_suffix(unit)}, got {text!r}")
        return value

    return parse


def positive_float(unit: str | None = None) -> Callable[[str], float]:
    """An argument type for a finite float > 0; ``unit`` (e.g. ``"s"``) is named in the error.

    The returned function raises ``argparse.ArgumentTypeError`` naming the rule and the text.
    """
    return _float_at_least("> 0", lambda v: v > 0.0, unit)


def non_negative_float(unit: str | None = None) -> Callable[[str], float]:
    """An argument type for a finite float >= 0; ``unit`` is named in the error."""
    return _float_at_least(">= 0", lambda v: v >= 0.0, unit)


def int_at_least(minimum: int) -> Callable[[str], int]:
    """An argument type for an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
        return value

    return parse


def checked(check: Callable[[str], object]) -> Callable[[str], object]:
    """An argparse type from a checking function (a name rule, say): its value, or its
    ``ValueError`` message as the argument's error (``argument --namespace: namespace
    '1a' is not a ROS namespace: ...``)."""

    def parse(text: str) -> object:
        try:
            return check(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = getattr(check, "__name__", "value")
    return parse


def with_ros_namespace(argv: list[str], namespace: str | None) -> list[str]:
    """``argv`` with ``--ros-args -r __ns:=NAMESPACE`` appended (a command's plain
    ``--namespace`` option, as ``ros2 run ... --ros-args -r __ns:=`` would give it);
    ``argv`` itself for None.

    Raises:
        ValueError: ``argv`` already remaps ``__ns`` (two namespaces: name one).
    """
    if namespace is None:
        return list(argv)
    given = [a for a in argv if a.startswith("__ns:=")]
    if given:
        raise ValueError(f"--namespace {namespace} and --ros-args -r {given[0]} name two "
                         "namespaces; give one")
    return [*argv, "--ros-args", "-r", f"__ns:={namespace}"]


def existing_file(text: str) -> Path:
    """The path of an existing regular file; ``argparse.ArgumentTypeError`` otherwise."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text!r}")
    return path


def new_path(text: str) -> Path:
    """A path where nothing is yet (a run's output folder); ``argparse.ArgumentTypeError``
    when something is there already (a recording is never written over)."""
    path = Path(text)
    if path.exists():
        raise argparse.ArgumentTypeError(f"{text!r} exists already")
    return path


def format_message(prog: str, level: str, text: object) -> str:
    """``PROG: LEVEL: TEXT`` on one line (runs of whitespace, newlines included, folded)."""
    return f"{prog}: {level}: {' '.join(str(text).split())}"


def print_error(prog: str, text: object, stream: TextIO | None = None) -> None:
    """Print ``PROG: error: TEXT`` (one line) on ``stream`` (default stderr)."""
    print(format_message(prog, "error", text), file=sys.stderr if stream is None else stream)


def print_warning(prog: str, text: object, stream: TextIO | None = None) -> None:
    """Print ``PROG: warning: TEXT`` (one line) on ``stream`` (default stderr)."""
    print(format_message(prog, "warning", text), file=sys.stderr if stream is None else stream)
