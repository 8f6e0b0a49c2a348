"""Reference set-ups of the simulator: contact environments and simple joint-level control.

Shared by the figures script, the benchmark and the tests: the pawn pressing on a horizontal
plane (§4.4, Fig. 4.6) and the dumbbell between two perpendicular vertical walls (§4.5,
Fig. 4.12), plus a gravity-compensating PD law in motor currents.
"""

from __future__ import annotations

import numpy as np

from wam_description import names
from wam_description.model import shared_model
from wam_description.reference import payloads
from wam_sim.contact import (
    ContactKind,
    Environment,
    EnvironmentType,
    make_environment,
    walls_through,
)
from wam_sim.simulator import Simulator

Q_PLANE = np.array([0.1, 0.9, 0.2, 1.5])  # pawn tip in front of the shoulder, elbow bent
Q_WALLS = np.array([0.0, 0.6, 0.0, 1.6])  # dumbbell beam roughly horizontal, in front
UP = np.array([0.0, 0.0, 1.0])


def plane_under_tip(q: np.ndarray = Q_PLANE, kind: int = ContactKind.RIGID, **law) -> Environment:
    """A horizontal plane through the pawn's tip at ``q``."""
    tip = shared_model("pawn").frame_position(q, names.TIP_FRAME)
    return make_environment(EnvironmentType.PLANE, [tip], [UP], "pawn", kind, **law)


def walls_at_spheres(q: np.ndarray = Q_WALLS) -> Environment:
    """Two perpendicular vertical walls touching the dumbbell's spheres at ``q``."""
    wam = shared_model("dumbbell")
    centres = np.array([wam.frame_position(q, f) for f in names.DUMBBELL_SPHERE_FRAMES])
    opening = np.cross(UP, centres[0] - centres[1])
    radius = payloads()["payloads"]["dumbbell"]["contact_spheres"][0]["radius"]
    surfaces = walls_through(centres, radius, opening / np.linalg.norm(opening))
    return make_environment(
        EnvironmentType.DUAL_WALLS,
        [s.point for s in surfaces],
        [s.normal for s in surfaces],
        "dumbbell",
    )


def contact_torque(sim: Simulator, forces, q: np.ndarray) -> np.ndarray:
    """Joint torque pushing ``forces`` (N) into the surfaces: ``−Σ J_iᵀ n_i f_i`` (Eq. 4.2.7)."""
    tau = np.zeros(sim.wam.nq)
    env = sim.environment
    for frame, surface, f in zip(env.frames, env.surfaces, forces, strict=True):
        tau -= sim.wam.frame_jacobian(q, frame)[:3].T @ (f * surface.normal)
    return tau


def pressing_currents(sim: Simulator, forces, q: np.ndarray) -> np.ndarray:
    """Motor currents holding ``q`` against gravity and pushing ``forces`` into the surfaces."""
    return sim.transmission.currents_for(sim.wam.gravity_torque(q) + contact_torque(sim, forces, q))


def pd_torque(
    sim: Simulator, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, kp: float, kd: float
) -> np.ndarray:
    """Gravity-compensating joint PD: ``g(q) + Kp (q_ref − q) − Kd q̇``."""
    return sim.wam.gravity_torque(q) + kp * (q_ref - q) - kd * v
