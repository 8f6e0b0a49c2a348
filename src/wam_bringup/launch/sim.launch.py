"""``ros2 launch wam_bringup sim.launch.py [payload:=…] [timing_mode:=…] [law:=…]``

Starts the suite's node set on the simulated WAM, the same executables with the same
parameter files as the main job (``ros2 run wam_bringup run_task``): both read
``config/system.yaml`` through :mod:`wam_bringup.system`.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from wam_bringup.system import arguments, node_set


def _nodes(context):
    values = {name: LaunchConfiguration(name).perform(context) for name in arguments()}
    return [
        Node(
            package=node.package,
            executable=node.executable,
            name=node.executable,
            parameters=[str(node.parameter_file), node.overrides],
            output="screen",
        )
        for node in node_set(values)
    ]


def generate_launch_description():
    declared = [
        DeclareLaunchArgument(
            name,
            default_value=argument.default,
            choices=list(argument.choices),
            description=argument.description,
        )
        for name, argument in arguments().items()
    ]
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
