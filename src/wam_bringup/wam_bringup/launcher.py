"""Start the node set's processes (a layout of :mod:`wam_bringup.system`) and wait for them.

Used by the main job and the system benchmark; each process runs from its installed
executable (what ``ros2 run`` executes) and is stopped by PID (:class:`NodeProcess`).
"""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from wam_bringup.system import ProcessLaunch, loop_nodes
from wam_description.node_process import NodeProcess

UP = "publishes:"  # the log line of node_support.log_interfaces, once per node


def workspace_install() -> Path:
    """The install tree the suite's packages are in (an isolated colcon install: the parent
    of ``wam_bringup``'s prefix, found through the ament index)."""
    return Path(get_package_prefix("wam_bringup")).parent


def realtime_permitted(priority: int) -> bool:
    """Whether this user may run processes under SCHED_FIFO ``priority`` (``chrt -f``)."""
    if shutil.which("chrt") is None:
        return False
    trial = subprocess.run(["chrt", "-f", str(priority), "true"], capture_output=True)
    return trial.returncode == 0


def realtime_prefix(priority: int, say: Callable[[str], None] = print) -> tuple[str, ...]:
    """``chrt -f priority`` for the loop's processes, or nothing (with a warning) when the
    priority is 0 or not permitted (README: granting real-time priority)."""
    if priority <= 0:
        return ()
    if not realtime_permitted(priority):
        say(f"warning: SCHED_FIFO priority {priority} not permitted (README: real-time "
            "priority); the loop runs at normal priority")  # fmt: skip
        return ()
    return ("chrt", "-f", str(priority))


def start_processes(launches: list[ProcessLaunch], namespace: str, logs: Path, timeout: float,
                    say: Callable[[str], None] = print,
                    realtime: tuple[str, ...] = ()) -> list[NodeProcess]:  # fmt: skip
    """Start ``launches`` in order, each in ``namespace``, waiting until all its nodes are up;
    the processes of the loop's nodes under the command prefix ``realtime``
    (:func:`realtime_prefix`).

    Raises RuntimeError (after stopping what started) if one fails or is late.
    """
    install = workspace_install()
    loop = loop_nodes()
    remap = ["-r", f"__ns:={namespace}"] if namespace != "/" else []
    started: list[NodeProcess] = []
    deadline = time.monotonic() + timeout
    try:
        for launch in launches:
            say(f"starting {', '.join(n.executable for n in launch.nodes)}")
            overrides = launch.write_overrides(logs) if launch.shared else None
            arguments = [*launch.arguments(overrides), *remap]
            prefix = realtime if any(n.executable in loop for n in launch.nodes) else ()
            process = NodeProcess(
                install, launch.package, launch.executable, arguments, logs, prefix
            )
            started.append(process)
            while process.output().count(UP) < len(launch.nodes):
                if not process.alive() or time.monotonic() > deadline:
                    raise RuntimeError(f"{process.name} did not start:\n{process.output()}")
                time.sleep(0.1)
    except BaseException:
        stop_processes(started)
        raise
    return started


def stop_processes(processes: list[NodeProcess], timeout: float = 20.0) -> list[str]:
    """Stop in reverse start order; returns a note per process that did not exit with 0."""
    notes = []
    for process in reversed(processes):
        status = process.stop(timeout=timeout)
        if status != 0:
            notes.append(f"{process.name} exited with status {status} (log: {process.log_path})")
    return notes
