"""``stg_driver_node``: the ServoToGo card as the WAM's motion I/O on the ROS graph.

The node translates messages, parameters, services and timing; the work is
:class:`wam_drivers.stg_driver.StgDriver` on a :class:`wam_drivers.servotogo.ServoToGoCard`.
Two backends run the same card code:

* ``simulated`` (default): an emulated card (:mod:`wam_drivers.emulated_card`) whose
  counters follow ``wam/motors/encoder_counts`` of ``sim_node``, and whose DAC outputs,
  through the amplifier gain, are sent as ``wam/motors/current_command``. Lockstep: each
  EncoderCounts of cycle k is one cycle; it is answered by exactly one MotorCurrentCommand of
  cycle k (repeated verbatim only when sim_node resends the cycle's sample, in case it was
  lost), as soon as the torque command for k arrives (event-driven), or at once with zero
  currents while the outputs are off, or, when no valid command has come ``command_timeout``
  s after the sample (a low-rate check timer, not on the hot path), without it (a missed
  cycle: the codes are held, and the watchdog counts it).
* ``hardware``: the real card through /dev/port, cycles ``k`` on a ``control_period`` timer
  (the DACs keep their output between cycles). Untested on a real card.

Per cycle the node publishes ``wam/joint_states`` (``sensor_msgs/JointState``, stamped
t_k = k T of the counts: positions from the homed counters; effort = the joint torques
applied over the cycle that ended at t_k, after clamping and DAC quantization; no velocity:
``velocity_estimator_node`` estimates it). It takes ``wam/joint_torque_command``
(``JointTorqueCommand``, ``cycle`` = k of the joint state it answers, i.e. stamp / T).

Ripple compensation (thesis §C.1): ``ripple_table_file`` names a table of
:mod:`wam_drivers.ripple` (written by ``identify_ripple``); the predicted ripple is subtracted
from every command before the current clamp. Empty (default): off. A file that cannot be used
(missing, another motor count or counts per revolution, non-finite values) is logged as an
error and counted (``ripple_table_file``), and the driver runs uncompensated; /diagnostics
shows ``ripple_compensation``.

Safety: the outputs start disabled unless ``enable_outputs_on_start``; services
``wam/driver/enable`` (``std_srvs/SetBool``) and ``wam/driver/emergency_stop``
(``std_srvs/Trigger``, latched until re-enabled); the output state is published on
``wam/driver/outputs_enabled`` (``std_msgs/Bool``, latched: transient local) at each change
and with the diagnostics, so a controller can stop driving an unpowered arm. Watchdog:
``watchdog_cycles`` consecutive missed cycles zero the currents. A missed cycle is logged
(a warning, at most one a second) and counted, with why the last one was missed
(``last_missed_cycle`` on /diagnostics); the watchdog fault is logged and
reported on /diagnostics (level ERROR, published at once and then periodically) and the
outputs stay off until re-enabled.
Rejected input (counted on /diagnostics, never applied): torque commands of the wrong
length, non-finite, beyond the motors' peak torque, of a stale or future cycle; encoder
counts of the wrong size or width, or of an old cycle; bad parameters.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from wam_description import diagnostics, intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.model import shared_model
from wam_description.node_support import (
    LATCHED,
    LOOP_PUBLISHED,
    LogThrottle,
    LoopLogger,
    log_interfaces,
    loop_received,
    publish_diagnostics,
    publish_rejections_periodically,
    run_node,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.rejections import InputError, RejectionCounter
from wam_description.transmission import wam_transmission
from wam_description.validation import finite_vector
from wam_drivers import ripple
from wam_drivers.emulated_card import EmulatedServoToGo, SimulatedAmplifiers
from wam_drivers.homing import Homing
from wam_drivers.motor_output import MotorOutput
from wam_drivers.port_io import DevPort, PortAccessError
from wam_drivers.safety import OutputSafety, OutputState
from wam_drivers.servotogo import CardError, ServoToGoCard
from wam_drivers.stg_driver import StaleCommandError, StgDriver
from wam_interfaces.msg import MotorCurrentCommand

NODE_NAME = "stg_driver_node"
BACKENDS = ("simulated", "hardware")
TIMEOUT_CHECK_PERIOD = 0.005  # s: resolution of the lockstep command timeout

PARAMETERS: dict[str, Spec] = {
    "backend": Spec(
        "simulated: the emulated card fed by sim_node, in lockstep; hardware: the real card "
        "through port_device (untested on a real card).",
        choices=BACKENDS,
        read_only=True,
    ),
    "card_base_address": Spec(
        "Card base address set by its jumpers, 0x200 + 0x20 i (decimal: 512 = 0x200).",
        low=0x200,
        high=0x3E0,
        read_only=True,
    ),
    "emulated_card_model": Spec("Model (1 or 2) of the emulated card.", 1, 2, read_only=True),
    "port_device": Spec("Port I/O device of the hardware backend.", read_only=True),
    "control_period": Spec(
        "Hardware backend: cycle period T (s); joint states are stamped t_k = k T.",
        1e-4,
        0.1,
        read_only=True,
    ),
    "home_positions": Spec(
        "Joint angles (rad) of the arm when the driver starts: the first sample is homed "
        "there (the counters are incremental).",
        read_only=True,
    ),
    "amplifier_gain": Spec(
        "Amplifier gain (A/V) from DAC volts to motor current.", 0.01, 10.0, read_only=True
    ),
    "current_limit_fraction": Spec(
        "Motor currents are clamped to this fraction of the cable-limit currents.", 0.01, 1.0
    ),
    "enable_outputs_on_start": Spec(
        "Outputs enabled at start-up (else: wam/driver/enable).", read_only=True
    ),
    "watchdog_cycles": Spec(
        "Consecutive cycles without a fresh, valid torque command that trip the watchdog.",
        1,
        100000,
    ),
    "command_timeout": Spec(
        "Lockstep: time (s) a cycle waits for its command before it is answered without one; "
        "keep it below sim_node's command_timeout.",
        0.001,
        10.0,
    ),
    "diagnostics_period": Spec(
        "Period (s) of the output state and counts on /diagnostics.", 0.01, 60.0, read_only=True
    ),
    "ripple_table_file": Spec(
        "Motor torque ripple table (identify_ripple) fed forward, thesis §C.1; empty: off. A "
        "bad file is logged, counted and ignored (uncompensated).",
        read_only=True,
    ),
}

PUBLISHED = LOOP_PUBLISHED
RECEIVED = loop_received()
LEVELS = {
    OutputState.ENABLED: diagnostics.OK,
    OutputState.DISABLED: diagnostics.OK,
    OutputState.EMERGENCY_STOP: diagnostics.ERROR,
    OutputState.WATCHDOG_FAULT: diagnostics.ERROR,
}


class StgDriverNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.log = LoopLogger(self)  # the 1 kHz processes: no rclpy caller lookup
        self.rejections = RejectionCounter()
        self.missed_log = LogThrottle()  # 1 kHz path: at most one warning a second
        self.late_log = LogThrottle()  # 1 kHz path: at most one warning a second
        self.transmission = wam_transmission()
        self.wam = shared_model("pawn")
        self.driver: StgDriver | None = None
        self.params = LiveParameters(
            self, "wam_drivers", NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        p = self.params
        self.simulated = p["backend"] == "simulated"
        self.period = float(p["control_period"])
        self.driver = self._make_driver(p.values)
        self.status: dict[str, str] = {}  # the driver's counters, for /diagnostics
        self._load_ripple_table(str(p["ripple_table_file"]))
        self._make_messages()
        self._make_interfaces(float(p["diagnostics_period"]))
        self._sampled_at = time.monotonic()
        self._reported_misses = 0
        self.publish_output_state()
        log_interfaces(self)
        self.log.info(
            f"{p['backend']} ServoToGo Model {self.driver.card.model} at "
            f"{p['card_base_address']:#x}; the first sample is taken as the home pose "
            f"{list(p['home_positions'])} rad; outputs {self.driver.safety.state.value}, "
            f"watchdog {p['watchdog_cycles']} cycles"
        )

    # --- parameters ----------------------------------------------------------------------
    def _apply_parameters(self, values: dict[str, Any]) -> None:
        home = finite_vector("parameter home_positions", values["home_positions"], 4)
        if not self.wam.within_limits(home):
            raise InputError(f"parameter home_positions: {home.tolist()} outside the joint limits")
        if values["card_base_address"] % 0x20:
            raise InputError("parameter card_base_address: must be 0x200 + 0x20 i")
        if self.driver is None:
            return  # start-up: the driver is built from these values
        output = MotorOutput(
            self.transmission, values["amplifier_gain"], values["current_limit_fraction"]
        )
        output.clamps = self.driver.output.clamps
        self.driver.output = output
        self.driver.safety.watchdog_cycles = int(values["watchdog_cycles"])

    def _load_ripple_table(self, path: str) -> None:
        """Switch the ripple compensation on from ``path``; a bad file leaves it off."""
        self.status["ripple_compensation"] = "off"
        if not path:
            return
        t = self.transmission
        try:
            table = ripple.load(Path(path), len(t.current_limit), t.counts_per_revolution)
        except InputError as err:
            total = self.rejections.count("ripple_table_file")
            self.log.error(
                f"ripple compensation off: {err} (rejected ripple_table_file, {total} so far)"
            )
            self.status["ripple_compensation"] = f"off (rejected {path})"
            return
        self.driver.ripple = table
        self.status["ripple_compensation"] = path
        self.log.info(
            f"ripple compensation on: {path} ({table.metadata.get('method')} method, "
            f"{table.metadata.get('date')})"
        )

    def _make_driver(self, p: dict[str, Any]) -> StgDriver:
        base = int(p["card_base_address"])
        if self.simulated:
            self.emulator = EmulatedServoToGo(base, int(p["emulated_card_model"]))
            self.amplifiers = SimulatedAmplifiers(float(p["amplifier_gain"]), 4)
            io = self.emulator
        else:
            try:
                io = DevPort(str(p["port_device"]))
            except PortAccessError as err:
                raise InputError(str(err)) from None
        try:
            return StgDriver(
                ServoToGoCard(io, base, 4),
                Homing(self.transmission, np.asarray(p["home_positions"], dtype=float)),
                MotorOutput(self.transmission, p["amplifier_gain"], p["current_limit_fraction"]),
                OutputSafety(int(p["watchdog_cycles"]), bool(p["enable_outputs_on_start"])),
            )
        except CardError as err:
            if not self.simulated:
                io.close()
            raise InputError(str(err)) from None

    # --- set-up --------------------------------------------------------------------------
    def _make_messages(self) -> None:
        self.state_out = loop_messages.joint_states().writer()
        self.current_out = loop_messages.motor_current_command().writer()
        self.current_sent = self.current_out.serialized()  # the last currents sent

    def _make_interfaces(self, diagnostics_period: float) -> None:
        pub = self.create_publisher
        self.state_pub = intra_process.publisher(
            self, JointState, names.JOINT_STATES_TOPIC, PUBLISHED
        )
        self.diagnostics_pub = pub(DiagnosticArray, names.DIAGNOSTICS_TOPIC, 10)
        self.outputs_pub = pub(Bool, names.DRIVER_OUTPUTS_ENABLED_TOPIC, LATCHED)
        subscribe(
            self, loop_messages.joint_torque_command(), names.JOINT_TORQUE_COMMAND_TOPIC,
            self.on_command, RECEIVED,
        )  # fmt: skip
        self.create_service(SetBool, names.DRIVER_ENABLE_SERVICE, self.on_enable)
        self.create_service(Trigger, names.DRIVER_EMERGENCY_STOP_SERVICE, self.on_emergency_stop)
        publish_rejections_periodically(
            self, self.rejections, diagnostics_period, {"driver": self.status}
        )
        self.create_timer(diagnostics_period, self.publish_output_state)
        if self.simulated:
            self.current_pub = intra_process.publisher(
                self, MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, PUBLISHED
            )
            subscribe(
                self, loop_messages.encoder_counts(), names.ENCODER_COUNTS_TOPIC,
                self.on_counts, RECEIVED,
            )  # fmt: skip
            self.create_timer(TIMEOUT_CHECK_PERIOD, self.on_timeout_check)
        else:
            self._hardware_cycle = 0
            self.create_timer(self.period, self.on_tick)

    # --- diagnostics ---------------------------------------------------------------------
    def publish_output_state(self) -> None:
        """The output state (ERROR on a watchdog fault or emergency stop) and the counters on
        /diagnostics, and whether the outputs are enabled."""
        self.status.update(self.driver.status())
        safety = self.driver.safety
        status = diagnostics.Status(
            LEVELS[safety.state],
            f"{self.get_fully_qualified_name()}: outputs",
            safety.state.value + (f": {safety.fault}" if safety.fault else ""),
            names.HARDWARE_ID,
            self.status.items(),
        )
        publish_diagnostics(self.diagnostics_pub, self, [status])
        self.outputs_pub.publish(Bool(data=safety.state is OutputState.ENABLED))
        self._reported_state = safety.state

    def _report_state_change(self) -> None:
        safety = self.driver.safety
        misses = safety.counts["missed_cycles"]
        if misses != self._reported_misses:
            self._reported_misses = misses
            if self.missed_log():
                self.log.warning(f"missed cycle ({misses} so far): {safety.last_miss}")
        if safety.state is self._reported_state:
            return
        if safety.state is OutputState.WATCHDOG_FAULT:
            self.log.error(f"watchdog tripped: {safety.fault}; currents zeroed")
        self.publish_output_state()

    def reject(self, kind: str, message: str, throttle: LogThrottle | None = None) -> None:
        """Count and log a rejection; with ``throttle``, log only when it lets one through."""
        total = self.rejections.count(kind)
        if throttle is None or throttle():
            self.log.warning(f"rejected {kind} ({total} so far): {message}")

    # --- cycles --------------------------------------------------------------------------
    def stamp(self, cycle: int) -> Time:
        ns = round(cycle * self.period * 1e9)
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def on_counts(self, msg: Any) -> None:
        driver = self.driver
        if msg.cycle == driver.cycle:
            if driver.answered:
                self.current_pub.publish(self.current_sent)  # a resend: ours may be lost
            return
        try:
            self._check_counts(msg)
            self.emulator.feed_encoder_counts(msg.counts, msg.counter_bits)
            positions = driver.sample(msg.cycle)
        except InputError as err:
            self.reject("encoder_counts", str(err))
            return
        self._sampled_at = time.monotonic()
        self.publish_state(msg.header.stamp, positions)
        self.answer()

    def _check_counts(self, msg: Any) -> None:
        """Refuse a sample before it reaches the emulated card's inputs."""
        t, last = self.transmission, self.driver.cycle
        if last is not None and msg.cycle < last:
            raise InputError(f"encoder counts of cycle {msg.cycle} are older than cycle {last}")
        if len(msg.counts) != 4:
            raise InputError(f"encoder counts: {len(msg.counts)} values, expected 4")
        if msg.counter_bits != t.counter_bits or msg.counts_per_revolution != (
            t.counts_per_revolution
        ):
            raise InputError(
                f"encoder counts: {msg.counter_bits}-bit counters of "
                f"{msg.counts_per_revolution} counts/rev, expected {t.counter_bits} and "
                f"{t.counts_per_revolution}"
            )
        counts = np.asarray(msg.counts).tolist()  # Python ints: min/max on numpy cost µs
        if min(counts) < 0 or max(counts) >= 1 << t.counter_bits:
            raise InputError(f"encoder counts {counts} outside the counter range")

    def on_tick(self) -> None:
        """Hardware backend: one cycle per control period."""
        cycle, self._hardware_cycle = self._hardware_cycle, self._hardware_cycle + 1
        positions = self.driver.sample(cycle)
        self._report_state_change()
        self.publish_state(self.stamp(cycle), positions)

    def publish_state(self, stamp: Any, positions: np.ndarray) -> None:
        out = self.state_out
        out.stamp(stamp.sec, stamp.nanosec)
        out["position"][:], out["effort"][:] = positions, self.driver.effort
        self.state_pub.publish(out.serialized())

    def answer(self) -> None:
        """Simulated backend: send the answered cycle's currents (the emulated amplifiers)."""
        driver = self.driver
        self._report_state_change()
        if not self.simulated or not driver.answered:
            return
        out, state = self.current_out, self.state_out
        out.stamp(state["header.stamp.sec"], state["header.stamp.nanosec"])
        out["cycle"][()] = driver.cycle
        out["currents"][:] = self.amplifiers.currents(self.emulator)
        self.current_sent = out.serialized()
        self.current_pub.publish(self.current_sent)

    def on_command(self, msg: Any) -> None:
        driver = self.driver
        was_answered = driver.answered
        try:
            applied = driver.command(msg.cycle, msg.effort)
        except StaleCommandError as err:  # a late answer: under load one every cycle
            self.reject("joint_torque_command", str(err), self.late_log)
            applied = False
        except InputError as err:
            self.reject("joint_torque_command", str(err))
            applied = False
        if applied or (driver.answered and not was_answered):
            self.answer()

    def on_timeout_check(self) -> None:
        driver = self.driver
        waited = time.monotonic() - self._sampled_at
        if driver.answered or waited < self.params["command_timeout"]:
            return
        driver.miss(f"no command for cycle {driver.cycle} within {waited:.3f} s")
        self.answer()

    # --- services ------------------------------------------------------------------------
    def on_enable(self, request: SetBool.Request, response: SetBool.Response):
        message = self.driver.safety.enable(bool(request.data))
        if not request.data and self.driver.outputs_off():
            self.answer()
        self.log.info(message)
        self.publish_output_state()
        response.success, response.message = True, message
        return response

    def on_emergency_stop(self, request: Trigger.Request, response: Trigger.Response):
        message = self.driver.safety.emergency_stop("service wam/driver/emergency_stop")
        if self.driver.outputs_off():
            self.answer()
        self.log.error(message)
        response.success, response.message = True, message
        return response


def main() -> None:
    run_node(StgDriverNode, executor_factory=EventsExecutor)
