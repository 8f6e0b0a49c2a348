"""Fixed-layout messages: a message's serialized form read and written in place.

rclpy turns every message it takes into Python message objects, and every message it
publishes back into C structures; for the 1 kHz loop's small messages that costs more CPU
than the control law (README: process layout). When the strings and the sequence lengths of a
message are fixed (joint names, frame ids, four joints), its serialized (CDR) bytes differ
from one message to the next only at fixed offsets: those of its numbers. A
:class:`FixedLayout` computes these offsets from a template message by the CDR rules and
checks them against rclpy's own serializer (every number set to a sentinel must land where
the layout says); then

* :class:`LayoutWriter` keeps one serialized message with writable numpy views of its
  numbers, published as ``bytes`` (the wire carries the standard type, for every reader:
  ``ros2 bag``, ``ros2 topic echo``, other nodes);
* :meth:`FixedLayout.read` takes a serialized message (a raw subscription,
  :func:`subscribe`): one of the layout becomes a read-only *view*, named tuples with the
  message's field names and numpy arrays for the number sequences, in a few microseconds;
  any other (other strings, lengths, padding or byte order) is deserialized the standard
  way. Every valid message is accepted either way, and the node's checks see the same field
  names in both.

Fields supported: numbers (scalars, fixed arrays and sequences of them), strings and string
sequences (constant, from the template), nested messages. A sequence of messages is refused.
"""

from __future__ import annotations

import copy
import struct
from collections import namedtuple
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import (
    AbstractNestedType,
    AbstractSequence,
    AbstractString,
    BasicType,
    NamespacedType,
)

from wam_description import intra_process

# rosidl basic types with a fixed-size little-endian encoding (the CDR_LE encapsulation): the
# numpy dtype and the struct code of each
DTYPES = {
    "double": ("<f8", "d"),
    "float": ("<f4", "f"),
    "int8": ("i1", "b"),
    "uint8": ("u1", "B"),
    "octet": ("u1", "B"),
    "int16": ("<i2", "h"),
    "uint16": ("<u2", "H"),
    "int32": ("<i4", "i"),
    "uint32": ("<u4", "I"),
    "int64": ("<i8", "q"),
    "uint64": ("<u8", "Q"),
    "boolean": ("?", "?"),
}
STRUCT_CODES = {np.dtype(dtype): code for dtype, code in DTYPES.values()}


class Field(NamedTuple):
    """Where one numeric field lies in the serialized message."""

    offset: int
    dtype: np.dtype
    count: int  # elements (1 for a scalar)
    scalar: bool


def _slots(msg: Any) -> list[tuple[str, Any]]:
    return list(zip(msg.get_fields_and_field_types(), type(msg).SLOT_TYPES, strict=True))


def _path_value(msg: Any, path: str) -> tuple[Any, str]:
    *parents, name = path.split(".")
    for part in parents:
        msg = getattr(msg, part)
    return msg, name


class _CdrLayout:
    """Offsets of the numbers and of the padding in ``msg``'s serialization: plain CDR
    (XCDR1, as Fast DDS serializes ROS 2 messages) after the 4-byte encapsulation header,
    fields in declaration order, nested messages inline, each primitive aligned to its size
    (at most 8) from the end of that header, sequences and strings after a uint32 length
    (strings with their NUL), fixed arrays without one."""

    def __init__(self, msg: Any) -> None:
        self.position = 4
        self.fields: dict[str, Field] = {}
        self.padding: list[tuple[int, int]] = []
        self.message(msg, "")

    def align(self, size: int) -> None:
        pad = -(self.position - 4) % min(size, 8)
        if pad:
            self.padding.append((self.position, self.position + pad))
            self.position += pad

    def message(self, msg: Any, prefix: str) -> None:
        for name, slot in _slots(msg):
            value, path = getattr(msg, name), prefix + name
            if isinstance(slot, NamespacedType):
                self.message(value, path + ".")
                continue
            nested = isinstance(slot, AbstractNestedType)
            base = slot.value_type if nested else slot
            if isinstance(slot, AbstractSequence):
                self.align(4)
                self.position += 4
            if isinstance(base, BasicType):
                self.numbers(path, base.typename, len(value) if nested else 1, not nested)
            elif isinstance(base, AbstractString):
                for text in value if nested else [value]:
                    self.align(4)
                    self.position += 4 + len(text.encode()) + 1
            elif isinstance(base, NamespacedType):
                if len(value):  # an empty one is constant
                    raise TypeError(f"fixed layout: {path} is a sequence of messages")
            else:
                raise TypeError(f"fixed layout: field {path} ({base}) is not supported")

    def numbers(self, path: str, typename: str, count: int, scalar: bool) -> None:
        if typename not in DTYPES:
            raise TypeError(f"fixed layout: basic type {typename!r} ({path}) is not supported")
        dtype = np.dtype(DTYPES[typename][0])
        if count:
            self.align(dtype.itemsize)
        self.fields[path] = Field(self.position, dtype, count, scalar)
        self.position += count * dtype.itemsize


def _sentinel(field: Field) -> Any:
    """Values of ``field``'s type every byte of which is 0x11 (booleans: True)."""
    if field.dtype.kind == "b":
        return True if field.scalar else [True] * field.count
    value = np.frombuffer(b"\x11" * field.dtype.itemsize, field.dtype)[0].item()
    return value if field.scalar else [value] * field.count


class FixedLayout:
    """The serialized layout of messages like ``template``: the same strings and sequence
    lengths, any numbers.

    ``fields`` maps each numeric field's dotted path (``header.stamp.sec``, ``position``) to
    its :class:`Field`. Padding bytes (whatever a serializer leaves there) are ignored when
    reading and zero when writing.
    """

    def __init__(self, template: Any) -> None:
        self.msg_type = type(template)
        cdr = _CdrLayout(template)
        self.fields, self.padding = cdr.fields, cdr.padding
        image = bytearray(serialize_message(template))
        if len(image) < cdr.position:
            raise TypeError(f"fixed layout: {self.msg_type.__name__} is not plain CDR")
        del image[cdr.position :]  # rmw_fastrtps may size its buffer by an upper bound
        for a, b in self.padding:
            image[a:b] = bytes(b - a)
        self.template, self.size = bytes(image), len(image)
        self._check_against_rclpy(template)
        self._constants = self._constant_spans()
        self._build = self._builder(template)

    def _check_against_rclpy(self, template: Any) -> None:
        """Every number set to a sentinel: rclpy's serialization must equal the writer's
        outside the padding (so every offset and every constant byte is right)."""
        probe, writer = copy.deepcopy(template), self.writer()
        for path, field in self.fields.items():
            if field.count:
                parent, name = _path_value(probe, path)
                setattr(parent, name, _sentinel(field))
                writer[path][...] = _sentinel(field)
        expected = bytearray(serialize_message(probe))[: self.size]
        for a, b in self.padding:
            expected[a:b] = bytes(b - a)
        if bytes(expected) != writer.serialized():
            raise TypeError(f"fixed layout: {self.msg_type.__name__} is not plain CDR")

    def _constant_spans(self) -> list[tuple[int, int, bytes]]:
        """The spans of bytes that are neither numbers nor padding, with the template's
        bytes there (lengths and strings)."""
        skipped = sorted(
            [(f.offset, f.offset + f.count * f.dtype.itemsize) for f in self.fields.values()]
            + self.padding
        )
        spans, start = [], 0
        for a, b in skipped:
            if a > start:
                spans.append((start, a))
            start = max(start, b)
        spans.append((start, self.size))
        return [(a, b, self.template[a:b]) for a, b in spans if b > a]

    def _builder(self, template: Any) -> Callable[[bytes], tuple]:
        """A function making the view of a serialized message of this layout: one unpack
        of all scalars, one ``frombuffer`` per number sequence, the template's strings, and
        a named tuple per (nested) message, generated as one expression (as
        :func:`collections.namedtuple` generates its class)."""
        scalars = sorted((f.offset, path) for path, f in self.fields.items() if f.scalar)
        index = {path: i for i, (_, path) in enumerate(scalars)}
        layout, at = "<", 0
        for offset, path in scalars:
            layout += f"{offset - at}x" + STRUCT_CODES[self.fields[path].dtype]
            at = offset + self.fields[path].dtype.itemsize
        namespace: dict[str, Any] = {
            "unpack": struct.Struct(layout).unpack_from,
            "frombuffer": np.frombuffer,
            "new": tuple.__new__,
        }

        def expression(msg: Any, prefix: str) -> str:
            items = []
            for name, slot in _slots(msg):
                path, value = prefix + name, getattr(msg, name)
                field, key = self.fields.get(path), f"c{len(namespace)}"
                if field is not None and field.scalar:
                    items.append(f"v[{index[path]}]")
                elif field is not None:
                    namespace[key] = field.dtype
                    items.append(f"frombuffer(data, {key}, {field.count}, {field.offset})")
                elif isinstance(slot, NamespacedType):
                    items.append(expression(value, path + "."))
                else:  # a string or string sequence: the template's
                    namespace[key] = value if isinstance(value, str) else tuple(value)
                    items.append(key)
            key = f"c{len(namespace)}"
            namespace[key] = namedtuple(f"{type(msg).__name__}View", [n for n, _ in _slots(msg)])
            return f"new({key}, ({', '.join(items)},))"

        source = f"lambda data: (lambda v: {expression(template, '')})(unpack(data))"
        return eval(source, namespace)

    def matches(self, data: bytes) -> bool:
        """Whether ``data`` is a serialized message of this layout (bytes after its end, as
        some serializers leave, are ignored, as CDR readers do)."""
        if len(data) < self.size:
            return False
        for a, b, constant in self._constants:  # noqa: SIM110 - a loop is faster than all()
            if data[a:b] != constant:
                return False
        return True

    def read(self, data: bytes) -> Any:
        """``data`` (a serialized message) as a view if it has this layout, else as the
        deserialized message; both have the message's field names."""
        if self.matches(data):
            return self._build(data)
        return deserialize_message(data, self.msg_type)

    def writer(self) -> LayoutWriter:
        return LayoutWriter(self)


class LayoutWriter:
    """One serialized message of a layout, its numbers writable in place.

    ``writer[path]`` is a numpy view of a numeric field (shape ``()`` for a scalar: write
    ``view[()] = x``); :meth:`serialized` gives the bytes to publish.
    """

    def __init__(self, layout: FixedLayout) -> None:
        self.layout = layout
        self.buffer = bytearray(layout.template)
        self.views = {
            path: np.ndarray((() if f.scalar else (f.count,)), f.dtype, self.buffer, f.offset)
            for path, f in layout.fields.items()
        }

    def __getitem__(self, path: str) -> np.ndarray:
        return self.views[path]

    def block(self, path: str, count: int) -> np.ndarray:
        """A view of ``count`` scalars of one type that lie back to back from ``path`` on
        (e.g. the six numbers of a ``geometry_msgs/Wrench``)."""
        first = self.layout.fields[path]
        step = first.dtype.itemsize
        scalars = {(f.offset, f.dtype) for f in self.layout.fields.values() if f.scalar}
        if any((first.offset + i * step, first.dtype) not in scalars for i in range(count)):
            raise KeyError(f"{count} scalars from {path} are not back to back")
        return np.ndarray((count,), first.dtype, self.buffer, first.offset)

    def stamp(self, sec: int, nanosec: int) -> None:
        """Set ``header.stamp``."""
        views = self.views
        views["header.stamp.sec"][()], views["header.stamp.nanosec"][()] = sec, nanosec

    def serialized(self) -> bytes:
        return bytes(self.buffer)

    def message(self) -> Any:
        """The message as a standard message object (for tests and logs)."""
        return deserialize_message(self.serialized(), self.layout.msg_type)


def subscribe(node: Any, layout: FixedLayout, topic: str, callback: Callable[[Any], None],
              qos: Any) -> Any:  # fmt: skip
    """A raw subscription of ``node`` to ``topic`` whose callback gets
    :meth:`FixedLayout.read` of each message (in-process from a publisher of the same
    process under :mod:`wam_description.intra_process`)."""
    read = layout.read

    def deliver(data: bytes) -> None:
        callback(read(data))

    def create() -> Any:
        return node.create_subscription(
            layout.msg_type, topic, intra_process.dispatched(deliver), qos, raw=True
        )

    return intra_process.subscription(node, topic, deliver, create)
