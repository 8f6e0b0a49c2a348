"""``node_container``: several of the suite's nodes in one process, on one EventsExecutor.

The Python counterpart of rclcpp's component container: ``node_container --nodes
wam_drivers.stg_driver_node:StgDriverNode wam_hybrid_control.controller_node:ControllerNode
--ros-args --params-file …``. The nodes stay separate ROS nodes that talk over topics (each
with its own name, parameters and diagnostics); sharing the process and the executor halves
the loop's latency and CPU on this machine (``../shared/research/rclpy_1khz.md``), which is
what lets the lockstep loop run faster than real time. Loop messages between its nodes are
delivered in-process (:mod:`wam_description.intra_process`, as rclcpp's intra-process
communication does) and still published over DDS for every other process. Parameter files
are keyed by node name, so one file may hold several nodes' sections.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rclpy.experimental import EventsExecutor
from rclpy.utilities import remove_ros_args

from wam_description import intra_process
from wam_description.node_support import run_node


def node_class(spec: str) -> type:
    """The class of ``package.module:Class``."""
    module, _, name = spec.partition(":")
    if not name:
        raise SystemExit(f"error: {spec!r} is not module:Class")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise SystemExit(f"error: cannot load node {spec!r}: {err}") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", nargs="+", required=True, metavar="MODULE:CLASS")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    intra_process.enable()
    run_node(*(node_class(spec) for spec in args.nodes), executor_factory=EventsExecutor)
