"""Ordering of stamped measurements: stale and out-of-order samples are rejected.

A driver node's input stream must advance in time: a sample stamped before the newest
accepted one arrived out of order (a stale sample), and filtering it would corrupt the
estimate. A sample stamped exactly at the newest one is a duplicate (sim_node resends a
cycle's sensors while it waits for a command, and the driver answers each resend): it is
dropped and reported as :class:`DuplicateStampError`, which callers count apart from
rejections. A jump forward beyond ``max_gap`` is accepted but tells the caller to restart
its filter (data were lost, or the source restarted).
"""

from __future__ import annotations

import math

from wam_description.rejections import InputError


class DuplicateStampError(InputError):
    """A sample with the newest accepted stamp again (a resend, not an error of the source)."""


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
        if stamp == self.newest:
            raise DuplicateStampError(f"{name}: stamp {stamp:.6f} s again (a resend)")
        if stamp < self.newest:
            raise InputError(
                f"{name}: stamp {stamp:.6f} s is out of order (stale); newest is "
                f"{self.newest:.6f} s"
            )
        elapsed = stamp - self.newest
        self.newest = stamp
        return elapsed if elapsed <= self.max_gap else math.inf
