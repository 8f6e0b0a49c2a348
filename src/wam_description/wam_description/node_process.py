"""Start installed node executables as processes and stop them by PID.

There is no ``ros2 launch`` in a PyPI-only ROS install, so the demo and the integration tests
use this small launcher. A node runs from ``install/<pkg>/lib/<pkg>/<exe>``, the file
``ros2 run <pkg> <exe>`` executes, and is stopped with SIGINT (rclpy shuts down cleanly and
releases its Fast DDS shared memory), then SIGKILL if it has not exited after a timeout.
DDS discovery is kept on the loopback interface.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path


def installed_executable(install_dir: Path, package: str, executable: str) -> Path:
    """The file ``ros2 run <package> <executable>`` would execute."""
    path = install_dir / package / "lib" / package / executable
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: run scripts/bootstrap first")
    return path


class NodeProcess:
    """A node running in its own process, its output captured in ``log_path``."""

    def __init__(
        self,
        install_dir: Path,
        package: str,
        executable: str,
        args: list[str],
        log_dir: Path,
        prefix: tuple[str, ...] = (),
    ) -> None:
        """``prefix``: a command the executable runs under (e.g. ``chrt -f 50``, which execs
        it: the PID stays the node's)."""
        self.name = f"{package}/{executable}"
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = log_dir / f"{package}.{executable}.{time.monotonic_ns()}.log"
        self._log = self.log_path.open("wb")
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.process = subprocess.Popen(
            [*prefix, str(installed_executable(install_dir, package, executable)), *args],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def output(self) -> str:
        if not self._log.closed:  # closed once stopped
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, wait up to ``timeout`` s, then SIGKILL. Returns the exit code."""
        if self.alive():
            os.kill(self.pid, signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.pid, signal.SIGKILL)
                self.process.wait(5.0)
        self._log.close()
        return self.process.returncode
