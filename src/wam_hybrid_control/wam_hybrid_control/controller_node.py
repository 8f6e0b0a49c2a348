"""``controller_node``: the joint-space hybrid motion/force controller at 1 kHz (thesis ch. 4).

Subscribes ``wam/joint_states_estimated`` (``sensor_msgs/JointState``: q and q̇ of cycle
``k``, stamped ``t_k = k T``) and ``wam/ft/contact_wrench`` (``geometry_msgs/WrenchStamped``,
frame ``wam_base``: the wrench the surface exerts on the probe, moment about the base origin).
Publishes ``wam/joint_torque_command`` (``JointTorqueCommand``, ``cycle`` = k of the state it
was computed from): exactly one command per arriving state (event-driven, so it runs in
lockstep with the simulator and in real time with the driver), never from a timer.
With each command it publishes ``wam/hybrid_control/reference`` (``HybridReference``: the
q_d, q̇_d, q̈_d and desired wrench that command tracked, same stamp and cycle), so any
recording shows desired against actual. A state
of the cycle already answered (a resend) gets the same command again; an older one is rejected
while a goal runs (with no goal, time going back is taken as a restarted source).

During a contact goal with ``wrench_wait`` > 0 the state of cycle k waits for the contact
wrench of cycle k, so the command uses the readings of one instant and, in lockstep, the JR3
chain is part of the handshake (a contact run is as deterministic as a free one; without it a
JR3 process slower than the loop delivers old wrenches, or none). A wait ends when the wrench
comes, when a newer state comes first, or after ``wrench_wait`` s; the last two answer with
the newest wrench, and no state waits again until a wrench catches up with the states
(counted on /diagnostics: ``wrench_waits``, ``wrench_wait_timeouts``). The package default 0
suits real time (the newest wrench at once); wam_bringup's lockstep sets it.

Action ``wam/execute_hybrid_trajectory`` (``ExecuteHybridTrajectory``): a goal is validated
(``wam_hybrid_control.execution``: lengths, finite values, increasing times, limits, first
point within ``start_tolerance`` of the state, desired wrenches complying with the contact
model, Jᵀ f_cd ∈ N_j as Eq. 4.3.23 requires, and pressing); an invalid goal is accepted and
at once aborted with the reason as its result message (rclpy's goal response carries none),
and counted on /diagnostics. A valid goal preempts a running one (aborted, "preempted"), is
executed with the law of parameter ``law``, sends feedback every ``feedback_cycles`` cycles,
can be cancelled, and returns the error statistics (RMS/max joint and force errors, executed
and missed cycles). With no goal the node holds the current pose with gravity compensation.

Safety: torque saturation at ``torque_limit``; a contact goal aborts on a stale contact
wrench, on a contact force beyond ``max_force`` and on loss of contact; a running goal aborts
when no joint state arrived for ``state_timeout`` s (checked by a watchdog timer that only
aborts, it computes no torque: without states there is nothing to answer, and the driver's own
watchdog zeroes the motor currents). The safe reaction to every abort is the hold of the pose
where it happened (gravity compensation, no desired force). The node follows the driver's
``wam/driver/outputs_enabled`` (``std_msgs/Bool``, latched): when the outputs go off a running
goal aborts ("driver outputs off"), goals are refused while they are off, and the hold restarts
from the arm's pose when they come back. Rejected and counted: joint states
and wrenches of the wrong size, names, frame or with non-finite values; bad goals; bad
parameters.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Bool

from wam_description import intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.model import shared_model
from wam_description.node_support import (
    LATCHED,
    LOOP_PUBLISHED,
    LogThrottle,
    LoopLogger,
    log_interfaces,
    loop_received,
    publish_rejections_periodically,
    run_node,
    seconds,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.reference import payload_names
from wam_description.rejections import InputError, RejectionCounter
from wam_description.validation import finite_vector, joint_vector
from wam_hybrid_control.execution import (
    LAWS,
    ControllerSettings,
    HybridController,
    check_goal,
    make_goal,
)
from wam_hybrid_control.hybrid_law import Gains
from wam_interfaces.action import ExecuteHybridTrajectory
from wam_interfaces.msg import HybridReference, JointTorqueCommand

PACKAGE = "wam_hybrid_control"
NODE_NAME = "controller_node"
_JOINT = "one value per joint J1..J4"
_TASK = "one value per twist/wrench component [x y z rx ry rz]"
PARAMETERS = {
    "payload": Spec(
        "Probe on the JR3 (pawn: plane, dumbbell: walls).", choices=payload_names(), read_only=True
    ),
    "control_period": Spec(
        "Period T (s) of the state stamps t_k = k T.", 1e-5, 0.1, read_only=True
    ),
    "law": Spec("Control law of the next goal.", choices=LAWS),
    "kp": Spec(f"Eq. 4.3.6 K_p (1/s²), {_JOINT}.", 0.0, 1e6),
    "kv": Spec(f"Eq. 4.3.6 K_v (1/s), {_JOINT}.", 0.0, 1e4),
    "ki": Spec(f"Eq. 4.3.6 K_i (1/s), {_JOINT}.", 0.0, 1e4),
    "integral_limit": Spec(f"Anti-windup bound of |K_i ∫| (N·m), {_JOINT}.", 0.0, 1e3),
    "task_kp": Spec(f"Operational-space K_p, {_TASK}.", 0.0, 1e6),
    "task_kv": Spec(f"Operational-space K_v, {_TASK}.", 0.0, 1e4),
    "task_ki": Spec(f"Operational-space K_i, {_TASK}.", 0.0, 1e4),
    "task_integral_limit": Spec(f"Operational-space anti-windup bound, {_TASK}.", 0.0, 1e3),
    "torque_limit": Spec(f"Torque saturation (N·m), {_JOINT}, within the cable limits.", 0.0, 1e3),
    "hold_kp": Spec(f"Hold K_p (1/s²), {_JOINT}.", 0.0, 1e6),
    "hold_kv": Spec(f"Hold K_v (1/s), {_JOINT}.", 0.0, 1e4),
    "stale_cycles": Spec(
        "A contact goal aborts when the newest wrench is older (cycles).", 1, 100000
    ),
    "wrench_wait": Spec(
        "Contact goals: longest wall-clock time (s) the command of cycle k waits for the "
        "contact wrench of cycle k (0: the newest wrench at once). Lockstep: the JR3 chain "
        "joins the handshake.",
        0.0,
        60.0,
        read_only=True,
    ),
    "state_timeout": Spec(
        "Wall-clock s without a joint state that abort a running goal.", 1e-3, 60.0
    ),
    "max_force": Spec("Contact force (N) beyond which a goal aborts.", 0.0, 1e4),
    "contact_loss_force": Spec("Normal force (N) below which contact counts as lost.", 0.0, 1e3),
    "contact_loss_cycles": Spec("Cycles of lost contact that abort a goal.", 1, 100000),
    "start_tolerance": Spec("Largest joint gap (rad) between state and first point.", 0.0, 3.2),
    "consistency_tolerance": Spec("Accepted relative residual of Eq. 4.3.23.", 0.0, 1.0),
    "feedback_cycles": Spec("Action feedback every this many cycles.", 1, 100000),
    "diagnostics_period": Spec("Period (s) of the counts on /diagnostics.", 0.01, 3600.0),
}

PUBLISHED = LOOP_PUBLISHED
RECEIVED = loop_received()


def _vector(values: dict[str, Any], name: str, size: int) -> np.ndarray:
    vector = np.asarray(values[name], dtype=float)
    if vector.shape != (size,):
        raise InputError(f"parameter {name}: needs {size} values, got {len(values[name])}")
    return vector


def settings_from(values: dict[str, Any], effort_limit: np.ndarray) -> ControllerSettings:
    """The controller settings of the node's parameters (cross-field checks included)."""
    torque_limit = _vector(values, "torque_limit", 4)
    if np.any(torque_limit > effort_limit):
        raise InputError(
            f"parameter torque_limit: {torque_limit.tolist()} beyond the cable limits "
            f"{effort_limit.tolist()} N·m"
        )
    joint = Gains(*(_vector(values, n, 4) for n in ("kp", "kv", "ki", "integral_limit")))
    task = Gains(
        *(_vector(values, n, 6) for n in ("task_kp", "task_kv", "task_ki", "task_integral_limit"))
    )
    return ControllerSettings(
        law=str(values["law"]),
        joint_gains=joint,
        task_gains=task,
        torque_limit=torque_limit,
        hold_kp=_vector(values, "hold_kp", 4),
        hold_kv=_vector(values, "hold_kv", 4),
        stale_cycles=int(values["stale_cycles"]),
        max_force=float(values["max_force"]),
        contact_loss_force=float(values["contact_loss_force"]),
        contact_loss_cycles=int(values["contact_loss_cycles"]),
        start_tolerance=float(values["start_tolerance"]),
        consistency_tolerance=float(values["consistency_tolerance"]),
    )


class StateSample(NamedTuple):
    """A validated joint state of ``cycle`` (stamp ``t``, s), received at monotonic ``since``."""

    q: np.ndarray
    v: np.ndarray
    t: float
    cycle: int
    stamp: Any
    since: float


class ActiveGoal:
    """The goal handle being executed and the future its execute callback awaits."""

    def __init__(self, handle: Any) -> None:
        self.handle = handle
        self.done = Future()


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.log = LoopLogger(self)  # the 1 kHz processes: no rclpy caller lookup
        self.rejections = RejectionCounter()
        self.reject_log = LogThrottle()  # 1 kHz path: at most one warning a second
        self.controller: HybridController | None = None
        self.params = LiveParameters(
            self, PACKAGE, NODE_NAME, PARAMETERS, self._apply, self.rejections
        )
        p = self.params
        self.period = float(p["control_period"])
        self.q = self.v = self.wrench = None
        self.state_cycle = self.wrench_cycle = None
        self.state_wall = self.goal_wall = 0.0
        self.waiting: StateSample | None = None  # a state waiting for its cycle's wrench
        self.wrench_late = False  # no waits until a wrench catches up with the states
        self.active: ActiveGoal | None = None
        self.status = {
            "commands": 0,
            "wrenches": 0,  # contact wrenches accepted
            "goals_succeeded": 0,
            "goals_aborted": 0,
            "goals_canceled": 0,
            "wrench_waits": 0,  # states that waited for their cycle's wrench
            "wrench_wait_timeouts": 0,  # ... and were answered without it after wrench_wait
        }
        self.command = loop_messages.joint_torque_command().writer()
        self.command_sent: tuple[int, bytes] | None = None  # the last command: cycle, bytes
        self.pub = intra_process.publisher(
            self, JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, PUBLISHED
        )
        self.reference = loop_messages.hybrid_reference().writer()
        self.reference_wrench = self.reference.block("wrench.force.x", 6)
        self.reference_pub = intra_process.publisher(
            self, HybridReference, names.HYBRID_REFERENCE_TOPIC, PUBLISHED
        )
        subscribe(
            self, loop_messages.joint_states_full(), names.JOINT_STATES_ESTIMATED_TOPIC,
            self.on_state, RECEIVED,
        )  # fmt: skip
        subscribe(
            self, loop_messages.wrench(names.BASE_FRAME), names.FT_CONTACT_WRENCH_TOPIC,
            self.on_wrench, RECEIVED,
        )  # fmt: skip
        self.create_subscription(Bool, names.DRIVER_OUTPUTS_ENABLED_TOPIC, self.on_outputs, LATCHED)
        self.action_server = ActionServer(
            self,
            ExecuteHybridTrajectory,
            names.EXECUTE_HYBRID_TRAJECTORY_ACTION,
            execute_callback=self.execute,
            goal_callback=lambda _: GoalResponse.ACCEPT,
            cancel_callback=self.on_cancel,
        )
        self.watchdog = self.create_timer(0.25 * float(p["state_timeout"]), self.check_state_age)
        self.wrench_wait = float(p["wrench_wait"])
        if self.wrench_wait > 0.0:
            self.create_timer(0.25 * self.wrench_wait, self.check_wrench_wait)
        self.diagnostics_timer = publish_rejections_periodically(
            self, self.rejections, float(p["diagnostics_period"]), {"controller": self.status}
        )
        log_interfaces(self, actions=(names.EXECUTE_HYBRID_TRAJECTORY_ACTION,))
        self.log.info(f"law {p['law']}, payload {p['payload']}, holding until a goal")

    # --- parameters ----------------------------------------------------------------------
    def _apply(self, values: dict[str, Any]) -> None:
        wam = shared_model(str(values["payload"]))
        settings = settings_from(values, wam.effort_limit)  # validates before any change
        if self.controller is None:
            self.wam = wam
            self.controller = HybridController(wam, settings)
        else:
            self.controller.update_settings(settings)
            self.watchdog.timer_period_ns = int(0.25e9 * float(values["state_timeout"]))
            self.diagnostics_timer.timer_period_ns = int(1e9 * float(values["diagnostics_period"]))
        self.state_timeout = float(values["state_timeout"])
        self.feedback_cycles = int(values["feedback_cycles"])

    def reject(self, kind: str, err: InputError) -> None:
        self.rejections.count(kind)
        if self.reject_log():
            self.log.warning(f"rejected {kind}: {err}")

    # --- inputs ---------------------------------------------------------------------------
    def _cycle(self, stamp: Any) -> tuple[float, int]:
        t = seconds(stamp)
        return t, round(t / self.period)

    def on_wrench(self, msg: Any) -> None:
        try:
            if msg.header.frame_id not in ("", names.BASE_FRAME):
                raise InputError(f"frame_id {msg.header.frame_id!r} is not {names.BASE_FRAME!r}")
            f, m = msg.wrench.force, msg.wrench.torque
            wrench = finite_vector("contact_wrench.wrench", [f.x, f.y, f.z, m.x, m.y, m.z])
        except InputError as err:
            self.reject("contact_wrench", err)
            return
        self.wrench, self.wrench_cycle = wrench, self._cycle(msg.header.stamp)[1]
        self.status["wrenches"] += 1
        over = self.controller.over_force(wrench)
        if over:  # at once: the next state's step might already see a newer wrench
            self.controller.stop(self.q)
            self._finish("aborted", over)
        if self.state_cycle is None or self.wrench_cycle >= self.state_cycle:
            self.wrench_late = False
        if self.waiting is not None and self.wrench_cycle >= self.waiting.cycle:
            self._answer(self.waiting)

    def _state(self, msg: Any) -> tuple[np.ndarray, np.ndarray]:
        q = joint_vector("joint_states_estimated.position", msg.name, msg.position)
        return q, joint_vector("joint_states_estimated.velocity", msg.name, msg.velocity)

    def on_state(self, msg: Any) -> None:
        try:
            q, v = self._state(msg)
        except InputError as err:
            self.reject("joint_state", err)
            return
        t, cycle = self._cycle(msg.header.stamp)
        if self.state_cycle is not None and cycle <= self.state_cycle:
            if cycle == self.state_cycle:  # a resend: our command may have been lost
                if self.command_sent is not None and self.command_sent[0] == cycle:
                    self.pub.publish(self.command_sent[1])
                return
            if self.active is not None:
                self.reject(
                    "joint_state",
                    InputError(
                        f"cycle {cycle} is older than cycle {self.state_cycle} (out of order)"
                    ),
                )
                return
            self.log.info(f"state time went back to cycle {cycle}: restarted source")
        self.q, self.v, self.state_cycle, self.state_wall = q, v, cycle, time.monotonic()
        state = StateSample(q, v, t, cycle, msg.header.stamp, self.state_wall)
        if self.waiting is not None:  # a newer state before the wrench: it is over a cycle late
            self.waiting, self.wrench_late = None, True
        elif self._waits_for_wrench(cycle):
            self.status["wrench_waits"] += 1
            self.waiting = state
            return
        self._answer(state)

    def _waits_for_wrench(self, cycle: int) -> bool:
        """Whether the state of ``cycle`` waits for that cycle's contact wrench (a contact
        goal, ``wrench_wait`` > 0, the wrench behind, but not late: see ``wrench_late``)."""
        goal = self.controller.goal
        if self.wrench_wait <= 0.0 or goal is None or goal.contacts is None or self.wrench_late:
            return False
        return self.wrench_cycle is None or self.wrench_cycle < cycle

    def check_wrench_wait(self) -> None:
        """Timer: a state that waited ``wrench_wait`` s is answered with the newest wrench
        (the goal's wrench checks then judge its age), and later states stop waiting until a
        wrench arrives."""
        state = self.waiting
        if state is None or time.monotonic() - state.since < self.wrench_wait:
            return
        self.status["wrench_wait_timeouts"] += 1
        self.wrench_late = True
        self.log.warning(
            f"no contact wrench of cycle {state.cycle} within {self.wrench_wait} s "
            f"(newest: cycle {self.wrench_cycle}); answering with the newest"
        )
        self._answer(state)

    def _answer(self, state: StateSample) -> None:
        """Compute, publish and report the command of ``state``."""
        self.waiting = None
        cycle, stamp = state.cycle, state.stamp
        tau, outcome = self.controller.step(
            state.q, state.v, state.t, cycle, self.wrench, self.wrench_cycle, self.period
        )
        command = self.command
        command.stamp(stamp.sec, stamp.nanosec)
        command["cycle"][()] = cycle
        command["effort"][:] = tau
        self.command_sent = (cycle, command.serialized())
        self.pub.publish(self.command_sent[1])
        self.publish_reference(stamp, cycle)
        self.status["commands"] += 1
        if self.active is not None:
            self._report(outcome)

    def publish_reference(self, stamp: Any, cycle: int) -> None:
        """The reference this cycle's command tracked (``wam/hybrid_control/reference``),
        if anything subscribes (it costs the 1 kHz loop CPU otherwise)."""
        if not self.reference_pub.get_subscription_count():
            return
        c, out = self.controller, self.reference
        ref = c.reference
        out.stamp(stamp.sec, stamp.nanosec)
        out["cycle"][()] = cycle
        out["active"][()], out["in_contact"][()] = c.reference_active, c.reference_in_contact
        out["positions"][:], out["velocities"][:] = ref.q, ref.v
        out["accelerations"][:], self.reference_wrench[:] = ref.a, ref.wrench
        self.reference_pub.publish(out.serialized())

    # --- goals ----------------------------------------------------------------------------
    def _report(self, outcome) -> None:
        if outcome.status == "running":
            if self.controller.statistics.cycles % self.feedback_cycles == 0:
                feedback = ExecuteHybridTrajectory.Feedback()
                feedback.time_from_start.sec = int(outcome.time_from_start)
                feedback.time_from_start.nanosec = int(1e9 * (outcome.time_from_start % 1.0))
                feedback.position_error = outcome.position_error.tolist()
                feedback.force_error = outcome.force_error
                self.active.handle.publish_feedback(feedback)
        elif outcome.status in ("succeeded", "aborted"):
            self._finish(outcome.status, outcome.message)

    def _result(self, success: bool, message: str) -> ExecuteHybridTrajectory.Result:
        s = self.controller.statistics
        return ExecuteHybridTrajectory.Result(
            success=success,
            message=message,
            rms_position_error=s.rms_position(4),
            max_position_error=s.position_max,
            rms_force_error=s.rms_force(),
            max_force_error=s.force_max,
            missed_control_cycles=s.missed,
            executed_cycles=s.cycles,
        )

    def _finish(self, status: str, message: str) -> None:
        """Resolve the active goal's future (its execute callback then sets the status)."""
        active, self.active = self.active, None
        if active is None or active.done.done():
            return
        s = self.controller.statistics
        if s.saturated:
            message += f"; torque saturated in {s.saturated} cycles"
        self.status[f"goals_{status}"] += 1
        # one call site per severity: rclpy refuses a call site whose severity changes
        if status == "succeeded":
            self.log.info(f"goal {status}: {message}")
        else:
            self.log.warning(f"goal {status}: {message}")
        active.done.set_result((status, self._result(status == "succeeded", message)))

    def on_outputs(self, msg: Bool) -> None:
        """The driver's outputs went on or off (published at each change and periodically)."""
        if bool(msg.data) == self.controller.outputs_enabled:
            return
        self.log.info(f"driver outputs {'enabled' if msg.data else 'off'}")
        if self.controller.set_outputs(msg.data):
            self._finish("aborted", "driver outputs off; holding the pose")

    def _validated(self, request: Any):
        if not self.controller.outputs_enabled:
            raise InputError(f"the driver's outputs are off (see {names.DRIVER_ENABLE_SERVICE})")
        if self.q is None:
            raise InputError("no joint state received yet on " + names.JOINT_STATES_ESTIMATED_TOPIC)
        trajectory = request.trajectory
        if trajectory.joint_names and list(trajectory.joint_names) != list(names.JOINT_NAMES):
            raise InputError(f"joint_names must be {list(names.JOINT_NAMES)} (or empty)")
        points = trajectory.points
        model = request.contact_model
        goal = make_goal(
            self.wam,
            [seconds(p.time_from_start) for p in points],
            [list(p.positions) for p in points],
            [list(p.velocities) for p in points],
            [list(p.accelerations) for p in points],
            [
                [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
                for w in request.desired_wrenches
            ],
            int(model.type),
            [[n.x, n.y, n.z] for n in model.surface_normals],
        )
        check_goal(self.wam, goal, self.q, self.controller.settings)
        return goal

    async def execute(self, handle: Any) -> ExecuteHybridTrajectory.Result:
        try:
            goal = self._validated(handle.request)
        except (InputError, ValueError) as err:
            self.reject("goal", InputError(str(err)))
            handle.abort()
            return self._rejected(f"goal rejected: {err}")
        if self.active is not None:
            self._finish("aborted", "preempted by a newer goal")
        self.controller.start(goal)
        active = self.active = ActiveGoal(handle)
        self.goal_wall = time.monotonic()
        self.log.info(
            f"executing {len(goal.times)} points over {goal.duration:.3f} s "
            f"({'free motion' if goal.contacts is None else 'contact'})"
        )
        status, result = await active.done
        {"succeeded": handle.succeed, "aborted": handle.abort, "canceled": handle.canceled}[
            status
        ]()
        return result

    def _rejected(self, message: str) -> ExecuteHybridTrajectory.Result:
        return ExecuteHybridTrajectory.Result(success=False, message=message)

    def on_cancel(self, handle: Any) -> CancelResponse:
        if self.active is not None and self.active.handle.goal_id == handle.goal_id:
            self.controller.stop(self.q)
            self._finish("canceled", "canceled; holding the pose")
        return CancelResponse.ACCEPT

    def check_state_age(self) -> None:
        """Watchdog: a running goal without joint states for ``state_timeout`` s (since the
        newest state or the goal's start) aborts."""
        age = time.monotonic() - max(self.state_wall, self.goal_wall)
        if self.active is not None and age > self.state_timeout:
            self.controller.stop(self.q)
            self._finish("aborted", f"stale joint state: none for {age:.3f} s")


def main() -> None:
    run_node(ControllerNode, executor_factory=EventsExecutor)


if __name__ == "__main__":
    main()
