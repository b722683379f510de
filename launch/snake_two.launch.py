"""Two complete robots in one ROS domain: ``ros2 launch snake_bringup snake_two.launch.py``.

Each robot is ``snake.launch.py`` included with ``namespace:=/snake1`` or ``/snake2``
(simulator, manipulability, controller, its goal and, with ``record:=true``, its recorder),
inside a group that remaps ``/clock`` and ``/diagnostics`` into the robot's namespace: each
lockstep simulator owns its robot's time, so the two must not share one ``/clock``, and each
bag then holds its robot only (``/snake1/clock``, ``/snake1/diagnostics``; the recorders
share only ``/tf``, which no node publishes on DDS, and write it into their own bags with
their robot's frames, ``odom`` -> ``snake1/head``). Nothing of one robot reaches the other:
every other name is relative, so it lands under the robot's namespace.

Goals: robot 1 holds the default goal of snake.launch.py, the x axis toward +x; robot 2 the
line y = ``lane_m`` toward +x (its own ``snake-goal --keep line --start 0 LANE``), so both
are told apart in one scene. Both share the world frame ``odom``
(``snake_msgs_py.names.frames``).

Arguments::

    config:=FILE          ROS parameter file of every node (default: the installed one)
    mode:=MODE            lockstep | free_running (default: the file's)
    loop:=LOOP            nodes | in-process (default nodes)
    controller:=KIND      proposed | ordinary | none | serpenoid (default: the file's)
    contact:=MODEL        exact | coulomb (default: the file's)
    goal:=BOOL            hold each robot's goal (default true)
    lane_m:=Y             robot 2's goal line y [m] (default 2.0)
    record:=BOOL          record each robot into its own bag (default false)
    bag:=DIR              folder of the bags DIR/snake1 and DIR/snake2 (default runs/two-<time>)
    use_foxglove:=BOOL    one Foxglove bridge showing both robots (default false)
    foxglove_port:=PORT   its port (default 8765)

Why two includes of snake.launch.py rather than ``robots:=N`` in it: the one-robot file stays
what a user reads first, every argument it checks (launch_plan) is checked here too, and the
remaps that make a robot a world of its own are a property of running several, said here in
one group per robot. More robots are more groups of the same three lines.
"""

import datetime as _dt
from pathlib import Path

from launch import LaunchContext, LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    GroupAction,
    IncludeLaunchDescription,
    OpaqueFunction,
)
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, SetRemap

ROBOTS = ("/snake1", "/snake2")
#: Passed on to each include as they are.
PASSED = ("config", "mode", "loop", "controller", "contact", "record")

ARGUMENTS = {
    "config": ("", "ROS parameter file of every node (default: the installed config/snake.yaml)"),
    "mode": ("", "simulator stepping mode: lockstep | free_running (default: the file's)"),
    "loop": ("nodes", "nodes | in-process (snake-realtime), as in snake.launch.py"),
    "controller": ("", "controller kind (default: the file's)"),
    "contact": ("", "wheel contact model: exact | coulomb (default: the file's)"),
    "goal": ("true", "hold each robot's goal (true | false)"),
    "lane_m": ("2.0", "robot 2's goal: the line y = lane_m toward +x [m]"),
    "record": ("false", "record each robot into its own bag (true | false)"),
    "bag": ("", "folder of the two bags, DIR/snake1 and DIR/snake2 (default runs/two-<time>)"),
    "use_foxglove": ("false", "one Foxglove bridge showing both robots (true | false)"),
    "foxglove_port": ("8765", "the bridge's port"),
}


def robots(context: LaunchContext) -> list:
    """One group per robot (its remaps and its include), and the bridge of both."""
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    try:
        lane = float(value["lane_m"])
    except ValueError:
        lane = float("nan")
    if lane != lane or abs(lane) == float("inf"):
        raise ValueError(f"launch argument lane_m:={value['lane_m']!r}: must be a finite number "
                         "of metres")
    goal = value["goal"].strip().lower() in ("true", "1")
    bag = Path(value["bag"] or f"runs/two-{_dt.datetime.now():%Y%m%d-%H%M%S}")
    here = Path(__file__).resolve().with_name("snake.launch.py")
    actions = []
    for index, ns in enumerate(ROBOTS):
        arguments = {name: value[name] for name in PASSED}
        # every argument of snake.launch.py is given: an included file sees the values of
        # the including one, so use_foxglove:=true here would start one bridge per robot
        arguments.update(namespace=ns, bag=str(bag / ns.strip("/")),
                         goal="true" if goal and index == 0 else "false",
                         use_foxglove="false", foxglove_port=value["foxglove_port"])
        group = [
            SetRemap(src="/clock", dst="clock"),  # the robot's own time: /snake1/clock
            SetRemap(src="/diagnostics", dst="diagnostics"),
            IncludeLaunchDescription(PythonLaunchDescriptionSource(str(here)),
                                     launch_arguments=list(arguments.items())),
        ]
        if goal and index > 0:
            group.append(Node(package="snake_bringup", executable="snake-goal",
                              name="snake_goal", namespace=ns, output="screen",
                              arguments=["--keep", "line", "--start", "0", repr(lane)]))
        actions.append(GroupAction(group, scoped=True))
    if value["use_foxglove"].strip().lower() in ("true", "1"):
        from snake_bringup.bringup import default_config_path

        # in the root namespace, showing both; its time is robot 1's clock. The namespace is
        # given so that launch_ros writes the dictionary under /foxglove (without one it
        # lands under /**, which the file's /**/foxglove section beats)
        actions.append(Node(
            package="snake_tools", executable="snake-foxglove", name="foxglove",
            namespace="/", output="screen",
            parameters=[value["config"] or str(default_config_path()),
                        {"use_sim_time": True, "namespaces": list(ROBOTS),
                         "port": int(value["foxglove_port"])}],
            remappings=[("/clock", f"{ROBOTS[0]}/clock")]))
    return actions


def generate_launch_description() -> LaunchDescription:
    """The launch arguments (see the module doc) and the two robots they configure."""
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()),
        OpaqueFunction(function=robots),
    ])
