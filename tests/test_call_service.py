"""The shared service call (wam_description.node_support.call_service) over DDS: a reply that
never comes is retried for an idempotent call, and the last failure names the service."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from wam_description.node_support import ServiceCallError, call_service, poll_until_done

SERVICE = "flaky_trigger"


class LateFirstAnswer:
    """A server (spun in its own thread) whose first answer comes after ``delay`` s."""

    def __init__(self, namespace: str, delay: float) -> None:
        self.node = rclpy.create_node("late_first_answer", namespace=namespace)
        self.node.create_service(Trigger, SERVICE, self.on_request)
        self.delay, self.requests = delay, 0
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self.spin, daemon=True)
        self.thread.start()

    def spin(self) -> None:
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def on_request(self, request: Trigger.Request, response: Trigger.Response):
        self.requests += 1
        if self.requests == 1:
            time.sleep(self.delay)  # the caller has given up on this one
        response.success, response.message = True, f"answer {self.requests}"
        return response

    def close(self) -> None:
        self.running = False
        self.thread.join(5.0)
        self.executor.remove_node(self.node)
        self.node.destroy_node()


@pytest.fixture
def late_server(ros_node, namespace):
    server = LateFirstAnswer(namespace, delay=1.5)
    yield server
    server.close()


def test_an_idempotent_call_is_retried_after_a_lost_answer(ros_node, late_server):
    reply = call_service(ros_node, Trigger, SERVICE, Trigger.Request(), 20.0, 1.0, attempts=2)
    assert reply.success and reply.message == "answer 2"
    assert late_server.requests == 2


def test_the_last_failure_names_the_service_and_the_attempts(ros_node, late_server):
    with pytest.raises(ServiceCallError, match=rf"service {SERVICE} did not answer within 1.0 s"):
        call_service(ros_node, Trigger, SERVICE, Trigger.Request(), 20.0, 1.0, attempts=1)
    assert late_server.requests == 1


def test_a_missing_service_is_reported_without_a_request(ros_node):
    with pytest.raises(ServiceCallError, match="service nobody_serves_this is not available"):
        call_service(ros_node, Trigger, "nobody_serves_this", Trigger.Request(), 0.5)


def test_a_node_spun_by_another_thread_polls_for_its_answer(ros_node, late_server):
    executor = SingleThreadedExecutor()
    executor.add_node(ros_node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        reply = call_service(
            ros_node, Trigger, SERVICE, Trigger.Request(), 20.0, 1.0, 3, poll_until_done
        )
    finally:
        stop.set()
        spinner.join(5.0)
        executor.remove_node(ros_node)
    assert reply.message == "answer 2"
