"""Fixed-layout messages against rclpy's own serializer, on seeded random contents."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from wam_description import loop_messages
from wam_description.fixed_layout import FixedLayout
from wam_interfaces.msg import HybridReference

LAYOUTS = {
    "joint_states": loop_messages.joint_states,
    "joint_states_full": loop_messages.joint_states_full,
    "wrench": lambda: loop_messages.wrench("jr3_sensor"),
    "encoder_counts": loop_messages.encoder_counts,
    "motor_current_command": loop_messages.motor_current_command,
    "joint_torque_command": loop_messages.joint_torque_command,
    "clock": loop_messages.clock,
}


def random_values(layout: FixedLayout, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Random numbers for every field, over each type's range (NaN and inf included)."""
    values = {}
    for path, f in layout.fields.items():
        shape = () if f.scalar else (f.count,)
        if f.dtype.kind == "f":
            v = rng.normal(0.0, 1e3, shape)
            if not f.scalar and f.count:
                v[rng.integers(f.count)] = rng.choice([np.nan, np.inf, -np.inf, 0.0, -0.0])
        elif f.dtype.kind == "b":
            v = rng.integers(0, 2, shape).astype(bool)
        else:
            info = np.iinfo(f.dtype)
            v = rng.integers(info.min, info.max, shape, dtype=f.dtype, endpoint=True)
        values[path] = np.asarray(v, dtype=f.dtype)
    return values


def set_message(msg, path: str, value: np.ndarray) -> None:
    *parents, name = path.split(".")
    for part in parents:
        msg = getattr(msg, part)
    setattr(msg, name, value.item() if value.ndim == 0 else value.tolist())


def get_view(view, path: str):
    for part in path.split("."):
        view = getattr(view, part)
    return view


def without_padding(layout: FixedLayout, data: bytes) -> bytes:
    """``data`` with its padding zeroed and no bytes after its end (rclpy's serializer
    leaves whatever was there)."""
    data = bytearray(data[: layout.size])
    for a, b in layout.padding:
        data[a:b] = bytes(b - a)
    return bytes(data)


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_writer_bytes_are_the_standard_serialization(name):
    layout, rng = LAYOUTS[name](), np.random.default_rng(7)
    for _ in range(50):
        values = random_values(layout, rng)
        writer = layout.writer()
        msg = deserialize_message(layout.template, layout.msg_type)
        for path, value in values.items():
            writer[path][...] = value
            set_message(msg, path, value)
        assert writer.serialized() == without_padding(layout, serialize_message(msg))


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_read_gives_every_number_of_a_standard_message(name):
    layout, rng = LAYOUTS[name](), np.random.default_rng(11)
    template = deserialize_message(layout.template, layout.msg_type)
    for _ in range(50):
        values = random_values(layout, rng)
        for path, value in values.items():
            set_message(template, path, value)
        view = layout.read(serialize_message(template))
        assert type(view).__name__ == layout.msg_type.__name__ + "View"
        for path, value in values.items():
            assert same(get_view(view, path), value), path


def test_view_has_the_template_strings_and_read_only_arrays():
    view = loop_messages.joint_states_full().read(
        serialize_message(
            JointState(name=["wam_j1", "wam_j2", "wam_j3", "wam_j4"], position=[1.0, 2, 3, 4],
                       velocity=[0.0] * 4, effort=[0.0] * 4)
        )
    )  # fmt: skip
    assert view.name == ("wam_j1", "wam_j2", "wam_j3", "wam_j4")
    assert view.header.frame_id == ""
    assert view.position.tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ValueError):
        view.position[0] = 5.0


@pytest.mark.parametrize(
    "msg",
    [
        JointState(name=["wam_j2", "wam_j1", "wam_j3", "wam_j4"], position=[1.0] * 4,
                   velocity=[2.0] * 4, effort=[3.0] * 4),  # other joint order, same length
        JointState(name=["wam_j1", "wam_j2", "wam_j3", "wam_j4"], position=[1.0] * 3,
                   velocity=[2.0] * 5, effort=[3.0] * 4),  # other lengths, same total
        JointState(name=["wam_j1", "wam_j2", "wam_j3", "wam_j4"], position=[1.0] * 4),
        JointState(position=[1.0] * 4, velocity=[2.0] * 4, effort=[3.0] * 4),
    ],
)  # fmt: skip
def test_a_message_of_another_layout_is_deserialized(msg):
    layout = loop_messages.joint_states_full()
    data = serialize_message(msg)
    assert not layout.matches(data)
    read = layout.read(data)
    assert isinstance(read, JointState)
    assert read == msg


def test_other_frame_or_byte_changes_outside_the_numbers_are_deserialized():
    layout = loop_messages.wrench("jr3_sensor")
    msg = WrenchStamped()
    msg.header.frame_id = "jr3_sensoR"  # same length, other string
    assert isinstance(layout.read(serialize_message(msg)), WrenchStamped)
    data = bytearray(layout.template)
    data[1] = 0  # the encapsulation: CDR big-endian
    assert not layout.matches(bytes(data))
    assert not layout.matches(layout.template[:-1])
    assert layout.matches(layout.template + b"\0" * 8)  # trailing bytes, as rclpy leaves


def test_whatever_lies_in_the_padding_the_layout_matches():
    layout, rng = loop_messages.encoder_counts(), np.random.default_rng(3)
    assert layout.padding  # after the frame id, before the uint64 cycle
    data = bytearray(layout.template)
    for a, b in layout.padding:
        data[a:b] = rng.integers(0, 256, b - a, dtype=np.uint8).tobytes()
    assert layout.matches(bytes(data))


def test_nested_messages_and_booleans():
    layout = FixedLayout(HybridReference(positions=[0.0] * 4, velocities=[0.0] * 4,
                                         accelerations=[0.0] * 4))  # fmt: skip
    assert layout.fields["active"].dtype == np.bool_
    writer = layout.writer()
    writer["active"][()] = True
    writer["wrench.torque.z"][()] = -math.pi
    writer["cycle"][()] = 2**63 + 1
    writer.stamp(5, 999_999_999)
    msg = writer.message()
    assert (msg.active, msg.in_contact, msg.wrench.torque.z) == (True, False, -math.pi)
    stamp = msg.header.stamp
    assert (msg.cycle, stamp.sec, stamp.nanosec) == (2**63 + 1, 5, 999_999_999)
    view = layout.read(writer.serialized())
    assert view.active is True and view.wrench.torque.z == -math.pi and view.cycle == 2**63 + 1


def test_sequences_of_messages_are_refused():
    with pytest.raises(TypeError, match="sequence of messages"):
        FixedLayout(DiagnosticArray(status=[DiagnosticStatus()]))
    empty = FixedLayout(DiagnosticArray())  # an empty one is constant
    assert list(empty.fields) == ["header.stamp.sec", "header.stamp.nanosec"]


def test_a_block_of_scalars_back_to_back():
    layout = loop_messages.wrench("wam_base")
    writer = layout.writer()
    writer.block("wrench.force.x", 6)[:] = [1, 2, 3, 4, 5, 6]
    f, t = writer.message().wrench.force, writer.message().wrench.torque
    assert [f.x, f.y, f.z, t.x, t.y, t.z] == [1, 2, 3, 4, 5, 6]
    with pytest.raises(KeyError):
        writer.block("wrench.force.x", 7)
    with pytest.raises(KeyError):
        writer.block("header.stamp.sec", 3)
