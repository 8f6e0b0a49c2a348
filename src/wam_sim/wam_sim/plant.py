"""Model mismatch: the simulated plant as a perturbed copy of the one WAM model.

The controllers use ``wam_description.model.WamModel`` unmodified; the simulator integrates a
plant whose dynamic parameters differ from it by :class:`ModelMismatch`, so that a controller's
robustness to model errors (thesis ch. 4, §4.4: disturbances at the joint level) can be
tested. For each link ``i`` (its body as Pinocchio merges it, the probe excluded):
``m_i → s_m,i m_i`` with the centre of mass kept, ``I_c,i → s_I,i I_c,i`` (rotational inertia
about the centre of mass); the probe (everything beyond the JR3 sensing reference) gets mass
``m + Δm`` and centre of mass ``c + Δc`` (sensor frame), its rotational inertia about the CoM
kept; the drive-train armature is scaled per joint. The JR3 senses the plant's probe. Friction
is plant-only already (``wam_sim.actuators``; its scale and Coulomb values are the friction
errors). Inertial parameters enter linearly as dynamic parameters
``π = [m, m c, I_origin]`` (``pinocchio.Inertia.toDynamicParameters``), so the probe is
swapped in link 4 as ``π₄ − π_probe + π'_probe``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wam_description import names
from wam_description.rejections import InputError
from wam_description.validation import finite_vector

NQ = 4


@dataclass(frozen=True)
class ModelMismatch:
    """Plant parameters relative to the controllers' model (all neutral by default)."""

    link_mass_scale: tuple[float, ...] = (1.0,) * NQ
    link_inertia_scale: tuple[float, ...] = (1.0,) * NQ
    armature_scale: tuple[float, ...] = (1.0,) * NQ
    payload_mass_error: float = 0.0  # kg
    payload_com_error: tuple[float, ...] = (0.0, 0.0, 0.0)  # m, sensor frame

    def validated(self) -> ModelMismatch:
        """Itself if physical (positive scales, finite errors); :class:`InputError` otherwise."""
        for name in ("link_mass_scale", "link_inertia_scale", "armature_scale"):
            scale = finite_vector(name, getattr(self, name), NQ)
            if np.any(scale <= 0.0):
                raise InputError(f"model mismatch {name} must be > 0, got {scale.tolist()}")
        finite_vector("payload_com_error", self.payload_com_error, 3)
        finite_vector("payload_mass_error", [self.payload_mass_error], 1)
        return self

    @property
    def neutral(self) -> bool:
        return self == ModelMismatch()


def probe_in_joint_frame(model: pin.Model, probe: pin.Inertia) -> pin.Inertia:
    """The probe's inertia (given in the jr3_sensor frame) in its parent joint's frame."""
    return model.frames[model.getFrameId(names.SENSOR_FRAME)].placement.act(probe)


def perturbed_probe(probe: pin.Inertia, mismatch: ModelMismatch) -> pin.Inertia:
    """The plant's probe: mass and CoM errors applied, rotational inertia about the CoM kept."""
    mass = probe.mass + mismatch.payload_mass_error
    if not mass > 0.0:
        raise InputError(
            f"payload_mass_error {mismatch.payload_mass_error} kg leaves a probe mass {mass} kg"
        )
    com = probe.lever + np.asarray(mismatch.payload_com_error, dtype=float)
    return pin.Inertia(mass, com, probe.inertia)


def plant_model(nominal: pin.Model, probe: pin.Inertia, mismatch: ModelMismatch) -> pin.Model:
    """A copy of ``nominal`` with ``mismatch`` applied (``probe``: nominal, sensor frame)."""
    mismatch.validated()
    model = pin.Model(nominal)
    probe_joint = model.frames[model.getFrameId(names.SENSOR_FRAME)].parentJoint
    nominal_probe = probe_in_joint_frame(model, probe).toDynamicParameters()
    plant_probe = probe_in_joint_frame(model, perturbed_probe(probe, mismatch))
    for i in range(NQ):
        joint = i + 1
        body = model.inertias[joint]
        if joint == probe_joint:
            body = pin.Inertia.FromDynamicParameters(body.toDynamicParameters() - nominal_probe)
        scaled = pin.Inertia(
            mismatch.link_mass_scale[i] * body.mass,
            body.lever,
            mismatch.link_inertia_scale[i] * body.inertia,
        )
        if joint == probe_joint:
            scaled = pin.Inertia.FromDynamicParameters(
                scaled.toDynamicParameters() + plant_probe.toDynamicParameters()
            )
        model.inertias[joint] = scaled
    model.armature = nominal.armature * np.asarray(mismatch.armature_scale, dtype=float)
    return model
