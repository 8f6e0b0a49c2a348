"""Pinocchio model of the 4-DOF WAM: kinematics and dynamics for every package.

Follows Pinocchio's model/data separation: a :class:`WamModel` holds the immutable
``pinocchio.Model`` (built once from the generated URDF, with the drive-train inertia as
armature and the reference gravity); every method takes an optional ``pinocchio.Data``
workspace, so hot loops create one with :meth:`WamModel.create_data` and reuse it.

Dynamics are those of thesis Eq. 4.2.8, ``H(q) q̈ + C(q, q̇) q̇ + g(q) = τ + Jᵀ f``:
``H`` by CRBA (armature included), ``C(q, q̇) q̇ + g(q)`` by RNEA with zero acceleration,
the Coriolis matrix ``C`` by Pinocchio's ``computeCoriolisMatrix`` (so that Ḣ − 2C is
skew-symmetric), ``g`` by ``computeGeneralizedGravity``.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin

from wam_description import names
from wam_description.reference import gravity, payload_names, wam4
from wam_description.urdf import build_urdf

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL
WORLD = pin.ReferenceFrame.WORLD


class WamModel:
    """The WAM with the JR3 sensor and a probe (``"pawn"`` or ``"dumbbell"``).

    Attributes:
        model: the ``pinocchio.Model`` (do not modify).
        data: a default ``pinocchio.Data``, used when a method is not given one.
        payload: the payload name.
        nq: number of joints (4).
        lower, upper: joint position limits (rad).
        effort_limit: single-joint torque limits (N·m), cable-limited.
        velocity_limit: no-load joint speeds (rad/s), a physical ceiling.
    """

    def __init__(self, payload: str = "pawn") -> None:
        self.payload = payload
        self.model = pin.buildModelFromXML(build_urdf(payload))
        self.model.gravity.linear = gravity()
        self.model.armature = np.asarray(
            wam4()["dynamics"]["drive_inertia"]["derived_joint_space_armature_diag"], dtype=float
        )
        self.data = self.model.createData()
        self.nq = self.model.nq
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.effort_limit = self.model.effortLimit.copy()
        self.velocity_limit = self.model.velocityLimit.copy()
        self._frame_ids = {f.name: i for i, f in enumerate(self.model.frames)}

    def create_data(self) -> pin.Data:
        """A fresh workspace for this model (one per thread / hot loop)."""
        return self.model.createData()

    def frame_id(self, frame: str) -> int:
        try:
            return self._frame_ids[frame]
        except KeyError:
            raise ValueError(f"unknown frame {frame!r} in the {self.payload} model") from None

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(self._frame_ids)

    # --- kinematics --------------------------------------------------------------------
    def frame_placement(self, q: np.ndarray, frame: str = names.TIP_FRAME, data=None) -> pin.SE3:
        """Pose of ``frame`` in the base frame (forward kinematics)."""
        data = data or self.data
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return data.oMf[fid]

    def frame_position(self, q: np.ndarray, frame: str = names.TIP_FRAME, data=None) -> np.ndarray:
        """Origin of ``frame`` in the base frame (m)."""
        return self.frame_placement(q, frame, data).translation.copy()

    def frame_rotation(self, q: np.ndarray, frame: str = names.TIP_FRAME, data=None) -> np.ndarray:
        """Orientation of ``frame`` in the base frame (3x3)."""
        return self.frame_placement(q, frame, data).rotation.copy()

    def frame_jacobian(
        self,
        q: np.ndarray,
        frame: str = names.TIP_FRAME,
        reference: pin.ReferenceFrame = LOCAL_WORLD_ALIGNED,
        data=None,
    ) -> np.ndarray:
        """6x4 frame Jacobian ``[v; ω] = J q̇`` (default: at the frame origin, base axes)."""
        data = data or self.data
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        return pin.getFrameJacobian(self.model, data, self.frame_id(frame), reference).copy()

    def frame_acceleration_drift(
        self, q: np.ndarray, v: np.ndarray, frame: str = names.TIP_FRAME, data=None
    ) -> np.ndarray:
        """Classical acceleration ``J̇ q̇`` of the frame origin (3,), base axes (q̈ = 0)."""
        data = data or self.data
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        pin.forwardKinematics(self.model, data, q, v, np.zeros(self.nq))
        pin.updateFramePlacements(self.model, data)
        return pin.getFrameClassicalAcceleration(
            self.model, data, self.frame_id(frame), LOCAL_WORLD_ALIGNED
        ).linear.copy()

    # --- dynamics (Eq. 4.2.8) -------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray, data=None) -> np.ndarray:
        """Joint-space inertia H(q) by CRBA, drive-train armature included (symmetric)."""
        data = data or self.data
        pin.crba(self.model, data, np.asarray(q, dtype=float))
        return np.triu(data.M) + np.triu(data.M, 1).T

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray, data=None) -> np.ndarray:
        """C(q, q̇) with Ḣ − 2C skew-symmetric."""
        data = data or self.data
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        return pin.computeCoriolisMatrix(self.model, data, q, v).copy()

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray, data=None) -> np.ndarray:
        """C(q, q̇) q̇ + g(q) by RNEA at zero acceleration."""
        data = data or self.data
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        return pin.nonLinearEffects(self.model, data, q, v).copy()

    def gravity_torque(self, q: np.ndarray, data=None) -> np.ndarray:
        """g(q): the generalized gravity (the torque the motors must apply to hold still)."""
        data = data or self.data
        return pin.computeGeneralizedGravity(self.model, data, np.asarray(q, dtype=float)).copy()

    def inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, data=None
    ) -> np.ndarray:
        """τ = H q̈ + C q̇ + g (RNEA, armature included)."""
        data = data or self.data
        q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
        return pin.rnea(self.model, data, q, v, a).copy()

    def potential_energy(self, q: np.ndarray, data=None) -> float:
        """Gravitational potential energy (J), zero at the base origin height."""
        data = data or self.data
        return float(pin.computePotentialEnergy(self.model, data, np.asarray(q, dtype=float)))

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """½ q̇ᵀ H(q) q̇ (J), drive-train inertia included."""
        v = np.asarray(v, dtype=float)
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower + margin) and np.all(q <= self.upper - margin))


@cache
def shared_model(payload: str = "pawn") -> WamModel:
    """One :class:`WamModel` per payload per process (the model is read-only)."""
    if payload not in payload_names():
        raise ValueError(f"unknown payload {payload!r}; choose one of {payload_names()}")
    return WamModel(payload)
