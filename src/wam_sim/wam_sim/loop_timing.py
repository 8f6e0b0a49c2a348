"""How fresh the commands are that the real-time simulator integrates (no rclpy).

In real time the simulator publishes the sensors of cycle k, then integrates cycle k at its
deadline with the newest command it holds. A command *answers* cycle k when it was computed
from cycle k's sensors (``MotorCurrentCommand.cycle == k``); a cycle integrated with an older
command is a *missed cycle* of the loop. :class:`CommandLatency` keeps the time from sending
a cycle's sensors to receiving its answer over the last ``window`` answers, preallocated (one
store per cycle on the 1 kHz path).
"""

from __future__ import annotations

import numpy as np

WINDOW = 1000  # answers kept: one second at 1 kHz
# Titles of sim_node's /diagnostics reports ("<node>: <title>"): its step counters and the
# answer latency of :class:`CommandLatency`.
TIMING_REPORT, LATENCY_REPORT = TIMING_REPORTS = ("timing", "command latency")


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
