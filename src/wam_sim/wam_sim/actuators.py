"""The WAM's actuators as the ServoToGo card drives them: currents → motor → joint torques.

Per motor: the amplifier saturates the commanded current ``I`` at its limit (wam4.yaml has
no published amplifier limit; the currents of the cable-limited motor torques are used, like
the pucks' MT); the motor gives
``τ_m = K_t I + τ_ripple`` with the ripple of Eq. C.1.1, ``τ_ripple = f₁(θ) I + f₂(θ)``
(``θ`` the rotor angle; ``f₁`` the electromagnetic torque fluctuation, ``f₂`` the cogging
torque); the cable transmission gives the joint torques ``τ = mt2jt · τ_m`` (J2/J3 differential
included, ``wam_description.transmission``). At the joints act viscous and Coulomb friction and
an optional white-noise torque disturbance (§4.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wam_description.rejections import InputError
from wam_description.transmission import Transmission


@dataclass(frozen=True)
class TorqueRipple:
    """Eq. C.1.1 with ``f₁(θ) = K_t a₁ sin(N₁ θ)`` and ``f₂(θ) = a₂ sin(N₂ θ)``.

    ``fluctuation_fraction`` (``a₁``) is the ripple relative to the commanded torque,
    ``cogging_torque`` (``a₂``, N·m at the motor) the ripple at zero current, and the
    ``*_periods`` (``N₁``, ``N₂``) the cycles per motor revolution.
    """

    fluctuation_fraction: float
    fluctuation_periods: int
    cogging_torque: float
    cogging_periods: int

    def motor_torque(
        self, rotor_angles: np.ndarray, currents: np.ndarray, torque_constant: float
    ) -> np.ndarray:
        f1 = (
            torque_constant
            * self.fluctuation_fraction
            * np.sin(self.fluctuation_periods * rotor_angles)
        )
        f2 = self.cogging_torque * np.sin(self.cogging_periods * rotor_angles)
        return f1 * currents + f2


class JointFriction:
    """``τ_f = −(D q̇ + τ_c tanh(q̇ / v_s))``: viscous plus (smoothed) Coulomb friction.

    Off (zero torque) unless :attr:`enabled`. The smoothing speed ``v_s`` keeps the torque a
    smooth function of ``q̇`` for the integrator; ``q̇ᵀ τ_f ≤ 0`` always (it only dissipates).
    """

    def __init__(self, viscous: np.ndarray, coulomb: np.ndarray, smoothing_speed: float) -> None:
        self.viscous = np.asarray(viscous, dtype=float)
        self.coulomb = np.asarray(coulomb, dtype=float)
        self.smoothing_speed = float(smoothing_speed)
        self.enabled = False
        self._zero = np.zeros_like(self.viscous)
        self._damping = -self.viscous
        self._inverse_speed = 1.0 / self.smoothing_speed
        self._coulomb_on = bool(np.any(self.coulomb != 0.0))

    def __call__(self, v: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return self._zero
        if not self._coulomb_on:
            return self._damping * v
        return self._damping * v - self.coulomb * np.tanh(v * self._inverse_speed)


class Actuators:
    """Current commands to joint torques through amplifiers, motors and cables."""

    def __init__(
        self,
        transmission: Transmission,
        saturation_current: np.ndarray,
        command_limit: float,
        ripple: TorqueRipple,
        torque_noise_std: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        self.transmission = transmission
        self.saturation_current = np.asarray(saturation_current, dtype=float)
        self._negative_saturation = -self.saturation_current
        self.command_limit = float(command_limit)
        self.ripple = ripple
        self.torque_noise_std = np.asarray(torque_noise_std, dtype=float)
        self.rng = rng
        self.ripple_on = False
        self.noise_on = False

    def validate(self, currents) -> np.ndarray:
        """The command as an array, or :class:`InputError` (wrong size, non-finite, too large)."""
        currents = np.asarray(currents, dtype=float)
        n = len(self.saturation_current)
        if currents.shape != (n,):
            raise InputError(f"current command needs {n} currents, got {currents.size}")
        values = currents.tolist()
        if not all(map(math.isfinite, values)):
            raise InputError(f"current command has non-finite values: {values}")
        if max(map(abs, values)) > self.command_limit:
            raise InputError(
                f"current command {values} A exceeds the ±{self.command_limit} A command range"
            )
        return currents

    def applied_currents(self, currents: np.ndarray) -> np.ndarray:
        """Amplifier output: the command clipped to the amplifier current limits."""
        return np.minimum(np.maximum(currents, self._negative_saturation), self.saturation_current)

    def joint_torque(self, currents: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Joint torques (N·m) for a validated command at joint angles ``q``."""
        t = self.transmission
        current = self.applied_currents(currents)
        motor_torque = t.torque_constant * current
        if self.ripple_on:
            motor_torque = motor_torque + self.ripple.motor_torque(
                t.motor_positions(q), current, t.torque_constant
            )
        tau = t.joint_torques(motor_torque)
        if self.noise_on:
            tau = tau + self.torque_noise_std * self.rng.standard_normal(len(tau))
        return tau
