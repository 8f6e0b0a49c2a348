"""Keep the CPUs out of their sleep states while the 1 kHz loop runs in real time.

A CPU with nothing to run enters an idle state (cpuidle); the loop's next wake-up then waits
until it leaves it: microseconds from a shallow C-state on bare metal, hundreds from a deep
one, and on a virtual machine a halted virtual CPU waits for the hypervisor to run it again,
which the guest counts as steal time. The loop sleeps between its cycles, so it pays that on
nearly every cycle.

Linux's PM QoS CPU latency request bounds it: while a process keeps ``/dev/cpu_dma_latency``
open after writing a bound (µs, a 32-bit integer), cpuidle uses only idle states that exit
within it; 0 leaves the polling idle loop (``POLL``), which wakes a thread at once. The
real-time Linux guides and ``cyclictest`` hold this request while they measure. An idle CPU
then spins instead of halting: it uses power (a host's CPU time), not the loop's CPU.

Measured on this 2-core virtual machine (KVM, ``haltpoll`` cpuidle with polling switched
off), the full node set in real time, 15 s windows (2026-12-21): without the request the
hypervisor took 23–30 % of the cores' time and the loop missed 34–51 % of its cycles; with
it, 4–6 % and 1.7–3.9 %.

Writing the device needs root or its group's write permission (README: real-time
priority); without it the loop runs as before, with a warning.
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
from collections.abc import Callable
from pathlib import Path

from wam_description.rejections import InputError

DEVICE = Path("/dev/cpu_dma_latency")
NO_REQUEST = -1  # the configuration value that holds no request


class CpuLatencyRequest:
    """A PM QoS CPU latency request of ``microseconds``, held from :meth:`acquire` until
    :meth:`release` (or the process ends); a context manager.

    ``held`` says whether the kernel took it; a device that is missing or not writable gives
    a warning through ``say`` and no request.
    """

    def __init__(
        self, microseconds: int, say: Callable[[str], None] = print, device: Path | None = None
    ) -> None:
        if microseconds < 0:
            raise ValueError(f"CPU latency bound must be >= 0 us, got {microseconds}")
        self.microseconds, self.say = int(microseconds), say
        self.device = DEVICE if device is None else device
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> CpuLatencyRequest:
        if self._fd is None:
            try:
                fd = os.open(self.device, os.O_WRONLY)
            except OSError as err:
                self.say(
                    f"warning: no CPU latency request ({self.device}: {err.strerror}; README: "
                    "real-time priority); idle CPUs may sleep between the loop's cycles"
                )
                return self
            try:
                os.write(fd, struct.pack("i", self.microseconds))
            except OSError as err:
                os.close(fd)
                self.say(f"warning: CPU latency request refused ({self.device}: {err.strerror})")
                return self
            self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # the kernel drops the request with the file
            self._fd = None

    def __enter__(self) -> CpuLatencyRequest:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def latency_bound(value: object, what: str = "cpu_latency_us") -> int:
    """A configured bound (system.yaml, a command-line option, a launch argument): an integer
    number of µs >= 0, or :data:`NO_REQUEST`; raises :class:`InputError` (a ValueError) naming
    ``what`` otherwise."""
    text = str(value).strip()
    if isinstance(value, bool) or not text.lstrip("-").isdigit() or int(text) < NO_REQUEST:
        raise InputError(f"{what} must be an integer >= {NO_REQUEST} (us; -1: none), got {value!r}")
    return int(text)


def bound_option(text: str) -> int:
    """:func:`latency_bound` as an argparse ``type`` (its message in argparse's error)."""
    try:
        return latency_bound(text, "the bound")
    except InputError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def request_for(microseconds: int, say: Callable[[str], None] = print) -> CpuLatencyRequest | None:
    """The request to hold for a configured bound (``system.yaml``'s ``cpu_latency_us``, a
    command-line option), None for :data:`NO_REQUEST`."""
    if microseconds == NO_REQUEST:
        return None
    return CpuLatencyRequest(microseconds, say)


def hold(argv: list[str]) -> None:
    """``hold_cpu_latency [--microseconds N]``: hold the request until interrupted (SIGINT or
    SIGTERM; the launch file's real-time runs start it beside the loop)."""
    parser = argparse.ArgumentParser(prog="hold_cpu_latency", description=__doc__.splitlines()[0])
    parser.add_argument("--microseconds", type=int, default=0, help="latency bound (us, >= 0)")
    args = parser.parse_args(argv)
    if args.microseconds < 0:
        parser.error(f"--microseconds must be >= 0, got {args.microseconds}")
    with CpuLatencyRequest(args.microseconds, lambda m: print(m, flush=True)) as request:
        if request.held:
            print(f"holding a CPU latency request of {args.microseconds} us", flush=True)
            while True:
                signal.pause()  # until the interrupt (run_script: KeyboardInterrupt)


def main() -> None:
    from wam_description.node_support import run_script  # (rclpy: only for the executable)

    run_script(hold)
