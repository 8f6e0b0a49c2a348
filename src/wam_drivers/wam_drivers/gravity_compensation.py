"""JR3 gravity compensation (thesis appendix C.3, Eq. C.3.1): the contact wrench from the raw one.

The JR3 reads, in its frame ``jr3_sensor``, the wrench the probe exerts on it
(``wam_sim.sensors``): its weight, the contact forces transmitted through it, and the probe's
inertial wrench, plus a constant bias. With ``E`` the sensor orientation in the base frame
(forward kinematics of the one WAM model) and ``g`` the gravity vector in base axes, gravity
in sensor axes is ``g_s = Eᵀ g`` and the payload's gravity wrench is Eq. C.3.1:

    ŵ = [m g_s; CoM × m g_s] = [m g_s; (m CoM) × g_s],

linear in the payload parameters ``m`` and ``m·CoM``. The compensated wrench
``w_c = w_raw − b − ŵ`` is the wrench the environment applies to the probe, referred to the
sensor origin in sensor axes. The inertial wrench is not removed: the arm moves slowly in
compliant motion (the thesis' premise for C.3), and at 1 rad/s² it is a few mN.

Contact wrench in ``wam_base``: ``w_c`` moved to the base, ``f₀ = E f_c`` and
``τ₀ = p × f₀ + E τ_c`` (``p`` the sensor origin): the force the surface exerts on the probe
and its moment about the base origin, the convention of the simulator's ground truth
(``…/contact_wrench/contact_<i>``: ``f = λ n`` acting through the contact sphere's centre).
With one contact (pawn) it equals that contact's wrench. With the dumbbell's two contacts the
sensor sees only their sum, so this is the sum of the two ground-truth wrenches; given the
surface normals (which the hybrid controller knows), :func:`split_two_contacts` recovers
the two normal forces λ₁, λ₂ from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from wam_description import names
from wam_description.geometry import cross
from wam_description.model import WamModel
from wam_description.rejections import InputError
from wam_description.validation import finite_vector


@dataclass(frozen=True)
class PayloadCalibration:
    """Payload and sensor-bias parameters: ``m`` (kg), ``m·CoM`` (kg·m, sensor frame) and the
    bias ``[f; τ]`` (N, N·m) of the raw reading."""

    mass: float
    mass_com: NDArray
    bias: NDArray

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass) and self.mass >= 0.0):
            raise InputError(f"mass: must be a finite number >= 0, got {self.mass}")
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "mass_com", finite_vector("mass_com", self.mass_com, 3))
        object.__setattr__(self, "bias", finite_vector("bias", self.bias, 6))

    @property
    def vector(self) -> NDArray:
        """``[m, m·CoM (3), bias (6)]``, the order of :mod:`wam_drivers.calibration`."""
        return np.concatenate([[self.mass], self.mass_com, self.bias])

    @classmethod
    def from_vector(cls, theta: NDArray) -> PayloadCalibration:
        return cls(float(theta[0]), theta[1:4], theta[4:10])


def gravity_wrench(gravity_sensor: NDArray, mass: float, mass_com: NDArray) -> NDArray:
    """Eq. C.3.1: the payload's weight ``[m g_s; (m CoM) × g_s]`` in sensor axes (arrays)."""
    g = gravity_sensor.tolist()
    return np.array([mass * g[0], mass * g[1], mass * g[2], *cross(mass_com.tolist(), g)])


class ForceCompensator:
    """Raw JR3 wrench and joint angles in; compensated and base-frame contact wrench out."""

    def __init__(self, model: WamModel, calibration: PayloadCalibration, gravity: NDArray):
        self.model = model
        self.data = model.create_data()
        self.frame_id = model.frame_id(names.SENSOR_FRAME)
        self.gravity = np.asarray(gravity, dtype=float)
        self.calibration = calibration
        self.gravity_sensor = np.zeros(3)  # g_s of the last compensate()
        self._wrench = pin.Force.Zero()  # reused: constructing a pin.Force costs ~2 µs

    def sensor_placement(self, q: NDArray) -> pin.SE3:
        """Pose of the sensor frame in the base frame (``E`` and ``p``)."""
        model = self.model.model
        pin.forwardKinematics(model, self.data, q)  # the one frame: half of all frames' cost
        return pin.updateFramePlacement(model, self.data, self.frame_id)

    def gravity_in_sensor(self, q: NDArray) -> NDArray:
        """``g_s = Eᵀ g`` at joint angles ``q``."""
        return self.sensor_placement(q).rotation.T @ self.gravity

    def compensate(self, q: NDArray, raw: NDArray) -> tuple[NDArray, NDArray]:
        """``(w_c, w_0)``: the compensated wrench (sensor frame) and the contact wrench (base
        frame, moment about the base origin)."""
        placement = self.sensor_placement(q)
        c = self.calibration
        g_s = self.gravity_sensor = placement.rotation.T @ self.gravity
        compensated = raw - c.bias - gravity_wrench(g_s, c.mass, c.mass_com)
        self._wrench.vector = compensated
        contact = placement.act(self._wrench).vector
        return compensated, contact


def split_two_contacts(wrench: NDArray, centres: NDArray, normals: NDArray) -> NDArray:
    """Normal forces ``λ₁, λ₂`` of two frictionless sphere contacts from their summed wrench.

    ``wrench``: ``[f; τ]`` in base axes, moment about the base origin (the contact wrench);
    ``centres``: the two sphere centres (2×3, base frame); ``normals``: the unit surface
    normals (2×3). Each contact force ``λᵢ nᵢ`` acts through its centre, so
    ``[f; τ] = Σ λᵢ [nᵢ; cᵢ × nᵢ]``, solved by least squares.
    """
    centres, normals = np.asarray(centres, float), np.asarray(normals, float)
    columns = np.column_stack(
        [np.concatenate([n, np.cross(c, n)]) for c, n in zip(centres, normals, strict=True)]
    )
    return np.linalg.lstsq(columns, np.asarray(wrench, float), rcond=None)[0]
