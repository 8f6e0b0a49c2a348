"""The robot's link transforms for ``/tf`` and ``/tf_static``, as robot_state_publisher gives them.

robot_state_publisher (not on PyPI) publishes, for each URDF joint, the transform from its
parent link to its child link: moving joints on ``/tf`` from the joint states, fixed joints once
on ``/tf_static``. Here the same transforms come from the one model
(``wam_description.model.WamModel``, built from the same URDF): Pinocchio's forward kinematics
give each link frame's placement ``⁰M_link`` and the joint's transform is
``⁰M_parent⁻¹ · ⁰M_child``, as translation and unit quaternion ``(x, y, z, w)``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wam_description.model import WamModel


@dataclass(frozen=True)
class LinkTransform:
    """Transform of ``child`` in ``parent``: translation (m) and quaternion ``[x, y, z, w]``."""

    parent: str
    child: str
    translation: np.ndarray
    rotation: np.ndarray


def urdf_joints(urdf: str) -> list[tuple[str, str, str]]:
    """``(type, parent link, child link)`` of every joint of the URDF text, in file order."""
    robot = ET.fromstring(urdf)
    return [
        (j.get("type"), j.find("parent").get("link"), j.find("child").get("link"))
        for j in robot.iter("joint")
    ]


class LinkTransforms:
    """Parent-to-child link transforms of a :class:`WamModel`'s URDF joints."""

    def __init__(self, wam: WamModel, urdf: str) -> None:
        self.model = wam.model
        self.data = wam.create_data()
        joints = urdf_joints(urdf)
        frame = self.model.getFrameId
        self.moving = [(frame(p), frame(c), p, c) for t, p, c in joints if t != "fixed"]
        self.fixed = [(frame(p), frame(c), p, c) for t, p, c in joints if t == "fixed"]

    def _transforms(self, pairs: list[tuple[int, int, str, str]]) -> list[LinkTransform]:
        placements = self.data.oMf
        out = []
        for parent_id, child_id, parent, child in pairs:
            relative = placements[parent_id].actInv(placements[child_id])
            rotation = pin.Quaternion(relative.rotation).coeffs().copy()
            out.append(LinkTransform(parent, child, relative.translation.copy(), rotation))
        return out

    def moving_transforms(self, q: np.ndarray) -> list[LinkTransform]:
        """The revolute joints' transforms at ``q`` (for ``/tf``)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self._transforms(self.moving)

    def fixed_transforms(self) -> list[LinkTransform]:
        """The fixed joints' transforms (for ``/tf_static``; independent of ``q``)."""
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        return self._transforms(self.fixed)
