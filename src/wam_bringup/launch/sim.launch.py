"""``ros2 launch wam_bringup sim.launch.py [payload:=…] [timing_mode:=…] [law:=…] [layout:=…]
[realtime_priority:=N] [cpu_latency_us:=US]``

Starts the suite's node set on the simulated WAM, the same executables with the same
parameter files and process layout as the main job (``ros2 run wam_bringup run_task``): both
read ``config/system.yaml`` through :mod:`wam_bringup.system`. Nodes that share a process run
in ``wam_bringup node_container``; their overrides go in a parameter file keyed by node name.
``realtime_priority:=N`` (1–99) runs the loop's processes under ``chrt -f N`` where permitted.
With ``timing_mode:=real_time``, ``hold_cpu_latency`` holds the PM QoS CPU latency request of
``cpu_latency_us`` (default: system.yaml's; -1: none) beside the loop, as the main job does.
"""

import tempfile
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

from wam_bringup.cpu_latency import latency_bound
from wam_bringup.launcher import realtime_prefix
from wam_bringup.system import (
    arguments,
    cpu_latency_us,
    default_layout,
    layouts,
    loop_nodes,
    node_set,
    processes,
)


def _cpu_latency(context) -> list:
    """Real time: the process holding the CPU latency request (wam_bringup.cpu_latency)."""
    bound = latency_bound(LaunchConfiguration("cpu_latency_us").perform(context))
    if LaunchConfiguration("timing_mode").perform(context) != "real_time" or bound < 0:
        return []
    holder = ExecutableInPackage(executable="hold_cpu_latency", package="wam_bringup")
    return [ExecuteProcess(cmd=[holder, "--microseconds", str(bound)], output="screen")]


def _nodes(context):
    values = {name: LaunchConfiguration(name).perform(context) for name in arguments()}
    layout = LaunchConfiguration("layout").perform(context)
    priority = int(LaunchConfiguration("realtime_priority").perform(context))
    realtime = " ".join(realtime_prefix(priority))
    actions = _cpu_latency(context)
    for process in processes(node_set(values), layout):
        loop = any(n.executable in loop_nodes() for n in process.nodes)
        prefix = {"prefix": realtime} if realtime and loop else {}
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
                    **prefix,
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
                    **prefix,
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
    declared.append(
        DeclareLaunchArgument(
            "realtime_priority",
            default_value="0",
            description="SCHED_FIFO priority (1-99) of the loop's processes (chrt -f); 0: normal",
        )
    )
    declared.append(
        DeclareLaunchArgument(
            "cpu_latency_us",
            default_value=str(cpu_latency_us()),
            description="real time: PM QoS CPU latency bound (us) held beside the loop; -1: none",
        )
    )
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
