"""Fixtures for integration tests that talk to the suite's nodes over DDS.

Each node under test runs as a separate process started from its installed executable
(``install/<pkg>/lib/<pkg>/<exe>``, the file ``ros2 run`` executes). Processes are ended by
PID: SIGINT first, SIGKILL after a timeout, so no test leaves an orphan behind. DDS
discovery stays on loopback and every test session gets its own ``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from wam_description.node_process import NodeProcess, installed_executable
from wam_description.node_support import ServiceCallError, call_service

WORKSPACE = Path(__file__).resolve().parents[1]
INSTALL = WORKSPACE / "install"

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Factory: ``start_node(package, executable, *args)`` starts a node process."""
    started: list[NodeProcess] = []

    def start(package: str, executable: str, *args: str) -> NodeProcess:
        node = NodeProcess(INSTALL, package, executable, list(args), tmp_path)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture
def run_executable() -> Callable[..., subprocess.CompletedProcess]:
    """``run_executable(package, executable, *args, timeout=120)``: run an installed
    executable (an example, a tool) to completion, its output captured."""

    def run(
        package: str, executable: str, *args: str, timeout: float = 120.0
    ) -> subprocess.CompletedProcess:
        command = [str(installed_executable(INSTALL, package, executable)), *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout)

    return run


@pytest.fixture(scope="session")
def rclpy_context() -> Iterator[None]:
    import rclpy

    rclpy.init()
    yield
    rclpy.shutdown()


@pytest.fixture
def ros_node(rclpy_context: None) -> Iterator[Any]:
    """A client-side rclpy node for the test itself."""
    import rclpy

    node = rclpy.create_node(f"test_client_{os.getpid()}_{time.monotonic_ns()}")
    yield node
    node.destroy_node()


@pytest.fixture
def service_caller(ros_node: Any) -> Callable[..., Any]:
    """``service_caller(SrvType, name, request)`` → response, over DDS."""

    def call(srv_type: Any, name: str, request: Any, timeout: float = 30.0) -> Any:
        try:
            return call_service(ros_node, srv_type, name, request, timeout)
        except ServiceCallError as err:
            pytest.fail(str(err))

    return call
