"""rosbag2 (MCAP) files of the suite's topics, through the ``rosbags`` library.

Bags are standard rosbag2 directories (``metadata.yaml`` + ``*.mcap``) that ``ros2 bag info``
and ``ros2 bag play`` of a stock ROS 2 Jazzy read: every connection carries its message
definition and its RIHS01 type hash. Stock types come from rosbags' Jazzy type store; the
suite's own types (``wam_interfaces``) are registered from their installed ``.msg`` files, and
their hashes are taken from the ``.json`` type descriptions rosidl generated next to them, so
they match what a stock install computes.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from ament_index_python.packages import get_package_share_directory
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

SUITE_INTERFACE_PACKAGES = ("wam_interfaces",)


def _interface_files(package: str) -> Iterator[tuple[str, Path]]:
    share = Path(get_package_share_directory(package))
    for kind in ("msg",):
        for path in sorted((share / kind).glob("*.msg")):
            yield f"{package}/{kind}/{path.stem}", path


@cache
def typestore() -> Typestore:
    """Jazzy's standard types plus the suite's messages."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for package in SUITE_INTERFACE_PACKAGES:
        for name, path in _interface_files(package):
            types.update(get_types_from_msg(path.read_text(), name))
    store.register(types)
    return store


@cache
def rosidl_type_hash(msgtype: str) -> str | None:
    """The RIHS01 hash rosidl generated for a suite type (None for other types)."""
    package, kind, name = msgtype.split("/")
    if package not in SUITE_INTERFACE_PACKAGES:
        return None
    path = Path(get_package_share_directory(package)) / kind / f"{name}.json"
    for entry in json.loads(path.read_text())["type_hashes"]:
        if entry["type_name"] == msgtype:
            return entry["hash_string"]
    raise KeyError(f"{path} has no hash of {msgtype}")


def ros_type_name(message_class: type) -> str:
    """``pkg/msg/Name`` of an rclpy message class."""
    module = message_class.__module__.split(".")
    return f"{module[0]}/{module[1]}/{message_class.__name__}"


class BagWriter:
    """Writes serialized (CDR) messages into a new rosbag2 MCAP bag at ``path``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str) -> None:
        store = typestore()
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        rihs01 = rosidl_type_hash(msgtype) or store.hash_rihs01(msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01
        )
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        self._writer.close()


@dataclass(frozen=True)
class BagMessage:
    topic: str
    timestamp_ns: int  # receive time (rosbag2's log time)
    message: Any


def read_bag(path: Path, topics: tuple[str, ...] | None = None) -> Iterator[BagMessage]:
    """Messages of a rosbag2 bag (MCAP or sqlite3, e.g. from ``ros2 bag record``), in log order,
    deserialized with :func:`typestore`."""
    store = typestore()
    with Reader(Path(path)) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, timestamp, data in reader.messages(connections=connections):
            yield BagMessage(
                connection.topic,
                timestamp,
                store.deserialize_cdr(data, connection.msgtype),
            )


def topic_counts(path: Path) -> dict[str, int]:
    """Messages per topic, from the bag's metadata."""
    with Reader(Path(path)) as reader:
        return {c.topic: c.msgcount for c in reader.connections}
