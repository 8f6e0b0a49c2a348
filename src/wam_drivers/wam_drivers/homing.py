"""Encoder counts → motor angles → joint angles, referenced at a known start pose (homing).

The ServoToGo counters are incremental: they start at zero wherever the arm stood when they
were reset, and the simulator adds an unknown power-up offset to its counts, so counts are
never absolute. :class:`Homing` takes the first sample as the arm standing at
``home_positions`` (a parameter; its default is the simulator's start pose), then tracks
every motor by unwrapping its 24-bit counter (``Transmission.unwrap_counts``):

    m = j2mp · q_home + (c − c₀) · 2π / counts_per_revolution,    q = m2jp · m,

the J2/J3 differential included (``wam_description.transmission``). The motor angle is then
within one count of the truth (the fraction of a count the arm stood at is unknown), so each
joint angle is within ``Σᵢ |m2jp|ⱼᵢ`` counts' worth of angle of the truth.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_description.transmission import Transmission


class Homing:
    """Joint angles from raw wrapped motor counts, homed at the first sample."""

    def __init__(self, transmission: Transmission, home_positions: NDArray) -> None:
        self.transmission = transmission
        self.home_positions = np.asarray(home_positions, dtype=float)
        self._home_motor = transmission.motor_positions(self.home_positions)
        self._start: NDArray | None = None
        self._counts: NDArray | None = None

    @property
    def homed(self) -> bool:
        return self._start is not None

    def rehome(self) -> None:
        """Forget the reference: the next sample is taken at ``home_positions`` again."""
        self._start = self._counts = None

    def joint_positions(self, raw_counts: NDArray) -> NDArray:
        """Joint angles (rad) of the raw counter values of one sample (homes on the first)."""
        raw = np.asarray(raw_counts, dtype=np.int64)
        if self._counts is None:
            self._start = self._counts = raw.copy()
        else:
            self._counts = self.transmission.unwrap_counts(raw, self._counts)
        t = self.transmission
        motor = self._home_motor + (self._counts - self._start) * t.radians_per_count
        return t.joint_positions(motor)

    def joint_quantum(self) -> NDArray:
        """Bound (rad) of each joint angle's error: one count on every motor it depends on."""
        t = self.transmission
        return np.abs(t.m2jp).sum(axis=1) * t.radians_per_count
