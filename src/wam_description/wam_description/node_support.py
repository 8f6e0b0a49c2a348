"""Small pieces every node of the suite shares: start-up/shutdown and diagnostics.

This is the only module of wam_description that imports rclpy; the model and the
mathematics stay ROS-free.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from wam_description.rejections import InputError, RejectionCounter

DIAGNOSTICS_TOPIC = "/diagnostics"


def run_node(make_node: Callable[[], Node], executor_factory=SingleThreadedExecutor) -> None:
    """``main()`` body of a node executable: init, spin until Ctrl-C/SIGINT, clean shutdown.

    Destroying the node and shutting rclpy down on SIGINT (instead of dying) releases the
    Fast DDS shared-memory segments, which a killed process would leak.
    """
    rclpy.init()
    node = None
    try:
        try:
            node = make_node()
        except InputError as err:  # bad parameters: one clear line, no traceback
            print(f"error: {err}", file=sys.stderr)
            raise SystemExit(2) from None
        executor = executor_factory()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def seconds(time: Any) -> float:
    """Seconds of a ``builtin_interfaces/Time`` or ``Duration`` (header stamps, time_from_start)."""
    return time.sec + 1e-9 * time.nanosec


class ServiceCallError(RuntimeError):
    """A service did not appear, or did not answer, within its time limit."""


def call_service(
    node: Node,
    srv_type: Any,
    name: str,
    request: Any,
    timeout: float,
    answer_timeout: float | None = None,
) -> Any:
    """Wait up to ``timeout`` s for service ``name``, call it once, return the response.

    ``answer_timeout`` (default ``timeout``) bounds the wait for the reply. The node must not
    be spinning in another executor meanwhile. Raises :class:`ServiceCallError`.
    """
    answer_timeout = timeout if answer_timeout is None else answer_timeout
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise ServiceCallError(f"service {name} is not available within {timeout} s")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=answer_timeout)
        if not future.done():
            raise ServiceCallError(f"service {name} did not answer within {answer_timeout} s")
        return future.result()
    finally:
        node.destroy_client(client)


def publish_rejections_periodically(
    node: Node,
    counter: RejectionCounter,
    period: float = 1.0,
    counters: dict[str, dict[str, Any]] | None = None,
) -> None:
    """Report ``counter`` on /diagnostics every ``period`` s (level WARN once any input failed).

    ``counters`` adds one OK status per entry, ``{status name: {key: value}}``, read at each
    report (pass live dicts, e.g. timing counters the node updates).
    """
    publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
    name = node.get_fully_qualified_name()

    def publish() -> None:
        statuses = [
            DiagnosticStatus(
                level=DiagnosticStatus.WARN if counter.total else DiagnosticStatus.OK,
                name=f"{name}: input validation",
                message=f"{counter.total} inputs rejected",
                hardware_id="wam",
                values=[KeyValue(key=k, value=v) for k, v in counter.diagnostic_values()],
            )
        ]
        for title, values in (counters or {}).items():
            statuses.append(
                DiagnosticStatus(
                    level=DiagnosticStatus.OK,
                    name=f"{name}: {title}",
                    hardware_id="wam",
                    values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
                )
            )
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = node.get_clock().now().to_msg()
        publisher.publish(msg)

    node.create_timer(period, publish)
