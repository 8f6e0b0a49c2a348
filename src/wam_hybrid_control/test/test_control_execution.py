"""The controller_node core without ROS: goal validation, sampling, hold, safety, statistics."""

import numpy as np
import pytest

from wam_description import names
from wam_description.model import shared_model
from wam_description.parameters import node_defaults
from wam_description.rejections import InputError
from wam_hybrid_control.controller_node import settings_from
from wam_hybrid_control.execution import (
    CONTACT_NONE,
    CONTACT_PLANE,
    HybridController,
    Sampler,
    check_goal,
    make_goal,
)
from wam_hybrid_control.hybrid_law import PointContacts
from wam_hybrid_control.lockstep import contact_wrench
from wam_hybrid_control.references import ConstrainedReference
from wam_sim.scenarios import Q_PLANE, UP, plane_under_tip
from wam_sim.simulator import Simulator, SimulatorConfig

WAM = shared_model("pawn")


def settings(**changes):
    values = {**node_defaults("wam_hybrid_control", "controller_node"), **changes}
    return settings_from(values, WAM.effort_limit)


def free_goal(times, q, v, a):
    return make_goal(WAM, times, q, v, a, [], CONTACT_NONE, [])


def test_sampler_reproduces_a_quintic_and_the_samples():
    rng = np.random.default_rng(2)
    coefficients = rng.uniform(-0.2, 0.2, (6, 4))

    def poly(t, order=0):
        powers = np.arange(6)
        factor = np.ones(6)
        for _ in range(order):
            factor = factor * powers
            powers = np.maximum(powers - 1, 0)
        return (factor * t**powers) @ coefficients

    times = np.array([0.0, 0.13, 0.4, 0.5])
    goal = free_goal(
        times,
        [Q_PLANE + poly(t) for t in times],
        [poly(t, 1) for t in times],
        [poly(t, 2) for t in times],
    )
    sampler = Sampler(goal)
    for t in np.linspace(0.0, 0.5, 37):
        ref = sampler.sample(t)
        np.testing.assert_allclose(ref.q, Q_PLANE + poly(t), atol=1e-12)
        np.testing.assert_allclose(ref.v, poly(t, 1), atol=1e-11)
        np.testing.assert_allclose(ref.a, poly(t, 2), atol=1e-9)
    end = sampler.sample(9.0)
    np.testing.assert_allclose(end.q, goal.q[-1])


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda g: g.update(times=[0.0, 0.2, 0.1]), "strictly increasing"),
        (lambda g: g.update(times=[-0.1, 0.2, 0.3]), ">= 0"),
        (lambda g: g.update(v=[[9.0, 0, 0, 0]] * 3), "speed limits"),
        (lambda g: g.update(q=[[9.0, 0, 0, 0]] * 3), "joint limits"),
        (lambda g: g.update(wrenches=[[0, 0, 5.0, 0, 0, 0]] * 3), "need a contact model"),
        (lambda g: g.update(contact=CONTACT_PLANE, normals=[[0, 0, 1.0]]), "one desired wrench"),
        (lambda g: g.update(contact=7), "unknown contact model"),
        (lambda g: g.update(contact=CONTACT_PLANE, normals=[]), "surface normal"),
    ],
)
def test_make_goal_rejects(edit, words):
    fields = {
        "times": [0.0, 0.1, 0.2],
        "q": [Q_PLANE] * 3,
        "v": [np.zeros(4)] * 3,
        "a": [np.zeros(4)] * 3,
        "wrenches": [],
        "contact": CONTACT_NONE,
        "normals": [],
    }
    edit(fields)
    with pytest.raises(InputError, match=words):
        make_goal(
            WAM,
            fields["times"],
            fields["q"],
            fields["v"],
            fields["a"],
            fields["wrenches"],
            fields["contact"],
            fields["normals"],
        )


def plane_setup():
    sim = Simulator(SimulatorConfig(payload="pawn"))
    environment = plane_under_tip()
    sim.set_environment(environment)
    path = ConstrainedReference(
        WAM, PointContacts((names.TIP_FRAME,), UP[None]), environment.surfaces[0].point[None], (1,)
    )
    return sim, path


def plane_goal(path, force, seconds=0.3):
    amplitude, w = np.array([0.2, 0.0, 0.2, 0.2]), np.pi
    times = np.arange(0.0, seconds + 1e-9, 0.01)
    refs = [
        path.sample(
            Q_PLANE + amplitude * np.sin(w * t),
            amplitude * w * np.cos(w * t),
            -amplitude * w * w * np.sin(w * t),
            [force],
        )
        for t in times
    ]
    return make_goal(
        WAM,
        times,
        [r.q for r in refs],
        [r.v for r in refs],
        [r.a for r in refs],
        [r.wrench for r in refs],
        CONTACT_PLANE,
        [UP],
    )


def drive(sim, controller, cycles, wrench_override=None):
    outcomes = []
    for _ in range(cycles):
        wrench = contact_wrench(sim, sim.sample.forces, sim.sample.centres)
        if wrench_override is not None:
            wrench = wrench_override
        tau, outcome = controller.step(sim.q, sim.v, sim.time, sim.cycle, wrench, sim.cycle, 1e-3)
        outcomes.append(outcome)
        sim.step(sim.transmission.currents_for(tau))
    return outcomes


def test_goal_check_accepts_a_consistent_goal_and_refuses_a_far_start():
    _, path = plane_setup()
    goal = plane_goal(path, 5.0)
    check_goal(WAM, goal, goal.q[0], settings())
    with pytest.raises(InputError, match="current state"):
        check_goal(WAM, goal, goal.q[0] + 0.05, settings())
    with pytest.raises(InputError, match="max_force"):
        check_goal(WAM, plane_goal(path, 50.0), goal.q[0], settings())


@pytest.mark.parametrize("law", ["joint_space", "operational_space"])
def test_goal_runs_to_success_then_holds(law):
    sim, path = plane_setup()
    goal = plane_goal(path, 5.0)
    sim.reset(goal.q[0], goal.v[0])
    controller = HybridController(WAM, settings(law=law))
    controller.start(goal)
    outcomes = drive(sim, controller, 400)
    statuses = [o.status for o in outcomes]
    finished = statuses.index("succeeded")
    assert finished == 300  # t = 0 … 0.3 s
    assert set(statuses[:finished]) == {"running"}
    assert set(statuses[finished + 1 :]) == {"idle"}
    assert controller.statistics.cycles == 301
    assert controller.statistics.rms_position(4) < 1e-4
    assert controller.statistics.position_max < 1e-4
    # the first measured force is the one at rest before the goal (its error the step to 5 N);
    # afterwards the force follows within the one-cycle measurement lag
    stats = controller.statistics
    assert stats.force_max > 4.0
    assert stats.force_square_sum - stats.force_max**2 < 300 * 0.05**2
    # then the hold: gravity compensated at the final point, no desired force
    np.testing.assert_allclose(controller.hold_pose, goal.q[-1])


def test_hold_keeps_the_pose_against_gravity():
    sim = Simulator(SimulatorConfig(payload="pawn"))
    q0 = np.array([0.3, 0.5, -0.4, 1.2])
    sim.reset(q0)
    controller = HybridController(WAM, settings())
    drive(sim, controller, 500)
    assert np.abs(sim.q - q0).max() < 1e-9
    assert controller.statistics.cycles == 0


def test_outputs_off_end_the_goal_and_the_hold_restarts_where_the_arm_is():
    sim = Simulator(SimulatorConfig(payload="pawn"))
    q0 = np.array([0.3, 0.5, -0.4, 1.2])
    sim.reset(q0)
    controller = HybridController(WAM, settings())
    rest = np.zeros(4)
    controller.start(free_goal([0.0, 2.0], [q0, q0], [rest, rest], [rest, rest]))
    drive(sim, controller, 10)
    assert controller.set_outputs(False)  # the goal ended
    assert not controller.active
    for _ in range(300):  # the driver applies nothing: the arm falls
        controller.step(sim.q, sim.v, sim.time, sim.cycle, None, None, 1e-3)
        sim.step(np.zeros(4))
    fallen = sim.q.copy()
    assert np.abs(fallen - q0).max() > 0.05
    assert not controller.set_outputs(True)
    drive(sim, controller, 1000)
    np.testing.assert_allclose(controller.hold_pose, fallen)  # not pulled back to q0
    assert np.abs(sim.q - fallen).max() < 0.05  # the fall's momentum, then held


def test_over_force_aborts_into_the_hold():
    sim, path = plane_setup()
    goal = plane_goal(path, 5.0)
    sim.reset(goal.q[0], goal.v[0])
    controller = HybridController(WAM, settings())
    controller.start(goal)
    drive(sim, controller, 20)
    q_abort = sim.q.copy()
    outcomes = drive(sim, controller, 2, wrench_override=np.array([0, 0, 45.0, 0, 0, 0]))
    assert outcomes[0].status == "aborted"
    assert "max_force" in outcomes[0].message
    assert not controller.active
    np.testing.assert_allclose(controller.hold_pose, q_abort)  # holds where it happened


def test_over_force_judges_any_wrench_of_a_contact_goal_only():
    _, path = plane_setup()
    controller = HybridController(WAM, settings())  # max_force 40 N
    spike = np.array([0.0, 30.0, -30.0, 0.0, 0.0, 0.0])  # |f| = 42.4 N
    assert controller.over_force(spike) == ""  # holding: nothing to abort
    goal = plane_goal(path, 5.0)
    controller.start(goal)
    assert controller.over_force(spike) == "contact force 42.4 N beyond max_force 40.0 N"
    assert controller.over_force(0.9 * spike) == ""
    rest = np.zeros(4)
    controller.start(free_goal([0.0, 2.0], [goal.q[0]] * 2, [rest, rest], [rest, rest]))
    assert controller.over_force(spike) == ""  # free motion: no contact force is wanted


def test_stale_wrench_and_contact_loss_abort():
    sim, path = plane_setup()
    goal = plane_goal(path, 5.0)
    sim.reset(goal.q[0], goal.v[0])
    controller = HybridController(WAM, settings(stale_cycles=5, contact_loss_cycles=3))
    controller.start(goal)
    drive(sim, controller, 10)
    _, outcome = controller.step(
        sim.q, sim.v, sim.time, sim.cycle, np.zeros(6), sim.cycle - 6, 1e-3
    )
    assert outcome.status == "aborted" and "stale contact wrench" in outcome.message
    controller.start(goal)
    outcomes = drive(sim, controller, 4, wrench_override=np.zeros(6))
    assert [o.status for o in outcomes[:2]] == ["running", "running"]
    assert outcomes[2].status == "aborted" and "contact lost" in outcomes[2].message
