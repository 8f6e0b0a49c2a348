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

from wam_bringup.system import arguments, node_set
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
        "launch.actions": {"DeclareLaunchArgument": Recorded, "OpaqueFunction": Recorded},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Recorded},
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
    [{}, {"payload": "dumbbell", "timing_mode": "real_time", "law": "fisher"}],
)
def test_launch_file_starts_the_node_set(launch_stand_ins, values):
    description = load_launch_file()
    *declared, opaque = description.args[0]
    assert {d.args[0]: d.kwargs["default_value"] for d in declared} == {
        name: a.default for name, a in arguments().items()
    }
    LaunchConfiguration.values = {name: a.default for name, a in arguments().items()} | values
    nodes = opaque.kwargs["function"](context=None)
    expected = node_set(values)
    assert [(n.kwargs["package"], n.kwargs["executable"]) for n in nodes] == [
        (e.package, e.executable) for e in expected
    ]
    for node, launch in zip(nodes, expected, strict=True):
        parameter_file, overrides = node.kwargs["parameters"]
        assert Path(parameter_file) == launch.parameter_file and overrides == launch.overrides
        assert node.kwargs["name"] == launch.executable


def test_node_set_applies_arguments_and_rejects_bad_ones():
    nodes = {n.executable: n for n in node_set({"payload": "dumbbell", "law": "fisher"})}
    assert nodes["sim_node"].overrides == {"payload": "dumbbell", "timing_mode": "lockstep"}
    assert nodes["controller_node"].overrides == {"payload": "dumbbell", "law": "fisher"}
    assert nodes["sim_node"].ros_arguments()[:3] == [
        "--ros-args",
        "--params-file",
        str(nodes["sim_node"].parameter_file),
    ]
    with pytest.raises(InputError, match="payload: 'anvil' is not one of"):
        node_set({"payload": "anvil"})
    with pytest.raises(InputError, match="unknown arguments"):
        node_set({"speed": "fast"})


def test_every_node_names_an_installed_parameter_section():
    from wam_description.parameters import node_defaults

    for node in node_set():
        if node.parameter_file.exists():
            assert node_defaults(node.package, node.executable)
