"""Every installed executable stops on SIGINT with exit status 0: no traceback, no FATAL.

Nodes are interrupted once they are up (their interface log line appeared); examples and
tools are interrupted while they run (or have already finished, with status 0). The list is
read from the install tree, so a new executable is covered without touching this test.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

INSTALL = Path(__file__).resolve().parents[1] / "install"

READY_TIMEOUT = 30.0  # s until a node has logged its interfaces
SCRIPT_RUN_TIME = 2.0  # s an example or tool runs before it is interrupted


# Further ways to start an executable that have their own shutdown path.
VARIANTS = {("wam_sim", "sim_node"): [("-p", "timing_mode:=real_time")]}


def installed_executables() -> list[tuple[str, str, tuple[str, ...]]]:
    found = sorted(
        (path.parent.name, path.name)
        for path in INSTALL.glob("*/lib/*/*")
        if path.is_file() and path.parent.parent.parent.name == path.parent.name
    )
    return [
        (package, executable, ros_args)
        for package, executable in found
        for ros_args in [(), *VARIANTS.get((package, executable), [])]
    ]


def wait_until_up(process, is_node: bool) -> None:
    if not is_node:
        time.sleep(SCRIPT_RUN_TIME)
        return
    deadline = time.monotonic() + READY_TIMEOUT
    while time.monotonic() < deadline and process.alive():
        if "publishes:" in process.output() or "serves:" in process.output():
            return
        time.sleep(0.1)
    pytest.fail(f"node did not come up:\n{process.output()}")


@pytest.mark.parametrize(("package", "executable", "ros_args"), installed_executables())
def test_sigint_stops_cleanly(
    start_node, tmp_path: Path, package: str, executable: str, ros_args: tuple[str, ...]
):
    is_node = executable.endswith("_node")
    args = () if is_node else ("--output-dir", str(tmp_path / "out"))
    if ros_args:
        args = (*args, "--ros-args", *ros_args)
    process = start_node(package, executable, *args)
    wait_until_up(process, is_node)
    status = process.stop(timeout=15.0)
    output = process.log_path.read_text(errors="replace")
    assert status == 0, output
    assert "Traceback" not in output and "FATAL" not in output, output
