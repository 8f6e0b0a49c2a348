"""The fixed layouts of the 1 kHz loop's messages: the one definition that their publishers
and subscribers share (:mod:`wam_description.fixed_layout`).

Each function names a topic of :mod:`wam_description.names` and gives its layout: the
message type with the strings and sequence lengths its publisher sends (joint names, frame
id, one value per joint or motor). A message of another layout on the same topic (a user's
node, ``ros2 bag play`` of an old bag) is still read, the standard way.
"""

from __future__ import annotations

from functools import cache

from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from wam_description import names
from wam_description.fixed_layout import FixedLayout
from wam_interfaces.msg import (
    EncoderCounts,
    HybridReference,
    JointTorqueCommand,
    MotorCurrentCommand,
)

JOINTS = len(names.JOINT_NAMES)
ZEROS = [0.0] * JOINTS


@cache
def joint_states() -> FixedLayout:
    """``wam/joint_states`` (the driver): positions and motor-side efforts, no velocities."""
    return FixedLayout(JointState(name=list(names.JOINT_NAMES), position=ZEROS, effort=ZEROS))


@cache
def joint_states_full() -> FixedLayout:
    """``wam/joint_states_estimated`` and the simulator's ground truth: positions,
    velocities and efforts."""
    return FixedLayout(
        JointState(name=list(names.JOINT_NAMES), position=ZEROS, velocity=ZEROS, effort=ZEROS)
    )


@cache
def wrench(frame: str) -> FixedLayout:
    """A ``WrenchStamped`` in ``frame``: ``wam/ft/raw`` and ``wam/ft/compensated`` (the JR3
    frame), ``wam/ft/contact_wrench`` (the base frame)."""
    return FixedLayout(WrenchStamped(header=Header(frame_id=frame)))


@cache
def encoder_counts() -> FixedLayout:
    """``wam/motors/encoder_counts``: one counter per motor."""
    return FixedLayout(EncoderCounts(header=Header(frame_id=names.BASE_FRAME), counts=[0] * JOINTS))


@cache
def motor_current_command() -> FixedLayout:
    """``wam/motors/current_command``: one current per motor."""
    return FixedLayout(MotorCurrentCommand(currents=ZEROS))


@cache
def joint_torque_command() -> FixedLayout:
    """``wam/joint_torque_command``: one torque per joint."""
    return FixedLayout(JointTorqueCommand(effort=ZEROS))


@cache
def hybrid_reference() -> FixedLayout:
    """``wam/hybrid_control/reference``: the controller's reference of each cycle."""
    return FixedLayout(
        HybridReference(
            header=Header(frame_id=names.BASE_FRAME),
            positions=ZEROS,
            velocities=ZEROS,
            accelerations=ZEROS,
        )
    )


@cache
def clock() -> FixedLayout:
    """``/clock``."""
    return FixedLayout(Clock())
