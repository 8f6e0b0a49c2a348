"""Joint torques → motor torques → currents → DAC voltages → DAC codes, clamped and counted.

Per cycle (``wam_description.transmission``, libbarrett's convention): motor torques
``τ_m = j2mt · τ`` (the J2/J3 differential couples M2 and M3), currents ``I = τ_m / K_t``,
DAC voltages ``V = I / g`` for the amplifier gain ``g`` (A/V), codes of
:func:`wam_drivers.servotogo.dac_codes`. Two limits act per motor, each clamp counted:

* ``cable_limit``: ``|I| ≤ fraction · I_cable``, the currents of the motor torques that keep
  the cables at ~20 % of their breaking strength (wam4.yaml ``cable_limit``; the simulator's
  amplifiers saturate at the same currents);
* ``dac_range``: the ±10 V DAC range, ``|I| ≤ 10 V · g``.

Commands the motors could not produce at all (a motor current beyond the motors' peak
torque, wam4.yaml ``peak`` / K_t) are rejected by :meth:`MotorOutput.validate`, as are wrong
lengths and non-finite values. The torques reported as applied are those of the codes
actually written (clamped and quantized): ``τ = mt2jt · K_t · g · V(code)``.
"""

from __future__ import annotations

import operator

import numpy as np
from numpy.typing import NDArray

from wam_description.reference import wam4
from wam_description.rejections import InputError
from wam_description.transmission import Transmission
from wam_description.validation import finite_vector
from wam_drivers.servotogo import (
    DAC_FULL_SCALE,
    DAC_MAX_CODE,
    DAC_ZERO_CODE,
    VOLTS_PER_CODE,
    dac_volts,
)

CLAMP_KINDS = ("cable_limit", "dac_range")
MAX_POSITIVE = DAC_ZERO_CODE  # code 0: +10 V
MAX_NEGATIVE = DAC_MAX_CODE - DAC_ZERO_CODE  # code 0x1FFF: -10 V * 4095/4096


def _beyond(currents: list[float], limits: list[float]) -> bool:
    """Whether some ``|Iᵢ|`` exceeds its limit, on Python floats (numpy's per-call cost
    exceeds the arithmetic on four values: the 1 kHz path)."""
    return any(map(operator.gt, map(abs, currents), limits))


def peak_currents(transmission: Transmission) -> NDArray:
    """Motor currents (A) of the motors' peak torques (wam4.yaml ``motor_level.peak``)."""
    peak = wam4()["limits"]["torque"]["motor_level"]["peak"]
    return np.asarray(peak, dtype=float) / transmission.torque_constant


class MotorOutput:
    """The driver's torque-to-DAC path, with clamp counts per kind and motor."""

    def __init__(
        self, transmission: Transmission, amplifier_gain: float, current_limit_fraction: float
    ) -> None:
        self.transmission = transmission
        self.gain = float(amplifier_gain)
        self.peak_current = peak_currents(transmission)
        self._peaks = self.peak_current.tolist()
        cable = current_limit_fraction * transmission.current_limit
        self.current_limit = np.minimum(cable, DAC_FULL_SCALE * self.gain)
        self._cable_binds = cable <= DAC_FULL_SCALE * self.gain
        self._amps_per_code = self.gain * VOLTS_PER_CODE
        # the most steps from zero whose current stays within the limit (rounding may not
        # step over a limit: the amplifier would clip what the driver reports), and the DAC's
        most = np.array([self._steps_within(limit) for limit in self.current_limit.tolist()])
        self._lowest, self._highest = (
            -np.minimum(most, MAX_NEGATIVE),
            np.minimum(most, MAX_POSITIVE),
        )
        # the same on Python numbers, for the per-cycle path
        self._limits = self.current_limit.tolist()
        self._step_bounds = list(zip(self._lowest.tolist(), self._highest.tolist(), strict=True))
        n = len(transmission.current_limit)
        self.clamps = {kind: np.zeros(n, dtype=np.int64) for kind in CLAMP_KINDS}
        self.zero_codes = np.full(n, DAC_ZERO_CODE, dtype=np.int64)

    @property
    def size(self) -> int:
        return len(self.zero_codes)

    def validate(self, torques) -> NDArray:
        """Joint torques (N·m) as an array, or :class:`InputError` (length, non-finite,
        beyond the motors' peak torque)."""
        tau = finite_vector("effort", torques, self.size)
        currents = self.transmission.currents_for(tau)
        if _beyond(currents.tolist(), self._peaks):
            m = int(np.flatnonzero(np.abs(currents) > self.peak_current)[0])
            raise InputError(
                f"effort {tau.tolist()} N·m needs {currents[m]:.3g} A on motor M{m + 1}, beyond "
                f"its peak {self.peak_current[m]:.3g} A"
            )
        return tau

    def _steps_within(self, limit: float) -> int:
        """The largest number of DAC steps whose current is at most ``limit`` (A)."""
        steps = int(limit / self._amps_per_code)
        while (steps + 1) * VOLTS_PER_CODE * self.gain <= limit:
            steps += 1
        while steps * VOLTS_PER_CODE * self.gain > limit:
            steps -= 1
        return steps

    def codes_for(self, torques: NDArray) -> NDArray:
        """DAC codes for validated joint torques, clamping (and counting) per motor: the
        nearest step to each current (``round``: half to even, as ``np.rint``), within the
        limits."""
        currents = self.transmission.currents_for(torques)
        values = currents.tolist()
        if _beyond(values, self._limits):
            over = np.abs(currents) > self.current_limit
            self.clamps["cable_limit"] += over & self._cable_binds
            self.clamps["dac_range"] += over & ~self._cable_binds
        per_code = self._amps_per_code
        codes = [
            DAC_ZERO_CODE - min(max(round(i / per_code), lowest), highest)
            for i, (lowest, highest) in zip(values, self._step_bounds, strict=True)
        ]
        return np.array(codes, dtype=np.int64)

    def currents_of(self, codes: NDArray) -> NDArray:
        """Amplifier currents (A) the codes command."""
        return self.gain * dac_volts(codes)

    def torques_of(self, codes: NDArray) -> NDArray:
        """Joint torques (N·m) the codes produce through ideal motors."""
        return self.transmission.joint_torques_from_currents(self.currents_of(codes))

    def resolution(self) -> NDArray:
        """Joint torque (N·m) of one DAC code on every motor a joint depends on."""
        t = self.transmission
        step = self.gain * VOLTS_PER_CODE * t.torque_constant
        return np.abs(t.mt2jt).sum(axis=1) * step
