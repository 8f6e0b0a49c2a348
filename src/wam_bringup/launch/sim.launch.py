"""``ros2 launch wam_bringup sim.launch.py [payload:=…] [timing_mode:=…] [law:=…] [layout:=…]``

Starts the suite's node set on the simulated WAM, the same executables with the same
parameter files and process layout as the main job (``ros2 run wam_bringup run_task``): both
read ``config/system.yaml`` through :mod:`wam_bringup.system`. Nodes that share a process run
in ``wam_bringup node_container``; their overrides go in a parameter file keyed by node name.
"""

import tempfile
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from wam_bringup.system import arguments, default_layout, layouts, node_set, processes


def _nodes(context):
    values = {name: LaunchConfiguration(name).perform(context) for name in arguments()}
    layout = LaunchConfiguration("layout").perform(context)
    actions = []
    for process in processes(node_set(values), layout):
        if process.shared:
            directory = Path(tempfile.mkdtemp(prefix="wam_bringup_"))
            actions.append(
                Node(
                    package=process.package,
                    executable=process.executable,
                    arguments=["--nodes", *(n.node_class for n in process.nodes)],
                    parameters=[
                        *dict.fromkeys(str(n.parameter_file) for n in process.nodes),
                        str(process.write_overrides(directory)),
                    ],
                    output="screen",
                )
            )
        else:
            node = process.nodes[0]
            actions.append(
                Node(
                    package=node.package,
                    executable=node.executable,
                    name=node.executable,
                    parameters=[str(node.parameter_file), node.overrides],
                    output="screen",
                )
            )
    return actions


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
    declared.append(
        DeclareLaunchArgument(
            "layout",
            default_value=default_layout(),
            choices=sorted(layouts()),
            description="process layout: which nodes share a process (config/system.yaml)",
        )
    )
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
