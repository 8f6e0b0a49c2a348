"""Exact derivatives of the end-effector position p(q) and link-4 axis o(q) up to order 3.

For a chain of revolute joints with world axes wⱼ(q) through points aⱼ(q), a vector attached
beyond joint j turns about wⱼ: ∂p/∂qⱼ = wⱼ × (p − aⱼ), ∂o/∂qⱼ = wⱼ × o, and ∂wₖ/∂qⱼ = wⱼ × wₖ
for j < k. Applying the rule again gives, for sorted indices i ≤ j ≤ k,

    ∂²p/∂qᵢ∂qⱼ = wᵢ × ∂p/∂qⱼ,     ∂³p/∂qᵢ∂qⱼ∂qₖ = wᵢ × ∂²p/∂qⱼ∂qₖ,

and the same for o. p, o and the wⱼ (the angular rows of the frame Jacobian, whose linear
rows are ∂p/∂qⱼ, Eq. 2.2.9) come from the joint placements of the Pinocchio model, a serial
chain of z-axis revolute joints (the WAM's URDF convention), composed for a whole batch at
once with vectorised numpy: oRⱼ = oRⱼ₋₁ ʲ⁻¹Rⱼ Rz(qⱼ), aⱼ = aⱼ₋₁ + oRⱼ₋₁ ʲ⁻¹aⱼ, wⱼ the z
column of oRⱼ. The higher orders follow exactly from cross products. o is the z axis of the
tip frame, along the forearm (link 4's z axis, Eq. 2.5.10).
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from wam_description import names
from wam_description.model import WamModel

RECENT_RESULTS = 6  # evaluations WamKinematics keeps (first-order ones included)


class TipKinematics(NamedTuple):
    """p (N, 3) with ∂p (N, 3, q), ∂²p (N, 3, q, q), ∂³p (N, 3, q, q, q); o with ∂o, ∂²o."""

    position: NDArray
    jacobian: NDArray
    hessian: NDArray
    third: NDArray | None  # only when asked for (the end-effector speed term needs it)
    axis: NDArray
    axis_jacobian: NDArray | None  # only when asked for (the alignment term needs them)
    axis_hessian: NDArray | None


def _turned(axes: NDArray, vectors: NDArray) -> NDArray:
    """wⱼ × vⱼ for axes, vectors (N, q, 3) (or vectors (N, 1, 3)), as columns (N, 3, q)."""
    w0, w1, w2 = axes[:, :, 0], axes[:, :, 1], axes[:, :, 2]
    v0, v1, v2 = vectors[:, :, 0], vectors[:, :, 1], vectors[:, :, 2]
    out = np.empty((axes.shape[0], 3, axes.shape[1]))
    out[:, 0] = w1 * v2 - w2 * v1
    out[:, 1] = w2 * v0 - w0 * v2
    out[:, 2] = w0 * v1 - w1 * v0
    return out


@functools.cache
def _multi_indices(q: int, order: int) -> tuple[NDArray, NDArray]:
    """For all sorted multi-indices i ≤ j ≤ … of an order: i, and the flat index of (j, …)."""
    index = np.sort(np.indices((q,) * order).reshape(order, -1), axis=0)
    return index[0], np.ravel_multi_index(tuple(index[1:]), (q,) * (order - 1))


def _raise_order(axes: NDArray, lower: NDArray, order: int) -> NDArray:
    """Order-m derivatives from order-(m−1) ones: ∂ᵢ X_s = wᵢ × X_s for i ≤ min(s).

    For every multi-index (sorted: i ≤ j ≤ …) the smallest index turns the lower-order
    derivative of the others; all multi-indices are evaluated at once.
    """
    count, _, q = lower.shape[:3]
    first, rest = _multi_indices(q, order)
    x = lower.reshape(count, 3, -1)[:, :, rest]  # (N, 3, qᵐ)
    w = axes[:, first, :]  # (N, qᵐ, 3)
    out = np.empty_like(x)
    out[:, 0] = w[:, :, 1] * x[:, 2] - w[:, :, 2] * x[:, 1]
    out[:, 1] = w[:, :, 2] * x[:, 0] - w[:, :, 0] * x[:, 2]
    out[:, 2] = w[:, :, 0] * x[:, 1] - w[:, :, 1] * x[:, 0]
    return out.reshape((count, 3) + (q,) * order)


class WamKinematics:
    """Batched tip kinematics of a :class:`WamModel` (a serial chain of z-axis revolute joints)."""

    def __init__(self, model: WamModel, frame: str = names.TIP_FRAME) -> None:
        self.model = model
        self.nq = model.nq
        chain, self._tip = _serial_chain(model.model, model.frame_id(frame))
        self._rotations = np.array([rotation for rotation, _ in chain])
        self._offsets = np.array([offset for _, offset in chain])
        self._recent: OrderedDict[tuple, TipKinematics | tuple] = OrderedDict()

    @functools.cached_property
    def axis_reach(self) -> NDArray:
        """Lⱼ ≥ max_q ‖∂p/∂qⱼ‖ per joint: ‖wⱼ × (p − aⱼ)‖ ≤ ‖p − aⱼ‖, at most the lengths of
        the offsets beyond joint j and the tip's (triangle inequality), for every q."""
        lengths = np.linalg.norm(self._offsets, axis=1)
        tip = float(np.linalg.norm(self._tip[1]))
        return np.array([lengths[j + 1 :].sum() + tip for j in range(self.nq)])

    @functools.cached_property
    def stretched_elbow(self) -> float:
        """The last joint's angle q* at which the tip is farthest from the shoulder.

        The shoulder is the origin of joint 2, where the axes of joints 1–3 meet, so the
        shoulder–tip distance d depends on the last joint only, and d² = A + B cos(q − q*)
        (a point turning about one axis): q* follows from d² at q = 0, π/2, π.
        """
        q = np.zeros((3, self.nq))
        q[:, -1] = 0.0, 0.5 * np.pi, np.pi
        p, _, _, _ = self.first_order(q)
        shoulder = self._shoulder(q)
        d2 = np.sum((p - shoulder) ** 2, axis=1)
        return float(np.arctan2(d2[1] - 0.5 * (d2[0] + d2[2]), 0.5 * (d2[0] - d2[2])))

    def elbow_branch(self, q: NDArray) -> NDArray:
        """+1 or −1 per configuration (N, q): on which side of the stretched (q*) and folded
        (q* + π) elbow the last joint is (0 exactly there).

        With the tip held on a surface the branch can change only through those singular
        configurations (the 4-DOF arm's self-motion keeps the shoulder–tip distance).
        """
        return np.sign(np.sin(q[:, -1] - self.stretched_elbow))

    def _shoulder(self, q: NDArray) -> NDArray:
        """The origins of joint 2 (N, 3) (fixed in the base when joint 1 turns about them)."""
        rotation = self._rotations[0] @ _rz(q[:, 0])
        return self._offsets[0] + rotation @ self._offsets[1]

    def position(self, q: NDArray) -> NDArray:
        """p(q) for a batch (N, q) → (N, 3). Not kept among the recent results: its batches
        (certificates over thousands of boxes, checks of every sample) are not evaluated
        again, and would push out the knots Newton does evaluate again."""
        return self._first_order(np.ascontiguousarray(q, dtype=float))[0]

    def first_order(self, q: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """p (N, 3), ∂p (N, 3, q), joint axes w (N, q, 3) and o (N, 3).

        The last few results are kept (read-only), as by :meth:`evaluate`: Newton's
        restoration ends at the knots where the cost terms are evaluated next.
        """
        q = np.ascontiguousarray(q, dtype=float)
        key = (q.tobytes() + np.asarray(q.shape).tobytes(), "first")
        if key not in self._recent:
            result = self._first_order(q)
            for part in result:
                part.flags.writeable = False
            self._keep(key, result)
        return self._recent[key]

    def _first_order(self, q: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        count, joints = q.shape[0], len(self._offsets)
        cos, sin = np.cos(q[:, :joints]), np.sin(q[:, :joints])
        turn = np.zeros((count, joints, 3, 3))  # Rz(qⱼ)
        turn[:, :, 0, 0], turn[:, :, 0, 1], turn[:, :, 1, 0] = cos, -sin, sin
        turn[:, :, 1, 1], turn[:, :, 2, 2] = cos, 1.0
        local = self._rotations @ turn  # ʲ⁻¹Rⱼ Rz(qⱼ)
        axes, origins = np.zeros((count, self.nq, 3)), np.zeros((count, self.nq, 3))
        rotation, origins[:, 0] = local[:, 0], self._offsets[0]
        axes[:, 0], origin = rotation[:, :, 2], origins[:, 0]
        for j in range(1, joints):
            origin = origin + rotation @ self._offsets[j]
            rotation = rotation @ local[:, j]
            axes[:, j], origins[:, j] = rotation[:, :, 2], origin
        tip_rotation, tip_offset = self._tip
        p = origin + rotation @ tip_offset
        jac = _turned(axes, p[:, None, :] - origins)
        return p, jac, axes, rotation @ tip_rotation[:, 2]

    def evaluate(self, q: NDArray, third_order: bool = False, axis: bool = True) -> TipKinematics:
        """Derivatives for a batch of configurations (N, q); ∂³p only if ``third_order``, the
        axis o's derivatives only if ``axis`` (else ``None``).

        The last few results are kept (read-only): Newton's line search evaluates the
        constraints and the cost terms at the same knots more than once.
        """
        q = np.ascontiguousarray(q, dtype=float)
        key = (q.tobytes() + np.asarray(q.shape).tobytes(), third_order, axis)
        if key in self._recent:
            return self._recent[key]
        p, jac, axes, o = self.first_order(q)
        hessian = _raise_order(axes, jac, 2)
        third = _raise_order(axes, hessian, 3) if third_order else None
        o_jac = o_hess = None
        if axis:
            o_jac = _turned(axes, o[:, None, :])
            o_hess = _raise_order(axes, o_jac, 2)
        result = TipKinematics(p, jac, hessian, third, o, o_jac, o_hess)
        self._keep(key, result)
        return result

    def _keep(self, key: tuple, result) -> None:
        self._recent[key] = result
        if len(self._recent) > RECENT_RESULTS:
            self._recent.popitem(last=False)


def _rz(angles: NDArray) -> NDArray:
    """Rz(θ) for a batch of angles (N,) → (N, 3, 3)."""
    cos, sin = np.cos(angles), np.sin(angles)
    turn = np.zeros((angles.size, 3, 3))
    turn[:, 0, 0], turn[:, 0, 1], turn[:, 1, 0], turn[:, 1, 1] = cos, -sin, sin, cos
    turn[:, 2, 2] = 1.0
    return turn


def _serial_chain(model: pin.Model, frame: int) -> tuple[list[tuple[NDArray, NDArray]], tuple]:
    """(ʲ⁻¹Rⱼ, ʲ⁻¹aⱼ) of the joints up to the frame's parent, and the frame's (R, a) on it."""
    parent = model.frames[frame].parentJoint
    chain = []
    for j in range(1, parent + 1):
        if model.parents[j] != j - 1 or model.joints[j].shortname() != "JointModelRZ":
            raise ValueError(f"joint {model.names[j]} is not a z revolute joint of a serial chain")
        placement = model.jointPlacements[j]
        chain.append((placement.rotation.copy(), placement.translation.copy()))
    placement = model.frames[frame].placement
    return chain, (placement.rotation.copy(), placement.translation.copy())
