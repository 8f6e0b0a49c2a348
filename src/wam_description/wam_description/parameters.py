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

from wam_description.rejections import InputError

Range = tuple[float | None, float | None]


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


def check_range(name: str, value: Any, bounds: Range) -> None:
    """Raise :class:`InputError` unless every number in ``value`` lies within ``bounds``."""
    low, high = bounds
    for number in value if isinstance(value, list | tuple) else [value]:
        if (low is not None and number < low) or (high is not None and number > high):
            raise InputError(f"parameter {name}: {value!r} outside [{low}, {high}]")


def declare_defaults(
    node: _DeclaresParameters,
    package: str,
    node_name: str,
    ranges: dict[str, Range] | None = None,
) -> dict[str, Any]:
    """Declare every default of ``node_name`` on ``node``; return the values in effect.

    Values given on the command line or in a ``--params-file`` override the defaults, and
    the returned dict holds what the node will actually use. An override of the wrong type,
    or a number outside its entry of ``ranges`` (``{name: (low, high)}``, either bound may be
    ``None``), raises :class:`InputError` naming the parameter.
    """
    values = {}
    for name, default in node_defaults(package, node_name).items():
        try:
            values[name] = node.declare_parameter(name, default).value
        except Exception as err:  # rclpy's InvalidParameterTypeException and kin
            raise InputError(f"parameter {name}: {err}") from None
        if ranges and name in ranges:
            check_range(name, values[name], ranges[name])
    return values
