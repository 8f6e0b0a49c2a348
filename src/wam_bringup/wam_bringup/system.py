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

from wam_bringup.cpu_latency import latency_bound
from wam_description.parameters import config_path, node_defaults
from wam_description.rejections import InputError


@dataclass(frozen=True)
class Argument:
    """A launch argument / main-job option and the node parameters it sets."""

    name: str
    description: str
    default: str
    choices: tuple[str, ...]
    sets: dict[str, str]  # node (executable) name -> parameter name
    values: dict[str, dict[str, dict[str, Any]]]  # value -> node -> further parameters


@dataclass(frozen=True)
class NodeLaunch:
    """One node of the set: its executable, parameter file and parameter overrides."""

    package: str
    executable: str
    parameter_file: Path
    overrides: dict[str, Any] = field(default_factory=dict)
    node_class: str = ""  # module:Class, for a shared process

    def parameter(self, name: str) -> Any:
        """The value ``name`` starts with: its override, else its parameter file's."""
        if name in self.overrides:
            return self.overrides[name]
        return node_defaults(self.package, self.executable, self.parameter_file)[name]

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
            dict(entry.get("values", {})),
        )
        for name, entry in _document()["arguments"].items()
    }


def node_set(values: dict[str, str] | None = None, main_job: bool = False) -> list[NodeLaunch]:
    """The nodes with the overrides of the argument ``values`` (defaults for the others),
    and with ``main_job`` the main job's own overrides, in start order.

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
        for node, parameters in argument.values.get(value, {}).items():
            overrides.setdefault(node, {}).update(parameters)
    if main_job:
        for node, parameters in _document()["main_job"].items():
            overrides.setdefault(node, {}).update(parameters)
    return [
        NodeLaunch(
            entry["package"],
            entry["executable"],
            config_path(entry["package"]),
            overrides.get(entry["executable"], {}),
            entry["class"],
        )
        for entry in _document()["nodes"]
    ]


@dataclass(frozen=True)
class ProcessLaunch:
    """One process of a layout: a node's own executable, or ``node_container`` with several
    nodes (in the order of the node set)."""

    name: str
    nodes: tuple[NodeLaunch, ...]

    @property
    def shared(self) -> bool:
        return len(self.nodes) > 1

    @property
    def package(self) -> str:
        return "wam_bringup" if self.shared else self.nodes[0].package

    @property
    def executable(self) -> str:
        return "node_container" if self.shared else self.nodes[0].executable

    def arguments(self, overrides_file: Path | None = None) -> list[str]:
        """Command-line arguments; a shared process takes the nodes' overrides from
        ``overrides_file`` (written by :meth:`write_overrides`), as ``-p`` would apply to all."""
        if not self.shared:
            return self.nodes[0].ros_arguments()
        args = ["--nodes", *(n.node_class for n in self.nodes), "--ros-args"]
        for file in dict.fromkeys(n.parameter_file for n in self.nodes):
            args += ["--params-file", str(file)]
        if overrides_file is not None:
            args += ["--params-file", str(overrides_file)]
        return args

    def overrides(self) -> dict[str, Any]:
        """The nodes' overrides as a parameter-file document keyed ``/**/<node name>``, so
        that they apply in any namespace (a bare node name matches the root namespace only)."""
        return {
            f"/**/{n.executable}": {"ros__parameters": n.overrides}
            for n in self.nodes
            if n.overrides
        }

    def write_overrides(self, directory: Path) -> Path:
        path = Path(directory) / f"{self.name}.overrides.yaml"
        path.write_text(yaml.safe_dump(self.overrides()))
        return path


def loop_nodes() -> set[str]:
    """Executables of the 1 kHz loop (``loop_nodes`` of system.yaml)."""
    return set(_document()["loop_nodes"])


def cpu_latency_us() -> int:
    """The PM QoS CPU latency bound (µs) held while the loop runs in real time
    (``cpu_latency_us`` of system.yaml; -1: none; :mod:`wam_bringup.cpu_latency`)."""
    return latency_bound(_document()["cpu_latency_us"], f"{system_file()}: cpu_latency_us")


def layouts() -> dict[str, dict[str, list[str]]]:
    """Process layouts by name: group name -> the nodes (executables) sharing a process."""
    return dict(_document()["layouts"])


def default_layout() -> str:
    return str(_document()["layout"])


def processes(nodes: list[NodeLaunch], layout: str | None = None) -> list[ProcessLaunch]:
    """The processes of ``layout`` (default: the file's) for ``nodes``, in start order: a
    group starts where its first node stands."""
    groups = layouts().get(layout or default_layout())
    if groups is None:
        raise InputError(f"layout {layout!r} is not one of {sorted(layouts())}")
    group_of = {node: group for group, members in groups.items() for node in members}
    result: list[ProcessLaunch] = []
    for node in nodes:
        group = group_of.get(node.executable)
        if group is None:
            result.append(ProcessLaunch(node.executable, (node,)))
        elif all(p.name != group for p in result):
            members = tuple(n for n in nodes if group_of.get(n.executable) == group)
            result.append(ProcessLaunch(group, members))
    return result


def recorder_launch(ros_arguments: list[str]) -> ProcessLaunch:
    """``bag_recorder`` as a process of its own, with ``ros_arguments`` (``-p …``)."""
    node = NodeLaunch("wam_bringup", "bag_recorder", config_path("wam_bringup"))
    return _ArgumentsLaunch("bag_recorder", (node,), tuple(ros_arguments))


@dataclass(frozen=True)
class _ArgumentsLaunch(ProcessLaunch):
    extra: tuple[str, ...] = ()

    def arguments(self, overrides_file: Path | None = None) -> list[str]:
        return [*super().arguments(overrides_file), *self.extra]
