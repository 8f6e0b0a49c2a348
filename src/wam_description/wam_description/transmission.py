"""The WAM's cable transmission and motors: joint ↔ motor positions, torques and currents.

Matrices and constants are those of ``wam4.yaml`` (``actuation``), in libbarrett's
convention (``config/wam4_README.md`` §4): motor angles ``m = j2mp · q``; joint angles
``q = m2jp · m``; motor torques ``τ_m = j2mt · τ`` with ``j2mt = m2jpᵀ``; joint torques
``τ = mt2jt · τ_m`` with ``mt2jt = j2mpᵀ``. J2 and J3 share motors M2 and M3 through the
cable differential, so limits are enforced on motor torques, not joint by joint.

Encoders: motor-side counts, ``counts_per_revolution`` per motor turn; a hardware counter of
``counter_bits`` bits wraps modulo 2^bits (the ServoToGo card latches 24-bit counters).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from wam_description.reference import wam4

SERVOTOGO_COUNTER_BITS = 24


@dataclass(frozen=True)
class Transmission:
    """The derived matrices and constants are computed once (read every control cycle)."""

    j2mp: np.ndarray
    m2jp: np.ndarray
    torque_constant: float  # N·m/A, equal for M1..M4
    motor_torque_limit: np.ndarray  # N·m per motor (cable limits)
    counts_per_revolution: int
    counter_bits: int = SERVOTOGO_COUNTER_BITS

    @cached_property
    def j2mt(self) -> np.ndarray:
        return self.m2jp.T

    @cached_property
    def mt2jt(self) -> np.ndarray:
        return self.j2mp.T

    @cached_property
    def current_limit(self) -> np.ndarray:
        """A per motor that produces the motor torque limit."""
        return self.motor_torque_limit / self.torque_constant

    # --- positions -------------------------------------------------------------------
    def motor_positions(self, q: np.ndarray) -> np.ndarray:
        """m = j2mp · q (rad at the motor shafts); ``q`` may be (..., 4)."""
        return np.dot(q, self.mt2jt)  # mt2jt = j2mpᵀ

    def joint_positions(self, m: np.ndarray) -> np.ndarray:
        """q = m2jp · m."""
        return np.dot(m, self.j2mt)  # j2mt = m2jpᵀ

    # --- torques and currents ---------------------------------------------------------
    def motor_torques(self, tau: np.ndarray) -> np.ndarray:
        """τ_m = j2mt · τ."""
        return np.dot(tau, self.m2jp)  # m2jp = j2mtᵀ

    def joint_torques(self, tau_m: np.ndarray) -> np.ndarray:
        """τ = mt2jt · τ_m."""
        return np.dot(tau_m, self.j2mp)  # j2mp = mt2jtᵀ

    def currents_for(self, tau: np.ndarray) -> np.ndarray:
        """Motor currents (A) that produce joint torques ``tau``."""
        return self.motor_torques(tau) / self.torque_constant

    def joint_torques_from_currents(self, currents: np.ndarray) -> np.ndarray:
        """Joint torques (N·m) from motor currents (A), ideal motors."""
        return self.joint_torques(np.asarray(currents) * self.torque_constant)

    # --- encoders -----------------------------------------------------------------------
    @cached_property
    def counter_mask(self) -> int:
        """``2^bits − 1``: a count ``& mask`` is the count modulo ``2^bits``."""
        return (1 << self.counter_bits) - 1

    @cached_property
    def radians_per_count(self) -> float:
        return 2.0 * np.pi / self.counts_per_revolution

    def encoder_counts(self, motor_angles: np.ndarray, offsets: np.ndarray | int = 0) -> np.ndarray:
        """Raw counter values of motor angles: quantized (floor), plus the counters' power-up
        ``offsets`` (counts at zero angle), wrapped to the counter width."""
        counts = np.floor(np.divide(motor_angles, self.radians_per_count)).astype(np.int64)
        counts += offsets
        counts &= self.counter_mask  # modulo 2^bits (two's complement)
        return counts

    def unwrap_counts(self, raw: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """Continuous counts from raw wrapped counts, given the previous continuous counts.

        Valid while a motor moves less than half the counter range between two samples.
        """
        previous = np.asarray(previous, dtype=np.int64)
        half = 1 << (self.counter_bits - 1)
        # the change taken in [−half, half): the shortest way round the wrap
        return previous + (np.asarray(raw, dtype=np.int64) - previous + half) % (2 * half) - half

    def joint_positions_from_counts(self, counts: np.ndarray) -> np.ndarray:
        """Joint angles of continuous (unwrapped) motor counts, at the centre of each count."""
        return self.joint_positions(
            (np.asarray(counts, dtype=float) + 0.5) * self.radians_per_count
        )


def wam_transmission() -> Transmission:
    """The WAM's transmission from ``wam4.yaml``."""
    act = wam4()["actuation"]
    return Transmission(
        j2mp=np.asarray(act["j2mp"], dtype=float),
        m2jp=np.linalg.inv(np.asarray(act["j2mp"], dtype=float)),
        torque_constant=float(act["motor"]["torque_constant"]),
        motor_torque_limit=np.asarray(
            wam4()["limits"]["torque"]["motor_level"]["cable_limit"], dtype=float
        ),
        counts_per_revolution=int(act["encoders"]["motor_counts_per_rev"]),
    )
