"""One control cycle of the ServoToGo driver, without ROS: counts in, joint angles out; joint
torques in, DAC codes out; safety in between (the hardware-interface layer of the suite).

Per cycle ``k`` (``t_k = k T``):

1. :meth:`StgDriver.sample` latches and reads the card's counters and returns the joint
   angles at t_k (:class:`~wam_drivers.homing.Homing`) and, in :attr:`StgDriver.effort`, the
   joint torques applied over the cycle that ended at t_k (the answer to cycle k − 1, as
   clamped and quantized). With the outputs off, cycle k is answered at once: zero codes.
2. :meth:`StgDriver.command` applies the torque command for cycle k (validated: the cycle
   must be the one waiting for its answer; length, finite values and the motors' peak are
   checked by :class:`~wam_drivers.motor_output.MotorOutput`) and answers the cycle. With a
   :attr:`StgDriver.ripple` table, the motor torques are first corrected by the predicted
   torque ripple at the rotor angles of t_k (feed-forward, Eq. C.1.1:
   :meth:`~wam_drivers.ripple.RippleTable.compensated_torques`), before the current clamp.
3. Or :meth:`StgDriver.miss` answers cycle k without a command (timeout, or its command was
   rejected): the last codes are held, until the watchdog trips and zeroes them
   (:class:`~wam_drivers.safety.OutputSafety`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_description.rejections import InputError
from wam_drivers.homing import Homing
from wam_drivers.motor_output import MotorOutput
from wam_drivers.ripple import RippleTable
from wam_drivers.safety import OutputSafety
from wam_drivers.servotogo import ServoToGoCard


class StaleCommandError(InputError):
    """A command for a cycle already answered: a late answer (the loop fell behind), not
    malformed input."""


class StgDriver:
    """The card, the homing, the torque-to-DAC path and the output safety, cycle by cycle."""

    def __init__(
        self, card: ServoToGoCard, homing: Homing, output: MotorOutput, safety: OutputSafety
    ) -> None:
        self.card, self.homing, self.output, self.safety = card, homing, output, safety
        card.initialize()
        self._amplifiers_on = False
        self.codes = output.zero_codes.copy()
        self.cycle: int | None = None
        self._last_off_cycle = -1  # last cycle sampled (and answered) with the outputs off
        self.answered = True
        self.applied = np.zeros(output.size)  # joint torques of the codes last written
        self.effort = self.applied.copy()  # applied over the cycle that ended at t_k
        self.counts = {"cycles": 0, "commands_applied": 0, "ignored_while_off": 0}
        self.ripple: RippleTable | None = None  # feed-forward ripple compensation, off if None
        self._motor_angles = np.zeros(output.size)  # homed rotor angles at t_k (rad)

    # --- sampling ----------------------------------------------------------------------
    def sample(self, cycle: int) -> NDArray:
        """Joint angles (rad) at t_k; answers cycle k at once when the outputs are off."""
        if self.cycle is not None and cycle <= self.cycle:
            raise InputError(f"sample of cycle {cycle} is not after cycle {self.cycle}")
        if not self.answered:
            self.miss(f"cycle {self.cycle} got no command before cycle {cycle}")
        self.card.latch_counters()
        positions = self.homing.joint_positions(self.card.read_counters())
        if self.ripple is not None:
            self._motor_angles = self.output.transmission.motor_positions(positions)
        self.cycle, self.answered = cycle, False
        self.effort = self.applied.copy()
        self.counts["cycles"] += 1
        if not self.safety.outputs_on:
            self._last_off_cycle = cycle
            self._write_off()
        return positions

    # --- answers -----------------------------------------------------------------------
    def command(self, cycle: int, torques) -> bool:
        """Apply the torque command for ``cycle``; True if that answered the waiting cycle.

        Raises :class:`StaleCommandError` for a stale cycle, :class:`InputError` for a future
        cycle and for invalid torques (an
        invalid command for the waiting cycle answers it as missed first). With the outputs
        off, or for a cycle that was sampled while they were off, commands are ignored
        (counted) and False returned.
        """
        if not self.safety.outputs_on or cycle <= self._last_off_cycle:
            self.counts["ignored_while_off"] += 1  # incl. late answers to cycles sampled off
            return False
        waiting = self.cycle if not self.answered else None
        if waiting is None or cycle < waiting:
            raise StaleCommandError(
                f"command for cycle {cycle} is stale (last sample: {self.cycle})"
            )
        if cycle > waiting:
            raise InputError(f"command for cycle {cycle} is ahead of cycle {waiting}")
        try:
            tau = self.output.validate(torques)
        except InputError as err:
            self.miss(f"invalid command: {err}")
            raise
        if self.ripple is not None:
            tau = self._compensated(tau)
        self._set_amplifiers(True)
        self._write(self.output.codes_for(tau))
        self.safety.command_applied()
        self.counts["commands_applied"] += 1
        return True

    def _compensated(self, tau: NDArray) -> NDArray:
        """Joint torques whose motor torques, with the predicted ripple, give ``tau``."""
        tr = self.output.transmission
        motor = self.ripple.compensated_torques(
            self._motor_angles, tr.motor_torques(tau), tr.torque_constant
        )
        return tr.joint_torques(motor)

    def miss(self, why: str) -> bool:
        """Answer the waiting cycle without a command; True if the watchdog tripped."""
        if self.answered:
            return False
        tripped = self.safety.cycle_missed(why)
        if self.safety.outputs_on:
            self._write(self.codes)
        else:
            self._write_off()
        return tripped

    def outputs_off(self) -> bool:
        """Zero the outputs now (disable, emergency stop); True if that answered the waiting
        cycle (an answered cycle keeps its one answer; the zeros hold from the next)."""
        waiting = not self.answered
        self._write_off()
        return waiting

    # --- card writes -------------------------------------------------------------------
    def _set_amplifiers(self, on: bool) -> None:
        if on != self._amplifiers_on:
            self.card.set_amplifiers_enabled(on)
            self._amplifiers_on = on

    def _write(self, codes: NDArray) -> None:
        self.card.write_dac_codes(codes)
        self.codes = codes
        self.applied = self.output.torques_of(codes) if self._amplifiers_on else 0.0 * self.applied
        self.answered = True

    def _write_off(self) -> None:
        self._set_amplifiers(False)
        self._write(self.output.zero_codes)

    # --- reports -----------------------------------------------------------------------
    def status(self) -> dict[str, str]:
        """Counters for /diagnostics: state, fault, cycles, misses (and why the last one was
        missed), trips, clamps per motor."""
        safety = self.safety
        values = {"state": safety.state.value, "fault": safety.fault or "none"}
        values.update({k: str(v) for k, v in self.counts.items()})
        values.update({k: str(v) for k, v in safety.counts.items()})
        values["last_missed_cycle"] = safety.last_miss
        for kind, per_motor in self.output.clamps.items():
            for m, n in enumerate(per_motor.tolist()):
                values[f"clamps.{kind}.M{m + 1}"] = str(n)
        return values
