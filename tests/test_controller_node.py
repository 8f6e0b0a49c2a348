"""controller_node over DDS, its plant played by the test: wam_sim's Simulator in this process.

Until the drivers land, the test publishes what they will publish: ``wam/joint_states_estimated``
(the simulator's exact state, stamped t_k = k T) and ``wam/ft/contact_wrench`` (its true
contact wrench, base frame, moment about the origin), and steps the simulator with each
``wam/joint_torque_command`` of the cycle it answers (lockstep).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point, Vector3, Wrench, WrenchStamped
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wam_description import names
from wam_hybrid_control.hybrid_law import PointContacts
from wam_hybrid_control.lockstep import contact_wrench
from wam_hybrid_control.references import ConstrainedReference
from wam_interfaces.action import ExecuteHybridTrajectory
from wam_interfaces.msg import ContactModel, HybridReference, JointTorqueCommand
from wam_sim.scenarios import Q_PLANE, UP, plane_under_tip
from wam_sim.simulator import Simulator, SimulatorConfig

PERIOD = 1e-3
AMPLITUDE = np.array([0.2, 0.0, 0.2, 0.2])
W = 2 * np.pi * 0.5


class Plant:
    """The simulated WAM behind the topics the controller reads and writes."""

    def __init__(self, node, sim: Simulator) -> None:
        self.node, self.sim = node, sim
        reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.state_pub = node.create_publisher(
            JointState, names.JOINT_STATES_ESTIMATED_TOPIC, reliable
        )
        self.wrench_pub = node.create_publisher(WrenchStamped, names.FT_CONTACT_WRENCH_TOPIC, 10)
        self.commands: dict[int, list[float]] = {}
        node.create_subscription(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, self.on_command, 10
        )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(node)
        self.wrench_override: np.ndarray | None = None
        self.send_wrench = True
        self.truth = []

    def on_command(self, msg: JointTorqueCommand) -> None:
        self.commands[msg.cycle] = list(msg.effort)

    def spin(self, seconds: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def stamp(self):
        stamp = self.node.get_clock().now().to_msg()
        stamp.sec, stamp.nanosec = divmod(round(self.sim.cycle * PERIOD * 1e9), 1_000_000_000)
        return stamp

    def publish_wrench(self) -> None:
        sim = self.sim
        w = contact_wrench(sim, sim.sample.forces, sim.sample.centres)
        if self.wrench_override is not None:
            w = self.wrench_override
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = self.stamp(), names.BASE_FRAME
        msg.wrench = Wrench(
            force=Vector3(x=w[0], y=w[1], z=w[2]), torque=Vector3(x=w[3], y=w[4], z=w[5])
        )
        self.wrench_pub.publish(msg)

    def publish_state(self) -> int:
        state = JointState(name=list(names.JOINT_NAMES))
        state.header.stamp = self.stamp()
        state.position, state.velocity = self.sim.q.tolist(), self.sim.v.tolist()
        self.state_pub.publish(state)
        return self.sim.cycle

    def publish(self) -> int:
        if self.send_wrench:
            self.publish_wrench()
        return self.publish_state()

    def wait_command(self, k: int, timeout: float = 5.0, resend: bool = True) -> None:
        """Spin until the command of cycle ``k`` came (resending the state), then integrate."""
        deadline = time.monotonic() + timeout
        while k not in self.commands:
            if time.monotonic() > deadline:
                pytest.fail(f"no torque command for cycle {k}")
            self.spin(0.05)
            if k not in self.commands and resend:
                self.publish()  # the state may have been dropped: send it again
        tau = np.array(self.commands.pop(k))
        self.truth.append(self.sim.step(self.sim.transmission.currents_for(tau)))

    def cycle(self, timeout: float = 5.0) -> None:
        """One lockstep cycle: publish cycle k, wait for its command, integrate it."""
        self.wait_command(self.publish(), timeout)

    def run_until(self, future, max_cycles: int) -> None:
        for _ in range(max_cycles):
            if future.done():
                return
            self.cycle()
        for _ in range(200):
            if future.done():
                return
            self.spin(0.01)
        pytest.fail("the action did not finish")


@pytest.fixture
def plane_plant(start_node, ros_node):
    return make_plane_plant(start_node, ros_node)


def make_plane_plant(start_node, ros_node, *parameters: str) -> Plant:
    """controller_node (with ``-p`` ``parameters``) holding the simulated arm on the plane."""
    # the lockstep plant in this (Python) process may pause on a loaded machine: a 3 s state
    # timeout keeps the watchdog for the test that stops the states on purpose
    controller = start_node(
        "wam_hybrid_control", "controller_node", "--ros-args", "-p", "state_timeout:=3.0",
        *parameters,
    )  # fmt: skip
    sim = Simulator(SimulatorConfig(payload="pawn"))
    environment = plane_under_tip()
    sim.set_environment(environment)
    path = ConstrainedReference(
        sim.wam,
        PointContacts((names.TIP_FRAME,), UP[None]),
        environment.surfaces[0].point[None],
        (1,),
    )
    plant = Plant(ros_node, sim)
    plant.path, plant.controller = path, controller
    plant.client = ActionClient(
        ros_node, ExecuteHybridTrajectory, names.EXECUTE_HYBRID_TRAJECTORY_ACTION
    )
    deadline = time.monotonic() + 60.0  # start-up on a loaded machine
    while not plant.client.server_is_ready():
        assert time.monotonic() < deadline, controller.output()
        plant.spin(0.1)
    sim.reset(reference(path, 0.0, 5.0).q)
    for _ in range(5):
        plant.cycle()  # the controller holds, and knows the state
    return plant


def reference(path, t: float, force: float):
    """A swing from rest at Q_PLANE (so the hold before the goal is at rest on the plane)."""
    s, c = np.sin(W * t), np.cos(W * t)
    return path.sample(
        Q_PLANE + AMPLITUDE * (1.0 - c), AMPLITUDE * W * s, AMPLITUDE * W * W * c, [force]
    )


def plane_goal(plant, seconds=0.5, step=0.01, force=lambda t: 5.0 + np.sin(4 * t), t0=None):
    """An ExecuteHybridTrajectory goal on the plane starting at the plant's time."""
    t0 = plant.sim.time if t0 is None else t0
    goal = ExecuteHybridTrajectory.Goal()
    goal.trajectory = JointTrajectory(joint_names=list(names.JOINT_NAMES))
    for t in np.arange(0.0, seconds + 1e-9, step):
        ref = reference(plant.path, t0 + t, force(t))
        point = JointTrajectoryPoint(
            positions=ref.q.tolist(), velocities=ref.v.tolist(), accelerations=ref.a.tolist()
        )
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(round(t * 1e9), 10**9)
        goal.trajectory.points.append(point)
        goal.desired_wrenches.append(
            Wrench(
                force=Vector3(x=ref.wrench[0], y=ref.wrench[1], z=ref.wrench[2]),
                torque=Vector3(x=ref.wrench[3], y=ref.wrench[4], z=ref.wrench[5]),
            )
        )
    goal.contact_model = ContactModel(type=ContactModel.PLANE)
    goal.contact_model.header.frame_id = names.BASE_FRAME
    surface = plant.sim.environment.surfaces[0]
    goal.contact_model.surface_points = [Point(x=p, y=q, z=r) for p, q, r in [surface.point]]
    goal.contact_model.surface_normals = [Vector3(x=0.0, y=0.0, z=1.0)]
    return goal


def send(plant, goal, feedback=None, paused=True):
    """Send ``goal``; with the plant ``paused`` (no state until the goal runs) its time 0 is
    the plant's next cycle (pausing a running goal for long would make its states stale)."""
    future = plant.client.send_goal_async(goal, feedback_callback=feedback)
    deadline = time.monotonic() + 10.0
    while not future.done():
        assert time.monotonic() < deadline, "no goal response"
        if paused:
            plant.spin(0.02)
        else:
            plant.cycle()
    handle = future.result()
    assert handle.accepted
    # EXECUTING is published just before the server queues the execute callback, so a state
    # sent after it reaches the goal: the goal's first cycle is the plant's next one
    waiting = (GoalStatus.STATUS_UNKNOWN, GoalStatus.STATUS_ACCEPTED)
    while handle.status in waiting:
        assert time.monotonic() < deadline, f"goal not executing: status {handle.status}"
        if paused:
            plant.spin(0.01)
        else:
            plant.cycle()
    return handle, handle.get_result_async()


def test_goal_executed_with_statistics_matching_the_ground_truth(plane_plant, ros_node):
    plant = plane_plant
    # the cycles whose commands tracked the goal, as the controller reports them (on a loaded
    # machine a state can reach the controller before the goal's execute callback has run)
    reported: dict[int, bool] = {}
    ros_node.create_subscription(
        HybridReference,
        names.HYBRID_REFERENCE_TOPIC,
        lambda msg: reported.__setitem__(msg.cycle, msg.active),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
    )
    for _ in range(200):  # hold until the controller publishes its reference to us
        if reported:
            break
        plant.cycle()
    assert reported and not any(reported.values())
    feedback = []
    start = plant.sim.time  # the goal's time 0 on the plant's path
    goal = plane_goal(plant, seconds=0.6, t0=start)
    _, result_future = send(plant, goal, lambda msg: feedback.append(msg.feedback))
    plant.run_until(result_future, 1000)
    response = result_future.result()
    result = response.result
    assert response.status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert result.success
    assert result.executed_cycles == 601  # t = 0 … 0.6 s
    assert result.missed_control_cycles == 0
    assert len(feedback) >= 20
    first = min(c for c, active in reported.items() if active)  # the goal's first cycle
    truth = [c for c in plant.truth if first <= c.cycle < first + result.executed_cycles]
    assert all(reported.get(c.cycle, True) for c in truth)  # (the last may still be on its way)
    lost = [c.cycle for c in truth if c.contact_forces[0] <= 0.0]
    assert not lost, f"contact lost at cycles {lost[:10]} (goal from cycle {truth[0].cycle})"
    # the action's statistics agree with the simulator's ground truth
    t0 = truth[0].time  # the controller samples the goal at the time since its first state
    errors = np.array(
        [reference(plant.path, start + c.time - t0, 0.0).q - c.positions for c in truth]
    )
    assert result.rms_position_error == pytest.approx(np.sqrt(np.mean(errors**2)), rel=1e-6)
    assert result.max_position_error == pytest.approx(np.abs(errors).max(), rel=1e-6)
    assert result.max_position_error < 3e-3  # rad (from the hold's start)
    desired = np.array([5.0 + np.sin(4 * (c.time - t0)) for c in truth])
    force_errors = np.abs(np.array([c.contact_forces[0] for c in truth]) - desired)
    assert force_errors[200:].max() < 0.01  # N, once the integral settled after the 0 → 5 N step
    # the node measures the force one cycle late (the wrench at t_k⁻): its first error is the
    # step 0 → 5 N from the hold, then it agrees with the truth of the previous cycle
    assert result.max_force_error == pytest.approx(5.0, abs=0.05)
    previous = np.abs(np.array([c.contact_forces[0] for c in truth[:-1]]) - desired[1:])
    truth_rms = np.sqrt((25.0 + np.sum(previous**2)) / len(truth))
    assert result.rms_force_error == pytest.approx(truth_rms, rel=0.05)


def bad_goals(plant):
    """(goal, expected words of the message) for each kind of bad goal."""
    good = plane_goal(plant, seconds=0.1)
    cases = []

    def variant(edit, words):
        goal = plane_goal(plant, seconds=0.1)
        edit(goal)
        cases.append((goal, words))

    variant(lambda g: g.trajectory.points.__delitem__(slice(1, None)), "at least 2 points")
    variant(lambda g: setattr(g.trajectory.points[3], "positions", [0.1, 0.2, 0.3]), "positions")
    variant(lambda g: setattr(g.trajectory.points[2], "velocities", [float("nan")] * 4), "finite")
    variant(
        lambda g: setattr(
            g.trajectory.points[5], "time_from_start", g.trajectory.points[4].time_from_start
        ),
        "strictly increasing",
    )
    variant(lambda g: g.desired_wrenches.pop(), "desired_wrenches")
    variant(
        lambda g: [
            setattr(p, "positions", (np.array(p.positions) + 0.1).tolist())
            for p in g.trajectory.points
        ],
        "current state",
    )
    variant(lambda g: [setattr(w.force, "x", 3.0) for w in g.desired_wrenches], "Eq. 4.3.23")
    variant(lambda g: [setattr(w.force, "z", -2.0) for w in g.desired_wrenches], "pulls")
    variant(lambda g: setattr(g.contact_model, "type", ContactModel.DUAL_WALLS), "dumbbell")
    variant(lambda g: setattr(g.contact_model, "surface_normals", [Vector3(x=0.0, z=2.0)]), "unit")
    assert good.trajectory.points  # the unedited goal is the reference
    return cases


def test_each_kind_of_bad_goal_is_rejected_with_a_message(plane_plant):
    plant = plane_plant
    for goal, words in bad_goals(plant):
        _, result_future = send(plant, goal)
        plant.run_until(result_future, 50)
        response = result_future.result()
        assert response.status == GoalStatus.STATUS_ABORTED
        assert not response.result.success
        assert "goal rejected" in response.result.message
        assert words in response.result.message, response.result.message


def test_stale_wrench_aborts_into_the_hold(plane_plant):
    plant = plane_plant
    _, result_future = send(plant, plane_goal(plant, seconds=2.0))
    for _ in range(100):
        plant.cycle()
    plant.send_wrench = False
    plant.run_until(result_future, 200)
    result = result_future.result()
    assert result.status == GoalStatus.STATUS_ABORTED
    assert "stale contact wrench" in result.result.message
    q_abort = plant.sim.q.copy()
    for _ in range(500):
        plant.cycle()  # holding: commands keep coming, the arm stops near where it was
    assert np.abs(plant.sim.v).max() < 1e-2
    assert np.abs(plant.sim.q - q_abort).max() < 0.05


def test_contact_goal_waits_for_the_wrench_of_its_cycle(start_node, ros_node):
    wait = 0.5
    plant = make_plane_plant(start_node, ros_node, "-p", f"wrench_wait:={wait}")
    _, result_future = send(plant, plane_goal(plant, seconds=2.0))
    for _ in range(20):
        plant.cycle()
    # the state first: no command until its cycle's wrench comes, then at once
    k = plant.publish_state()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        plant.spin(0.02)
    assert k not in plant.commands
    plant.publish_wrench()
    plant.wait_command(k, timeout=1.0, resend=False)
    # no wrench at all: answered after wrench_wait with the newest, then no more waits ...
    plant.send_wrench = False
    start = time.monotonic()
    plant.cycle()
    waited = time.monotonic() - start
    assert wait <= waited < wait + 0.25 * wait + 0.5, waited
    start = time.monotonic()
    for _ in range(5):
        plant.cycle()
    assert time.monotonic() - start < wait, "a state waited again"
    assert "no contact wrench of cycle" in plant.controller.output()
    # ... and the goal's own check judges the wrench's age
    plant.run_until(result_future, 50)
    result = result_future.result()
    assert result.status == GoalStatus.STATUS_ABORTED
    assert "stale contact wrench (21 cycles old" in result.result.message, result.result.message
    assert result.result.missed_control_cycles == 0


def test_over_force_aborts(plane_plant):
    plant = plane_plant
    _, result_future = send(plant, plane_goal(plant, seconds=2.0))
    for _ in range(50):
        plant.cycle()
    plant.wrench_override = np.array([0.0, 0.0, 80.0, 0.0, 0.0, 0.0])
    plant.run_until(result_future, 50)
    result = result_future.result()
    assert result.status == GoalStatus.STATUS_ABORTED
    assert "beyond max_force" in result.result.message


def test_loss_of_contact_is_detected(plane_plant):
    plant = plane_plant
    _, result_future = send(plant, plane_goal(plant, seconds=2.0))
    for _ in range(50):
        plant.cycle()
    plant.wrench_override = np.zeros(6)  # the sensor sees no contact force any more
    plant.run_until(result_future, 100)
    result = result_future.result()
    assert result.status == GoalStatus.STATUS_ABORTED
    assert "contact lost" in result.result.message


def test_cancel_and_preemption(plane_plant):
    plant = plane_plant
    first_goal = plane_goal(plant, seconds=2.0)
    # built beforehand: building it while the first goal runs would starve it of states
    second_goal = plane_goal(plant, seconds=2.0, t0=plant.sim.time + 0.05)
    _, first_future = send(plant, first_goal)
    for _ in range(50):
        plant.cycle()
    second, second_future = send(plant, second_goal, paused=False)
    plant.run_until(first_future, 20)
    first = first_future.result()
    assert first.status == GoalStatus.STATUS_ABORTED
    assert "preempted" in first.result.message
    assert first.result.executed_cycles >= 50
    for _ in range(30):
        plant.cycle()
    cancel = second.cancel_goal_async()
    while not cancel.done():
        plant.cycle()
    plant.run_until(second_future, 20)
    assert second_future.result().status == GoalStatus.STATUS_CANCELED
    assert "canceled" in second_future.result().result.message
    assert second_future.result().result.executed_cycles >= 30


def test_stale_joint_state_aborts(plane_plant):
    plant = plane_plant
    _, result_future = send(plant, plane_goal(plant, seconds=2.0))
    for _ in range(30):
        plant.cycle()
    deadline = time.monotonic() + 10.0
    while not result_future.done() and time.monotonic() < deadline:
        plant.spin(0.05)  # no more states
    assert result_future.done()
    assert result_future.result().status == GoalStatus.STATUS_ABORTED
    assert "stale joint state" in result_future.result().result.message


def test_bad_parameter_stops_the_node_with_one_line(run_executable):
    result = run_executable(
        "wam_hybrid_control",
        "controller_node",
        "--ros-args",
        "-p",
        "torque_limit:=[500.0, 1.0, 1.0, 1.0]",
        timeout=30,
    )
    assert result.returncode == 2
    assert "torque_limit" in result.stderr
    assert "Traceback" not in result.stderr


def test_live_parameters_take_effect_or_are_refused(plane_plant, parameters):
    """A law switch applies to the next goal; a torque limit beyond the cables, a gain vector
    of the wrong length and a read-only period are refused with the reason."""
    plant = plane_plant
    (result,) = parameters.set("controller_node", law="operational_space")
    assert result.successful, result.reason
    (result,) = parameters.set("controller_node", torque_limit=[500.0, 1.0, 1.0, 1.0])
    assert not result.successful and "cable limits" in result.reason
    (result,) = parameters.set("controller_node", kp=[1.0, 2.0])
    assert not result.successful and "kp" in result.reason
    (result,) = parameters.set("controller_node", control_period=0.002)
    assert not result.successful and "read-only" in result.reason
    plant.executor.add_node(plant.node)  # the service calls spun the node in their executor
    _, result_future = send(plant, plane_goal(plant, seconds=0.2))
    plant.run_until(result_future, 400)
    response = result_future.result()
    assert response.status == GoalStatus.STATUS_SUCCEEDED, response.result.message
    assert response.result.max_position_error < 3e-3
