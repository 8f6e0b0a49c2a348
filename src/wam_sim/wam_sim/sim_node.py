"""``sim_node``: the simulated WAM on the ROS graph, at motor level (the ServoToGo card's view).

The node only translates parameters, messages and timing; the physics is
:class:`wam_sim.simulator.Simulator`. Per cycle ``k`` (sim time ``t_k = k T``, carried in
every header; ``/clock`` is published too, but nodes need not use sim time):

* before the command: ``/clock`` = t_k, encoder counts (``EncoderCounts``, ``cycle = k``,
  ``frame_id`` = ``wam_base``: the arm whose motors are counted; the counts are joint-space
  data) and the raw JR3 wrench (``…/ft/raw``, frame ``jr3_sensor``) of the state at t_k;
* after the command for cycle k was integrated, the ground truth of cycle k at t_k:
  ``…/joint_states`` (position, velocity, effort = the joint torque the motors applied, plus
  the torque-noise disturbance), ``…/joint_accelerations`` (``wam_interfaces/JointAccelerations``:
  q̈ per joint name) and, every cycle for every contact of the environment,
  ``…/contact_wrench/contact_<i>`` (``WrenchStamped`` in ``wam_base``: the force the surface
  exerts on the probe at contact i, torque about the base origin; zero when not in contact);
  at each impact within cycle k, ``…/contact_impulse/contact_<i>`` (``WrenchStamped`` in
  ``wam_base``, stamped at the impact instant: the impulse Λ n (N·s) and its moment about the
  base origin (N·m·s));
* ``/tf`` (the joints' link transforms, as robot_state_publisher computes them) every
  ``1 / tf_publish_rate`` of sim time; ``/tf_static`` and ``/robot_description`` (the URDF,
  ``std_msgs/String``) once, transient local (latched).

The ground truth, ``/tf`` and ``/clock`` are built and published only while something
subscribes (the matched subscriptions are counted each cycle, 1 µs): each publication costs
the 1 kHz loop tens of µs of CPU, for a topic that only a recorder, a test or a node with
``use_sim_time`` reads.

Timing: ``lockstep`` integrates cycle k when a valid ``MotorCurrentCommand`` with ``cycle = k``
arrives; while waiting, the sensors of cycle k are republished every ``resend_period``
(counted as waits). With ``command_timeout`` = 0 (default) it waits indefinitely, so a run
depends on nothing but the commands; with ``command_timeout`` > 0 a cycle is integrated after
that time with the last accepted command held (counted as a stale-command step). Commands for
an already integrated cycle are counted as late and dropped. ``real_time`` releases cycles
on absolute deadlines ``t₀ + k T``: cycle k is integrated with the newest command held at
its deadline and the sensors of k + 1 go out then. The first ``warmup_cycles`` (default 100)
run in lockstep, each waiting for its command, and the schedule starts after them: the
loop's start-up (discovery, first calls) is no missed cycle and the arm does not fall
meanwhile. Started at once (``warmup_cycles`` 0) or at the first command, the clock ran
ahead of a loop whose first ~20 cycles took 3 ms each, and the driver's watchdog tripped
within 40 ms in every run. A reset restarts the schedule at its cycle 0. An answer
to cycle k that arrives before the deadline is that newest command, so cycle k is integrated
on its arrival and only released (published) at the deadline, by a sleep to it in the same
callback: the integration is off the loop's critical path, which keeps nearly the whole
period for the answer. A late answer (to a cycle already integrated with the held command)
makes the current cycle integrate at once with it held, a speculation (counted as
``speculations``) that the cycle's own answer replaces if it comes before the deadline
(``Simulator.snapshot``/``restore``). Without it a late answer made the next deadline
integrate before sending the sensors, 0.2–0.5 ms late, which left the next answer too
little time: misses came in runs of up to 18 cycles. Missed periods are caught up (at most
``MAX_CATCH_UP`` per tick; of cycles caught up back to back only the last publishes its
sensors, all publish their ground truth); ``lost_periods`` = elapsed periods − released
cycles, and the cycles integrated with a command that does not answer them count as
stale-command steps (a missed cycle of the loop: ``MotorCurrentCommand.cycle`` older than
the cycle). In both modes /diagnostics reports the latency from sending a cycle's sensors to
receiving the command that answers it (p50/p99/max over the last 1000 answers,
``loop_timing``) and, since start, how many cycles drove the arm with a torque of each age
(``command_age_1``: computed from the cycle's own sensors; ``command_age_2``: from the
previous cycle's, …).

QoS: the loop's (``node_support.LOOP_PUBLISHED``): publishers RELIABLE, KEEP_LAST 1000 (any
subscriber kind can match; a recorder lagging up to a second loses nothing), the command
subscription BEST_EFFORT, KEEP_LAST 1 (any publisher kind can match); a lost command is
covered by the resend path. Invalid commands (wrong size, non-finite, beyond
``command_limit``) and invalid service requests are answered/logged, counted on /diagnostics
and never reach the integrator. A diverging integration resets the arm to
``initial_positions`` (counted as ``divergence_resets``).
"""

from __future__ import annotations

import time
from functools import partial
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped, WrenchStamped
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from wam_description import intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.geometry import cross
from wam_description.node_support import (
    LATCHED,
    LOOP_PUBLISHED,
    LoopLogger,
    log_interfaces,
    loop_received,
    publish_rejections_periodically,
    run_node,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.rejections import InputError, RejectionCounter
from wam_description.urdf import build_urdf
from wam_description.validation import finite_vector, positive
from wam_interfaces.msg import EncoderCounts, JointAccelerations
from wam_interfaces.srv import ResetSimulation, SetDisturbances, SetEnvironment
from wam_sim.actuators import TorqueRipple
from wam_sim.contact import make_environment
from wam_sim.dynamics import Impact
from wam_sim.loop_timing import LATENCY_REPORT, TIMING_REPORT, CommandAge, CommandLatency
from wam_sim.plant import ModelMismatch
from wam_sim.simulator import CycleTruth, Disturbances, Simulator, SimulatorConfig, Snapshot
from wam_sim.transforms import LinkTransform, LinkTransforms

NODE_NAME = "sim_node"
TIMING_MODES = ("lockstep", "real_time")
MAX_CONTACTS = 2
MAX_CATCH_UP = 20  # real time: cycles integrated back-to-back in one tick at most
DEADLINE_MARGIN = 2e-6  # s past a deadline: the cycle count of the wall clock has moved on
SENT_KEPT = 16  # cycles whose sensor send times are kept (latency of late answers too)


PUBLISHED = LOOP_PUBLISHED
RECEIVED = loop_received()
IMPULSES = QoSProfile(
    depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
TF = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)

FIXED = " Read-only: fixed at start-up."
PARAMETERS: dict[str, Spec] = {
    "payload": Spec(
        "Probe on the JR3: pawn (plane, §4.4) or dumbbell (dual walls, §4.5)." + FIXED,
        choices=("pawn", "dumbbell"),
        read_only=True,
    ),
    "timing_mode": Spec(
        "lockstep (cycle k integrated when its command arrives) or real_time (absolute "
        "wall-clock deadlines, after warmup_cycles in lockstep)." + FIXED,
        choices=TIMING_MODES,
        read_only=True,
    ),
    "control_period": Spec("Control period T (s)." + FIXED, low=1e-5, high=1.0, read_only=True),
    "substeps": Spec(
        "RK4 sub-steps per period, at least (a compliant contact raises it).", low=1, high=100
    ),
    "gravity": Spec("Gravity on." + FIXED, read_only=True),
    "baumgarte_frequency": Spec(
        "Natural frequency (rad/s) of the critically damped drift stabilisation.",
        low=1e-3,
        high=1e4,
    ),
    "restitution": Spec("Newton's coefficient of restitution of rigid impacts.", 0.0, 1.0),
    "command_timeout": Spec(
        "Lockstep: 0 waits indefinitely for each command; > 0 integrates with the held command "
        "after this time (s), counted as a stale-command step.",
        low=0.0,
        high=3600.0,
    ),
    "resend_period": Spec(
        "Period (s) of the sensor resends while a cycle waits for its command (lockstep; real "
        "time: the warm-up).",
        low=1e-3,
        high=60.0,
    ),
    "warmup_cycles": Spec(
        "Real time: cycles run in lockstep (each waits for its command) before the wall-clock "
        "schedule starts, the loop's start-up; 0: the schedule starts at start-up." + FIXED,
        low=0,
        high=1_000_000,
        read_only=True,
    ),
    "initial_positions": Spec(
        "Joint configuration (rad) at start-up and after a divergence reset.", -3.2, 3.2
    ),
    "seed": Spec(
        "Seed of the noise streams (from the next reset) and, at start-up, of the random "
        "encoder offsets.",
        low=0,
        high=2**62,
    ),
    "encoder_offsets": Spec(
        "Encoder counts at the zero motor angle per motor, -1 random (power-up)." + FIXED,
        low=-1,
        high=2**24 - 1,
        read_only=True,
    ),
    "command_limit": Spec("Commands with |I| above this (A) are rejected.", 1e-3, 1e3),
    "viscous_friction_scale": Spec("Scale of wam4.yaml's joint viscous friction.", 0.0, 100.0),
    "coulomb_friction": Spec("Joint Coulomb friction (N·m).", low=0.0, high=100.0),
    "coulomb_smoothing_speed": Spec("Speed (rad/s) of the tanh smoothing.", 1e-6, 10.0),
    "joint_stop_stiffness": Spec("Joint-stop spring (N·m/rad).", low=1e-3, high=1e6),
    "joint_stop_damping": Spec("Joint-stop damper (N·m·s/rad).", low=0.0, high=1e4),
    "ripple.fluctuation_fraction": Spec("Eq. C.1.1: a₁, ripple relative to K_t I.", 0.0, 1.0),
    "ripple.fluctuation_periods": Spec("Eq. C.1.1: N₁ per motor revolution.", 0, 1000),
    "ripple.cogging_torque": Spec("Eq. C.1.1: a₂ (N·m at the motor).", low=0.0, high=10.0),
    "ripple.cogging_periods": Spec("Eq. C.1.1: N₂ per motor revolution.", 0, 1000),
    "torque_noise_std": Spec("White joint torque noise (N·m per cycle).", low=0.0, high=100.0),
    "sensor_bias": Spec("JR3 raw bias [fx fy fz tx ty tz] (N, N·m).", low=-1e3, high=1e3),
    "sensor_noise_std": Spec("JR3 white noise std (N, N·m).", low=0.0, high=100.0),
    "disturbances.torque_ripple": Spec("Motor torque ripple on (also SetDisturbances)."),
    "disturbances.joint_friction": Spec("Joint friction on (also SetDisturbances)."),
    "disturbances.torque_noise": Spec("Joint torque noise on (also SetDisturbances)."),
    "disturbances.sensor_noise": Spec("JR3 noise on (also SetDisturbances)."),
    "model_mismatch.link_mass_scale": Spec(
        "Plant link masses / model's (CoM kept), per link." + FIXED, 0.01, 100.0, read_only=True
    ),
    "model_mismatch.link_inertia_scale": Spec(
        "Plant link inertias about the CoM / model's, per link." + FIXED,
        0.01,
        100.0,
        read_only=True,
    ),
    "model_mismatch.armature_scale": Spec(
        "Plant armature / model's, per joint." + FIXED, 0.01, 100.0, read_only=True
    ),
    "model_mismatch.payload_mass_error": Spec(
        "Plant probe mass − model's (kg)." + FIXED, -10.0, 10.0, read_only=True
    ),
    "model_mismatch.payload_com_error": Spec(
        "Plant probe CoM − model's (m, jr3_sensor frame)." + FIXED, -1.0, 1.0, read_only=True
    ),
    "tf_publish_rate": Spec("Rate (Hz of sim time) of /tf; 0 off.", low=0.0, high=1e4),
    "diagnostics_period": Spec("Period (s) of the counts on /diagnostics.", 0.01, 3600.0),
}


def _positive(p: dict[str, Any], name: str) -> float:
    return positive(f"parameter {name}", float(p[name]))


def _non_negative(p: dict[str, Any], name: str) -> float:
    value = float(p[name])
    if not value >= 0.0:
        raise InputError(f"parameter {name} must be >= 0, got {p[name]}")
    return value


def mismatch_from(p: dict[str, Any]) -> ModelMismatch:
    prefix = "model_mismatch."
    return ModelMismatch(
        link_mass_scale=tuple(p[prefix + "link_mass_scale"]),
        link_inertia_scale=tuple(p[prefix + "link_inertia_scale"]),
        armature_scale=tuple(p[prefix + "armature_scale"]),
        payload_mass_error=float(p[prefix + "payload_mass_error"]),
        payload_com_error=tuple(p[prefix + "payload_com_error"]),
    ).validated()


def config_from_parameters(p: dict[str, Any]) -> SimulatorConfig:
    """The simulator configuration of the node's parameters (validated)."""
    if int(p["substeps"]) < 1:
        raise InputError(f"parameter substeps must be >= 1, got {p['substeps']}")
    if int(p["seed"]) < 0:
        raise InputError(f"parameter seed must be >= 0, got {p['seed']}")
    if not 0.0 <= float(p["restitution"]) <= 1.0:
        raise InputError(f"parameter restitution must be in [0, 1], got {p['restitution']}")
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
        restitution=float(p["restitution"]),
        encoder_offsets=tuple(int(c) for c in p["encoder_offsets"]),
        mismatch=mismatch_from(p),
    )


def disturbances_from(p: dict[str, Any]) -> Disturbances:
    return Disturbances(
        bool(p["disturbances.torque_ripple"]),
        bool(p["disturbances.joint_friction"]),
        bool(p["disturbances.torque_noise"]),
        bool(p["disturbances.sensor_noise"]),
    )


def transform_message(transform: LinkTransform, stamp: Time) -> TransformStamped:
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id = stamp, transform.parent
    msg.child_frame_id = transform.child
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = transform.translation.tolist()
    r.x, r.y, r.z, r.w = transform.rotation.tolist()
    return msg


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.log = LoopLogger(self)  # the 1 kHz processes: no rclpy caller lookup
        self.sim: Simulator | None = None
        self._speculation: Snapshot | None = None  # real time: the state before a speculation
        self.watchdog_timer = self.diagnostics_timer = None
        self.rejections = RejectionCounter()
        self.params = LiveParameters(
            self, "wam_sim", NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        p = self.params.values
        self.lockstep = p["timing_mode"] == "lockstep"
        # real time: cycles in lockstep first, then whether the schedule runs
        self.warmup_cycles = 0 if self.lockstep else int(p["warmup_cycles"])
        self._started = False
        period = self.sim.config.period
        self.period_ns = round(period * 1e9)
        self.timing = {
            "steps": 0,
            "waits": 0,
            "stale_command_steps": 0,
            "late_commands": 0,
            "divergence_resets": 0,
            "elapsed_periods": 0,
            "lost_periods": 0,
            "late_periods": 0,
            "speculations": 0,
        }
        self.command = np.zeros(self.sim.wam.nq)  # last accepted command, held
        self._command_cycle = -1  # the cycle it answers
        self._integrated_age = 1  # the age of the command the cycle integrated last used
        self.latency = CommandLatency()
        self.age = CommandAge()
        self._sent = [0.0] * SENT_KEPT  # when the sensors of the last cycles went out
        self._ahead = False  # real time: the current cycle integrated before its deadline
        self._ahead_truth: CycleTruth | None = None
        urdf = build_urdf(self.sim.config.payload)
        self.transforms = LinkTransforms(self.sim.wam, urdf)
        self._make_messages()
        self._make_interfaces(float(p["diagnostics_period"]))
        self._publish_latched(urdf)
        self._fresh = True  # sensors of a new cycle sent since the last watchdog tick
        self._waiting_since = time.monotonic()
        if not (self.lockstep or self.warmup_cycles):
            self._start_schedule()
        self.publish_sensors()
        self.log.info(
            f"{p['timing_mode']} simulation of the WAM with the {self.sim.config.payload}, "
            f"T = {period * 1e3:g} ms, {self._timing_note()}"
        )
        log_interfaces(self)

    def _timing_note(self) -> str:
        if not self.lockstep:
            if self._started:
                return "schedule running"
            return f"schedule starts after {self.warmup_cycles} lockstep warm-up cycles"
        if self.command_timeout > 0.0:
            return f"command timeout {self.command_timeout:g} s"
        return "waiting indefinitely for each command"

    # --- parameters ----------------------------------------------------------------------
    def _apply_parameters(self, values: dict[str, Any]) -> None:
        """Start-up and every live change: validate everything first, then apply."""
        config = config_from_parameters(values)
        initial = finite_vector("parameter initial_positions", values["initial_positions"], 4)
        tf_rate = _non_negative(values, "tf_publish_rate")
        command_timeout = _non_negative(values, "command_timeout")
        resend_period = _positive(values, "resend_period")
        diagnostics_period = _positive(values, "diagnostics_period")
        if self.sim is None:
            sim = Simulator(config)
            sim.reset(initial)  # InputError if outside the limits
            self.sim = sim
        else:
            if not self.sim.wam.within_limits(initial):
                raise InputError(f"parameter initial_positions {initial.tolist()} outside limits")
            self._settle()
            self.sim.configure(config)
            if self.watchdog_timer is not None:
                self.watchdog_timer.timer_period_ns = round(resend_period * 1e9)
            if self.diagnostics_timer is not None:
                self.diagnostics_timer.timer_period_ns = round(diagnostics_period * 1e9)
        self.sim.set_disturbances(disturbances_from(values))
        self.initial_positions = initial.tolist()
        self.command_timeout, self.resend_period = command_timeout, resend_period
        period = self.sim.config.period
        self.tf_every = max(1, round(1.0 / (tf_rate * period))) if tf_rate > 0.0 else 0

    # --- set-up --------------------------------------------------------------------------
    def _make_messages(self) -> None:
        joints = list(names.JOINT_NAMES)
        self.clock_out = loop_messages.clock().writer()
        self.counts_out = loop_messages.encoder_counts().writer()
        self.counts_out["counter_bits"][()] = self.sim.transmission.counter_bits
        self.counts_out["counts_per_revolution"][()] = self.sim.transmission.counts_per_revolution
        self.ft_out = loop_messages.wrench(names.SENSOR_FRAME).writer()
        self.ft_wrench = self.ft_out.block("wrench.force.x", 6)
        self.state_out = loop_messages.joint_states_full().writer()
        self.acceleration_msg = JointAccelerations(name=joints)
        self.contact_msgs = [WrenchStamped() for _ in range(MAX_CONTACTS)]
        for msg in self.contact_msgs:
            msg.header.frame_id = names.BASE_FRAME

    def _make_interfaces(self, diagnostics_period: float) -> None:
        pub = self.create_publisher
        # the topics published only while read (their matched readers counted by events)
        read = partial(intra_process.publisher, self)
        self.clock_pub = read(Clock, names.CLOCK_TOPIC, PUBLISHED)
        # The sensors go over DDS even to the loop's nodes in this process (layout single):
        # taking them from DDS is what hands the executor the thread once per cycle (timers,
        # services, actions); an executor task in its place (create_task) stalled the loop
        # for up to ~30 ms a cycle on a loaded machine (2026-12-21).
        self.counts_pub = pub(EncoderCounts, names.ENCODER_COUNTS_TOPIC, PUBLISHED)
        self.ft_pub = pub(WrenchStamped, names.FT_RAW_TOPIC, PUBLISHED)
        self.state_pub = read(JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, PUBLISHED)
        self.acceleration_pub = read(
            JointAccelerations, names.SIM_GROUND_TRUTH_JOINT_ACCELERATIONS_TOPIC, PUBLISHED
        )
        self.contact_pubs = [
            read(WrenchStamped, names.sim_contact_wrench_topic(i), PUBLISHED)
            for i in range(MAX_CONTACTS)
        ]
        self.impulse_pubs = [
            pub(WrenchStamped, names.sim_contact_impulse_topic(i), IMPULSES)
            for i in range(MAX_CONTACTS)
        ]
        self.tf_pub = read(TFMessage, names.TF_TOPIC, TF)
        self.tf_static_pub = pub(TFMessage, names.TF_STATIC_TOPIC, LATCHED)
        self.description_pub = pub(String, names.ROBOT_DESCRIPTION_TOPIC, LATCHED)
        subscribe(
            self, loop_messages.motor_current_command(), names.MOTOR_CURRENT_COMMAND_TOPIC,
            self.on_command, RECEIVED,
        )  # fmt: skip
        self.create_service(ResetSimulation, names.SIM_RESET_SERVICE, self.on_reset)
        self.create_service(
            SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, self.on_set_environment
        )
        self.create_service(
            SetDisturbances, names.SIM_SET_DISTURBANCES_SERVICE, self.on_set_disturbances
        )
        self.diagnostics_timer = publish_rejections_periodically(
            self,
            self.rejections,
            diagnostics_period,
            {TIMING_REPORT: self.timing, LATENCY_REPORT: self._freshness},
        )
        if self.lockstep or self.warmup_cycles:  # cycles that wait for their commands
            self.watchdog_timer = self.create_timer(self.resend_period, self.on_watchdog)
        if not self.lockstep:
            self.create_timer(self.sim.config.period, self.on_tick)

    def _publish_latched(self, urdf: str) -> None:
        self.description_pub.publish(String(data=urdf))
        stamp = self.stamp(0)
        fixed = [transform_message(t, stamp) for t in self.transforms.fixed_transforms()]
        self.tf_static_pub.publish(TFMessage(transforms=fixed))

    # --- time and messages --------------------------------------------------------------
    def stamp_parts(self, cycle: int, offset_ns: int = 0) -> tuple[int, int]:
        """``(sec, nanosec)`` of t_k = k T (plus ``offset_ns``)."""
        return divmod(cycle * self.period_ns + offset_ns, 1_000_000_000)

    def stamp(self, cycle: int, offset_ns: int = 0) -> Time:
        sec, nanosec = self.stamp_parts(cycle, offset_ns)
        return Time(sec=sec, nanosec=nanosec)

    def publish_sensors(self) -> None:
        """/clock, encoder counts and the raw JR3 wrench of the current cycle."""
        sim = self.sim
        sec, nanosec = self.stamp_parts(sim.cycle)
        if self.clock_pub.readers:  # nodes with use_sim_time
            clock = self.clock_out
            clock["clock.sec"][()], clock["clock.nanosec"][()] = sec, nanosec
            self.clock_pub.publish(clock.serialized())
        counts = self.counts_out
        counts.stamp(sec, nanosec)
        counts["cycle"][()], counts["counts"][:] = sim.cycle, sim.counts
        self.counts_pub.publish(counts.serialized())
        self.ft_out.stamp(sec, nanosec)
        self.ft_wrench[:] = sim.wrench
        self.ft_pub.publish(self.ft_out.serialized())
        self._sent[sim.cycle % SENT_KEPT] = time.monotonic()

    def publish_truth(self, truth: CycleTruth) -> None:
        """The integrated cycle's ground truth, on the topics someone subscribes to (no
        message is built for a topic nobody reads: the loop's CPU goes to the loop)."""
        sec, nanosec = self.stamp_parts(truth.cycle)
        if self.state_pub.readers:
            state = self.state_out
            state.stamp(sec, nanosec)
            state["position"][:], state["velocity"][:] = truth.positions, truth.velocities
            state["effort"][:] = truth.torques
            self.state_pub.publish(state.serialized())
        for impact in truth.impacts:
            self.publish_impulses(truth, impact)
        accelerations = self.acceleration_pub.readers
        contacts = any(p.readers for p in self.contact_pubs)
        tf = self.tf_every and truth.cycle % self.tf_every == 0 and self.tf_pub.readers
        if not (accelerations or contacts or tf):
            return
        stamp = Time(sec=sec, nanosec=nanosec)
        if accelerations:
            acceleration = self.acceleration_msg
            acceleration.header.stamp = stamp
            acceleration.acceleration = truth.accelerations.tolist()
            self.acceleration_pub.publish(acceleration)
        if contacts:
            self.publish_contact_wrenches(truth, stamp)
        if tf:
            moving = self.transforms.moving_transforms(truth.positions)
            self.tf_pub.publish(TFMessage(transforms=[transform_message(t, stamp) for t in moving]))

    def publish_contact_wrenches(self, truth: CycleTruth, stamp: Time) -> None:
        forces = (truth.contact_forces[:, None] * truth.contact_normals).tolist()
        points = truth.contact_points.tolist()
        for i, force in enumerate(forces):
            msg = self.contact_msgs[i]
            msg.header.stamp = stamp
            w = msg.wrench
            w.force.x, w.force.y, w.force.z = force
            w.torque.x, w.torque.y, w.torque.z = cross(points[i], force)
            self.contact_pubs[i].publish(msg)

    def publish_impulses(self, truth: CycleTruth, impact: Impact) -> None:
        """The impulses of one impact, per contact that took one, stamped at its instant."""
        stamp = self.stamp(truth.cycle, round(impact.time * 1e9))
        centres = np.array(
            [self.sim.wam.frame_position(impact.positions, f) for f in self.sim.environment.frames]
        )
        for i in np.flatnonzero(impact.impulses > 0.0):
            impulse = impact.impulses[i] * truth.contact_normals[i]
            msg = WrenchStamped()
            msg.header.stamp, msg.header.frame_id = stamp, names.BASE_FRAME
            w = msg.wrench
            w.force.x, w.force.y, w.force.z = impulse.tolist()
            w.torque.x, w.torque.y, w.torque.z = np.cross(centres[i], impulse).tolist()
            self.impulse_pubs[i].publish(msg)

    # --- stepping -----------------------------------------------------------------------
    def advance(self, currents: np.ndarray, sensors: bool = True) -> None:
        """Integrate the current cycle with ``currents`` and release it at once."""
        self.release(self.integrate(currents), sensors)

    def integrate(self, currents: np.ndarray) -> CycleTruth | None:
        """Integrate the current cycle with ``currents``; None if the integration diverged
        (the arm is reset to ``initial_positions``)."""
        self._integrated_age = self.sim.cycle + 1 - self._command_cycle
        try:
            return self.sim.step(currents)
        except FloatingPointError as err:
            self.timing["divergence_resets"] += 1
            self.log.error(
                f"{err}; resetting to initial_positions "
                f"({self.timing['divergence_resets']} divergence resets so far)"
            )
            self.sim.reset(self.initial_positions, restart=False)
            return None

    def release(self, truth: CycleTruth | None, sensors: bool = True) -> None:
        """Publish the next cycle's sensors (unless ``sensors`` is False: a cycle caught up
        and passed at once), then the integrated cycle's truth (the sensors first: they start
        the loop's next cycle)."""
        self.timing["steps"] += 1
        self.age.add(self._integrated_age)
        if sensors:
            self.publish_sensors()
        self._fresh = True
        self._waiting_since = time.monotonic()
        if truth is not None:
            self.publish_truth(truth)

    def _freshness(self) -> dict[str, float]:
        """The "command latency" report: sensors-to-answer latency and the torques' ages."""
        return {**self.latency.summary(), **self.age.summary()}

    def reject(self, kind: str, message: str) -> None:
        total = self.rejections.count(kind)
        self.log.warning(f"rejected {kind} ({total} so far): {message}")

    def on_command(self, msg: Any) -> None:
        try:
            currents = self.sim.actuators.validate(msg.currents)
        except InputError as err:
            self.reject("current_command", str(err))
            return
        waits = self.lockstep or not self._started  # for each cycle's command
        if waits and msg.cycle != self.sim.cycle:
            if msg.cycle > self.sim.cycle:
                self.reject("current_command", f"cycle {msg.cycle} is ahead of {self.sim.cycle}")
            else:
                self.timing["late_commands"] += 1  # an answer to a cycle already integrated
            return
        self.command, self._command_cycle = currents, msg.cycle
        if 0 <= self.released - msg.cycle < SENT_KEPT:
            self.latency.add(time.monotonic() - self._sent[msg.cycle % SENT_KEPT])
        if waits:
            starts = not self.lockstep and self.sim.cycle + 1 >= self.warmup_cycles
            if starts:  # logged first: a first log call reads source files for milliseconds
                self.log.info(
                    f"real-time schedule starts after {self.warmup_cycles} lockstep warm-up cycles"
                )
            self.advance(currents)
            if starts:
                self._start_schedule()
        elif msg.cycle == self.released and (self._speculation is not None or not self._ahead):
            # the answer came before the deadline: integrate now (instead of a speculation),
            # release at the deadline
            self._settle()
            if self._integrate_ahead(currents):
                self._release_at_deadline()
        elif msg.cycle < self.released and not self._ahead:
            # a late answer (its cycle went out with the held command): the next answer will
            # likely be late too, so integrate the current cycle now with this command held;
            # its deadline then releases it at once instead of integrating first and sending
            # the next sensors late, which would make the following answer late as well
            snapshot = self.sim.snapshot()
            if self._integrate_ahead(currents):
                self._speculation = snapshot
                self.timing["speculations"] += 1

    def _integrate_ahead(self, currents: np.ndarray) -> bool:
        """Real time: integrate the current cycle before its deadline; False if that
        diverged (the arm was reset: nothing is ahead)."""
        truth = self.integrate(currents)
        if truth is not None:
            self._ahead, self._ahead_truth = True, truth
        return truth is not None

    def _release_at_deadline(self) -> None:
        """Real time: wait here for the deadline of the cycle integrated ahead and release
        it. A sleep wakes this thread on time; the executor's timer, which releases
        the cycles whose answers did not come, reaches the callback through the
        executor's timer thread, up to 0.4 ms late at p99 here."""
        period = self.sim.config.period
        wait = self._t0 + (self.released + 1) * period - time.monotonic()
        if wait < period:
            time.sleep(max(wait, 0.0) + DEADLINE_MARGIN)
            self.on_tick()

    def _settle(self) -> None:
        """Undo a speculative integration (before a service or a parameter changes the
        simulation, and when the answer it stood in for arrives)."""
        if self._speculation is not None:
            self.sim.restore(self._speculation)
            self._speculation, self._ahead = None, False

    @property
    def released(self) -> int:
        """The cycle whose sensors went out last (one behind an integration ahead)."""
        return self.sim.cycle - self._ahead

    def on_watchdog(self) -> None:
        """Lockstep (and the real-time warm-up), every resend_period: resend the sensors if
        no new cycle went out since the last tick (so an idle wait resends at exactly
        resend_period); with a command timeout, integrate with the held command once it
        passed."""
        if not self.context.ok() or self._started:
            return
        if self._fresh:
            self._fresh = False
            return
        waited = time.monotonic() - self._waiting_since
        if self.command_timeout > 0.0 and waited >= self.command_timeout:
            self.timing["stale_command_steps"] += 1
            self.advance(self.command)
            return
        self.timing["waits"] += 1
        self.publish_sensors()

    def _start_schedule(self) -> None:
        """Real time: from now on cycle k is due at ``t₀ + (k + 1) T``, the current cycle one
        period from now."""
        self._t0 = time.monotonic() - self.sim.cycle * self.sim.config.period
        self._started = True

    def on_tick(self) -> None:
        """Real time: integrate every cycle whose deadline passed (at most MAX_CATCH_UP).

        Cycles caught up back to back publish their ground truth, but only the last one its
        sensors: the others' would be superseded at once (the loop's subscriptions keep the
        newest sample), as a late control computer reads only the newest encoder counts;
        publishing them cost a behind loop the CPU it needed to catch up (2026-12-21).
        """
        if not (self._started and self.context.ok()):  # (warming up: on_watchdog resends)
            return
        due = int((time.monotonic() - self._t0) / self.sim.config.period)
        first = self.released
        steps = min(due - first, MAX_CATCH_UP)
        for k in range(steps):
            newest = k == steps - 1
            if self._ahead:
                if self._speculation is not None:  # integrated with the held command
                    self._speculation = None
                    self.timing["stale_command_steps"] += 1
                self._ahead = False
                self.release(self._ahead_truth, newest)
                continue
            self.timing["stale_command_steps"] += 1  # a missed cycle of the loop
            self.advance(self.command, newest)
        # cycle c is late if integrated more than one period after its deadline (c + 1) T
        self.timing["late_periods"] += max(0, min(first + steps, due - 1) - first)
        self.timing["elapsed_periods"] = due
        self.timing["lost_periods"] = max(0, due - self.released)

    # --- services -----------------------------------------------------------------------
    def on_reset(self, request, response):
        seed = None if request.seed == -1 else int(request.seed)
        try:
            used = self.sim.reset(
                request.joint_positions,
                request.joint_velocities,
                request.project_onto_surface,
                seed=seed,
            )
        except InputError as err:
            self.reject("reset_request", str(err))
            response.success, response.message = False, str(err)
            return response
        response.success, response.joint_positions_used = True, used.tolist()
        response.message = f"reset: cycle 0, seed {self.sim.seed}"
        self._command_cycle = -1  # the held command answers no cycle of the new run
        self._ahead, self._speculation = False, None
        if self._started:
            self._start_schedule()
        self.publish_sensors()
        self._fresh = True
        self._waiting_since = time.monotonic()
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
            self._settle()
            response.message = self.sim.set_environment(environment)
        except InputError as err:
            self.reject("environment_request", str(err))
            response.success, response.message = False, str(err)
            return response
        response.success = True
        self.publish_sensors()
        self._fresh = True
        return response

    def on_set_disturbances(self, request, response):
        self._settle()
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
