"""The WAM's sensors as the suite's drivers see them: encoder counts and the raw JR3 wrench.

Encoders: the resolvers' simulated shaft encoders, ``counts_per_revolution`` per motor turn,
latched by the ServoToGo card in ``counter_bits``-bit counters that wrap around
(``wam_description.transmission``).

JR3 (appendix C.3): the sensor reads the wrench the probe (everything beyond the sensing
reference, frame ``jr3_sensor``) exerts on it, in that frame. By Newton–Euler for the probe,

    w = w_gravity + w_contact − (I a + v ×* I v),

with ``I`` the probe's spatial inertia (``payloads.yaml``: m = 0.200 kg and m·CoM =
(0, 0, 0.00405) kg·m, Eqs. C.3.2–C.3.5), ``v, a`` its spatial velocity and acceleration, the
gravity wrench of Eq. C.3.1 ``[m Eg; CoM × m Eg]`` (``E g`` gravity in sensor axes), and the
contact forces ``λ n`` acting through the contact sphere centres. An impact adds the impulsive
wrench ``Λ_c − I Δv`` (contact impulses, probe momentum jump), which the reading shows as its
mean over the sample period. A constant bias and optional white noise are added.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wam_description import names
from wam_description.reference import payloads
from wam_description.transmission import Transmission
from wam_description.urdf import combine_parts

LOCAL = pin.ReferenceFrame.LOCAL


def encoder_counts(transmission: Transmission, q: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Raw wrapped counter values of the four motors at joint angles ``q``: the quantized
    motor angle plus the power-up ``offsets`` (counts), modulo the counter width."""
    return transmission.encoder_counts(transmission.motor_positions(q), offsets)


def probe_inertia(payload: str) -> pin.Inertia:
    """Spatial inertia of the probe beyond the JR3 sensing reference, in frame jr3_sensor."""
    mass, com, inertia = combine_parts(payloads()["payloads"][payload]["parts"])
    return pin.Inertia(mass, com, inertia)


def exact_calibration(payload: str, bias: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """``(m, m·CoM, bias)`` a perfect JR3 calibration (Eqs. C.3.2–C.3.5) finds for the
    simulated sensor: the probe of :func:`probe_inertia` and the sensor's ``bias``."""
    inertia = probe_inertia(payload)
    return inertia.mass, inertia.mass * np.array(inertia.lever), np.asarray(bias, dtype=float)


class ForceSensor:
    """The JR3 6-axis sensor between link 4 and the probe: raw wrench ``[f; τ]`` in its frame."""

    def __init__(
        self,
        model: pin.Model,
        probe: str | pin.Inertia,
        bias: np.ndarray,
        noise_std: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.frame_id = model.getFrameId(names.SENSOR_FRAME)
        # the probe by payload name (its payloads.yaml inertia) or as the plant's inertia
        self.inertia = probe_inertia(probe) if isinstance(probe, str) else probe
        self._gravity = pin.Motion(model.gravity.linear, np.zeros(3))
        self._contact = pin.Force.Zero()
        self.bias = np.asarray(bias, dtype=float)
        self.noise_std = np.asarray(noise_std, dtype=float)
        self.rng = rng
        self.noise_on = False

    def true_wrench(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, contact: np.ndarray | None
    ) -> np.ndarray:
        """The wrench the probe exerts on the sensor (no bias, no noise), sensor axes.

        ``contact``: the contact forces as one wrench ``[f; τ]`` at the base origin, base axes
        (``None`` without contacts).
        """
        model, data, inertia, frame = self.model, self.data, self.inertia, self.frame_id
        pin.forwardKinematics(model, data, q, v, a)
        placement = pin.updateFramePlacement(model, data, frame)
        velocity = pin.getFrameVelocity(model, data, frame, LOCAL)
        acceleration = pin.getFrameAcceleration(model, data, frame, LOCAL)
        gravity = placement.actInv(self._gravity)  # [E g; 0], Eq. C.3.1
        wrench = inertia * (gravity - acceleration) - inertia.vxiv(velocity)
        if contact is not None:
            self._contact.vector = contact  # (cheaper than a new pin.Force)
            wrench += placement.actInv(self._contact)
        return wrench.vector

    def impulse(self, q: np.ndarray, dv: np.ndarray, contact: pin.Force) -> np.ndarray:
        """Impulsive wrench on the sensor of an impact at ``q`` with joint velocity jump ``dv``
        and contact impulses ``contact`` (one wrench at the base origin, base axes)."""
        model, data, frame = self.model, self.data, self.frame_id
        jacobian = pin.computeFrameJacobian(model, data, q, frame, LOCAL)
        placement = pin.updateFramePlacement(model, data, frame)
        jump = pin.Motion(jacobian @ dv)
        return (placement.actInv(contact) - self.inertia * jump).vector

    def reading(self, true_wrench: np.ndarray) -> np.ndarray:
        """Raw reading: true wrench + bias (+ white noise when :attr:`noise_on`)."""
        wrench = true_wrench + self.bias
        if self.noise_on:
            wrench = wrench + self.noise_std * self.rng.standard_normal(6)
        return wrench
