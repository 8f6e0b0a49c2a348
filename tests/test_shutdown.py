"""Every installed executable stops on SIGINT with exit status 0: no traceback, no FATAL.

Nodes are interrupted once they are up (their interface log line appeared); examples and
tools once their main runs (``run_script`` has installed its SIGTERM handler: before that,
during the imports, Python's own start-up is still going on), while they work or after they
finished (status 0 either way). The list is
read from the install tree, so a new executable is covered without touching this test. The
processes an executable started (run_task's nodes, compare_laws' run_task) must end with it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

INSTALL = Path(__file__).resolve().parents[1] / "install"

READY_TIMEOUT = 30.0  # s until a node has logged its interfaces
SCRIPT_RUN_TIME = 1.0  # s an example or tool runs its main before it is interrupted
STOP_TIMEOUT = 30.0  # s from SIGINT to exit (a tool may first stop the nodes it started)
SIGTERM_CAUGHT = 1 << 14  # bit of signal 15 in /proc/PID/status SigCgt


def catches_sigterm(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) & SIGTERM_CAUGHT)


# ROS arguments of each start: one start without any unless listed; each further entry is a
# way to start the executable with a shutdown path of its own. ``{tmp}``: a scratch directory.
ROS_ARGUMENTS = {
    ("wam_sim", "sim_node"): [(), ("-p", "timing_mode:=real_time")],
    ("wam_bringup", "bag_recorder"): [("-p", "output:={tmp}/bag", "-p", "topics:=[/clock]")],
}
# Arguments of examples and tools besides --output-dir ({tmp}: the scratch directory).
SCRIPT_ARGUMENTS = {("wam_bringup", "analyze_run"): ("{tmp}/bag",)}
# Tools without an output folder, with their arguments (instead of --output-dir).
TOOL_ARGUMENTS = {("wam_bringup", "hold_cpu_latency"): ("--microseconds", "0")}
# Executables that are nodes but not named *_node, with the arguments they need.
NODE_ARGUMENTS = {
    ("wam_bringup", "node_container"): ("--nodes", "wam_interp.interp_node:InterpNode"),
    ("wam_bringup", "bag_recorder"): (),
}


def installed_executables() -> list[tuple[str, str, tuple[str, ...]]]:
    found = sorted(
        (path.parent.name, path.name)
        for path in INSTALL.glob("*/lib/*/*")
        if path.is_file() and path.parent.parent.parent.name == path.parent.name
    )
    return [
        (package, executable, ros_args)
        for package, executable in found
        for ros_args in ROS_ARGUMENTS.get((package, executable), [()])
    ]


def write_small_bag(path: Path) -> None:
    """A bag of a few /clock messages, for the analysis tool to read."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from wam_bringup.bag import BagWriter

    bag = BagWriter(path)
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for k in range(3):
        bag.write("/clock", k, serialize_message(Clock()))
    bag.close()


def descendants(pid: int) -> list[int]:
    """The processes ``pid`` started, and theirs (from /proc)."""
    parents: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        children = parents.get(todo.pop(), [])
        found += children
        todo += children
    return found


def left_running(pids: list[int], timeout: float = 15.0) -> list[int]:
    """Those of ``pids`` still running after ``timeout`` s (then ended: SIGINT, SIGKILL)."""
    deadline = time.monotonic() + timeout
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in alive if Path(f"/proc/{p}").exists()]
    for sig in (signal.SIGINT, signal.SIGKILL):
        for p in alive:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, sig)
        time.sleep(2.0)
    return alive


def wait_until_up(process, is_node: bool) -> None:
    deadline = time.monotonic() + READY_TIMEOUT
    while time.monotonic() < deadline and process.alive():
        if is_node and ("publishes:" in process.output() or "serves:" in process.output()):
            return
        if not is_node and catches_sigterm(process.pid):
            time.sleep(SCRIPT_RUN_TIME)
            return
        time.sleep(0.05)
    if is_node or process.alive():
        pytest.fail(f"did not come up:\n{process.output()}")


@pytest.mark.parametrize(("package", "executable", "ros_args"), installed_executables())
def test_sigint_stops_cleanly(
    start_node, tmp_path: Path, package: str, executable: str, ros_args: tuple[str, ...]
):
    is_node = executable.endswith("_node") or (package, executable) in NODE_ARGUMENTS
    if is_node:
        args = NODE_ARGUMENTS.get((package, executable), ())
    elif (package, executable) in TOOL_ARGUMENTS:
        args = TOOL_ARGUMENTS[package, executable]
    else:
        extra = SCRIPT_ARGUMENTS.get((package, executable), ())
        args = ("--output-dir", str(tmp_path / "out"), *(a.format(tmp=tmp_path) for a in extra))
    if executable == "analyze_run":
        write_small_bag(tmp_path / "bag")
    if ros_args:
        args = (*args, "--ros-args", *(a.format(tmp=tmp_path) for a in ros_args))
    process = start_node(package, executable, *args)
    wait_until_up(process, is_node)
    children = descendants(process.pid)
    status = process.stop(timeout=STOP_TIMEOUT)
    output = process.log_path.read_text(errors="replace")
    assert status == 0, output
    assert "Traceback" not in output and "FATAL" not in output, output
    assert not left_running(children), f"processes it started outlived it:\n{output}"


OVERDUE_NODE = """
import time
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from wam_description.node_support import run_node

class Overdue(Node):
    def __init__(self):
        super().__init__("overdue_node")
        self.create_timer(1e-3, self.work)
        self.get_logger().info("publishes: nothing (up)")

    def work(self):
        end = time.perf_counter() + 3e-3  # every callback makes the next one overdue
        while time.perf_counter() < end:
            pass

run_node(Overdue, executor_factory=EventsExecutor)
"""


def sigint_python(code: str, log: Path) -> tuple[int, float]:
    """Run ``python -c code`` until it prints "(up)", SIGINT it: (exit status, seconds)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    with log.open("wb") as out:
        process = subprocess.Popen(
            [sys.executable, "-c", code], stdout=out, stderr=subprocess.STDOUT, env=env
        )
    try:
        deadline = time.monotonic() + READY_TIMEOUT
        while "(up)" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        start = time.monotonic()
        os.kill(process.pid, signal.SIGINT)
        status = process.wait(STOP_TIMEOUT)
        return status, time.monotonic() - start
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_sigint_stops_a_node_whose_timer_is_always_overdue(tmp_path: Path):
    """An EventsExecutor kept busy by an overdue timer (a real-time loop on a loaded machine)
    does not return at its spin timeout: run_node's signal handler completes the future it
    spins on instead."""
    log = tmp_path / "overdue.log"
    status, stopped_in = sigint_python(OVERDUE_NODE, log)
    assert status == 0, log.read_text()
    assert stopped_in < 3.0, f"SIGINT took {stopped_in:.1f} s"


BUSY_SCRIPT = """
import time
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from wam_description.node_support import run_script

def main(argv):
    node = Node("busy_script")
    pub = node.create_publisher(JointState, "busy", 100)
    node.create_subscription(JointState, "busy", lambda m: None, 100)
    msg = JointState(name=["a", "b", "c", "d"], position=[1.0] * 4)
    node.create_timer(1e-4, lambda: pub.publish(msg))  # the spin converts messages non-stop
    executor = EventsExecutor()
    executor.add_node(node)
    print("(up)", flush=True)
    while True:
        executor.spin_once(timeout_sec=0.1)

run_script(main)
"""


def test_sigint_stops_a_script_while_its_executor_converts_a_message(tmp_path: Path):
    """A KeyboardInterrupt raised while an EventsExecutor converts a message for a callback
    comes out of the spin as a RuntimeError: run_script takes it as the interrupt (status 0).
    Several tries, as the signal lands there in about a third of them."""
    for attempt in range(6):
        log = tmp_path / f"busy{attempt}.log"
        status, _ = sigint_python(BUSY_SCRIPT, log)
        assert status == 0, log.read_text()
        assert "Traceback" not in log.read_text()
