"""x86 port I/O, the bus the ServoToGo ISA card sits on: the interface and its hardware backend.

The card layer (:mod:`wam_drivers.servotogo`) talks to the card only through
:class:`PortIO`'s four calls (``inb``/``outb`` for bytes, ``inw``/``outw`` for 16-bit words,
little-endian: the low byte at ``port``, the high byte at ``port + 1``, as on the ISA bus).
Two backends implement it:

* :class:`DevPort`: Linux port I/O through the character device ``/dev/port`` (one byte per
  file offset = port number; needs root or CAP_SYS_RAWIO). **Untested on a real card**: the
  suite has never run on the WAM's ServoToGo board. ``/dev/port`` performs byte accesses only,
  so a word is written low byte first, then high byte.
* :class:`wam_drivers.emulated_card.EmulatedServoToGo`: the card emulated at register level,
  fed from the simulator (the default robot).
"""

from __future__ import annotations

import os
from typing import Protocol


class PortIO(Protocol):
    """Byte and word access to x86 I/O ports."""

    def inb(self, port: int) -> int: ...

    def outb(self, value: int, port: int) -> None: ...

    def inw(self, port: int) -> int: ...

    def outw(self, value: int, port: int) -> None: ...


class PortAccessError(OSError):
    """The port I/O device cannot be opened or accessed."""


class DevPort:
    """Port I/O through ``/dev/port`` (hardware backend; untested on a real ServoToGo card)."""

    def __init__(self, path: str = "/dev/port") -> None:
        try:
            self._fd = os.open(path, os.O_RDWR | os.O_SYNC)
        except OSError as err:
            raise PortAccessError(
                f"cannot open {path} for port I/O ({err.strerror}); the hardware backend "
                "needs root or CAP_SYS_RAWIO"
            ) from None
        self.path = path

    def inb(self, port: int) -> int:
        return os.pread(self._fd, 1, port)[0]

    def outb(self, value: int, port: int) -> None:
        os.pwrite(self._fd, bytes((value & 0xFF,)), port)

    def inw(self, port: int) -> int:
        return self.inb(port) | (self.inb(port + 1) << 8)

    def outw(self, value: int, port: int) -> None:
        self.outb(value & 0xFF, port)
        self.outb((value >> 8) & 0xFF, port + 1)

    def close(self) -> None:
        os.close(self._fd)
