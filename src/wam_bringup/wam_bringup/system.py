"""The suite's node set (``config/system.yaml``): which nodes run, with which parameters.

Read by the launch file (``launch/sim.launch.py``) and by the main job (``run_task``), so
that ``ros2 launch`` and the main job start the same executables with the same parameter
files and overrides.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import get_package_share_directory

from wam_description.parameters import config_path
from wam_description.rejections import InputError


@dataclass(frozen=True)
class Argument:
    """A launch argument / main-job option and the node parameters it sets."""

    name: str
    description: str
    default: str
    choices: tuple[str, ...]
    sets: dict[str, str]  # node (executable) name -> parameter name


@dataclass(frozen=True)
class NodeLaunch:
    """One node of the set: its executable, parameter file and parameter overrides."""

    package: str
    executable: str
    parameter_file: Path
    overrides: dict[str, Any] = field(default_factory=dict)

    def ros_arguments(self) -> list[str]:
        """The command-line ROS arguments ``ros2 run`` would be given for this node."""
        args = ["--ros-args", "--params-file", str(self.parameter_file)]
        for name, value in self.overrides.items():
            args += ["-p", f"{name}:={value}"]
        return args


def system_file() -> Path:
    return Path(get_package_share_directory("wam_bringup")) / "config" / "system.yaml"


@cache
def _document() -> dict[str, Any]:
    return yaml.safe_load(system_file().read_text())


def arguments() -> dict[str, Argument]:
    """The arguments of ``config/system.yaml``, by name."""
    return {
        name: Argument(
            name,
            entry["description"],
            str(entry["default"]),
            tuple(entry["choices"]),
            dict(entry["sets"]),
        )
        for name, entry in _document()["arguments"].items()
    }


def node_set(values: dict[str, str] | None = None) -> list[NodeLaunch]:
    """The nodes with the overrides of the argument ``values`` (defaults for the others).

    Raises :class:`InputError` for an unknown argument or a value outside its choices.
    """
    values = dict(values or {})
    known = arguments()
    unknown = set(values) - set(known)
    if unknown:
        raise InputError(f"unknown arguments {sorted(unknown)}; known: {sorted(known)}")
    overrides: dict[str, dict[str, Any]] = {}
    for name, argument in known.items():
        value = values.get(name, argument.default)
        if value not in argument.choices:
            raise InputError(f"{name}: {value!r} is not one of {list(argument.choices)}")
        for node, parameter in argument.sets.items():
            overrides.setdefault(node, {})[parameter] = value
    return [
        NodeLaunch(
            entry["package"],
            entry["executable"],
            config_path(entry["package"]),
            overrides.get(entry["executable"], {}),
        )
        for entry in _document()["nodes"]
    ]
