"""The launch file starts exactly the main job's node set (config/system.yaml).

The ``launch`` packages are not on PyPI, so the launch file runs against stand-ins that
record what it builds: its arguments and, for given argument values, each Node's package,
executable, name and parameters.
"""

from __future__ import annotations

import sys
import types
from pathlib import Path
from typing import ClassVar

import pytest

from wam_bringup.launcher import realtime_prefix, workspace_install
from wam_bringup.run_task import with_overrides
from wam_bringup.system import (
    arguments,
    cpu_latency_us,
    default_layout,
    loop_nodes,
    node_set,
    processes,
)
from wam_description.node_process import installed_executable
from wam_description.parameters import node_defaults
from wam_description.rejections import InputError

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "sim.launch.py"


class Recorded:
    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


class LaunchConfiguration(Recorded):
    values: ClassVar[dict[str, str]] = {}

    def perform(self, context) -> str:
        return self.values[self.args[0]]


@pytest.fixture
def launch_stand_ins(monkeypatch):
    modules = {
        "launch": {"LaunchDescription": Recorded},
        "launch.actions": {
            "DeclareLaunchArgument": Recorded,
            "ExecuteProcess": Recorded,
            "OpaqueFunction": Recorded,
        },
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Recorded},
        "launch_ros.substitutions": {"ExecutableInPackage": Recorded},
    }
    for name, attributes in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        monkeypatch.setitem(sys.modules, name, module)


def load_launch_file():
    namespace: dict = {}
    exec(compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), "exec"), namespace)
    return namespace["generate_launch_description"]()


@pytest.mark.parametrize(
    "values",
    [
        {},
        {"layout": "separate"},
        {"payload": "dumbbell", "timing_mode": "real_time", "law": "fisher", "layout": "loop"},
        {"timing_mode": "real_time", "layout": "single"},
        {"realtime_priority": "10"},
        {"timing_mode": "real_time", "cpu_latency_us": "-1"},
        {"timing_mode": "real_time", "cpu_latency_us": "5"},
    ],
)
def test_launch_file_starts_the_node_set(launch_stand_ins, values):
    import yaml

    description = load_launch_file()
    *declared, opaque = description.args[0]
    defaults = {name: a.default for name, a in arguments().items()}
    defaults |= {
        "layout": default_layout(),
        "realtime_priority": "0",
        "cpu_latency_us": str(cpu_latency_us()),
    }
    assert {d.args[0]: d.kwargs["default_value"] for d in declared} == defaults
    LaunchConfiguration.values = defaults | values
    launched = opaque.kwargs["function"](context=None)
    # real time: first the process holding the CPU latency request (system.yaml's bound)
    bound = int(LaunchConfiguration.values["cpu_latency_us"])
    if LaunchConfiguration.values["timing_mode"] == "real_time" and bound >= 0:
        holder, *launched = launched
        executable, *options = holder.kwargs["cmd"]
        assert executable.kwargs == {"executable": "hold_cpu_latency", "package": "wam_bringup"}
        assert installed_executable(workspace_install(), "wam_bringup", "hold_cpu_latency")
        assert options == ["--microseconds", str(bound)]
    launch_only = ("layout", "realtime_priority", "cpu_latency_us")
    node_values = {k: v for k, v in values.items() if k not in launch_only}
    expected = processes(node_set(node_values), values.get("layout"))
    assert [(n.kwargs["package"], n.kwargs["executable"]) for n in launched] == [
        (p.package, p.executable) for p in expected
    ]
    realtime = " ".join(realtime_prefix(int(values.get("realtime_priority", "0"))))
    for action, process in zip(launched, expected, strict=True):
        loop = any(n.executable in loop_nodes() for n in process.nodes)
        assert action.kwargs.get("prefix") == (realtime if realtime and loop else None)
        if not process.shared:
            (node,) = process.nodes
            parameter_file, overrides = action.kwargs["parameters"]
            assert Path(parameter_file) == node.parameter_file and overrides == node.overrides
            assert action.kwargs["name"] == node.executable
            continue
        assert "name" not in action.kwargs  # a name would rename every node of the process
        assert action.kwargs["arguments"] == ["--nodes", *(n.node_class for n in process.nodes)]
        *files, overrides_file = action.kwargs["parameters"]
        assert [Path(f) for f in files] == list(
            dict.fromkeys(n.parameter_file for n in process.nodes)
        )
        assert yaml.safe_load(Path(overrides_file).read_text()) == (process.overrides() or None)


@pytest.mark.parametrize("bound", ["-2", "fast", "1.5", ""])
def test_launch_file_rejects_a_bad_cpu_latency_bound(launch_stand_ins, bound):
    *_, opaque = load_launch_file().args[0]
    defaults = {name: a.default for name, a in arguments().items()}
    LaunchConfiguration.values = defaults | {
        "layout": default_layout(),
        "realtime_priority": "0",
        "timing_mode": "real_time",
        "cpu_latency_us": bound,
    }
    with pytest.raises(InputError, match="cpu_latency_us must be an integer >= -1"):
        opaque.kwargs["function"](context=None)


def test_layouts_group_the_loop_nodes():
    separate = processes(node_set(), "separate")
    assert [p.executable for p in separate] == [n.executable for n in node_set()]
    loop = processes(node_set(), "loop")
    shared = [p for p in loop if p.shared]
    assert len(shared) == 1 and shared[0].executable == "node_container"
    assert [n.executable for n in shared[0].nodes] == [
        "stg_driver_node", "velocity_estimator_node", "jr3_node", "controller_node"
    ]  # fmt: skip
    assert sum(len(p.nodes) for p in loop) == len(node_set())
    single = processes(node_set(), "single")  # the default: the simulator joins the loop
    assert default_layout() == "single"
    (shared,) = [p for p in single if p.shared]
    # in the node set's order: the simulator, the loop's clock, is made last
    assert [n.executable for n in shared.nodes] == [
        "stg_driver_node",
        "velocity_estimator_node",
        "jr3_node",
        "controller_node",
        "sim_node",
    ]  # fmt: skip
    assert {n.executable for n in shared.nodes} == loop_nodes()
    with pytest.raises(InputError, match="layout 'fast' is not one of"):
        processes(node_set(), "fast")


def test_node_set_applies_arguments_and_rejects_bad_ones():
    nodes = {n.executable: n for n in node_set({"payload": "dumbbell", "law": "fisher"})}
    assert nodes["sim_node"].overrides == {"payload": "dumbbell", "timing_mode": "lockstep"}
    assert "enable_outputs_on_start" not in nodes["stg_driver_node"].overrides
    main = {n.executable: n for n in node_set(main_job=True)}
    assert main["stg_driver_node"].overrides["enable_outputs_on_start"] is True
    assert list(main)[-1] == "sim_node"  # the clock starts last
    assert nodes["controller_node"].overrides == {
        "payload": "dumbbell",
        "law": "fisher",
        "state_timeout": 5.0,
        "wrench_wait": 1.0,
    }
    assert nodes["sim_node"].ros_arguments()[:3] == [
        "--ros-args",
        "--params-file",
        str(nodes["sim_node"].parameter_file),
    ]
    # the value a node starts with: its override, else its parameter file's
    assert nodes["controller_node"].parameter("law") == "fisher"
    defaults = node_defaults("wam_hybrid_control", "controller_node")
    assert nodes["controller_node"].parameter("hold_kp") == defaults["hold_kp"]
    with pytest.raises(InputError, match="payload: 'anvil' is not one of"):
        node_set({"payload": "anvil"})
    with pytest.raises(InputError, match="unknown arguments"):
        node_set({"speed": "fast"})


def test_command_line_overrides_are_typed_as_ros_parses_them():
    """``--driver-param watchdog_cycles:=20`` reaches a shared process's parameter file as
    the integer 20 (a string there was refused by the node), and ``-p`` as ROS reads it."""
    nodes = with_overrides(
        node_set(), "stg_driver_node", ["watchdog_cycles:=20", "backend:=simulated",
                                        "home_positions:=[0.0, 0.9, 0.0, 1.5]"],
    )  # fmt: skip
    driver = next(n for n in nodes if n.executable == "stg_driver_node")
    assert driver.overrides["watchdog_cycles"] == 20
    assert driver.overrides["backend"] == "simulated"
    assert driver.overrides["home_positions"] == [0.0, 0.9, 0.0, 1.5]
    shared = next(p for p in processes(nodes, "loop") if p.shared)
    document = shared.overrides()
    assert document["/**/stg_driver_node"]["ros__parameters"]["watchdog_cycles"] == 20
    with pytest.raises(SystemExit, match="use NAME:=VALUE"):
        with_overrides(nodes, "stg_driver_node", ["watchdog_cycles=20"])


def test_every_node_names_an_installed_parameter_section():
    for node in node_set():
        if node.parameter_file.exists():
            assert node_defaults(node.package, node.executable)
