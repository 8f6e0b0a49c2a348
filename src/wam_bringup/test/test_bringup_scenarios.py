"""The main job's scenarios without ROS: the contact tasks' seat and their hand-over force.

The seat (``scenarios.seat_pose``) is checked on the simulator's core with the controller's
own hold law and gains: held about the seat pose, the arm rests at the task's start pressing
the surfaces with ``seat_force``, and the contact goal's desired force starts from there.
"""

import numpy as np
import pytest

from wam_bringup.scenarios import SCENARIOS, seat_pose
from wam_bringup.task import plane_segments
from wam_description import names
from wam_description.model import shared_model
from wam_description.parameters import node_defaults
from wam_hybrid_control.hybrid_law import Gains, JointSpaceHybridLaw, Reference
from wam_hybrid_control.lockstep import run
from wam_sim.contact import EnvironmentType, make_environment
from wam_sim.scenarios import plane_under_tip, sphere_centres, walls_at_spheres
from wam_sim.simulator import Simulator, SimulatorConfig

CONTROLLER = node_defaults("wam_hybrid_control", "controller_node")
SEATED = ["plane", "plane_stretched", "walls"]
SIM_ENVIRONMENTS = {"plane": plane_under_tip, "plane_stretched": plane_under_tip,
                    "walls": walls_at_spheres}  # fmt: skip


def hold_law(payload: str) -> JointSpaceHybridLaw:
    """``controller_node``'s hold: the free-motion law with ``hold_kp``, ``hold_kv``."""
    kp, kv = np.array(CONTROLLER["hold_kp"]), np.array(CONTROLLER["hold_kv"])
    zeros = np.zeros(4)
    wam = shared_model(payload)
    return JointSpaceHybridLaw(wam, Gains(kp, kv, zeros, zeros), CONTROLLER["torque_limit"])


def contact_points(payload: str, q: np.ndarray) -> np.ndarray:
    """The points that touch the surfaces: the pawn's tip, or the dumbbell's sphere centres."""
    if payload == "dumbbell":
        return sphere_centres(q)
    return shared_model(payload).frame_position(q)[None]


@pytest.mark.parametrize("name", SEATED)
def test_the_seat_pose_is_beyond_the_surfaces(name):
    scenario = SCENARIOS[name]
    q_seat = scenario.seat(CONTROLLER["hold_kp"])
    push = contact_points(scenario.payload, scenario.start) - contact_points(
        scenario.payload, q_seat
    )
    depths = np.einsum("ij,ij->i", scenario.environment().normals, push)
    assert np.all(depths > 1e-3), depths  # m: each contact pressed, none hovering


@pytest.mark.parametrize("name", SEATED)
def test_the_hold_about_the_seat_rests_at_the_start_pressing_with_the_seat_force(name):
    scenario = SCENARIOS[name]
    sim = Simulator(SimulatorConfig(payload=scenario.payload))
    sim.set_environment(SIM_ENVIRONMENTS[name](scenario.start))
    sim.reset(scenario.start, np.zeros(4))
    q_seat = scenario.seat(CONTROLLER["hold_kp"])
    zero = np.zeros(4)
    law = hold_law(scenario.payload)
    record = run(sim, law, lambda t: Reference(q_seat, zero, zero, np.zeros(6)), 1000)
    np.testing.assert_allclose(record.forces, scenario.seat_force, rtol=1e-3)
    assert np.abs(record.q - scenario.start).max() < 1e-5  # rad: it stays at the start
    assert np.abs(record.v).max() < 1e-4


def test_the_walls_goal_ramps_up_from_the_seat_forces():
    scenario = SCENARIOS["walls"]
    segment = scenario.segment(None, 1.0)  # solved on the walls: no planner
    normals = scenario.environment().normals
    np.testing.assert_allclose(
        segment.wrenches[0][:3], scenario.seat_force * normals.sum(axis=0), atol=1e-12
    )
    assert np.abs(np.diff(segment.wrenches, axis=0)).max() < 0.05  # N, N·m per cycle


def test_the_plane_goal_ramps_up_from_the_seat_force():
    scenario = SCENARIOS["plane"]
    normal = scenario.environment().normals[0]
    t = np.linspace(0.0, 1.0, 1001)
    q = np.tile(scenario.start, (len(t), 1))
    still = np.zeros_like(q)
    segment = plane_segments([(t, q, still, still)], normal, scenario.mean_force,
                             scenario.force_amplitude, scenario.force_frequency,
                             scenario.ramp_time, scenario.seat_force)  # fmt: skip
    np.testing.assert_allclose(segment.wrenches[0], [0, 0, scenario.seat_force, 0, 0, 0])
    steps = np.abs(np.diff(segment.wrenches[:, 2]))
    assert steps.max() < 0.05  # N per cycle: no step anywhere, the hand-over included
    np.testing.assert_allclose(segment.wrenches[-1], np.zeros(6), atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_the_seat_holds_any_pose_on_any_plane_with_any_force(seed):
    """Seeded random poses inside the limits, planes through the tip at random tilts, random
    forces: the hold about ``seat_pose`` rests at the pose pressing with that force."""
    rng = np.random.default_rng(seed)
    wam = shared_model("pawn")
    q0 = rng.uniform(wam.lower + 0.3, wam.upper - 0.3)
    normal = rng.normal(size=3)
    normal[2] = abs(normal[2]) + 0.5  # any tilt up to ~70° from the vertical
    normal /= np.linalg.norm(normal)
    force = rng.uniform(0.5, 5.0)
    sim = Simulator(SimulatorConfig(payload="pawn"))
    tip = wam.frame_position(q0)
    sim.set_environment(make_environment(EnvironmentType.PLANE, [tip], [normal], "pawn"))
    sim.reset(q0, np.zeros(4))
    q_seat = seat_pose("pawn", q0, (names.TIP_FRAME,), normal[None], [force],
                       CONTROLLER["hold_kp"])  # fmt: skip
    zero = np.zeros(4)
    record = run(sim, hold_law("pawn"), lambda t: Reference(q_seat, zero, zero, np.zeros(6)), 500)
    np.testing.assert_allclose(record.forces[:, 0], force, rtol=1e-3)
    assert np.abs(record.q - q0).max() < 1e-5
