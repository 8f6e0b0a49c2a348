"""Ordering of stamped measurements: stale, repeated and out-of-order samples are rejected.

A driver node's input stream must advance in time: a sample stamped at or before the newest
accepted one is a repeat or arrived out of order (a stale sample), and filtering it would
corrupt the estimate. A jump forward beyond ``max_gap`` is accepted but tells the caller to
restart its filter (data were lost, or the source restarted).
"""

from __future__ import annotations

import math

from wam_description.rejections import InputError


class StampOrder:
    """The newest accepted stamp of one input stream (s)."""

    def __init__(self, max_gap: float) -> None:
        self.max_gap = max_gap
        self.newest = -math.inf

    def reset(self) -> None:
        self.newest = -math.inf

    def check(self, name: str, stamp: float) -> float:
        """Validate ``stamp`` (s) as the next sample; return the time since the previous one
        (``inf`` for the first sample or after a gap beyond ``max_gap``). Raises
        :class:`InputError` naming the ``name`` stream for a stamp not after the newest."""
        if not math.isfinite(stamp):
            raise InputError(f"{name}: stamp {stamp} is not finite")
        if stamp <= self.newest:
            kind = "repeated" if stamp == self.newest else "out of order (stale)"
            raise InputError(
                f"{name}: stamp {stamp:.6f} s is {kind}; newest is {self.newest:.6f} s"
            )
        elapsed = stamp - self.newest
        self.newest = stamp
        return elapsed if elapsed <= self.max_gap else math.inf
