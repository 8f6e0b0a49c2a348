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
from wam_description.model import shared_model
from wam_description.node_support import (
    log_interfaces,
    publish_rejections_periodically,
    run_node,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.reference import payload_names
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
_RESTART = "Fixed for the simulator's life (restart to change)."
PARAMETERS = {
    "payload": Spec(
        "Probe on the JR3 sensor: pawn (plane contact, §4.4) or dumbbell (dual walls, §4.5).",
        choices=payload_names(),
        read_only=True,
    ),
    "timing_mode": Spec(
        "lockstep: cycle k is integrated once its command arrived; real_time: wall-clock rate.",
        choices=TIMING_MODES,
        read_only=True,
    ),
    "control_period": Spec(f"Control period T (s). {_RESTART}", 1e-5, 0.1, read_only=True),
    "substeps": Spec(f"RK4 sub-steps per control period. {_RESTART}", 1, 1000, read_only=True),
    "gravity": Spec(f"Gravity on. {_RESTART}", read_only=True),
    "baumgarte_frequency": Spec(
        f"Natural frequency (rad/s) of the drift stabilisation. {_RESTART}",
        1e-3,
        1e5,
        read_only=True,
    ),
    "command_timeout": Spec(
        "Lockstep: integrate with the held command after this long (s) without one.", 1e-3, 3600.0
    ),
    "resend_period": Spec(
        "Lockstep: republish the waiting cycle's sensors this often (s).", 1e-3, 60.0
    ),
    "initial_positions": Spec(
        "Joint configuration (rad) at start-up and after a divergence reset.", -3.2, 3.2
    ),
    "seed": Spec(f"Seed of the noise streams. {_RESTART}", 0, 2**63 - 1, read_only=True),
    "command_limit": Spec(
        f"Commands with |I| above this (A) are rejected. {_RESTART}", 1e-3, 100.0, read_only=True
    ),
    "viscous_friction_scale": Spec(
        f"Scale of the joint viscous friction of wam4.yaml. {_RESTART}", 1e-6, 100.0, read_only=True
    ),
    "coulomb_friction": Spec(
        f"Joint Coulomb friction (N·m). {_RESTART}", 0.0, 100.0, read_only=True
    ),
    "coulomb_smoothing_speed": Spec(
        f"Speed (rad/s) below which Coulomb friction is smoothed. {_RESTART}",
        1e-6,
        10.0,
        read_only=True,
    ),
    "joint_stop_stiffness": Spec(
        f"Joint-stop spring (N·m/rad). {_RESTART}", 1e-3, 1e7, read_only=True
    ),
    "joint_stop_damping": Spec(
        f"Joint-stop damper (N·m·s/rad). {_RESTART}", 0.0, 1e5, read_only=True
    ),
    "ripple.fluctuation_fraction": Spec(
        f"Eq. C.1.1 f₁ amplitude relative to K_t. {_RESTART}", 0.0, 1.0, read_only=True
    ),
    "ripple.fluctuation_periods": Spec(
        f"Eq. C.1.1 f₁ cycles per motor revolution. {_RESTART}", 0, 4096, read_only=True
    ),
    "ripple.cogging_torque": Spec(
        f"Eq. C.1.1 f₂ amplitude (N·m at the motor). {_RESTART}", 0.0, 10.0, read_only=True
    ),
    "ripple.cogging_periods": Spec(
        f"Eq. C.1.1 f₂ cycles per motor revolution. {_RESTART}", 0, 4096, read_only=True
    ),
    "torque_noise_std": Spec(
        f"White-noise joint torque disturbance (N·m, std per cycle). {_RESTART}",
        0.0,
        100.0,
        read_only=True,
    ),
    "sensor_bias": Spec(
        f"JR3 raw wrench bias [fx fy fz tx ty tz] (N, N·m). {_RESTART}", -1e3, 1e3, read_only=True
    ),
    "sensor_noise_std": Spec(
        f"JR3 white noise std [fx fy fz tx ty tz] (N, N·m). {_RESTART}", 0.0, 1e3, read_only=True
    ),
    "disturbances.torque_ripple": Spec("Motor torque ripple (Eq. C.1.1) on."),
    "disturbances.joint_friction": Spec("Joint viscous and Coulomb friction on."),
    "disturbances.torque_noise": Spec("White-noise joint torque disturbance on."),
    "disturbances.sensor_noise": Spec("JR3 wrench noise on."),
    "diagnostics_period": Spec(
        "Period (s) of the rejection and timing counts on /diagnostics.", 0.01, 3600.0
    ),
}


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
        self.sim = self.watchdog_timer = self.diagnostics_timer = None
        self.rejections = RejectionCounter()
        self.params = LiveParameters(
            self, "wam_sim", NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        p = self.params.values
        self.lockstep = p["timing_mode"] == "lockstep"
        self.period_ns = round(self.sim.config.period * 1e9)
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
    def _apply_parameters(self, p: dict[str, Any]) -> None:
        """Build the simulator at start-up; later, apply the live parameters (timing, start
        configuration, disturbances, diagnostics period). The others are read-only."""
        wam = shared_model(p["payload"])
        q0 = p["initial_positions"]
        if len(q0) != wam.nq or not wam.within_limits(q0):
            raise InputError(
                f"parameter initial_positions: {q0} is not {wam.nq} joint angles within the "
                "joint limits"
            )
        if self.sim is None:
            self.sim = Simulator(config_from_parameters(p))
            self.sim.set_disturbances(disturbances_from(p))
            self.sim.reset(q0)
        elif disturbances_from(p) != self.sim.disturbances:
            self.sim.set_disturbances(disturbances_from(p))
        self.command_timeout, self.resend_period = p["command_timeout"], p["resend_period"]
        if self.watchdog_timer is not None:
            self.watchdog_timer.timer_period_ns = round(
                min(self.resend_period, self.command_timeout) * 1e9
            )
        if self.diagnostics_timer is not None:
            self.diagnostics_timer.timer_period_ns = round(p["diagnostics_period"] * 1e9)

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
        self.diagnostics_timer = publish_rejections_periodically(
            self, self.rejections, diagnostics_period, {"timing": self.timing}
        )
        if self.lockstep:
            self.watchdog_timer = self.create_timer(
                min(self.resend_period, self.command_timeout), self.on_watchdog
            )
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
            self.sim.reset(self.params["initial_positions"])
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
