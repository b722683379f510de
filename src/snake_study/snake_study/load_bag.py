"""A recorded run as a :class:`snake_study.record.RunRecord`: :func:`load_run`.

Reads a rosbag2 MCAP bag recorded from the ROS suite (``snake-record`` / ``snake-bringup``)
with :func:`snake_bag.read_bag` (a killed recording is read up to the last flush),
decodes the messages' CDR bytes with :mod:`snake_msgs_py.cdr_decode` (no rclpy, no message
classes: the report runs where ROS is not installed) and builds the same arrays as
``snake-experiment`` (one row per control instant), as a RunRecord. A topic whose type is
not the suite's is not read (a problem line; for a state topic an error).

Rows (the experiment's convention, :mod:`snake_study.run`):

* the state at t_k: ``joint_states`` (phi), ``head_pose`` (x, y, theta_1) and ``head_twist``
  (r_dot) with header stamp t_k (the first message of each stamp: the simulator re-publishes
  its initial state while it waits);
* tau_k: the ``joint_commands`` message stamped t_k (the command computed from that state),
  ``tau_source = "joint_commands"``. Rows are the states that have a command. Without
  commands in the bag, tau_k is the ``effort`` of the next state (the torque the simulator
  held over [t_k, t_{k+1})), ``tau_source = "joint_states.effort (next state)"``;
* f_k = f(theta_k, r_dot_k, tau_k), eq. (16), from the robot parameters (the simulator's
  ``side_forces`` pairs the state with the PREVIOUS torque). The recorded ``side_forces``
  serve as a check of the parameters: ``bag.side_force_check_max_abs_N`` is the largest
  difference between them and f(theta_k, r_dot_k, effort_k) (a ``side_forces`` message has
  no header: it belongs to the ``joint_states`` published just before it, by DDS source
  time);
* sigma2_k (proposed, eqs. 18-20) and sigma2_ordinary_k: entries 1 and 3 of the
  ``manipulability_detail`` message of that state (no header: it belongs to the stamped
  ``alpha_m`` that the node publishes just after it), else computed with
  :func:`snake_model.manipulability`; ``bag.sigma2_source`` says which.

Robot parameters: ``--config`` (a ROS parameter file such as config/snake.yaml, or a file
with a ``robot:`` section), else the ``robot.*`` values the recorder stored in the bag's
``custom_data``, else the defaults with the bag's number of links. Goals: every valid
``goal_path`` of the bag takes effect at the first state the recorder logged at or after it
(``RunRecord.goals``), and the cross-track error of a row is taken from the goal in force at
its time; ``path`` is the last goal (default the x axis). Gaps in the state and command
topics (``snake_bag.bag_info``) refuse the bag unless ``allow_gaps``, and so do files cut
short (a killed recording: ``bag_info``'s ``damaged``) unless ``allow_damaged``; the controller
kind is the ``kind`` value of the controller's ``/diagnostics`` (a bag recorded before that
value existed: the text before ':' of its status message); ``wall_s`` from the publish (DDS
source) times of the first and last state (of a re-published state, its last publication);
``slip_steps`` from the simulator's last ``/diagnostics`` counters (published once per wall
second, so it may miss the last steps). Keys the bag cannot give (``joint_work_J``,
``dissipated_J``) are null.

:func:`load_run` reads, then assembles; the checks that refuse a bad bag run where their data
is ready. Reading (:func:`read_bag_messages`, a :class:`BagMessages`): the robot's topics and
their types, the gap policy, the decoded messages. Assembling (:func:`assemble_run`): the
state and torque arrays, the pairing of the header-less topics, the robot parameters and their
fallbacks, the goals, the diagnostics. Checking (the ``_check_*`` functions at the end): a cut
short bag, missing or mistyped state topics, gaps, no complete state, the wrong number of
links, fewer than 2 rows, and the robot parameters against the recorded side forces.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

import snake_model as sm
from snake_controller.config import ControllerConfig
from snake_msgs_py import cdr_decode as cd
from snake_msgs_py.fields import MessageError
from snake_msgs_py.names import (
    ROOT_NAMESPACE,
    NamespaceError,
    check_namespace,
    robot_namespaces,
    robot_topic,
    same_type,
)
from snake_msgs_py.names import TOPIC_TYPES as SUITE_TOPIC_TYPES
from snake_msgs_py.names import joint_names as suite_joint_names

from .errors import BagCutShortError, ReportError
from .record import RunRecord, goal_in_force

__all__ = ["CONVENTIONS", "STATE_TOPICS", "TOPIC_BASES", "TOPIC_TYPES", "BagMessages",
           "assemble_run", "cut_short_text", "gaps_text", "load_run", "read_bag_messages",
           "topic_gaps"]

STATE_TOPICS = ("joint_states", "head_pose", "head_twist")
TOPIC_BASES = STATE_TOPICS + ("joint_commands", "side_forces", "wheel_slip",
                              "manipulability_detail", "alpha_m", "goal_path", "diagnostics")
#: The message type of each topic the report reads.
TOPIC_TYPES = {base: type_name for base in TOPIC_BASES
               for topic, type_name in SUITE_TOPIC_TYPES.items() if topic.lstrip("/") == base}
#: The reader of each topic's CDR bytes.
_DECODERS: dict[str, Callable[[bytes], Any]] = {
    "joint_states": partial(cd.decode_joint_state, names=False),
    "head_pose": cd.decode_pose,
    "head_twist": cd.decode_twist,
    "joint_commands": partial(cd.decode_joint_state, what="joint_commands"),
    "side_forces": partial(cd.decode_float64_array, what="side_forces"),
    "wheel_slip": partial(cd.decode_float64_array, what="wheel_slip"),
    "manipulability_detail": partial(cd.decode_float64_array, what="manipulability_detail"),
    "alpha_m": partial(cd.decode_vector, what="alpha_m"),
    "goal_path": partial(cd.decode_path, what="goal_path"),
    "diagnostics": partial(cd.decode_diagnostics, what="diagnostics"),
}
#: The ``conventions`` entry of a report's summary.json.
CONVENTIONS = {
    "rows": "the recorded states that have a torque (see bag.tau_source), by stamp",
    "tau": "torque computed from the state of the row (held over [t_k, t_k+1))",
    "f": "side forces eq. (16) at the state of the row under the tau of the row",
    "sigma2": "proposed measure (eqs. 18-20) at the state of the row",
    "cross_track": "from the goal in force at the row (each goal_path from the first state "
                   "logged at or after it)",
    "second_half": "rows with t >= t_0 + (t_N - t_0) / 2",
    "max_abs_side_force_physics_N": "max over the rows' f and the recorded "
                                    "side_forces (no per-physics-step forces in a bag)",
    "slip_steps": "simulator /diagnostics counter at its last message (or null)",
    "wall_s": "publish (DDS source) time from the first to the last row's state",
}


def load_run(bag: str | Path, *, config: str | Path | None = None,
             namespace: str | None = None, allow_gaps: bool = False,
             allow_damaged: bool = False) -> RunRecord:
    """The arrays of the run recorded in ``bag`` (module docstring).

    ``allow_gaps``: build the record even when the state or command topics have gaps (their
    stamps skip periods, :func:`snake_bag.bag_info`); the gaps are then named in
    ``problems`` and in ``provenance["gaps"]``. Without it such a bag raises ReportError:
    a summary over the rows that are left would look like a complete run.

    ``allow_damaged``: build the record from what is readable of a bag whose files were cut
    short (``bag_info(...)["damaged"]``: a killed recording, with no summary and often a
    truncated last chunk; the problems are then in ``problems``). Without it such a bag
    raises BagCutShortError (``snake-bag recover`` repairs it; a recovered bag is read).

    Raises:
        snake_bag.BagError: not a readable ROS 2 bag.
        BagCutShortError: the bag's files were cut short (unless ``allow_damaged``).
        ReportError: no complete state, a malformed state or command, unusable parameters,
            gaps in the state or command topics (unless ``allow_gaps``).
    """
    read = read_bag_messages(bag, namespace=namespace, allow_gaps=allow_gaps,
                             allow_damaged=allow_damaged)
    return assemble_run(read, config=config)


# ------------------------------------------------------------------------------ reading


@dataclass(frozen=True)
class BagMessages:
    """What :func:`read_bag_messages` read from a bag, for :func:`assemble_run`.

    Attributes:
        path: the bag.
        info: its :func:`snake_bag.bag_info`.
        names: the bag topic read for each base name of :data:`TOPIC_BASES` (None: not in
            the bag, or of another type).
        gaps: the gaps of the state and command topics (:func:`topic_gaps`).
        missing: messages missing in those topics, by topic.
        problems: the problem lines so far (the bag's own, topics not read, gaps, messages
            that do not deserialize, the reader's warnings).
        by_base: the decoded messages of each base name, as (message, publish time [ns]).
        goal_logs: the log time of each decoded ``goal_path`` [ns].
        state_logs: (log time, stamp) of each decoded ``joint_states`` [ns].
    """

    path: Path
    info: dict[str, Any]
    names: dict[str, str | None]
    gaps: list[dict[str, Any]]
    missing: dict[str, int]
    problems: list[str]
    by_base: dict[str, list[tuple[Any, int]]]
    goal_logs: list[int]
    state_logs: list[tuple[int, int]]


def read_bag_messages(bag: str | Path, *, namespace: str | None = None,
                      allow_gaps: bool = False, allow_damaged: bool = False) -> BagMessages:
    """The robot's topics of ``bag``, decoded (arguments and errors: :func:`load_run`, but for
    the checks of the arrays, which :func:`assemble_run` makes)."""
    from snake_bag import bag_info

    bag = Path(bag)
    info = bag_info(bag)
    _check_cut_short(bag, info, allow_damaged)
    problems = list(info["problems"])
    types = {t["name"]: t["type"] for t in info["topics"]}
    names = _topic_names(list(types), namespace)
    _check_state_topics(bag, names, types)
    names, wanted = _readable_topics(names, types, problems)
    gaps, missing = _gap_policy(bag, info, names, allow_gaps, problems)
    by_base, goal_logs, state_logs = _decode_messages(bag, wanted, problems)
    return BagMessages(path=bag, info=info, names=names, gaps=gaps, missing=missing,
                       problems=problems, by_base=by_base, goal_logs=goal_logs,
                       state_logs=state_logs)


def _topic_names(available: Sequence[str], namespace: str | None) -> dict[str, str | None]:
    """Bag topic of each base name (``joint_states`` -> ``/ns/joint_states``) or None.

    The robot is the one of ``namespace``, or, without it, the only robot of the bag (the
    namespace of its ``joint_states``). ``diagnostics`` is the robot's own
    (``/ns/diagnostics``, remapped into its namespace) or else the shared ``/diagnostics``.

    Raises:
        ReportError: ``namespace`` is not a namespace or holds no robot, or the bag holds
            several robots and ``namespace`` is None (the message lists them).
    """
    robots = robot_namespaces(available)
    if namespace is not None:
        try:
            ns = check_namespace(namespace)
        except NamespaceError as exc:
            raise ReportError(f"--namespace: {exc}") from None
        if robots and ns not in robots:
            raise ReportError(f"the bag holds no robot in namespace {ns!r}; it holds "
                              f"{', '.join(robots)} (namespaces of joint_states)")
    elif len(robots) > 1:
        raise ReportError(f"the bag holds {len(robots)} robots, in namespaces "
                          f"{', '.join(robots)}; choose one with --namespace")
    else:
        ns = robots[0] if robots else ROOT_NAMESPACE
    out: dict[str, str | None] = {}
    for base in TOPIC_BASES:
        want = robot_topic(ns, base)
        if base == "diagnostics" and want not in available:
            want = "/diagnostics"
        out[base] = want if want in available else None
    return out


def _readable_topics(names: dict[str, str | None], types: dict[str, str],
                     problems: list[str]) -> tuple[dict[str, str | None], dict[str, str]]:
    """(``names`` without the topics of another type than the suite's, {topic: base name} of
    the topics to read); each topic left out is a problem line."""
    names = dict(names)
    wanted = {v: k for k, v in names.items() if v is not None}
    for topic, base in list(wanted.items()):
        want = TOPIC_TYPES[base]
        if same_type(types[topic], want):
            continue
        problems.append(f"{topic} is a {types[topic]}, expected {want}; not read")
        del wanted[topic]
        names[base] = None
    return names, wanted


def _gap_policy(bag: Path, info: dict[str, Any], names: dict[str, str | None],
                allow_gaps: bool, problems: list[str]) -> tuple[list[dict[str, Any]],
                                                                 dict[str, int]]:
    """(gaps, missing messages by topic) of the state and command topics: refused unless
    ``allow_gaps``, else each topic's loss is a problem line, and so is each reason the
    recording was cut short."""
    checked = [names[b] for b in (*STATE_TOPICS, "joint_commands") if names[b]]
    gaps = topic_gaps(info, checked)
    missing = {t["name"]: t["missing_count"] for t in info["topics"]
               if t["name"] in checked and t["missing_count"]}
    _check_gaps(bag, gaps, allow_gaps)
    for name, count in missing.items():
        own = [g for g in gaps if g["topic"] == name]
        problems.append(f"{name}: {count} messages missing in {len(own)} gaps "
                        f"({gaps_text(own)})")
    for reason in info.get("cut_short_reasons") or []:
        problems.append(f"the recording was cut short: {reason}")
    return gaps, missing


def topic_gaps(info: dict[str, Any], topics: Sequence[str]) -> list[dict[str, Any]]:
    """The gaps of ``topics`` in a :func:`snake_bag.bag_info` dict, in sim time.

    One dict per gap: ``topic``, ``after_s`` (the last stamp before it), ``next_s`` (the
    first after it), ``length_s`` (the time without messages, ``next - after - period``) and
    ``missing`` (messages), ordered by topic, then time.
    """
    by_name = {t["name"]: t for t in info["topics"]}
    out = []
    for name in topics:
        entry = by_name.get(name) or {}
        period = entry.get("period_ns") or 0
        for g in entry.get("gaps") or []:
            out.append({"topic": name, "after_s": g["start_ns"] * 1e-9,
                        "next_s": g["end_ns"] * 1e-9,
                        "length_s": (g["end_ns"] - g["start_ns"] - period) * 1e-9,
                        "missing": int(g["missing"])})
    return out


def _decode_messages(bag: Path, wanted: dict[str, str], problems: list[str]
                     ) -> tuple[dict[str, list[tuple[Any, int]]], list[int],
                                list[tuple[int, int]]]:
    """(decoded messages by base name, goal_path log times, joint_states (log time, stamp))
    of the ``wanted`` topics; a message that does not deserialize and each warning of the
    reader are problem lines."""
    from snake_bag import BagWarning, read_bag

    decoders = {topic: _DECODERS[base] for topic, base in wanted.items()}
    by_base: dict[str, list[tuple[Any, int]]] = {b: [] for b in TOPIC_BASES}
    goal_logs: list[int] = []  # log time of each goal_path message [ns]
    state_logs: list[tuple[int, int]] = []  # (log time, stamp) of each joint_states [ns]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BagWarning)
        for m in read_bag(bag, topics=set(wanted)):
            try:
                msg = decoders[m.topic](m.data)
            except MessageError as exc:
                problems.append(f"{m.topic}: a message does not deserialize ({exc}); skipped")
                continue
            base = wanted[m.topic]
            by_base[base].append((msg, m.publish_time_ns))
            if base == "goal_path":
                goal_logs.append(m.log_time_ns)
            elif base == "joint_states":
                state_logs.append((m.log_time_ns, msg.stamp_ns))
    problems += [str(w.message) for w in caught if str(w.message) not in problems]
    return by_base, goal_logs, state_logs


# ------------------------------------------------------------------------------ assembling


def assemble_run(read: BagMessages, *, config: str | Path | None = None) -> RunRecord:
    """The RunRecord of the messages ``read`` (module docstring; ``config``: :func:`load_run`).

    Raises:
        ReportError: no complete state, a malformed state, unusable parameters, fewer than 2
            states with a torque.
    """
    bag, by_base, problems = read.path, read.by_base, list(read.problems)
    parts, last_pub = _state_parts(by_base)
    stamps = sorted(s for s, p in parts.items() if len(p) == 3)
    _check_complete_states(bag, stamps)
    n = len(parts[stamps[0]]["joint_states"][0].position) + 1
    params, params_source = _robot_params(config, read.info["custom_data"], n)
    _check_links(bag, n, params, params_source)
    states = _state_arrays(bag, parts, stamps, last_pub, n)
    rows, tau, tau_source = _torques(by_base["joint_commands"], states, stamps, n, problems)
    _check_rows(bag, rows)

    t = np.array(rows, dtype=np.float64) * 1e-9
    theta = np.array([states[s][0] for s in rows])
    r = np.array([states[s][1] for s in rows])
    r_dot = np.array([states[s][2] for s in rows])
    f = np.array([sm.side_forces(params, th, rd, ta)
                  for th, rd, ta in zip(theta, r_dot, tau, strict=True)])

    # side_forces and wheel_slip (coulomb mode) have no header: the simulator publishes them
    # right after the joint_states of the same state, so each belongs to the last
    # joint_states published (DDS source time, same process) before it.
    js_pub = [(pub, m.stamp_ns) for m, pub in by_base["joint_states"]]
    recorded_f = [(cd.values_from_decoded(m), pub) for m, pub in by_base["side_forces"]]
    recorded_max = max((float(np.abs(x).max()) for x, _ in recorded_f if x.size), default=None)
    slip_by_stamp = _wheel_slip(js_pub, by_base["wheel_slip"], n, problems)
    check = _check_side_forces(read, js_pub, recorded_f, recorded_max, slip_by_stamp, states,
                               params, params_source, problems)
    s2, s2o, sigma2_source = _sigma2(by_base, rows, theta, r_dot, params)
    goals, path, path_source = _goals(by_base["goal_path"], read.goal_logs, read.state_logs,
                                      stamps, problems)
    kind, slip = _diagnostics(by_base["diagnostics"])
    if goals:
        which = goal_in_force(t, [g[0] for g in goals])
        cte = np.array([goals[i][1].cross_track_error(p) for i, p in zip(which, r, strict=True)])
    else:
        cte = np.array([path.cross_track_error(p) for p in r])
    pub = [states[s][4] for s in rows]
    wall = (pub[-1] - pub[0]) * 1e-9 if pub[-1] > pub[0] else None

    peak = float(np.abs(f).max())
    if recorded_max is not None:
        peak = max(peak, recorded_max)
    ke = (float(sm.kinetic_energy(params, theta[0], r_dot[0])),
          float(sm.kinetic_energy(params, theta[-1], r_dot[-1])))
    sliding_t, v_lat_arr, sliding_arr = _sliding_arrays(slip_by_stamp, rows)
    provenance = _provenance(read, len(stamps), len(rows), goals, {
        "tau_source": tau_source,
        "f_source": "model: eq. (16) at the state of the row under the tau of the row",
        "sigma2_source": sigma2_source,
        "path_source": path_source,
        "params_source": params_source,
        "side_force_check_max_abs_N": check,
    })
    return RunRecord(
        kind=kind, params=params, path=path, duration_s=float(t[-1] - t[0]), t=t, theta=theta,
        r=r, r_dot=r_dot, tau=tau, f=f, sigma2=np.array(s2), sigma2_ordinary=np.array(s2o),
        cross_track_m=cte, max_abs_side_force_physics_N=peak, kinetic_energy_J=ke,
        wall_s=wall, parameters={"robot": params.as_dict(), "source": params_source},
        conventions=dict(CONVENTIONS), slip_steps_counter=slip, source=bag,
        sliding=sliding_arr, lateral_velocity_mps=v_lat_arr, sliding_t=sliding_t,
        provenance=provenance, problems=tuple(problems), goals=tuple(goals),
    )


def _state_parts(by_base: dict[str, list[tuple[Any, int]]]
                 ) -> tuple[dict[int, dict[str, tuple[Any, int]]], dict[int, int]]:
    """({stamp: {state topic: (first message of that stamp, publish time)}}, {stamp: last
    publish time of its joint_states}): a re-published state is used at its last
    publication."""
    parts: dict[int, dict[str, tuple[Any, int]]] = {}
    last_pub: dict[int, int] = {}
    for base in STATE_TOPICS:
        for msg, pub_ns in by_base[base]:
            stamp = msg.stamp_ns
            parts.setdefault(stamp, {}).setdefault(base, (msg, pub_ns))
            if base == "joint_states":
                last_pub[stamp] = pub_ns
    return parts, last_pub


def _robot_params(config: str | Path | None, custom: dict[str, Any],
                  n: int) -> tuple[sm.SnakeParams, str]:
    """(robot parameters, where they came from): ``--config``, else the bag's custom_data,
    else the defaults with the bag's ``n`` links."""
    if config is not None:
        return _params_from_file(Path(config)), f"--config {config}"
    params = _params_from_custom_data(custom)
    if params is None:
        return sm.SnakeParams(n_links=n), "defaults (n_links from the bag)"
    return params, "bag custom_data"


def _params_from_file(path: Path) -> sm.SnakeParams:
    """SnakeParams from a ROS parameter file (``/**``/any node ``robot``) or a robot.yaml."""
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ReportError(f"--config {str(path)!r}: cannot read it ({exc})") from None
    if isinstance(data, dict) and "robot" in data:
        return sm.load_params(path)
    if isinstance(data, dict):
        for section in ["/**", *data]:
            robot = ((data.get(section) or {}).get("ros__parameters") or {}).get("robot")
            if isinstance(robot, dict):
                try:
                    return sm.SnakeParams(**robot)
                except (TypeError, sm.ParameterError) as exc:
                    raise ReportError(f"--config {str(path)!r}: robot section: {exc}") from None
    raise ReportError(f"--config {str(path)!r} has no robot parameters (robot: or "
                      "/**: ros__parameters: robot:)")


def _params_from_custom_data(custom: dict[str, Any]) -> sm.SnakeParams | None:
    values = {k.split(".", 1)[1]: v for k, v in custom.items() if str(k).startswith("robot.")}
    if not values:
        return None
    try:
        fields = {k: (int(v) if k == "n_links" else float(v)) for k, v in values.items()}
        return sm.SnakeParams(**fields)
    except (TypeError, ValueError) as exc:
        raise ReportError(f"the bag's robot parameters {values} are unusable: {exc}") from None


def _state_arrays(bag: Path, parts: dict[int, dict[str, tuple[Any, int]]], stamps: list[int],
                  last_pub: dict[int, int], n: int
                  ) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]]:
    """{stamp: (theta, r, r_dot, effort, publish time)} of the complete states.

    Raises:
        ReportError: a malformed state.
    """
    states: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]] = {}
    for s in stamps:
        js, pub_ns = parts[s]["joint_states"]
        try:
            theta, r, r_dot = cd.state_from_decoded(js, parts[s]["head_pose"][0],
                                                    parts[s]["head_twist"][0], n)
        except MessageError as exc:
            raise ReportError(f"{bag}: state at {s * 1e-9:.3f} s: {exc}") from None
        effort = js.effort
        states[s] = (theta, r, r_dot, effort, last_pub.get(s, pub_ns))
    return states


def _torques(command_msgs: list[tuple[Any, int]], states: dict[int, tuple], stamps: list[int],
             n: int, problems: list[str]) -> tuple[list[int], np.ndarray, str]:
    """(row stamps, tau, tau_source): the states that have a ``joint_commands`` of their stamp,
    or, with fewer than 2 of those, each state with the ``effort`` of the next one."""
    joint_names = suite_joint_names(n)
    commands: dict[int, np.ndarray] = {}
    for msg, _ in command_msgs:
        s = msg.stamp_ns
        if s in states and s not in commands:
            try:
                commands[s] = cd.torques_from_decoded(msg, joint_names)
            except MessageError as exc:
                problems.append(f"joint_commands at {s * 1e-9:.3f} s: {exc}; skipped")
    if len(commands) >= 2:
        rows = sorted(commands)
        return rows, np.array([commands[s] for s in rows]), "joint_commands"
    rows = [s for s, nxt in zip(stamps, stamps[1:], strict=False)
            if states[nxt][3].shape == (n - 1,)]
    tau = np.array([states[stamps[stamps.index(s) + 1]][3] for s in rows])
    return rows, tau, "joint_states.effort (next state)"


def _wheel_slip(js_pub: list[tuple[int, int]], slip_msgs: list[tuple[Any, int]], n: int,
                problems: list[str]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{stamp: (lateral velocity, sliding)} of the ``wheel_slip`` messages (coulomb mode),
    each paired with the joint_states published just before it."""
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for stamp, msg in _pair_by_publish_time(
            js_pub, [(m, pub) for m, pub in slip_msgs], after=False).items():
        try:
            v_lat, sliding = cd.wheel_slip_from_decoded(msg)
        except MessageError as exc:
            problems.append(f"wheel_slip at {stamp * 1e-9:.3f} s skipped: {exc}")
            continue
        if v_lat.shape == (n,):
            out[stamp] = (v_lat, sliding)
    return out


def _pair_by_publish_time(stamped: list[tuple[int, int]], unstamped: list[tuple[Any, int]], *,
                          after: bool) -> dict[int, Any]:
    """Stamp -> value for header-less messages published next to stamped ones.

    ``stamped``: (publish time, stamp) of the stamped topic; ``unstamped``: (value, publish
    time). ``after=False``: a value belongs to the last stamped message published at or before
    it; ``after=True``: to the first one published at or after it. The first value per stamp
    is kept. Publish times are DDS source times of one process, so their order is the order
    of the publish calls.
    """
    if not stamped or not unstamped:
        return {}
    order = sorted(stamped)
    pubs = np.array([p for p, _ in order], dtype=np.int64)
    out: dict[int, Any] = {}
    for value, pub in unstamped:
        if after:
            i = int(np.searchsorted(pubs, pub, side="left"))
        else:
            i = int(np.searchsorted(pubs, pub, side="right")) - 1
        if 0 <= i < len(order):
            out.setdefault(order[i][1], value)
    return out


def _sigma2(by_base: dict[str, list[tuple[Any, int]]], rows: list[int], theta: np.ndarray,
            r_dot: np.ndarray, params: sm.SnakeParams) -> tuple[list[float], list[float], str]:
    """(sigma2, sigma2_ordinary, sigma2_source) of the rows: entries 1 and 3 of the
    ``manipulability_detail`` of the row's state, else the model's.

    manipulability_detail has no header; the manipulability node publishes it just before
    the alpha_m (stamped) of the same state.
    """
    alpha_pub = [(pub, m.stamp_ns) for m, pub in by_base["alpha_m"]]
    details = [(cd.values_from_decoded(m), pub)
               for m, pub in by_base["manipulability_detail"]]
    detail_by_stamp = _pair_by_publish_time(alpha_pub, details, after=True)
    rcond = ControllerConfig().pinv_rcond  # the controllers' and the experiment's default
    s2, s2o, from_bag = [], [], 0
    for s, th, rd in zip(rows, theta, r_dot, strict=True):
        d = detail_by_stamp.get(s)
        if d is not None and d.size >= 4:
            s2.append(float(d[1]))
            s2o.append(float(d[3]))
            from_bag += 1
        else:
            s2.append(sm.manipulability(params, th, rd, "proposed", rcond=rcond)[1])
            s2o.append(sm.manipulability(params, th, rd, "ordinary", rcond=rcond)[1])
    if from_bag == len(rows):
        return s2, s2o, "manipulability_detail"
    if not from_bag:
        return s2, s2o, "model"
    return s2, s2o, f"manipulability_detail ({from_bag} rows), model ({len(rows) - from_bag})"


def _goals(goal_msgs: list[tuple[Any, int]], goal_logs: list[int],
           state_logs: list[tuple[int, int]], stamps: list[int], problems: list[str]
           ) -> tuple[list[tuple[float, Any]], Any, str]:
    """(goals as (from_s, path), the last path, path_source).

    Each valid goal_path takes effect at the first state the recorder logged at or after it
    (log times of one clock, so this holds for sim-time and wall-time recordings); a rejected
    goal leaves the previous one in force, as in the controller. Without a goal the path is
    the x axis.
    """
    from snake_controller.errors import PathError
    from snake_controller.paths import LinePath, path_from_points

    state_logs = sorted(state_logs)
    log_ns = np.array([lg for lg, _ in state_logs], dtype=np.int64)
    goals: list[tuple[float, Any]] = []
    for (msg, _), logged in zip(goal_msgs, goal_logs, strict=True):
        try:
            goal = path_from_points(cd.path_points_from_decoded(msg))
        except (MessageError, PathError) as exc:
            problems.append(f"goal_path logged at {logged * 1e-9:.3f} s: {exc}; ignored")
            continue
        k = int(np.searchsorted(log_ns, logged, side="left"))
        start_ns = state_logs[k][1] if k < len(state_logs) else stamps[-1] + 1
        if goals and start_ns * 1e-9 < goals[-1][0]:
            start_ns = int(round(goals[-1][0] * 1e9))  # log order is arrival order
        goals.append((start_ns * 1e-9, goal))
    if not goals:
        return goals, LinePath((0.0, 0.0), (1.0, 0.0)), "default (x axis)"
    if len(goals) > 1:
        return goals, goals[-1][1], f"goal_path ({len(goals)} goals, each from its arrival)"
    return goals, goals[-1][1], "goal_path"


def _diagnostics(diagnostics: list[tuple[Any, int]]) -> tuple[str | None, int | None]:
    """(controller kind, the simulator's slip_steps counter) from the last ``/diagnostics``
    statuses that give them (None: none does).

    The kind is the ``kind`` value of the controller's status (hardware id
    ``snake_controller``); the status text is not read. A bag recorded before the controller
    published that value has none: then, and only then, the kind is the text before ':' of the
    controller's status message (``proposed: tracking``), as the loader read it before.
    """
    kind = old_kind = slip = None
    for msg, _ in diagnostics:
        for st in msg.status:
            values = cd.diagnostic_values_from_decoded(st)
            if st.hardware_id == "snake_controller":
                if "kind" in values:
                    kind = values["kind"].strip() or None
                elif ":" in st.message:
                    old_kind = st.message.split(":", 1)[0].strip()
            if st.hardware_id == "snake_sim" and values.get("slip_steps", "").isdigit():
                slip = int(values["slip_steps"])
    return (kind if kind is not None else old_kind), slip


def _sliding_arrays(slip_by_stamp: dict[int, tuple[np.ndarray, np.ndarray]], rows: list[int]
                    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """(sliding_t, lateral velocity, sliding) of the wheel_slip states within the rows, or
    three None without any."""
    slip_stamps = sorted(s for s in slip_by_stamp if rows[0] <= s <= rows[-1])
    if not slip_stamps:
        return None, None, None
    return (np.array(slip_stamps, dtype=np.float64) * 1e-9,
            np.array([slip_by_stamp[s][0] for s in slip_stamps]),
            np.array([slip_by_stamp[s][1] for s in slip_stamps]))


def _provenance(read: BagMessages, n_states: int, n_rows: int, goals: list[tuple[float, Any]],
                sources: dict[str, Any]) -> dict[str, Any]:
    """``RunRecord.provenance`` (summary.json ``bag``): where each array came from
    (``sources``, in their order after ``rows``) and what the bag lost."""
    info = read.info
    return {
        "path": str(read.path),
        "topics": {t["name"]: t["message_count"] for t in info["topics"]},
        "states": n_states,
        "rows": n_rows,
        **sources,
        "use_sim_time": info["custom_data"].get("use_sim_time"),
        "damaged": info["damaged"],
        "gaps": read.gaps,
        "missing_messages": read.missing,
        "cut_short": info.get("cut_short", False),
        "data_duration_s": (None if info.get("data_duration_ns") is None
                            else info["data_duration_ns"] * 1e-9),
        "goals": [{"from_s": t0, "path": repr(g)} for t0, g in goals],
    }


# ------------------------------------------------------------------------------ checking


def _check_cut_short(bag: Path, info: dict[str, Any], allow_damaged: bool) -> None:
    """BagCutShortError for a bag whose files were cut short, unless ``allow_damaged``."""
    if info["damaged"] and not allow_damaged:
        raise BagCutShortError(cut_short_text(bag, info))


def cut_short_text(bag: str | Path, info: dict[str, Any]) -> str:
    """One line: the bag's files were cut short (:func:`snake_bag.bag_info` ``damaged``),
    the first problem, and how to repair it (the advice of ``snake-bag info``)."""
    problems = info["problems"]
    first = problems[0] if problems else "a file is incomplete"
    more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
    return (f"{bag} was cut short (a killed recording?): {first}{more}; repair it with "
            f"'snake-bag recover {bag}', or report what is readable with --allow-damaged")


def _check_state_topics(bag: Path, names: dict[str, str | None], types: dict[str, str]) -> None:
    """ReportError for a state topic that is not in the bag or not of the suite's type."""
    if not all(names[b] for b in STATE_TOPICS):
        missing = [b for b in STATE_TOPICS if not names[b]]
        raise ReportError(f"{bag}: no {', '.join(missing)} topic in the bag "
                          f"(topics: {sorted(types)})")
    for base in STATE_TOPICS:
        topic, want = names[base], TOPIC_TYPES[base]
        if not same_type(types[topic], want):
            raise ReportError(f"{bag}: {topic} is a {types[topic]}, expected {want}")


def _check_gaps(bag: Path, gaps: list[dict[str, Any]], allow_gaps: bool) -> None:
    """ReportError for gaps in the state or command topics, unless ``allow_gaps``: a summary
    over the rows that are left would look like a complete run."""
    if gaps and not allow_gaps:
        raise ReportError(
            f"{bag}: {sum(g['missing'] for g in gaps)} messages are missing in the state/command "
            f"topics ({gaps_text(gaps)}); a summary would hide the loss (--allow-gaps reports "
            "anyway, naming the gaps)")


def gaps_text(gaps: Sequence[dict[str, Any]], limit: int = 3) -> str:
    """``/joint_states: 4 missing after 0.190 s (0.040 s), ...`` (the first ``limit``)."""
    shown = [f"{g['topic']}: {g['missing']} missing after {g['after_s']:.3f} s "
             f"({g['length_s']:.3f} s)" for g in gaps[:limit]]
    more = len(gaps) - limit
    return ", ".join(shown) + (f" and {more} more gaps" if more > 0 else "")


def _check_complete_states(bag: Path, stamps: list[int]) -> None:
    """ReportError when no stamp has all three state messages."""
    if not stamps:
        raise ReportError(f"{bag}: no complete state (joint_states + head_pose + head_twist "
                          "with one stamp)")


def _check_links(bag: Path, n: int, params: sm.SnakeParams, params_source: str) -> None:
    """ReportError when the states' joints do not match the robot parameters' links."""
    if params.n_links != n:
        raise ReportError(f"{bag}: the states have {n - 1} joints but the robot parameters "
                          f"({params_source}) have n_links = {params.n_links}")


def _check_rows(bag: Path, rows: list[int]) -> None:
    """ReportError with fewer than 2 states that have a torque."""
    if len(rows) < 2:
        raise ReportError(f"{bag}: fewer than 2 states with a torque ({len(rows)})")


def _check_side_forces(read: BagMessages, js_pub: list[tuple[int, int]],
                       recorded_f: list[tuple[np.ndarray, int]], recorded_max: float | None,
                       slip_by_stamp: dict[int, tuple[np.ndarray, np.ndarray]],
                       states: dict[int, tuple], params: sm.SnakeParams, params_source: str,
                       problems: list[str]) -> float | None:
    """The largest difference between the recorded side_forces and f(theta_k, r_dot_k,
    effort_k) of their states (None: no pair), a check of the robot parameters; a difference
    beyond round-off is a problem line.

    In the coulomb mode side_forces is the ground's force: after a physics step in which a
    wheel slid it is the friction impulse / dt, not eq. (16). Such states (a wheel sliding at
    the state or at the state before) are not checked. A joint_states missing after stamp s
    leaves the side_forces of the missing state next to s; if the side_forces of s is missing
    too, the pairing would be wrong: such pairs are not checked either.
    """
    n = params.n_links
    slid = sorted(slip_by_stamp)
    unchecked = {s for i, s in enumerate(slid)
                 if slip_by_stamp[s][1].any() or (i > 0 and slip_by_stamp[slid[i - 1]][1].any())}
    js_gap_starts = {int(round(g["after_s"] * 1e9)) for g in read.gaps
                     if g["topic"] == read.names["joint_states"]}
    diffs = []
    for stamp, fr in _pair_by_publish_time(js_pub, recorded_f, after=False).items():
        if stamp in js_gap_starts or stamp in unchecked:
            continue
        if stamp in states and fr.shape == (n,) and states[stamp][3].shape == (n - 1,):
            theta_s, _, rd_s, effort, _ = states[stamp]
            diffs.append(float(np.abs(sm.side_forces(params, theta_s, rd_s, effort) - fr).max()))
    check = max(diffs) if diffs else None
    if check is not None and check > 1e-6 * max(1.0, recorded_max or 0.0):
        if read.missing:
            problems.append(
                f"the recorded side_forces differ from the model's by up to {check:.3g} N, "
                f"but data is missing ({', '.join(f'{k}: {v}' for k, v in read.missing.items())} "
                "messages), so states and side_forces may be mispaired: this does not show "
                f"that the robot parameters ({params_source}) are wrong")
        else:
            problems.append(
                f"the recorded side_forces differ from the model's by up to {check:.3g} N: the "
                f"robot parameters ({params_source}) are not the simulator's; use --config")
    return check
