"""Node parameters: defaults from each package's YAML file, descriptors, live changes.

Every package keeps its nodes' defaults in ``config/<package>.yaml`` (the standard ROS 2
parameter-file layout, ``<node_name>: ros__parameters: {...}``), installed to
``share/<package>/config``: the one place a default lives; ``--ros-args --params-file`` and
``-p name:=value`` override it. Each node module describes its parameters once, as a
``{name: Spec}`` table (description, range, choices, read-only), in the spirit of
generate_parameter_library; :class:`LiveParameters` declares them with standard ROS 2
descriptors (so ``ros2 param describe`` shows them) and keeps them live: ``ros2 param set``
runs the same checks as start-up and either applies the value or refuses it with the reason.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import yaml
from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from wam_description.rejections import InputError, RejectionCounter

Range = tuple[float | None, float | None]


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


@dataclass(frozen=True)
class Spec:
    """What a parameter means and which values it takes (its default lives in the YAML file).

    ``low``/``high`` bound every number of the value (scalars and arrays alike; either bound
    may be ``None``); ``choices`` lists the allowed strings; ``read_only`` marks a parameter
    whose change the node cannot honour while running (set it at start-up instead).
    """

    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def check(self, name: str, value: Any) -> None:
        """Raise :class:`InputError` naming the parameter unless ``value`` is allowed."""
        if self.choices and value not in self.choices:
            raise InputError(f"parameter {name}: {value!r} is not one of {list(self.choices)}")
        numbers = value if isinstance(value, list | tuple) else [value]
        if any(isinstance(x, float) and not math.isfinite(x) for x in numbers):
            raise InputError(f"parameter {name}: {value!r} is not finite")
        check_range(name, value, (self.low, self.high))

    def descriptor(self, name: str, default: Any) -> ParameterDescriptor:
        """The ROS 2 descriptor ``ros2 param describe`` shows (range, constraints, read-only)."""
        constraints = []
        if self.low is not None or self.high is not None:
            constraints.append(f"every value in [{self.low}, {self.high}]")
        if self.choices:
            constraints.append(f"one of {list(self.choices)}")
        descriptor = ParameterDescriptor(
            name=name,
            description=self.description,
            additional_constraints="; ".join(constraints),
            read_only=self.read_only,
        )
        if self.low is not None and self.high is not None:
            if isinstance(default, bool):
                pass
            elif isinstance(default, int):
                descriptor.integer_range = [
                    IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)
                ]
            elif isinstance(default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=self.low, to_value=self.high, step=0.0)
                ]
        return descriptor


def _kind(value: Any) -> tuple[str, str | None]:
    """("scalar", type) or ("array", element type or None when empty) of a parameter value."""
    if isinstance(value, list | tuple | array.array):
        return ("array", type(value[0]).__name__ if len(value) else None)
    return ("scalar", type(value).__name__)


def _plain(value: Any) -> Any:
    """Arrays as lists (rclpy hands set_parameters arrays over as ``array.array``)."""
    return list(value) if isinstance(value, array.array) else value


class _ParameterNode(Protocol):
    def declare_parameter(self, name: str, value: Any = ...) -> Any: ...

    def set_descriptor(self, name: str, descriptor: Any) -> Any: ...

    def describe_parameter(self, name: str) -> Any: ...

    def add_pre_set_parameters_callback(self, callback: Callable[[list[Any]], Any]) -> None: ...

    def add_on_set_parameters_callback(self, callback: Callable[[list[Any]], Any]) -> None: ...

    def get_logger(self) -> Any: ...


class LiveParameters:
    """A node's parameters: declared once with descriptors, validated, and live.

    At construction every parameter of ``node_name``'s section in ``config/<package>.yaml`` is
    declared with its :class:`Spec` (each must have one, and each spec a default), the values
    in effect (defaults, overridden by the command line or a params file) are checked, and
    ``apply(values)`` is called with all of them. Afterwards each ``ros2 param set`` (or
    ``set_parameters`` call) is checked the same way and handed to ``apply`` with the full
    candidate set; a refused change (:class:`InputError` from a check or from ``apply``) leaves
    every value as it was, is counted in ``rejections`` (kind ``parameter``) and its reason is
    returned to the caller. ``apply`` must validate before it changes anything.

    Raises :class:`InputError` at start-up for a bad value, so ``run_node`` prints one line.
    """

    def __init__(
        self,
        node: _ParameterNode,
        package: str,
        node_name: str,
        specs: Mapping[str, Spec],
        apply: Callable[[dict[str, Any]], None] | None = None,
        rejections: RejectionCounter | None = None,
    ) -> None:
        defaults = node_defaults(package, node_name)
        missing, extra = set(defaults) - set(specs), set(specs) - set(defaults)
        if missing or extra:
            raise KeyError(
                f"{package}/{node_name}: parameters without a Spec {sorted(missing)}, "
                f"Specs without a default in config/{package}.yaml {sorted(extra)}"
            )
        self.specs = dict(specs)
        self._types = {name: _kind(default) for name, default in defaults.items()}
        self._logger = node.get_logger()
        self._apply = apply
        self._rejections = rejections
        self.values: dict[str, Any] = {}
        for name, default in defaults.items():
            # Declared plain first, so a bad override is reported by the Spec's own check;
            # the full descriptor (range, read-only) is attached once the value passed it.
            try:
                value = node.declare_parameter(name, default).value
            except Exception as err:  # rclpy's InvalidParameterTypeException and kin
                raise InputError(f"parameter {name}: {err}") from None
            self._check(name, value)
            descriptor = specs[name].descriptor(name, default)
            descriptor.type = node.describe_parameter(name).type
            node.set_descriptor(name, descriptor)
            self.values[name] = value
        if apply is not None:
            apply(dict(self.values))
        node.add_pre_set_parameters_callback(self._screen)
        node.add_on_set_parameters_callback(self._on_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _check(self, name: str, value: Any) -> None:
        """The Spec's check, after the type check rclpy makes too (so no check sees a string
        where a number belongs)."""
        kind, expected = _kind(value), self._types[name]
        if kind != expected and not (kind[1] is None and expected[0] == "array"):
            shape, element = expected
            wanted = f"a list of {element}" if shape == "array" else f"a {element}"
            raise InputError(f"parameter {name}: {value!r} is not {wanted}")
        self.specs[name].check(name, _plain(value))

    def _refused(self, err: InputError) -> None:
        if self._rejections is not None:
            self._rejections.count("parameter")
        self._logger.warning(f"refused parameter change: {err}")

    def _screen(self, parameters: list[Any]) -> list[Any]:
        """Pre-set hook: log and count values the Specs refuse, including those that the
        descriptor's range then refuses before :meth:`_on_set` sees them."""
        for p in parameters:
            if p.name in self.specs:
                try:
                    self._check(p.name, p.value)
                except InputError as err:
                    self._refused(err)
        return parameters

    def _on_set(self, parameters: list[Any]) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in parameters if p.name in self.specs}
        try:
            for name, value in changes.items():
                self._check(name, value)  # refusals already counted by _screen
        except InputError as err:
            return SetParametersResult(successful=False, reason=str(err))
        candidate = {**self.values, **changes}
        try:
            if changes and self._apply is not None:
                self._apply(dict(candidate))
        except InputError as err:
            self._refused(err)
            return SetParametersResult(successful=False, reason=str(err))
        except Exception as err:  # a bug in apply() must not take the node down
            self._logger.error(f"applying {changes} failed: {err!r}")
            return SetParametersResult(successful=False, reason=f"internal error: {err}")
        for name, value in changes.items():
            self._logger.info(f"parameter {name} := {value!r}")
        self.values = candidate
        return SetParametersResult(successful=True)
