"""Running a joint-level commanding tool against ``stg_driver_node`` (``pose_sequence``,
``identify_ripple``): enable the driver's outputs, run the tool's node until it is done or its
wall-clock limit, then disable the outputs (unless asked to leave them on)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from std_srvs.srv import SetBool

from wam_description import names
from wam_description.node_support import ServiceCallError, call_service

SERVICE_TIMEOUT = 20.0  # s for wam/driver/enable to appear and answer


def set_outputs(node: Node, on: bool, timeout: float = SERVICE_TIMEOUT) -> None:
    """``wam/driver/enable`` (retried once: the call is idempotent); exits with a one-line
    error when the driver does not answer."""
    request = SetBool.Request(data=on)
    try:
        response = call_service(
            node, SetBool, names.DRIVER_ENABLE_SERVICE, request, timeout, attempts=2
        )
    except ServiceCallError as err:
        sys.exit(f"error: {err}: start stg_driver_node")
    print(f"{node.get_name()}: driver: {response.message}", flush=True)


def drive(
    node: Node,
    start: Callable[[], None],
    done: Callable[[], bool],
    timeout: float,
    keep_enabled: bool,
) -> bool:
    """Enable the outputs, ``start()``, spin ``node`` until ``done()`` or ``timeout`` s, then
    disable the outputs unless ``keep_enabled``. Returns whether it is done."""
    set_outputs(node, True)
    start()
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    executor.remove_node(node)
    if not keep_enabled:
        set_outputs(node, False)
    return done()
