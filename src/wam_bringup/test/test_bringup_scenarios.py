"""The main job's scenarios without ROS: the plane task's seat and its hand-over force.

The seat (``Plane.seat``) is checked on the simulator's core with the controller's own hold
law and gains: held about the seat pose, the arm rests at the task's start pressing the
plane with ``seat_force``, and the contact goal's desired force starts from that force.
"""

import numpy as np
import pytest

from wam_bringup.scenarios import SCENARIOS
from wam_bringup.task import plane_segments
from wam_description.model import shared_model
from wam_description.parameters import node_defaults
from wam_hybrid_control.hybrid_law import Gains, JointSpaceHybridLaw, Reference
from wam_hybrid_control.lockstep import run
from wam_sim.scenarios import plane_under_tip
from wam_sim.simulator import Simulator, SimulatorConfig

CONTROLLER = node_defaults("wam_hybrid_control", "controller_node")
PLANES = ["plane", "plane_stretched"]


def hold_law() -> JointSpaceHybridLaw:
    """``controller_node``'s hold: the free-motion law with ``hold_kp``, ``hold_kv``."""
    kp, kv = np.array(CONTROLLER["hold_kp"]), np.array(CONTROLLER["hold_kv"])
    zeros = np.zeros(4)
    wam = shared_model("pawn")
    return JointSpaceHybridLaw(wam, Gains(kp, kv, zeros, zeros), CONTROLLER["torque_limit"])


@pytest.mark.parametrize("name", PLANES)
def test_the_seat_pose_is_below_the_plane(name):
    scenario = SCENARIOS[name]
    wam = shared_model(scenario.payload)
    q_seat = scenario.seat(CONTROLLER["hold_kp"])
    normal = scenario.environment().normals[0]
    depth = normal @ (wam.frame_position(scenario.start) - wam.frame_position(q_seat))
    assert depth > 1e-3  # m: a real press, not a hover


@pytest.mark.parametrize("name", PLANES)
def test_the_hold_about_the_seat_rests_at_the_start_pressing_with_the_seat_force(name):
    scenario = SCENARIOS[name]
    sim = Simulator(SimulatorConfig(payload=scenario.payload))
    sim.set_environment(plane_under_tip(scenario.start))
    sim.reset(scenario.start, np.zeros(4))
    q_seat = scenario.seat(CONTROLLER["hold_kp"])
    zero = np.zeros(4)
    record = run(sim, hold_law(), lambda t: Reference(q_seat, zero, zero, np.zeros(6)), 1000)
    np.testing.assert_allclose(record.forces[:, 0], scenario.seat_force, rtol=1e-3)
    assert np.abs(record.q - scenario.start).max() < 1e-5  # rad: it stays at the start
    assert np.abs(record.v).max() < 1e-4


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
