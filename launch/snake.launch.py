"""The wheeled snake suite for ``ros2 launch snake_bringup snake.launch.py`` (ROS 2 Jazzy).

Starts, like ``snake-bringup`` does, the simulator, the manipulability monitor and the
controller (or, with ``loop:=in-process``, ``snake-realtime``: the loop in a process of its
own with those nodes at its edge), the recorder with ``record:=true``, the Foxglove bridge
with ``use_foxglove:=true``, and ``snake-goal --keep line``, which holds the default goal (the
x axis toward +x). Every node reads the shipped parameter file
``share/snake_bringup/config/snake.yaml`` (or ``config:=FILE``); every node but the simulator
runs with ``use_sim_time``.

Arguments (``ros2 launch snake_bringup snake.launch.py --show-args`` lists them)::

    config:=FILE          ROS parameter file (default: the installed config/snake.yaml)
    namespace:=NS         the robot's namespace, e.g. /snake1 (default: none)
    loop:=LOOP            nodes | in-process (default nodes)
    mode:=MODE            lockstep | free_running (default: the file's)
    contact:=MODEL        exact | coulomb (default: the file's)
    controller:=KIND      proposed | ordinary | none | serpenoid (default: the file's)
    goal:=BOOL            hold the default goal (default true)
    record:=BOOL          record a bag (default false)
    bag:=DIR              the bag folder (default runs/launch-<time>; must not exist)
    use_foxglove:=BOOL    start the Foxglove bridge (default false)
    foxglove_port:=PORT   its port (default 8765)

A value that is refused stops the launch before anything starts, with one line naming it
(:mod:`snake_bringup.launch_plan`, which also says how the overrides reach the nodes: as
parameter dictionaries after the file, so they win over it).

The simulator holds t = 0 until its peers are matched (controller and manipulability, plus
the recorder and the bridge when they run, read joint_states; the controller writes
joint_commands), as under ``snake-bringup``. Ctrl-C stops every process; the recorder closes
its bag with every state it received.
"""

from pathlib import Path

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from snake_bringup.launch_plan import ARGUMENTS, launch_plan, write_parameter_file

SIM_TIME = {"use_sim_time": True}


def _parameters(config: str, *overrides: dict) -> list:
    """The parameter file first, then each non-empty dictionary of overrides (later wins)."""
    return [config, *(o for o in overrides if o)]


def suite(context: LaunchContext) -> list[Node]:
    """The processes of one robot, from the launch arguments (refused ones stop the launch)."""
    plan = launch_plan({name: LaunchConfiguration(name).perform(context)
                        for name in ARGUMENTS})
    config = LaunchConfiguration("config").perform(context)
    if not config:
        from snake_bringup.bringup import default_config_path

        config = str(default_config_path())
    ns = plan.namespace
    actions = []
    if plan.loop == "nodes":
        actions += [
            Node(package="snake_sim", executable="simulator", name="simulator", namespace=ns,
                 output="screen", parameters=_parameters(config, plan.simulator)),
            Node(package="snake_controller", executable="manipulability", name="manipulability",
                 namespace=ns, output="screen", parameters=_parameters(config, SIM_TIME)),
            Node(package="snake_controller", executable="controller", name="controller",
                 namespace=ns, output="screen",
                 parameters=_parameters(config, SIM_TIME, plan.controller)),
        ]
        if plan.record:
            actions.append(Node(package="snake_tools", executable="snake-record",
                                name="recorder", namespace=ns, output="screen",
                                parameters=_parameters(config, SIM_TIME, plan.recorder)))
    else:
        # one process holds the nodes simulator, controller and manipulability: no __node
        # remap (it would rename all three); its overrides are node sections of a file
        sections = plan.realtime_sections()
        files = [config] + ([Path(write_parameter_file(sections))] if sections else [])
        actions.append(Node(package="snake_bringup", executable="snake-realtime", namespace=ns,
                            output="screen", arguments=plan.realtime_arguments,
                            parameters=files))
    if plan.foxglove_port is not None:
        actions.append(Node(package="snake_tools", executable="snake-foxglove", name="foxglove",
                            namespace=ns, output="screen",
                            parameters=_parameters(config, SIM_TIME, plan.foxglove)))
    if plan.goal:
        actions.append(Node(package="snake_bringup", executable="snake-goal", name="snake_goal",
                            namespace=ns, output="screen", arguments=["--keep", "line"]))
    return actions


def generate_launch_description() -> LaunchDescription:
    """The launch arguments (see the module doc) and the suite they configure."""
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()),
        OpaqueFunction(function=suite),
    ])
