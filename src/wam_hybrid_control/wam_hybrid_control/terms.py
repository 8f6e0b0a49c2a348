"""The model terms a control cycle needs: H, C, J, J̇ and contact points, from the one WAM model.

Everything comes from ``wam_description.model.WamModel`` (its ``pinocchio.Model``, drive-train
armature and gravity included); one ``pinocchio.Data`` per :class:`ModelTerms` is reused every
cycle (Pinocchio's model/data separation). Jacobians are ``WORLD`` (spatial) Jacobians, the
convention of ``wam_hybrid_control.contact``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wam_description import names
from wam_description.model import WamModel

WORLD = pin.ReferenceFrame.WORLD
LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ModelTerms:
    """``H(q)``, ``C(q, q̇)`` (Coriolis and gravity, Eq. 4.2.18), ``J``, ``J̇`` and frame points
    (:attr:`position` of the Jacobian's frame, :attr:`points` of the contact frames).

    :attr:`J_point` is the same frame's Jacobian at its origin (``LOCAL_WORLD_ALIGNED``):
    ``J_pointᵀ [f; τ_p] = Jᵀ [f; τ_p + p × f]``, the joint torque of a wrench given about the
    frame origin ``p`` without moving it to the base origin first.

    :meth:`update` evaluates them at ``(q, q̇)`` in one ``computeAllTerms`` pass (plus the
    Jacobian time variation when asked); the arrays are overwritten in place every call.
    """

    def __init__(
        self, wam: WamModel, frame: str = names.TIP_FRAME, points: tuple[str, ...] = ()
    ) -> None:
        self.wam = wam
        self.model = wam.model
        self.data = wam.create_data()
        self.frame_id = wam.frame_id(frame)
        self.point_ids = [wam.frame_id(f) for f in points]
        nq = wam.nq
        self.H = np.zeros((nq, nq))
        self.C = np.zeros(nq)
        self.J = np.zeros((6, nq))
        self.J_point = np.zeros((6, nq))  # the frame's LOCAL_WORLD_ALIGNED Jacobian
        self.J_dot = np.zeros((6, nq))
        self.position = np.zeros(3)  # origin of the Jacobian's frame (the tip), base frame
        self.points = np.zeros((len(points), 3))
        self._upper = np.triu_indices(nq, 1)
        # A frame's WORLD Jacobian is the joints' (data.J, from computeAllTerms) when every
        # joint supports it (the WAM's serial chain, the tip on its last link)
        parent = self.model.frames[self.frame_id].parentJoint
        self._world_is_joints = len(self.model.supports[parent]) == self.model.njoints

    def update(self, q: np.ndarray, v: np.ndarray, time_variation: bool = False) -> None:
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        H = self.H
        H[:] = data.M
        H.T[self._upper] = H[self._upper]  # CRBA fills the upper triangle
        self.C[:] = data.nle
        if self._world_is_joints:
            self.J[:] = data.J
        else:
            self.J[:] = pin.getFrameJacobian(model, data, self.frame_id, WORLD)
        self.J_point[:] = pin.getFrameJacobian(model, data, self.frame_id, LOCAL_WORLD_ALIGNED)
        self.position[:] = pin.updateFramePlacement(model, data, self.frame_id).translation
        for i, fid in enumerate(self.point_ids):
            self.points[i] = pin.updateFramePlacement(model, data, fid).translation
        if time_variation:
            pin.computeJointJacobiansTimeVariation(model, data, q, v)
            self.J_dot[:] = pin.getFrameJacobianTimeVariation(model, data, self.frame_id, WORLD)

    def placement(self) -> pin.SE3:
        """Pose of the Jacobian's frame at the last :meth:`update`."""
        return self.data.oMf[self.frame_id]
