"""The driver's output safety: enable/disable, latched emergency stop, and the watchdog.

Outputs (the amplifier-enable line and non-zero DAC codes) are on only in state
``ENABLED``. Every other state answers each cycle with zero currents:

* ``DISABLED``: at start-up unless enabled by parameter, or after ``enable(False)``;
* ``EMERGENCY_STOP``: latched by :meth:`OutputSafety.emergency_stop` until ``enable(True)``;
* ``WATCHDOG_FAULT``: no fresh, valid torque command for ``watchdog_cycles`` consecutive
  cycles (a missed cycle is one answered without its command: lost, rejected, or not in
  time); the outputs stay off until ``enable(True)``.

While enabled, a missed cycle holds the last applied DAC codes (as the card's DACs do),
until the watchdog trips at the ``watchdog_cycles``-th consecutive miss and zeroes them.
"""

from __future__ import annotations

from enum import Enum


class OutputState(Enum):
    DISABLED = "disabled"
    ENABLED = "enabled"
    EMERGENCY_STOP = "emergency stop"
    WATCHDOG_FAULT = "watchdog fault"


class OutputSafety:
    """State machine of the outputs, with counts for diagnostics."""

    def __init__(self, watchdog_cycles: int, enabled: bool) -> None:
        self.watchdog_cycles = int(watchdog_cycles)
        self.state = OutputState.ENABLED if enabled else OutputState.DISABLED
        self.fault = ""
        self.missed = 0  # consecutive missed cycles while enabled
        self.last_miss = "none"  # why the last missed cycle was missed
        self.counts = {"missed_cycles": 0, "watchdog_trips": 0, "emergency_stops": 0}

    @property
    def outputs_on(self) -> bool:
        return self.state is OutputState.ENABLED

    def enable(self, on: bool) -> str:
        """Switch the outputs on (clearing a latched stop or fault) or off; a message."""
        before = self.state
        self.state = OutputState.ENABLED if on else OutputState.DISABLED
        self.missed = 0
        if on and before in (OutputState.EMERGENCY_STOP, OutputState.WATCHDOG_FAULT):
            cleared, self.fault = self.fault, ""
            return f"outputs enabled (cleared {before.value}: {cleared})"
        return f"outputs {self.state.value} (were {before.value})"

    def emergency_stop(self, reason: str) -> str:
        self.state = OutputState.EMERGENCY_STOP
        self.fault = reason
        self.counts["emergency_stops"] += 1
        return f"emergency stop latched ({reason}); outputs off until re-enabled"

    def command_applied(self) -> None:
        self.missed = 0

    def cycle_missed(self, why: str) -> bool:
        """Count a missed cycle; True if the watchdog tripped now."""
        if not self.outputs_on:
            return False
        self.missed += 1
        self.counts["missed_cycles"] += 1
        self.last_miss = why
        if self.missed < self.watchdog_cycles:
            return False
        self.state = OutputState.WATCHDOG_FAULT
        self.fault = f"no valid torque command for {self.missed} cycles (last: {why})"
        self.counts["watchdog_trips"] += 1
        return True
