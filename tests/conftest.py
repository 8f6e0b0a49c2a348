"""Fixtures for integration tests that talk to the suite's nodes over DDS.

Each node under test runs as a separate process started from its installed executable
(``install/<pkg>/lib/<pkg>/<exe>``, the file ``ros2 run`` executes). Processes are ended by
PID: SIGINT first, SIGKILL after a timeout, so no test leaves an orphan behind. DDS
discovery stays on loopback and every test session gets its own ``ROS_DOMAIN_ID``.

Every test runs in its own ROS namespace (``namespace`` fixture): the nodes it starts, the
executables it runs and its client node all resolve the suite's relative names there, so a
test never talks to a node another test started or is still stopping.
"""

from __future__ import annotations

import itertools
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
_NAMESPACES = itertools.count()


@pytest.fixture
def namespace() -> str:
    """This test's own ROS namespace, e.g. ``/test_4711_3``."""
    return f"/test_{os.getpid()}_{next(_NAMESPACES)}"


def in_namespace(args: tuple[str, ...], namespace: str) -> list[str]:
    """``args`` followed by the ROS arguments that put a process's nodes in ``namespace``."""
    return [*args, "--ros-args", "-r", f"__ns:={namespace}"]


@pytest.fixture
def start_node(tmp_path: Path, namespace: str) -> Iterator[Callable[..., NodeProcess]]:
    """Factory: ``start_node(package, executable, *args)`` starts a node process in the
    test's namespace."""
    started: list[NodeProcess] = []

    def start(package: str, executable: str, *args: str) -> NodeProcess:
        node = NodeProcess(INSTALL, package, executable, in_namespace(args, namespace), tmp_path)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture
def run_executable(namespace: str) -> Callable[..., subprocess.CompletedProcess]:
    """``run_executable(package, executable, *args, timeout=120)``: run an installed
    executable (an example, a tool) to completion in the test's namespace, output captured."""

    def run(
        package: str, executable: str, *args: str, timeout: float = 120.0
    ) -> subprocess.CompletedProcess:
        command = [
            str(installed_executable(INSTALL, package, executable)),
            *in_namespace(args, namespace),
        ]
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout)

    return run


@pytest.fixture(scope="session")
def rclpy_context() -> Iterator[None]:
    import rclpy

    rclpy.init()
    yield
    rclpy.shutdown()


@pytest.fixture
def ros_node(rclpy_context: None, namespace: str) -> Iterator[Any]:
    """A client-side rclpy node for the test itself, in the test's namespace."""
    import rclpy

    node = rclpy.create_node(
        f"test_client_{os.getpid()}_{time.monotonic_ns()}", namespace=namespace
    )
    yield node
    node.destroy_node()


@pytest.fixture
def service_caller(ros_node: Any) -> Callable[..., Any]:
    """``service_caller(SrvType, name, request)`` → response, over DDS; retried once when no
    answer comes (the services tested are idempotent; pass ``attempts=1`` otherwise)."""

    def call(
        srv_type: Any, name: str, request: Any, timeout: float = 30.0, attempts: int = 2
    ) -> Any:
        try:
            return call_service(ros_node, srv_type, name, request, timeout, attempts=attempts)
        except ServiceCallError as err:
            pytest.fail(str(err))

    return call


class ParameterClient:
    """``ros2 param set/describe`` over DDS for the test: the standard parameter services."""

    def __init__(self, call: Callable[..., Any]) -> None:
        self.call = call

    def set(self, node_name: str, **values: Any) -> list[Any]:
        """Set ``values`` on node ``node_name`` (in the test's namespace), one by one, as
        ``ros2 param set`` does; returns the ``SetParametersResult`` of each."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        return self.call(SetParameters, f"{node_name}/set_parameters", request).results

    def describe(self, node_name: str, *names: str) -> list[Any]:
        from rcl_interfaces.srv import DescribeParameters

        request = DescribeParameters.Request(names=list(names))
        return self.call(
            DescribeParameters, f"{node_name}/describe_parameters", request
        ).descriptors


@pytest.fixture
def parameters(service_caller: Callable[..., Any]) -> ParameterClient:
    return ParameterClient(service_caller)


def write_jr3_calibration(path: Path) -> Path:
    """A JR3 calibration file with the simulator's own pawn and bias (its defaults in
    config/wam_sim.yaml and payloads.yaml: ``wam_sim.sensors.exact_calibration``), so
    compensation is exact without a calibration run and no test reads a file another run
    left in ~/.ros."""
    from wam_description.parameters import node_defaults
    from wam_drivers import calibration_file
    from wam_drivers.gravity_compensation import PayloadCalibration
    from wam_sim.sensors import exact_calibration

    bias = node_defaults("wam_sim", "sim_node")["sensor_bias"]
    calibration = PayloadCalibration(*exact_calibration("pawn", bias))
    calibration_file.write(path, calibration, "pawn", {"source": "tests/conftest.py"})
    return path


@pytest.fixture
def jr3_calibration() -> Callable[[Path], Path]:
    """:func:`write_jr3_calibration`, for tests."""
    return write_jr3_calibration


@pytest.fixture
def calibrated_ros_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``ROS_HOME`` of this test only, holding the exact JR3 calibration (jr3_node loads
    ``$ROS_HOME/wam_drivers/jr3_calibration_pawn.yaml``): a run with ``--calibration skip``
    compensates exactly and never reads what another run left in ~/.ros."""
    home = tmp_path / "ros_home"
    monkeypatch.setenv("ROS_HOME", str(home))
    write_jr3_calibration(home / "wam_drivers" / "jr3_calibration_pawn.yaml")
    return home
