"""How fresh the commands are that the real-time simulator integrates (no rclpy).

In real time the simulator publishes the sensors of cycle k, then integrates cycle k at its
deadline with the newest command it holds. A command *answers* cycle k when it was computed
from cycle k's sensors (``MotorCurrentCommand.cycle == k``); a cycle integrated with an older
command is a *missed cycle* of the loop. :class:`CommandLatency` keeps the time from sending
a cycle's sensors to receiving its answer over the last ``window`` answers, preallocated (one
store per cycle on the 1 kHz path). :class:`CommandAge` counts how old the torque in use is:
cycle k integrated with the answer to cycle j drives the arm until ``t_{k+1}`` with a
torque computed from the sensors of ``t_j``, ``k + 1 − j`` periods before (1 for the cycle's
own answer, 2 after one missed cycle).
"""

from __future__ import annotations

import numpy as np

WINDOW = 1000  # answers kept: one second at 1 kHz
# Titles of sim_node's /diagnostics reports ("<node>: <title>"): its step counters and the
# answer latency of :class:`CommandLatency`.
TIMING_REPORT, LATENCY_REPORT = TIMING_REPORTS = ("timing", "command latency")
OLDEST_AGE = 8  # cycles: older commands share the last bin
AGE_KEYS = (
    *(f"command_age_{age}" for age in range(1, OLDEST_AGE)),
    f"command_age_{OLDEST_AGE}_or_more",
)


class CommandLatency:
    """Sensors-to-answer latencies (s) of the last ``window`` answered cycles."""

    def __init__(self, window: int = WINDOW) -> None:
        self._samples = np.full(window, np.nan)
        self._next = 0

    def add(self, seconds: float) -> None:
        self._samples[self._next % self._samples.size] = seconds
        self._next += 1

    def summary(self) -> dict[str, float]:
        """p50, p99 and max (ms) over the window; NaN before the first answer."""
        kept = self._samples[: min(self._next, self._samples.size)] * 1e3
        if not kept.size:
            return {"latency_p50_ms": np.nan, "latency_p99_ms": np.nan, "latency_max_ms": np.nan}
        p50, p99 = np.percentile(kept, [50, 99])
        return {
            "latency_p50_ms": round(float(p50), 3),
            "latency_p99_ms": round(float(p99), 3),
            "latency_max_ms": round(float(kept.max()), 3),
        }


class CommandAge:
    """How many integrated cycles drove the arm with a torque of each age (periods from the
    sensors it was computed from to the end of the cycle; 1 = the cycle's own answer), since
    start; ages of :data:`OLDEST_AGE` and more share the last bin."""

    def __init__(self) -> None:
        self.counts = [0] * OLDEST_AGE

    def add(self, age: int) -> None:
        self.counts[min(max(age, 1), OLDEST_AGE) - 1] += 1

    def summary(self) -> dict[str, int]:
        """The counts per age, as :data:`AGE_KEYS`."""
        return dict(zip(AGE_KEYS, self.counts, strict=True))


def age_percentile(counts: list[int] | np.ndarray, percent: float) -> int | None:
    """The ``percent``-th percentile of the ages binned as :class:`CommandAge` (the smallest
    age with at least that share of the cycles at or below it; :data:`OLDEST_AGE` stands for
    that age or more); None without cycles."""
    cumulative = np.cumsum(counts)
    if not cumulative.size or cumulative[-1] <= 0:
        return None
    return int(np.searchsorted(cumulative, percent * cumulative[-1] / 100.0)) + 1
