"""A misspelled parameter key is refused, in a node's own section, under ``/**`` and in ``-p``.

rclpy ignores an override that the node never declares, so ``modle: coulomb`` used to run on
with the default. Now each node refuses, at start, a key of its own section (matched as rcl
matches: ``controller``, ``/**/controller``, ``/ns/controller``) or of ``-p`` that it does not
declare, and a key under ``/**`` that no node of the suite declares (exit 2, one line naming
the key, the node and the closest names); ``snake-bringup`` refuses the same before starting
anything, and ``--print-config`` says which values came from the file and which are defaults
(a file cut short at a line end parses).
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from snake_node_kit.overrides import (
    Entry,
    check_file_sections,
    command_line_entries,
    effective_values,
    names_a_node,
    section_matches,
)
from snake_node_kit.params import ParameterValueError, parameter_specs

ROOT = Path(__file__).resolve().parents[1]
SNAKE_YAML = ROOT / "config" / "snake.yaml"


@pytest.mark.parametrize("section, fqn, matches", [
    ("/**", "/controller", True), ("/**", "/snake1/controller", True),
    ("controller", "/controller", True), ("controller", "/snake1/controller", False),
    ("/controller", "/controller", True), ("/**/controller", "/controller", True),
    ("/**/controller", "/a/b/controller", True), ("/snake1/controller", "/snake1/controller", True),
    ("/snake1/controller", "/snake2/controller", False), ("/*/controller", "/a/controller", True),
    ("/*/controller", "/controller", False), ("/snake1/**", "/snake1/controller", True),
    ("simulator", "/controller", False), ("/**/controller", "/controller_x", False),
])
def test_sections_match_nodes_as_rcl_matches_them(section, fqn, matches):
    assert section_matches(section, fqn) is matches


def test_shared_sections_end_in_a_wildcard():
    assert [names_a_node(s) for s in ("/**", "/snake1/*", "controller", "/**/controller")] == [
        False, False, True, True]


def _entries(tmp_path: Path, text: str, *extra: str) -> list[Entry]:
    f = tmp_path / "p.yaml"
    f.write_text(text)
    return command_line_entries(["prog", "--ros-args", "--params-file", str(f), *extra])


def test_entries_carry_their_file_line_and_section(tmp_path):
    entries = _entries(tmp_path, "/**:\n  ros__parameters:\n    robot:\n      m: 0.5\n"
                                 "/**/controller:\n  ros__parameters:\n    k_per_s: 2.0\n",
                       "-p", "use_sim_time:=true", "-p", "controller:v_mps:=0.5")
    assert [(e.name, e.value, e.section, e.where.rsplit(", ", 1)[-1]) for e in entries] == [
        ("robot.m", 0.5, "/**", "line 4"), ("k_per_s", 2.0, "/**/controller", "line 7"),
        ("use_sim_time", True, "/**", "-p use_sim_time:=true"),
        ("v_mps", 0.5, "controller", "-p controller:v_mps:=0.5")]


SUITE = {"/simulator": {"mode", "dt_s", "robot.m"}, "/controller": {"k_per_s", "robot.m"},
         "/recorder": {"output"}}


@pytest.mark.parametrize("text, error", [
    ("controller:\n  ros__parameters:\n    k_pers: 1.0\n",
     r"node '/controller' has no parameter 'k_pers' \(parameter file '.*p\.yaml', line 3, "
     r"section 'controller'\); did you mean 'k_per_s'\?"),
    ("/**:\n  ros__parameters:\n    modle: lockstep\n",
     r"no node of the suite has a parameter 'modle' \(.*line 3, section '/\*\*'\); "
     r"did you mean 'mode'\?"),
    ("/**/simulater:\n  ros__parameters:\n    dt_s: 0.001\n",
     r"section '/\*\*/simulater' \(.*line 3\) matches no node of the suite; did you mean "
     r"'/simulator'\?"),
    ("/**/controller:\n  ros__parameters:\n    mode: lockstep\n",  # the simulator's, not its
     r"node '/controller' has no parameter 'mode'.*known: k_per_s, robot\.m"),
])
def test_a_file_with_a_key_no_node_uses_is_refused(tmp_path, text, error):
    with pytest.raises(ParameterValueError, match=error):
        check_file_sections(_entries(tmp_path, text), SUITE)


def test_shared_keys_need_only_one_node_and_rclpy_own_are_fine(tmp_path):
    text = ("/**:\n  ros__parameters:\n    mode: lockstep\n    robot:\n      m: 0.5\n"
            "    use_sim_time: true\n    qos_overrides:\n      /clock:\n        subscription:\n"
            "          depth: 10\n/controller:\n  ros__parameters:\n    k_per_s: 2.0\n")
    check_file_sections(_entries(tmp_path, text), SUITE)


def test_the_shipped_file_passes_unchanged_for_every_node():
    from snake_bringup.config_check import check_config

    check_config(SNAKE_YAML, ["simulator", "manipulability", "controller", "recorder",
                              "foxglove"])


def test_effective_values_say_what_came_from_the_file_and_what_is_default(tmp_path):
    from snake_controller.node_config import ControllerNodeConfig

    entries = _entries(tmp_path, "/**:\n  ros__parameters:\n    k_per_s: 5.0\n    v_mps: 0.1\n"
                                 "controller:\n  ros__parameters:\n    k_per_s: 2.0\n",
                       "-p", "v_mps:=0.2")
    rows = {n: (v, w) for n, v, w in effective_values(
        entries, "/controller", parameter_specs(ControllerNodeConfig))}
    # the node's own section comes after /** here, so it wins; the -p joins /** (first) but
    # sets what the node section does not
    assert rows["k_per_s"] == (2.0, f"parameter file {str(tmp_path / 'p.yaml')!r}, line 7")
    assert rows["v_mps"] == (0.2, "-p v_mps:=0.2")
    assert rows["lookahead_m"] == (2.0, "default")


# ------------------------------------------------------------------------- the executables


def _write(tmp_path: Path, name: str, text: str) -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def _replace(old: str, new: str) -> str:
    text = SNAKE_YAML.read_text()
    assert text.count(old) == 1, old
    return text.replace(old, new)


@pytest.fixture
def suite(tmp_path):
    from rosproc import Suite, require_executables

    require_executables(("snake_controller", "controller"), ("snake_bringup", "snake-bringup"))
    s = Suite("test_param_keys", tmp_path / "logs")
    yield s
    assert s.close() == []


def _error_line(out: str, prog: str) -> str:
    lines = [ln for ln in out.splitlines() if ln.startswith(f"{prog}: error:")]
    assert len(lines) == 1, out
    return lines[0]


@pytest.mark.parametrize("case", ["own section", "/** section", "-p", "-p node:"])
def test_a_node_refuses_a_misspelled_key_with_one_line(suite, tmp_path, case):
    args = ["--ros-args"]
    if case == "own section":  # written for any namespace, as a launch file may write it
        text = _replace("/**/controller:\n  ros__parameters:\n",
                        "/**/controller:\n  ros__parameters:\n    lookahed_m: 1.0\n")
        args += ["--params-file", str(_write(tmp_path, "c.yaml", text))]
        want = r"node '/controller' has no parameter 'lookahed_m' \(parameter file .*c\.yaml'"
    elif case == "/** section":
        text = _replace("/**:\n  ros__parameters:\n", "/**:\n  ros__parameters:\n    modle: x\n")
        args += ["--params-file", str(_write(tmp_path, "s.yaml", text))]
        want = r"no node of the suite has a parameter 'modle' .*section '/\*\*'.*'mode'"
    elif case == "-p":
        args += ["--params-file", str(SNAKE_YAML), "-p", "k_pers:=2.0"]
        want = r"no node of the suite has a parameter 'k_pers' \(-p k_pers:=2\.0.*'k_per_s'"
    else:
        args += ["-p", "controller:lookahed_m:=1.0"]
        want = r"node '/controller' has no parameter 'lookahed_m' \(-p controller:"
    rc, out = suite.run("snake_controller", "controller", *args, timeout_s=60.0)
    assert rc == 2, out
    assert re.search(want, _error_line(out, "controller")), out
    assert "Traceback" not in out


def test_a_node_takes_the_shipped_file_and_logs_its_defaults_at_debug_level(suite, tmp_path):
    # cut short at a line end inside the controller's section: rcl reads what is there
    text = SNAKE_YAML.read_text()
    cut = text[:text.index("    lookahead_m:")]
    short = _write(tmp_path, "short.yaml", cut)
    ctl = suite.start("snake_controller", "controller", "--ros-args", "--params-file", str(short),
                      "--log-level", "controller:=debug")
    m = ctl.wait_for_output(r"parameters at their defaults \((\d+) of (\d+)\): ([^\n]*)", 30.0)
    defaulted = m.group(3).split(", ")
    assert "lookahead_m" in defaulted and "tau_max_Nm" in defaulted and "executor" in defaulted
    assert "k_per_s" not in defaulted and "robot.m" not in defaulted
    ctl.wait_for_output(r"controller: proposed", 30.0)
    assert ctl.stop() == 0


BRINGUP_TYPOS = {
    "modle": ("    mode: lockstep", "    modle: coulomb",
              r"node '/simulator' has no parameter 'modle' \(parameter file '.*', line 42, "
              r"section '/\*\*/simulator'\); did you mean 'mode'\?"),
    "control_perod_s": ("    control_period_s: 0.01", "    control_perod_s: 0.01",
                        r"'control_perod_s' .*line 25.*did you mean 'control_period_s'"),
}


@pytest.mark.parametrize("key", sorted(BRINGUP_TYPOS))
def test_bringup_refuses_a_misspelled_key_before_starting_anything(suite, tmp_path, key):
    old, new, want = BRINGUP_TYPOS[key]
    f = _write(tmp_path, "typo.yaml", _replace(old, new))
    rc, out = suite.run("snake_bringup", "snake-bringup", "--config", str(f), "--no-record",
                        "--log-dir", str(tmp_path / "logs-run"), "--duration", "1",
                        timeout_s=60.0)
    assert rc == 2, out
    assert re.search(want, _error_line(out, "snake-bringup")), out
    assert not (tmp_path / "logs-run").exists()  # nothing was started


def test_bringup_print_config_shows_the_file_lines_and_the_defaults(tmp_path):
    from snake_bringup.bringup import main

    text = SNAKE_YAML.read_text()
    cut = text[:text.index("    lookahead_m:")]  # a file cut short at a line end
    short = _write(tmp_path, "short.yaml", cut)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["--config", str(short), "--no-record", "--print-config"]) == 0
    out = buf.getvalue()
    blocks = dict(re.findall(r"^(/\w+): [^\n]*\n((?:  [^\n]*\n)*)", out, re.M))
    assert set(blocks) == {"/simulator", "/manipulability", "/controller"}
    rows = {m.group(1): (m.group(2), m.group(3)) for m in
            re.finditer(r"^  (\S+): (.*?)\s+# (.*)$", blocks["/controller"], re.M)}
    k_line = next(i for i, t in enumerate(cut.splitlines(), 1) if t.startswith("    k_per_s:"))
    assert rows["k_per_s"] == ("1.0", f"parameter file {str(short)!r}, line {k_line}")
    assert rows["lookahead_m"] == ("2.0", "default")
    assert rows["tau_max_Nm"] == ("0.0", "default")
    assert rows["use_sim_time"] == ("true", "-p use_sim_time:=true")
    sim = {m.group(1): m.group(3) for m in
           re.finditer(r"^  (\S+): (.*?)\s+# (.*)$", blocks["/simulator"], re.M)}
    assert sim["start_joint_states_subscribers"] == \
        "-p simulator:start_joint_states_subscribers:=2"
    assert re.search(r"^/controller: \d+ of \d+ parameters given, \d+ at their defaults$", out,
                     re.M)


SECTIONS = {  # one parameter file each: a section key and k_per_s in it
    "plain": "controller:\n  ros__parameters:\n    k_per_s: {v}\n",
    "wild": "/**:\n  ros__parameters:\n    k_per_s: {v}\n",
    "any_ns": "/**/controller:\n  ros__parameters:\n    k_per_s: {v}\n",
    "full": "/controller:\n  ros__parameters:\n    k_per_s: {v}\n",
    "both": "/**:\n  ros__parameters:\n    k_per_s: {v}\n"
            "/**/controller:\n  ros__parameters:\n    k_per_s: {w}\n",
}


@pytest.mark.parametrize("files, extra", [
    (("plain", "wild"), ()), (("wild", "plain"), ()), (("both", "wild"), ()),
    (("any_ns", "full"), ()), (("full", "any_ns"), ()), (("any_ns", "any_ns"), ()),
    (("both",), ("-p", "k_per_s:=9.0")), (("both",), ("-p", "controller:k_per_s:=9.0")),
    (("plain",), ("-p", "k_per_s:=9.0")), (("wild",), ("-p", "controller:k_per_s:=9.0")),
])
def test_effective_values_agree_with_rclpy_on_which_value_wins(tmp_path, files, extra):
    """The value --print-config names is the one rclpy hands the node, whatever the order of
    the files and of -p (rcl: sections in the order their keys first appear)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from snake_controller.node_config import ControllerNodeConfig

    argv = ["prog", "--ros-args"]
    for i, kind in enumerate(files):
        f = tmp_path / f"{i}-{kind}.yaml"
        f.write_text(SECTIONS[kind].format(v=float(i + 1), w=float(10 * (i + 1))))
        argv += ["--params-file", str(f)]
    argv += list(extra)
    ctx = Context()
    rclpy.init(args=argv, context=ctx, domain_id=0)
    try:
        node = Node("controller", context=ctx, start_parameter_services=False)
        try:
            got = node.declare_parameter("k_per_s", 0.0).value
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    rows = {n: v for n, v, _ in effective_values(
        command_line_entries(argv), "/controller", parameter_specs(ControllerNodeConfig))}
    assert rows["k_per_s"] == got
