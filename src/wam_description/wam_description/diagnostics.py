"""The /diagnostics message (``diagnostic_msgs/DiagnosticArray``) written straight to CDR.

Every node reports its counters once a second. Built as rclpy message objects, a report of
the driver's size (three statuses, ~40 key/value pairs) takes ~0.35 ms of the loop's thread
to build, convert and publish; in the 1 kHz loop's process five such reports a second each
delay a cycle by that much (README: process layout). :func:`serialized_array` writes the
same bytes rclpy's serializer would (the CDR_LE encapsulation of the standard message,
checked against ``rclpy.serialization`` by the tests) from plain Python values, in a few
tens of microseconds; the node publishes them as a serialized message, so every reader
(``ros2 topic echo``, the diagnostics aggregator, ``ros2 bag``) sees the standard type.

CDR (XCDR1) rules used: numbers little-endian at their natural alignment, counted from the
end of the 4-byte encapsulation header; a string is a ``uint32`` length (the UTF-8 bytes
and the terminating NUL) aligned to 4, then the bytes and the NUL; a sequence is a
``uint32`` count aligned to 4, then its elements.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from functools import lru_cache
from typing import NamedTuple

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little-endian, no options
OK, WARN, ERROR, STALE = 0, 1, 2, 3  # DiagnosticStatus levels
_UINT32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class Status(NamedTuple):
    """One ``diagnostic_msgs/DiagnosticStatus``: level (:data:`OK`, :data:`WARN`,
    :data:`ERROR`, :data:`STALE`), name, message, hardware id and the key/value pairs
    (strings)."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: Iterable[tuple[str, str]]


@lru_cache(maxsize=4096)
def _chunk(text: str) -> bytes:
    """The CDR string ``text`` without its alignment: length, UTF-8 bytes, NUL (names and
    keys repeat from report to report: cached). As in rclpy, a C string: it ends at the
    first NUL of ``text``."""
    data = text.split("\x00", 1)[0].encode()
    return _UINT32.pack(len(data) + 1) + data + b"\x00"


_PADDING = (b"", b"\x00\x00\x00", b"\x00\x00", b"\x00")  # by payload offset mod 4


def _aligned(chunk: bytes, offset: int) -> bytes:
    """``chunk`` (a string or a sequence length) preceded by the padding that aligns it to 4
    at payload offset ``offset``."""
    return _PADDING[offset % 4] + chunk


@lru_cache(maxsize=8192)
def _pair(key: str, value: str, offset: int) -> bytes:
    """A ``KeyValue`` at payload offset ``offset`` (mod 4), padding included (most pairs
    repeat from report to report: cached)."""
    key_part = _aligned(_chunk(key), offset)
    return key_part + _aligned(_chunk(value), offset + len(key_part))


def serialized_array(sec: int, nanosec: int, statuses: list[Status], frame_id: str = "") -> bytes:
    """The serialized ``DiagnosticArray`` with ``header.stamp = (sec, nanosec)``, the header's
    ``frame_id`` and ``statuses`` in order."""
    parts = [ENCAPSULATION, _STAMP.pack(sec, nanosec), _chunk(frame_id)]
    size = 8 + len(parts[-1])  # payload bytes so far
    parts.append(_aligned(_UINT32.pack(len(statuses)), size))
    size += len(parts[-1])
    for status in statuses:
        parts.append(bytes((status.level,)))  # octet: no alignment
        size += 1
        for text in (status.name, status.message, status.hardware_id):
            parts.append(_aligned(_chunk(text), size))
            size += len(parts[-1])
        values = list(status.values)
        parts.append(_aligned(_UINT32.pack(len(values)), size))
        size += len(parts[-1])
        for key, value in values:
            pair = _pair(key, value, size % 4)
            parts.append(pair)
            size += len(pair)
    return b"".join(parts)
