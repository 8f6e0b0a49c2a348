"""Pose sets and a gravity-compensated joint PD that drives the arm through them via the driver.

:data:`CALIBRATION_POSES` is the default pose set of ``pose_sequence`` and of the JR3 payload
calibration (thesis §C.3): the gravity direction in the sensor frame, ``Eᵀ g``, takes eight
directions that span all three sensor axes with both signs of x, y and z among them, so the
regressor of the gravity wrench ``[m Eᵀg; c × m Eᵀg]`` plus the six biases has full rank. All
poses lie inside the joint limits with a margin of at least 0.1 rad, and keep the probe tip
above z = −0.25 m (base frame).

The motion (:class:`PoseSequence`) joins the poses by minimum-jerk segments (zero velocity and
acceleration at each pose) of ``move_time`` s, each followed by ``dwell_time`` s at rest. The
control law (:class:`GravityCompensatedPD`) is ``τ = g(q) + Kp (q_d − q) + Kd (q̇_d − q̂̇)``,
with ``g(q)`` from the one WAM model and ``q̂̇`` a first-order low-pass (cut-off ω) of the
differenced measured angles; the torques are limited at motor level to the cable limits so
the driver never has to clamp them.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

from wam_description.model import WamModel
from wam_description.rejections import InputError
from wam_description.transmission import Transmission

CALIBRATION_POSES: Final = (
    (0.1, 0.9, 0.2, 1.5),  # sim_node's start pose
    (0.0, 0.0, 0.0, 0.0),  # straight up: gravity along −z of the sensor
    (0.0, 0.6, 1.4, 1.2),  # +x, −y
    (0.0, 0.6, -1.4, 1.2),  # +x, +y
    (0.0, 1.2, 0.0, 1.5),  # +z
    (0.0, 1.5, 0.0, 2.8),  # −x
    (0.0, -0.5, 1.5, 2.5),  # +x, +y, +z
    (0.0, -0.8, -1.5, 2.0),  # +x, −y, +z
)
KP: Final = (300.0, 300.0, 100.0, 60.0)  # N·m/rad
KD: Final = (8.0, 8.0, 3.0, 1.5)  # N·m·s/rad
VELOCITY_CUTOFF: Final = 180.0  # rad/s, libbarrett's joint velocity filter (wam4.yaml)


def parse_poses(text: str, size: int = 4) -> tuple[tuple[float, ...], ...]:
    """Poses from ``"q1 q2 q3 q4; q1 q2 q3 q4; ..."`` (rad), or :class:`InputError`."""
    poses = []
    for i, chunk in enumerate(p for p in text.split(";") if p.strip()):
        try:
            pose = tuple(float(x) for x in chunk.replace(",", " ").split())
        except ValueError:
            raise InputError(f"pose {i}: {chunk.strip()!r} is not {size} numbers") from None
        if len(pose) != size or not np.all(np.isfinite(pose)):
            raise InputError(f"pose {i}: {chunk.strip()!r} is not {size} finite numbers")
        poses.append(pose)
    if not poses:
        raise InputError("no poses given")
    return tuple(poses)


def minimum_jerk(s: float) -> tuple[float, float]:
    """Shape 10s³ − 15s⁴ + 6s⁵ and its derivative d/ds, for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2), 30.0 * s**2 * (1.0 - s) ** 2


class PoseSequence:
    """q_d(t) from ``start`` through ``poses``: ``move_time`` per move, ``dwell_time`` at rest."""

    def __init__(
        self,
        model: WamModel,
        start: NDArray,
        poses,
        move_time: float,
        dwell_time: float,
        margin: float = 0.05,
    ) -> None:
        if not (move_time > 0.0 and dwell_time >= 0.0):
            raise InputError(
                f"move time must be > 0 and dwell time >= 0, got {move_time} and {dwell_time}"
            )
        self.poses = np.asarray(poses, dtype=float)
        for i, pose in enumerate(self.poses):
            if not model.within_limits(pose, margin):
                raise InputError(f"pose {i} {pose.tolist()} is not {margin} rad inside the limits")
        self.waypoints = np.vstack([np.asarray(start, dtype=float), self.poses])
        self.move_time, self.dwell_time = float(move_time), float(dwell_time)
        self.segment_time = self.move_time + self.dwell_time

    @property
    def duration(self) -> float:
        return len(self.poses) * self.segment_time

    def segment(self, t: float) -> int:
        """Index of the pose being approached or held at time t (clamped to the last)."""
        return min(int(max(t, 0.0) // self.segment_time), len(self.poses) - 1)

    def reference(self, t: float) -> tuple[NDArray, NDArray]:
        """q_d(t) and q̇_d(t)."""
        i = self.segment(t)
        a, b = self.waypoints[i], self.waypoints[i + 1]
        shape, rate = minimum_jerk((t - i * self.segment_time) / self.move_time)
        return a + shape * (b - a), (rate / self.move_time) * (b - a)


class GravityCompensatedPD:
    """``τ = g(q) + Kp (q_d − q) + Kd (q̇_d − q̂̇)``, limited to the cable limits (motor level)."""

    def __init__(
        self,
        model: WamModel,
        transmission: Transmission,
        kp=KP,
        kd=KD,
        velocity_cutoff: float = VELOCITY_CUTOFF,
    ) -> None:
        self.model, self.transmission = model, transmission
        self.data = model.create_data()
        self.kp, self.kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        self.cutoff = float(velocity_cutoff)
        self._q: NDArray | None = None
        self._t = 0.0
        self.velocity = np.zeros(len(self.kp))

    def torques(self, t: float, q: NDArray, q_d: NDArray, v_d: NDArray) -> NDArray:
        """Joint torques (N·m) for the measured angles ``q`` at time ``t``."""
        if self._q is not None and t > self._t:
            dt = t - self._t
            alpha = 1.0 - np.exp(-self.cutoff * dt)
            self.velocity += alpha * ((q - self._q) / dt - self.velocity)
        self._q, self._t = q.copy(), t
        tau = self.model.gravity_torque(q, self.data)
        tau = tau + self.kp * (q_d - q) + self.kd * (v_d - self.velocity)
        tr = self.transmission
        limit = tr.motor_torque_limit
        return tr.joint_torques(np.clip(tr.motor_torques(tau), -limit, limit))
