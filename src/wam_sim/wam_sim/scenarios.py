"""Reference set-ups of the simulator: contact environments and simple joint-level control.

Shared by the figures script, the benchmark and the tests: the pawn pressing on a horizontal
plane (§4.4, Fig. 4.6) and the dumbbell between two perpendicular vertical walls (§4.5,
Fig. 4.12), plus a gravity-compensating PD law in motor currents.

§4.5 geometry: at :data:`Q_WALLS` the dumbbell beam is horizontal (inclination below 1e-6 rad)
with the rod centre ``wam_tip`` at (0.772, 0, 0.200) m; :func:`walls_at_spheres` puts two
vertical walls, perpendicular to each other and each at 45° to the beam (the "V-shape"), through
the two sphere contacts, the V opening towards the robot. The motion left to the 4-DOF arm with
both contacts held is two-dimensional: the rod centre's height ``z`` and the twist ``θ`` (the
beam's yaw, sliding both spheres along their walls), the coordinates of Eq. 4.5.1;
:func:`walls_configuration` gives the joint configuration of a ``(z, θ)`` on the walls.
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
#: dumbbell beam horizontal, rod centre 0.772 m in front at 0.200 m height, elbow bent
Q_WALLS = np.array([0.532599, 1.49325, -1.931671, 1.354186])
UP = np.array([0.0, 0.0, 1.0])
NEWTON_TOLERANCE = 1e-12
NEWTON_ITERATIONS = 30


def plane_under_tip(q: np.ndarray = Q_PLANE, kind: int = ContactKind.RIGID, **law) -> Environment:
    """A horizontal plane through the pawn's tip at ``q``."""
    tip = shared_model("pawn").frame_position(q, names.TIP_FRAME)
    return make_environment(EnvironmentType.PLANE, [tip], [UP], "pawn", kind, **law)


def sphere_centres(q: np.ndarray) -> np.ndarray:
    """The dumbbell's two sphere centres at ``q`` (2×3, base frame)."""
    wam = shared_model("dumbbell")
    return np.array([wam.frame_position(q, f) for f in names.DUMBBELL_SPHERE_FRAMES])


def beam_inclination(q: np.ndarray) -> float:
    """Angle (rad) of the dumbbell beam above the horizontal at ``q``."""
    u = np.subtract(*sphere_centres(q))
    return float(np.arcsin(u[2] / np.linalg.norm(u)))


def walls_at_spheres(q: np.ndarray = Q_WALLS, kind: int = ContactKind.RIGID, **law) -> Environment:
    """The V of Fig. 4.12: two perpendicular vertical walls touching the dumbbell's spheres at
    ``q``, each at 45° to the beam's horizontal direction, opening towards the robot."""
    centres = sphere_centres(q)
    u = centres[0] - centres[1]
    u[2] = 0.0
    u /= np.linalg.norm(u)
    opening = np.cross(UP, u)
    if opening @ centres.mean(axis=0) > 0.0:
        opening = -opening
    level = centres.copy()
    level[:, 2] = centres.mean(axis=0)[2]  # walls_through needs the beam ⊥ opening
    radius = payloads()["payloads"]["dumbbell"]["contact_spheres"][0]["radius"]
    surfaces = walls_through(level, radius, opening)
    return make_environment(
        EnvironmentType.DUAL_WALLS,
        [s.point for s in surfaces],
        [s.normal for s in surfaces],
        "dumbbell",
        kind,
        **law,
    )


def twist(q: np.ndarray) -> float:
    """The twist ``θ`` of Eq. 4.5.1 at ``q``: yaw (rad) of the beam about the vertical."""
    u = np.subtract(*sphere_centres(q))
    return float(np.arctan2(u[1], u[0]))


def walls_configuration(
    environment: Environment, z: float, theta: float, q_guess: np.ndarray
) -> np.ndarray:
    """Joint configuration with both spheres on their walls, rod centre at height ``z`` and
    twist ``θ`` (Eq. 4.5.1), by Newton's method from ``q_guess`` (finite-difference Jacobian
    of the four conditions)."""
    from wam_sim.contact import ContactKinematics

    wam = shared_model("dumbbell")
    kinematics = ContactKinematics(wam.model, environment)
    data = wam.create_data()

    def conditions(q: np.ndarray) -> np.ndarray:
        gaps = kinematics.gaps_at(data, q)
        return np.array([*gaps, wam.frame_position(q)[2] - z, twist(q) - theta])

    q = np.array(q_guess, dtype=float)
    for _ in range(NEWTON_ITERATIONS):
        residual = conditions(q)
        if np.max(np.abs(residual)) < NEWTON_TOLERANCE:
            return q
        jacobian = np.empty((4, 4))
        for j in range(4):
            dq = np.zeros(4)
            dq[j] = 1e-7
            jacobian[:, j] = (conditions(q + dq) - conditions(q - dq)) / 2e-7
        q = q - np.linalg.solve(jacobian, residual)
    raise ValueError(f"no configuration on the walls at z = {z}, θ = {theta}")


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
