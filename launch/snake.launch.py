"""The wheeled snake suite for ``ros2 launch snake_bringup snake.launch.py`` (ROS 2 Jazzy).

Starts, like ``snake-bringup`` does, the simulator, the manipulability monitor, the controller
and, with ``record:=true``, the recorder, all with the shipped parameter file
``share/snake_bringup/config/snake.yaml`` (or ``config:=FILE``); every node but the simulator
runs with ``use_sim_time``. With ``goal:=true`` (the default) ``snake-goal line --keep`` holds
the default goal (the x axis toward +x, latched).

Arguments::

    config:=FILE      ROS parameter file (default: the installed config/snake.yaml)
    record:=BOOL      also start the recorder (default false)
    bag:=DIR          the recorder's bag folder (default runs/launch-bag; must not exist)
    goal:=BOOL        publish the default goal (default true)
    mode:=MODE        lockstep | free_running (default: the file's simulator mode)

The simulator holds t = 0 until its peers are matched (controller and manipulability, plus
the recorder when recording, read joint_states; the controller writes joint_commands), as
under ``snake-bringup``.

Untested in the suite's own checks: ``launch`` and ``launch_ros`` are not installable from
PyPI, so this file is only compiled there; it needs a real Jazzy install (see the README).
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

MODES = ("lockstep", "free_running")


def simulator(context: LaunchContext) -> list[Node]:
    """The simulator node, told which peers to wait for and, optionally, its mode."""
    config = LaunchConfiguration("config").perform(context)
    record = LaunchConfiguration("record").perform(context).lower() in ("true", "1")
    mode = LaunchConfiguration("mode").perform(context)
    if mode and mode not in MODES:
        raise ValueError(f"launch argument mode:={mode!r}: must be one of {', '.join(MODES)}")
    # node-qualified -p overrides: a plain one loses against the file's "simulator:" entry;
    # controller and manipulability (and the recorder) read joint_states
    args = ["-p", f"simulator:start_joint_states_subscribers:={2 + record}",
            "-p", "simulator:start_joint_commands_publishers:=1"]
    if mode:
        args += ["-p", f"simulator:mode:={mode}"]
    return [Node(package="snake_sim", executable="simulator", name="simulator", output="screen",
                 parameters=[config], ros_arguments=args)]


def generate_launch_description() -> LaunchDescription:
    """The suite's nodes and the launch arguments that configure them (see the module doc)."""
    config = LaunchConfiguration("config")
    record = LaunchConfiguration("record")
    sim_time = {"use_sim_time": True}
    return LaunchDescription([
        DeclareLaunchArgument(
            "config",
            default_value=PathJoinSubstitution(
                [FindPackageShare("snake_bringup"), "config", "snake.yaml"]),
            description="ROS parameter file of every node"),
        DeclareLaunchArgument("record", default_value="false",
                              description="also start the recorder (true/false)"),
        DeclareLaunchArgument("bag", default_value="runs/launch-bag",
                              description="bag folder of the recorder (must not exist)"),
        DeclareLaunchArgument("goal", default_value="true",
                              description="publish the default goal, the x axis (true/false)"),
        DeclareLaunchArgument("mode", default_value="",
                              description="simulator mode override: lockstep | free_running"),
        OpaqueFunction(function=simulator),
        Node(package="snake_controller", executable="manipulability", name="manipulability",
             output="screen", parameters=[config, sim_time]),
        Node(package="snake_controller", executable="controller", name="controller",
             output="screen", parameters=[config, sim_time]),
        Node(package="snake_tools", executable="snake-record", name="recorder",
             output="screen", parameters=[config, sim_time],
             ros_arguments=["-p", ["output:=", LaunchConfiguration("bag")]],
             condition=IfCondition(record)),
        Node(package="snake_bringup", executable="snake-goal", name="snake_goal",
             output="screen", arguments=["line", "--keep"],
             condition=IfCondition(LaunchConfiguration("goal"))),
    ])
