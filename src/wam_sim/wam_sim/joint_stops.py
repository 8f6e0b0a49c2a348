"""The WAM's mechanical joint stops (§4.2.1: ``q`` lies in a product of open intervals).

Beyond a joint limit a stiff spring–damper pushes the joint back,
``τ_stop = −k (q − q_limit) − c q̇`` clamped so that it only pushes away from the stop (a stop
cannot pull: ``τ_stop ≥ 0`` below the lower limit, ``≤ 0`` above the upper one, the same
clamp as the compliant contact's ``max(0, −k φ − c φ̇)``), zero inside the limits, so a falling
or uncontrolled arm rests on its stops instead of passing through itself.
"""

from __future__ import annotations

import operator

import numpy as np


class JointStops:
    """Spring–damper stops at ``lower``/``upper`` (rad) with stiffness ``k``, damping ``c``."""

    def __init__(
        self, lower: np.ndarray, upper: np.ndarray, stiffness: float, damping: float
    ) -> None:
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self._lower, self._upper = self.lower.tolist(), self.upper.tolist()
        self.stiffness, self.damping = float(stiffness), float(damping)

    def engaged(self, q: np.ndarray) -> bool:
        """Whether a joint is beyond a limit (on Python floats: cheaper than numpy for 4)."""
        q = q.tolist()
        return any(map(operator.lt, q, self._lower)) or any(map(operator.gt, q, self._upper))

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The stops' joint torque (N·m); call when :meth:`engaged`."""
        below, above = np.minimum(q - self.lower, 0.0), np.maximum(q - self.upper, 0.0)
        push = -self.stiffness * (below + above) - self.damping * v
        return np.maximum(push, 0.0) * (below < 0.0) + np.minimum(push, 0.0) * (above > 0.0)
