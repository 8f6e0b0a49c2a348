"""``sim_node``: the simulated WAM on the ROS graph, at motor level (the ServoToGo card's view).

The node only translates parameters, messages and timing; the physics is
:class:`wam_sim.simulator.Simulator`. Per cycle ``k`` (sim time ``t_k = k T``, carried in
every header; ``/clock`` is published too, but nodes need not use sim time):

* before the command: ``/clock`` = t_k, encoder counts (``EncoderCounts``, ``cycle = k``) and
  the raw JR3 wrench (``/wam/ft/raw``, frame ``jr3_sensor``) of the state at t_k;
* after the command for cycle k was integrated, the ground truth of cycle k at t_k:
  ``…/joint_states`` (position, velocity, effort = the joint torque the motors applied, plus
  the torque-noise disturbance), ``…/joint_accelerations`` (a ``sensor_msgs/JointState``
  holding the time derivative of joint_states: ``position`` = q̇, ``velocity`` = q̈, ``effort``
  empty) and ``…/contact_wrench/contact_<i>`` (``WrenchStamped`` in ``wam_base``: the force the
  surface exerts on the probe at contact i, torque about the base origin; zero when free).

Timing: ``lockstep`` integrates cycle k when a valid ``MotorCurrentCommand`` with ``cycle = k``
arrives, or, after ``command_timeout``, with the last accepted command held (counted); while
waiting, the sensors of cycle k are republished every ``resend_period``. ``real_time`` steps
on a wall-clock timer with the newest accepted command, counting overruns (late ticks).

QoS: publishers are RELIABLE, KEEP_LAST 1 (any subscriber kind can match), the command
subscription is BEST_EFFORT, KEEP_LAST 1 (any publisher kind can match); a lost command is
covered by the resend path. Invalid commands (wrong size, non-finite, beyond
``command_limit``) and invalid service requests are answered/logged, counted on /diagnostics
and never reach the integrator.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.node_support import (
    log_interfaces,
    publish_rejections_periodically,
    run_node,
)
from wam_description.parameters import declare_defaults
from wam_description.rejections import InputError, RejectionCounter
from wam_description.validation import positive
from wam_interfaces.msg import EncoderCounts, MotorCurrentCommand
from wam_interfaces.srv import ResetSimulation, SetDisturbances, SetEnvironment
from wam_sim.actuators import TorqueRipple
from wam_sim.contact import make_environment
from wam_sim.simulator import CycleTruth, Disturbances, Simulator, SimulatorConfig

NODE_NAME = "sim_node"
TIMING_MODES = ("lockstep", "real_time")
MAX_CONTACTS = 2


PUBLISHED = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
RECEIVED = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
)


def _positive(p: dict[str, Any], name: str) -> float:
    return positive(f"parameter {name}", float(p[name]))


def config_from_parameters(p: dict[str, Any]) -> SimulatorConfig:
    """The simulator configuration of the node's parameters (validated)."""
    if int(p["substeps"]) < 1:
        raise InputError(f"parameter substeps must be >= 1, got {p['substeps']}")
    for name in ("viscous_friction_scale", "coulomb_smoothing_speed"):
        _positive(p, name)
    for name in ("coulomb_friction", "torque_noise_std", "sensor_noise_std", "joint_stop_damping"):
        if np.any(np.asarray(p[name], dtype=float) < 0.0):
            raise InputError(f"parameter {name} must be >= 0, got {p[name]}")
    return SimulatorConfig(
        payload=str(p["payload"]),
        period=_positive(p, "control_period"),
        substeps=int(p["substeps"]),
        gravity=bool(p["gravity"]),
        baumgarte_frequency=_positive(p, "baumgarte_frequency"),
        command_limit=_positive(p, "command_limit"),
        viscous_friction_scale=float(p["viscous_friction_scale"]),
        coulomb_friction=tuple(p["coulomb_friction"]),
        coulomb_smoothing_speed=float(p["coulomb_smoothing_speed"]),
        joint_stop_stiffness=_positive(p, "joint_stop_stiffness"),
        joint_stop_damping=float(p["joint_stop_damping"]),
        ripple=TorqueRipple(
            float(p["ripple.fluctuation_fraction"]),
            int(p["ripple.fluctuation_periods"]),
            float(p["ripple.cogging_torque"]),
            int(p["ripple.cogging_periods"]),
        ),
        torque_noise_std=tuple(p["torque_noise_std"]),
        sensor_bias=tuple(p["sensor_bias"]),
        sensor_noise_std=tuple(p["sensor_noise_std"]),
        seed=int(p["seed"]),
    )


def disturbances_from(p: dict[str, Any]) -> Disturbances:
    return Disturbances(
        bool(p["disturbances.torque_ripple"]),
        bool(p["disturbances.joint_friction"]),
        bool(p["disturbances.torque_noise"]),
        bool(p["disturbances.sensor_noise"]),
    )


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        p = declare_defaults(self, "wam_sim", NODE_NAME)
        if p["timing_mode"] not in TIMING_MODES:
            raise InputError(f"parameter timing_mode must be one of {TIMING_MODES}")
        self.lockstep = p["timing_mode"] == "lockstep"
        self.command_timeout = _positive(p, "command_timeout")
        self.resend_period = _positive(p, "resend_period")
        self.sim = Simulator(config_from_parameters(p))
        self.sim.set_disturbances(disturbances_from(p))
        self.sim.reset(p["initial_positions"])
        self.period_ns = round(self.sim.config.period * 1e9)
        self.rejections = RejectionCounter()
        self.timing = {"command_timeouts": 0, "resends": 0, "overruns": 0, "steps": 0}
        self.command = np.zeros(self.sim.wam.nq)  # last accepted command, held
        self._make_messages()
        self._make_interfaces(float(p["diagnostics_period"]))
        self._sent = self._waiting_since = time.monotonic()
        self.publish_sensors()
        self.get_logger().info(
            f"{p['timing_mode']} simulation of the WAM with the {self.sim.config.payload}, "
            f"T = {self.sim.config.period * 1e3:g} ms"
        )
        log_interfaces(self)

    # --- set-up --------------------------------------------------------------------------
    def _make_messages(self) -> None:
        joints = list(names.JOINT_NAMES)
        self.clock_msg = Clock()
        self.counts_msg = EncoderCounts(
            counter_bits=self.sim.transmission.counter_bits,
            counts_per_revolution=self.sim.transmission.counts_per_revolution,
        )
        self.ft_msg = WrenchStamped()
        self.ft_msg.header.frame_id = names.SENSOR_FRAME
        self.state_msg = JointState(name=joints)
        self.rate_msg = JointState(name=joints)
        self.contact_msgs = [WrenchStamped() for _ in range(MAX_CONTACTS)]
        for msg in self.contact_msgs:
            msg.header.frame_id = names.BASE_FRAME

    def _make_interfaces(self, diagnostics_period: float) -> None:
        pub = self.create_publisher
        self.clock_pub = pub(Clock, names.CLOCK_TOPIC, PUBLISHED)
        self.counts_pub = pub(EncoderCounts, names.ENCODER_COUNTS_TOPIC, PUBLISHED)
        self.ft_pub = pub(WrenchStamped, names.FT_RAW_TOPIC, PUBLISHED)
        self.state_pub = pub(JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, PUBLISHED)
        self.rate_pub = pub(JointState, names.SIM_GROUND_TRUTH_JOINT_ACCELERATIONS_TOPIC, PUBLISHED)
        self.contact_pubs = [
            pub(WrenchStamped, names.sim_contact_wrench_topic(i), PUBLISHED)
            for i in range(MAX_CONTACTS)
        ]
        self.create_subscription(
            MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, self.on_command, RECEIVED
        )
        self.create_service(ResetSimulation, names.SIM_RESET_SERVICE, self.on_reset)
        self.create_service(
            SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, self.on_set_environment
        )
        self.create_service(
            SetDisturbances, names.SIM_SET_DISTURBANCES_SERVICE, self.on_set_disturbances
        )
        publish_rejections_periodically(
            self, self.rejections, diagnostics_period, {"timing": self.timing}
        )
        if self.lockstep:
            self.create_timer(min(self.resend_period, self.command_timeout), self.on_watchdog)
        else:
            self.create_timer(self.sim.config.period, self.on_tick)
            self._next_tick = time.monotonic() + self.sim.config.period

    # --- time and messages --------------------------------------------------------------
    def stamp(self, cycle: int) -> Time:
        ns = cycle * self.period_ns
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def publish_sensors(self) -> None:
        """/clock, encoder counts and the raw JR3 wrench of the current cycle."""
        sim = self.sim
        stamp = self.stamp(sim.cycle)
        self.clock_msg.clock = stamp
        self.clock_pub.publish(self.clock_msg)
        counts = self.counts_msg
        counts.header.stamp, counts.cycle = stamp, sim.cycle
        counts.counts = sim.counts.astype(np.int32).tolist()
        self.counts_pub.publish(counts)
        ft = self.ft_msg
        ft.header.stamp = stamp
        f, m = ft.wrench.force, ft.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = sim.wrench.tolist()
        self.ft_pub.publish(ft)
        self._sent = time.monotonic()

    def publish_truth(self, truth: CycleTruth) -> None:
        stamp = self.stamp(truth.cycle)
        state, rate = self.state_msg, self.rate_msg
        state.header.stamp = rate.header.stamp = stamp
        state.position, state.velocity = truth.positions.tolist(), truth.velocities.tolist()
        state.effort = truth.torques.tolist()
        rate.position, rate.velocity = state.velocity, truth.accelerations.tolist()
        self.state_pub.publish(state)
        self.rate_pub.publish(rate)
        for i in range(len(truth.contact_forces)):
            force = truth.contact_forces[i] * truth.contact_normals[i]
            torque = np.cross(truth.contact_points[i], force)
            msg = self.contact_msgs[i]
            msg.header.stamp = stamp
            w = msg.wrench
            w.force.x, w.force.y, w.force.z = force.tolist()
            w.torque.x, w.torque.y, w.torque.z = torque.tolist()
            self.contact_pubs[i].publish(msg)

    # --- stepping -----------------------------------------------------------------------
    def advance(self, currents: np.ndarray) -> None:
        """Integrate the current cycle with ``currents``, publish its truth and the next
        cycle's sensors."""
        try:
            truth = self.sim.step(currents)
        except FloatingPointError as err:
            self.get_logger().error(f"{err}; resetting to the start configuration")
            self.sim.reset(self.get_parameter("initial_positions").value)
        else:
            self.publish_truth(truth)
        self.timing["steps"] += 1
        self.publish_sensors()
        self._waiting_since = self._sent

    def reject(self, kind: str, message: str) -> None:
        total = self.rejections.count(kind)
        self.get_logger().warning(f"rejected {kind} ({total} so far): {message}")

    def on_command(self, msg: MotorCurrentCommand) -> None:
        try:
            currents = self.sim.actuators.validate(msg.currents)
        except InputError as err:
            self.reject("current_command", str(err))
            return
        if self.lockstep and msg.cycle != self.sim.cycle:
            if msg.cycle > self.sim.cycle:
                self.reject("current_command", f"cycle {msg.cycle} is ahead of {self.sim.cycle}")
            return  # a late answer to a cycle already integrated after a timeout
        self.command = currents
        if self.lockstep:
            self.advance(currents)

    def on_watchdog(self) -> None:
        now = time.monotonic()
        if now - self._waiting_since >= self.command_timeout:
            self.timing["command_timeouts"] += 1
            self.advance(self.command)
        elif now - self._sent >= self.resend_period:
            self.timing["resends"] += 1
            self.publish_sensors()

    def on_tick(self) -> None:
        now, period = time.monotonic(), self.sim.config.period
        if now - self._next_tick > period:
            self.timing["overruns"] += 1
            self._next_tick = now
        self._next_tick += period
        self.advance(self.command)

    # --- services -----------------------------------------------------------------------
    def on_reset(self, request, response):
        try:
            used = self.sim.reset(
                request.joint_positions, request.joint_velocities, request.project_onto_surface
            )
        except InputError as err:
            self.reject("reset_request", str(err))
            response.success, response.message = False, str(err)
            return response
        response.success, response.joint_positions_used = True, used.tolist()
        response.message = f"reset at cycle {self.sim.cycle}"
        self.publish_sensors()
        self._waiting_since = self._sent
        return response

    def on_set_environment(self, request, response):
        env = request.environment
        try:
            if env.header.frame_id not in ("", names.BASE_FRAME):
                raise InputError(
                    f"environment.header.frame_id must be {names.BASE_FRAME!r} (or empty), "
                    f"got {env.header.frame_id!r}"
                )
            environment = make_environment(
                env.type,
                [[p.x, p.y, p.z] for p in env.surface_points],
                [[n.x, n.y, n.z] for n in env.surface_normals],
                self.sim.config.payload,
                request.contact_kind,
                request.stiffness,
                request.damping,
            )
        except InputError as err:
            self.reject("environment_request", str(err))
            response.success, response.message = False, str(err)
            return response
        response.success, response.message = True, self.sim.set_environment(environment)
        self.publish_sensors()
        return response

    def on_set_disturbances(self, request, response):
        self.sim.set_disturbances(
            Disturbances(
                request.torque_ripple,
                request.joint_friction,
                request.torque_noise,
                request.sensor_noise,
            )
        )
        response.success, response.message = True, str(self.sim.disturbances)
        return response


def main() -> None:
    run_node(SimNode, executor_factory=EventsExecutor)
