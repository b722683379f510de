"""snake_node_kit.cli: the argument types and the error format every command shares."""

from __future__ import annotations

import argparse
import io
import subprocess
import sys

import pytest

from snake_node_kit import cli


@pytest.mark.parametrize(
    "parse, text, value",
    [
        (cli.finite_float, "-2.5", -2.5),
        (cli.positive_float("s"), "0.25", 0.25),
        (cli.non_negative_float(), "0", 0.0),
        (cli.int_at_least(3), "3", 3),
    ],
)
def test_types_accept_good_values(parse, text, value):
    assert parse(text) == value


@pytest.mark.parametrize(
    "parse, text, match",
    [
        (cli.finite_float, "x", r"not a number: 'x'"),
        (cli.finite_float, "inf", r"must be finite, got 'inf'"),
        (cli.positive_float("s"), "abc", r"must be a number > 0 \[s\], got 'abc'"),
        (cli.positive_float("s"), "0", r"must be a finite number > 0 \[s\], got '0'"),
        (cli.positive_float(), "nan", r"must be a finite number > 0, got 'nan'"),
        (cli.non_negative_float("s"), "-1", r"must be a finite number >= 0 \[s\], got '-1'"),
        (cli.int_at_least(3), "2", r"must be an integer >= 3, got '2'"),
        (cli.int_at_least(3), "ten", r"must be an integer >= 3, got 'ten'"),
        (cli.existing_file, "/no/such/file.yaml", r"no such file: '/no/such/file.yaml'"),
    ],
)
def test_types_reject_bad_values_naming_rule_and_value(parse, text, match):
    with pytest.raises(argparse.ArgumentTypeError, match=match):
        parse(text)


def test_existing_file_accepts_a_file(tmp_path):
    f = tmp_path / "a.yaml"
    f.write_text("x: 1\n")
    assert cli.existing_file(str(f)) == f
    with pytest.raises(argparse.ArgumentTypeError, match="no such file"):
        cli.existing_file(str(tmp_path))  # a folder is not a file


def test_new_path_refuses_what_exists(tmp_path):
    fresh = tmp_path / "bag"
    assert cli.new_path(str(fresh)) == fresh
    fresh.mkdir()
    with pytest.raises(argparse.ArgumentTypeError, match="exists already"):
        cli.new_path(str(fresh))
    (tmp_path / "f").write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match="exists already"):
        cli.new_path(str(tmp_path / "f"))


def test_argparse_reports_the_flag_and_exits_2(capsys):
    ap = argparse.ArgumentParser(prog="snake-x")
    ap.add_argument("--duration", type=cli.positive_float("s"))
    with pytest.raises(SystemExit) as exc:
        ap.parse_args(["--duration", "-1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "snake-x: error: argument --duration: must be a finite number > 0 [s], got '-1'" in err


@pytest.mark.parametrize("text", ["-2", "-2.", "-.5", "-1e3", "-1.5e-3", "-2E+2", "-inf", "-nan"])
def test_number_parser_takes_every_negative_number_for_a_value(text):
    ap = cli.NumberArgumentParser(prog="snake-x")
    ap.add_argument("--at", nargs=2, type=float)
    ap.add_argument("--flag", action="store_true")
    sub = ap.add_subparsers(dest="kind")
    sub.add_parser("pos").add_argument("xs", nargs="+", type=float)
    args = ap.parse_args(["--at", "0", text, "--flag"])
    assert args.at[1] == float(text) or (args.at[1] != args.at[1] and text == "-nan")
    assert args.flag
    assert ap.parse_args(["pos", text, "1"]).xs[1] == 1.0  # the subparser too


@pytest.mark.parametrize("text", ["-x", "-e3", "--1", "-1e", "-1x"])
def test_number_parser_leaves_what_is_no_number_an_option(capsys, text):
    ap = cli.NumberArgumentParser(prog="snake-x")
    ap.add_argument("--at", nargs=2, type=float)
    with pytest.raises(SystemExit):
        ap.parse_args(["--at", "0", text])
    assert "argument --at: expected 2 arguments" in capsys.readouterr().err


def test_error_and_warning_lines_fold_whitespace():
    out = io.StringIO()
    cli.print_error("snake-x", "bad\n  value   here", stream=out)
    cli.print_warning("snake-x", ValueError("two\nlines"), stream=out)
    assert out.getvalue() == "snake-x: error: bad value here\nsnake-x: warning: two lines\n"
    assert cli.format_message("p", "error", "a\tb") == "p: error: a b"


def test_importing_it_pulls_in_neither_rclpy_nor_numpy():
    code = ("import sys, snake_node_kit.cli; "
            "print(sorted(m for m in ('rclpy', 'numpy') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert res.stdout.strip() == "[]", res.stdout
