"""Small pieces every node of the suite shares: start-up/shutdown, names and diagnostics.

This is the only module of wam_description that imports rclpy; the model and the
mathematics stay ROS-free.

Shutdown: rclpy's own SIGINT handler shuts the context down at once, while callbacks may still
run (timers then die with "[FATAL] Exception in 'timers' callback"). :func:`run_node` installs
no rclpy handler instead: SIGINT/SIGTERM set a flag, the spin loop (``spin_once`` with a
timeout, which the EventsExecutor needs) ends, and the executor, the node and the context are
taken down in that order, so the process exits with status 0, no traceback, and its Fast DDS
shared memory released.
"""

from __future__ import annotations

import gc
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.timer import Timer
from rclpy.utilities import remove_ros_args

from wam_description import diagnostics, intra_process
from wam_description.names import DIAGNOSTICS_TOPIC, HARDWARE_ID
from wam_description.rejections import InputError, RejectionCounter

SPIN_TIMEOUT = 0.1  # s: how soon a shutdown from outside (rclpy.ok) is noticed

# QoS of the 1 kHz loop's topics, the same for every node. Published: RELIABLE, KEEP_LAST 1000,
# so a RELIABLE reader that falls behind by up to a second of the loop loses nothing (ros2 bag
# record adapts to RELIABLE and records every message; the main job's recorder on a loaded
# machine was seen to fall 110 messages behind; best-effort depth-1 readers get the newest).
LOOP_PUBLISHED = QoSProfile(
    depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
# QoS of a state that changes rarely and that late subscribers must get (robot_description,
# /tf_static, the driver's output state): the last value, reliable, kept for late joiners.
LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


# Fast DDS publishes from the publishing thread instead of handing every sample to a flow
# controller thread (the rmw_fastrtps default, ASYNCHRONOUS): one thread wake-up less per
# message. Measured here, the lockstep loop ran 1.45x faster and the simulator needed 40 %
# less CPU per cycle (benchmarks/bench_system.py). Set for every node and script process
# before rclpy starts; the environment overrides it.
PUBLICATION_MODE = ("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")


def _init_rclpy() -> None:
    """rclpy with the ROS arguments of ``sys.argv``, no signal handlers of its own, and
    :data:`PUBLICATION_MODE` unless the environment sets one."""
    os.environ.setdefault(*PUBLICATION_MODE)
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)


def loop_received(depth: int = 1) -> QoSProfile:
    """QoS of a loop subscription: BEST_EFFORT (matches any publisher), newest ``depth``."""
    return QoSProfile(
        depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
    )


# Interfaces every rclpy node has; log_interfaces leaves them out.
_STANDARD_TOPICS = ("/rosout", "/parameter_events")
_PARAMETER_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "get_type_description",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
)


class LoopLogger:
    """A node's logger for the processes of the 1 kHz loop: rcutils logging (console and
    /rosout, the node's logger name and level) without rclpy's caller lookup.

    ``Node.get_logger().info(...)`` finds its caller through ``inspect.getframeinfo`` and
    ``realpath`` on every call: 2.4–3.7 ms a call measured here (the first one 100 ms), so
    one warning made the loop miss 3 cycles, and the driver's first missed-cycle warnings
    tripped its watchdog. This passes the caller's function, file and line from its frame
    to the same rcutils call rclpy makes (``rclpy_logging_rcutils_log``).
    """

    def __init__(self, node: Node) -> None:
        self.name = node.get_logger().name

    def _log(self, severity: LoggingSeverity, message: str) -> None:
        caller = sys._getframe(2)
        _rclpy.rclpy_logging_rcutils_log(
            severity, self.name, message, caller.f_code.co_name, caller.f_code.co_filename,
            caller.f_lineno,
        )  # fmt: skip

    def info(self, message: str) -> None:
        self._log(LoggingSeverity.INFO, message)

    def warning(self, message: str) -> None:
        self._log(LoggingSeverity.WARN, message)

    def error(self, message: str) -> None:
        self._log(LoggingSeverity.ERROR, message)


class LogThrottle:
    """True at most once per ``period`` s: guards a log call on a 1 kHz path, where under
    load the same warning comes every cycle. Ask it first: ``if self.late_log(): log(...)``.

    rclpy's own ``throttle_duration_sec`` finds its caller (as :class:`LoopLogger`
    explains) on every call, also when it then drops the message: those throttled warnings
    took half of the loop's CPU under load, which kept it late.
    """

    def __init__(self, period: float = 1.0) -> None:
        self.period = float(period)
        self._next = -math.inf

    def __call__(self) -> bool:
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period
        return True


_STOP = threading.Event()  # set by SIGINT/SIGTERM in a run_node process


def _stop_on_signals(stopped: Future) -> None:
    """SIGINT and SIGTERM set the stop event and complete ``stopped``, the future the
    executor spins on (Python handlers: no exception inside callbacks). The future matters:
    an EventsExecutor kept busy by an overdue timer (a real-time loop on a loaded machine)
    does not return at its timeout, only when the future completes."""

    def handler(signum: int, frame: Any) -> None:
        _STOP.set()
        if not stopped.done():
            stopped.set_result(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def stop_requested() -> bool:
    """True once the process was asked to stop: a callback that runs long (a service that
    collects data) checks it and returns early, so the node can shut down."""
    return _STOP.is_set()


def _freeze_startup_objects() -> None:
    """Collect the start-up's garbage once, then keep the objects that remain (modules, the
    nodes, the model) out of every later collection (``gc.freeze``, as CPython's documentation
    suggests for long-running processes): a full collection over them took 38 ms of the
    loop's thread here, 38 missed cycles at 1 kHz."""
    gc.collect()
    gc.freeze()


def run_node(*make_nodes: Callable[[], Node], executor_factory=SingleThreadedExecutor) -> None:
    """``main()`` body of a node executable: init, spin until SIGINT/SIGTERM, clean shutdown.

    Several ``make_nodes`` share the process and one executor (as ROS 2 composition does):
    each stays a separate node talking over topics. ROS arguments (``--ros-args -r
    __ns:=/ns -p name:=value ...``) are taken from ``sys.argv``. A bad parameter
    (:class:`InputError` from a node's constructor) stops the process with one line on stderr
    and exit status 2; a signal ends it with status 0.
    """
    _init_rclpy()
    stopped = Future()
    _stop_on_signals(stopped)
    nodes: list[Node] = []
    executor = None
    try:
        try:
            for make_node in make_nodes:
                nodes.append(make_node())
        except InputError as err:  # bad parameters: one clear line, no traceback
            print(f"error: {err}", file=sys.stderr)
            raise SystemExit(2) from None
        in_process = intra_process.connect()
        if in_process:
            nodes[0].get_logger().info(f"delivered in-process: {', '.join(in_process)}")
        executor = executor_factory()
        for node in nodes:
            executor.add_node(node)
        _freeze_startup_objects()
        while not stopped.done() and rclpy.ok():  # in the executor's loop, back now and then
            executor.spin_until_future_complete(stopped, timeout_sec=SPIN_TIMEOUT)
    except ExternalShutdownException:
        pass
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()


def _interrupt(signum: int, frame: Any) -> None:
    """A script's SIGINT/SIGTERM: the stop request (:func:`stop_requested`), then
    KeyboardInterrupt. Raised while an EventsExecutor converts a message for a callback, it
    comes out of the spin as a RuntimeError ("Unable to convert call argument"), which
    :func:`run_script` then also takes as the interrupt."""
    _STOP.set()
    raise KeyboardInterrupt


def run_script(main: Callable[[list[str]], None]) -> None:
    """``main()`` body of an example or tool: ``main(argv)`` with the ROS arguments removed.

    rclpy is initialised with the ROS arguments of ``sys.argv`` (so ``--ros-args -r
    __ns:=/ns`` puts the script's nodes in that namespace, like ``ros2 run``). SIGINT and
    SIGTERM raise KeyboardInterrupt in the script (rclpy installs no handler of its own), which
    ends it with status 0 and the word "interrupted" instead of a traceback; once ``main``
    has returned, further signals are ignored while rclpy shuts down.
    """
    _init_rclpy()
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        main(remove_ros_args(sys.argv)[1:])
    except (KeyboardInterrupt, ExternalShutdownException):
        print("interrupted", file=sys.stderr)
    except Exception:
        if not stop_requested():
            raise
        print("interrupted", file=sys.stderr)  # the interrupt, as an executor's error
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        rclpy.try_shutdown()


def log_interfaces(node: Node, actions: tuple[str, ...] = ()) -> None:
    """Log the node's resolved interface names (namespace and remappings applied).

    ``actions``: the names given to its action servers (rclpy does not list those).
    """
    own = node.get_fully_qualified_name()
    parameter_services = {f"{own}/{name}" for name in _PARAMETER_SERVICES}

    lines = {
        "publishes": sorted({p.topic_name for p in node.publishers} - set(_STANDARD_TOPICS)),
        "subscribes": sorted({s.topic_name for s in node.subscriptions}),
        "serves": sorted(
            {node.resolve_service_name(s.srv_name) for s in node.services} - parameter_services
        ),
        "calls": sorted({node.resolve_service_name(c.srv_name) for c in node.clients}),
        "actions": sorted(node.resolve_topic_name(a) for a in actions),
    }
    for kind, names_ in lines.items():
        if names_:
            node.get_logger().info(f"{kind}: {', '.join(names_)}")


def seconds(time: Any) -> float:
    """Seconds of a ``builtin_interfaces/Time`` or ``Duration`` (header stamps, time_from_start)."""
    return time.sec + 1e-9 * time.nanosec


class ServiceCallError(RuntimeError):
    """A service did not appear, or did not answer, within its time limit."""


REPLY_SETTLE = 0.25  # s a new client waits after its service appears, before its request


def spin_until_done(node: Node) -> Callable[[Any, float], bool]:
    """A reply waiter for :func:`call_service` that spins ``node`` (spun nowhere else)."""

    def wait(future: Any, timeout: float) -> bool:
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        return future.done()

    return wait


def poll_until_done(future: Any, timeout: float) -> bool:
    """A reply waiter for :func:`call_service` of a node that another thread spins."""
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    return future.done()


def call_service(
    node: Node,
    srv_type: Any,
    name: str,
    request: Any,
    timeout: float,
    answer_timeout: float | None = None,
    attempts: int = 1,
    wait: Callable[[Any, float], bool] | None = None,
) -> Any:
    """Wait up to ``timeout`` s for service ``name``, call it, return the response.

    Each attempt uses a new client. A new client's first request can be answered before the
    server has discovered the client's reply reader, and that reply is lost (rmw_fastrtps):
    the client therefore waits :data:`REPLY_SETTLE` s once the service has appeared, and an
    *idempotent* call may pass ``attempts`` > 1 to be retried when no answer came within
    ``answer_timeout`` s (default ``timeout``). ``wait(future, timeout) -> bool`` waits for
    the reply: by default :func:`spin_until_done` (the node must not be spinning in another
    executor meanwhile); :func:`poll_until_done` for a node another thread spins. Raises
    :class:`ServiceCallError` naming the service after the last attempt.
    """
    answer_timeout = timeout if answer_timeout is None else answer_timeout
    wait = spin_until_done(node) if wait is None else wait
    for attempt in range(1, attempts + 1):
        client = node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise ServiceCallError(f"service {name} is not available within {timeout} s")
            time.sleep(REPLY_SETTLE)
            future = client.call_async(request)
            if wait(future, answer_timeout):
                return future.result()
        finally:
            node.destroy_client(client)
        if attempt < attempts:
            node.get_logger().warning(
                f"service {name}: no answer within {answer_timeout} s, retrying "
                f"({attempt + 1} of {attempts})"
            )
    raise ServiceCallError(
        f"service {name} did not answer within {answer_timeout} s ({attempts} attempts)"
    )


def publish_diagnostics(publisher: Any, node: Node, statuses: list[diagnostics.Status]) -> None:
    """Publish ``statuses`` as one ``DiagnosticArray`` stamped now, serialized by
    :func:`wam_description.diagnostics.serialized_array` (a tenth of the loop-thread time of
    rclpy's message objects)."""
    sec, nanosec = node.get_clock().now().seconds_nanoseconds()
    publisher.publish(diagnostics.serialized_array(sec, nanosec, statuses))


def publish_rejections_periodically(
    node: Node,
    counter: RejectionCounter,
    period: float = 1.0,
    counters: dict[str, dict[str, Any] | Callable[[], dict[str, Any]]] | None = None,
) -> Timer:
    """Report ``counter`` on /diagnostics every ``period`` s (level WARN once any input failed).

    ``counters`` adds one OK status per entry, ``{status name: {key: value}}``, read at each
    report (pass live dicts, e.g. timing counters the node updates, or a function returning
    one, for values computed only when reported). Returns the timer (its
    ``timer_period_ns`` may be changed, e.g. by a live parameter).
    """
    publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
    name = node.get_fully_qualified_name()

    def publish() -> None:
        statuses = [
            diagnostics.Status(
                diagnostics.WARN if counter.total else diagnostics.OK,
                f"{name}: input validation",
                f"{counter.total} inputs rejected",
                HARDWARE_ID,
                counter.diagnostic_values(),
            )
        ]
        for title, entry in (counters or {}).items():
            values = entry() if callable(entry) else entry
            statuses.append(
                diagnostics.Status(
                    diagnostics.OK,
                    f"{name}: {title}",
                    "",
                    HARDWARE_ID,
                    [(k, str(v)) for k, v in values.items()],
                )
            )
        publish_diagnostics(publisher, node, statuses)

    return node.create_timer(period, publish)
