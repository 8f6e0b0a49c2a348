"""Default node parameters, loaded from each package's installed YAML file.

Every package keeps its nodes' defaults in ``config/<package>.yaml`` (the standard ROS 2
parameter-file layout, ``<node_name>: ros__parameters: {...}``), installed to
``share/<package>/config``. Nodes declare exactly those parameters with those defaults, so the
YAML file is the one place a default lives, and ``--ros-args --params-file`` overrides it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import yaml
from ament_index_python.packages import get_package_share_directory


class _DeclaresParameters(Protocol):
    def declare_parameter(self, name: str, value: Any = ...) -> Any: ...


def config_path(package: str) -> Path:
    """The installed parameter file ``share/<package>/config/<package>.yaml``."""
    return Path(get_package_share_directory(package)) / "config" / f"{package}.yaml"


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def node_defaults(package: str, node_name: str, path: Path | None = None) -> dict[str, Any]:
    """Flat ``{dotted.name: value}`` defaults of ``node_name`` in the package's YAML file."""
    source = path or config_path(package)
    document = yaml.safe_load(source.read_text()) or {}
    try:
        params = document[node_name]["ros__parameters"]
    except (KeyError, TypeError) as err:
        raise KeyError(f"{source} has no '{node_name}: ros__parameters:' section") from err
    return _flatten(params)


def declare_defaults(node: _DeclaresParameters, package: str, node_name: str) -> dict[str, Any]:
    """Declare every default of ``node_name`` on ``node``; return the values in effect.

    Values given on the command line or in a ``--params-file`` override the defaults, and
    the returned dict holds what the node will actually use.
    """
    values = {}
    for name, default in node_defaults(package, node_name).items():
        values[name] = node.declare_parameter(name, default).value
    return values
