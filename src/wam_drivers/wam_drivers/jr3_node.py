"""``jr3_node``: the JR3 wrench with the probe's weight and the sensor bias removed (§C.3).

Subscribes ``wam/ft/raw`` (``WrenchStamped``, frame ``jr3_sensor``) and ``wam/joint_states``
(the driver's measured angles). Each raw reading is paired with the joint state of the same
stamp (within ``stamp_tolerance``; whichever arrives second triggers the output, so the node
is event-driven) and published, with the raw reading's stamp, as

* ``wam/ft/compensated`` (frame ``jr3_sensor``): ``w_raw − b − ŵ(E)``, Eq. C.3.1, the wrench
  the environment applies to the probe, at the sensor origin;
* ``wam/ft/contact_wrench`` (frame ``wam_base``): the same wrench in base axes with its
  moment about the base origin, the sign and reference of the simulator's ground truth (the
  force the surface exerts on the probe, acting at the contact point). With the dumbbell it
  is the sum of the two contacts' wrenches (the sensor cannot tell them apart;
  :func:`wam_drivers.gravity_compensation.split_two_contacts` splits it given the normals).

``wam/ft/compensated`` is published only while something subscribes (no CPU of the 1 kHz
loop for a topic nobody reads); the contact wrench, the controller's input, always.

The orientation ``E`` comes from the forward kinematics of the one WAM model. The payload
(m, m·CoM) and bias come from ``calibration_file`` when it exists, else from the
``default_*`` parameters (the thesis' values, zero bias; a warning says so).

Service ``wam/ft/calibrate`` (``CalibrateForceSensor``): collects the readings taken while
the arm is at rest (no joint faster than ``calibration.max_joint_speed`` over
``calibration.still_window`` samples) as whoever moves the arm (e.g. ``pose_sequence``)
moves it through poses, runs the RLS of :mod:`wam_drivers.calibration` until
``min_samples`` are in and the poses excite every parameter (or the timeout), checks the
conditioning and the fit, then applies the result and saves it to ``calibration_file``. A
failed calibration changes nothing and says why. A service reply in rclpy must come from its
callback, which waits for the whole collection, and the EventsExecutor runs one callback at a
time (for every node of a ``node_container``). So the service belongs to a companion node,
``jr3_node_calibration``, spun by its own thread: its callback waits while the node's normal
callbacks collect the readings, and nothing else in the process stalls (compensated output,
/diagnostics and parameters keep working, and the 1 kHz chain may share the process).

Rejected and counted on /diagnostics: non-finite readings or angles, wrong lengths or joint
names, a wrench in another frame, stamps before the newest of their stream. A repeat of the
newest stamp (sim_node's resend while it waits) is dropped and counted as a duplicate.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from wam_description import intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.model import shared_model
from wam_description.node_support import (
    LOOP_PUBLISHED,
    LogThrottle,
    LoopLogger,
    log_interfaces,
    loop_received,
    publish_rejections_periodically,
    run_node,
    seconds,
    stop_requested,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.reference import gravity, payload_names
from wam_description.rejections import InputError, RejectionCounter
from wam_description.validation import finite_vector, joint_vector
from wam_drivers import calibration_file
from wam_drivers.calibration import CalibrationError, PayloadCalibrator, Stillness
from wam_drivers.gravity_compensation import ForceCompensator, PayloadCalibration
from wam_drivers.stamps import DuplicateStampError, StampOrder
from wam_interfaces.srv import CalibrateForceSensor

NODE_NAME = "jr3_node"
CALIBRATION_NODE_NAME = f"{NODE_NAME}_calibration"  # serves wam/ft/calibrate (docstring)
COMPANION_NODES = (CALIBRATION_NODE_NAME,)  # the executable's other nodes
PACKAGE = "wam_drivers"
PUBLISHED = LOOP_PUBLISHED
RECEIVED = loop_received(10)
EXCITATION_CHECK_EVERY = 100  # samples between excitation checks once min_samples are in
# how the start-up log says which calibration is in use (the main job reports it)
CALIBRATION_LOADED = "payload calibration from"
NO_CALIBRATION = "no calibration file"
STOP_POLL = 0.1  # s: how often a waiting calibration checks for a stop request
PARAMETERS = {
    "payload": Spec(
        "Probe on the sensor (the model's FK and names).", choices=payload_names(), read_only=True
    ),
    "calibration_file": Spec(
        "YAML file of the payload/bias calibration, loaded at start and written by "
        "wam/ft/calibrate; empty: $ROS_HOME/wam_drivers/jr3_calibration_<payload>.yaml.",
        read_only=True,
    ),
    "default_mass": Spec(
        "Payload mass (kg) used at start when there is no calibration file (Eq. C.3.2).",
        low=0.0,
        high=10.0,
        read_only=True,
    ),
    "default_mass_com": Spec(
        "m·CoM (kg·m, sensor frame) used at start without a calibration file (Eqs. C.3.3-C.3.5).",
        low=-1.0,
        high=1.0,
        read_only=True,
    ),
    "default_bias": Spec(
        "Sensor bias [f; τ] (N, N·m) used at start without a calibration file.",
        low=-1000.0,
        high=1000.0,
        read_only=True,
    ),
    "stamp_tolerance": Spec(
        "A reading and a joint state pair when their stamps differ by at most this (s).",
        low=0.0,
        high=0.1,
    ),
    "noise_std": Spec(
        "Per-axis noise std of the raw reading [f; τ] (N, N·m): calibration weights and fit check.",
        low=1e-9,
        high=100.0,
    ),
    "calibration.min_samples": Spec(
        "Readings at rest needed (request 0).", low=20, high=10_000_000
    ),
    "calibration.timeout": Spec("Collection time limit (s) (request 0).", low=0.1, high=3600.0),
    "calibration.max_condition": Spec(
        "Largest accepted condition number of the scaled information matrix.", low=1.0, high=1e12
    ),
    "calibration.max_normalized_residual": Spec(
        "Largest accepted RMS fit residual, in units of noise_std.", low=0.5, high=1000.0
    ),
    "calibration.still_window": Spec(
        "Samples (at 1 kHz) over which stillness is judged.", low=1, high=10_000
    ),
    "calibration.max_joint_speed": Spec(
        "Readings count as at rest below this joint speed (rad/s).", low=0.0, high=10.0
    ),
    "diagnostics_period": Spec("Period (s) of the counts on /diagnostics.", low=0.01, high=3600.0),
}


def default_calibration_path(payload: str) -> Path:
    """``$ROS_HOME/wam_drivers/jr3_calibration_<payload>.yaml``: one file per probe, so a
    calibration with one payload never stops the node starting with the other."""
    home = os.environ.get("ROS_HOME") or os.path.join(os.path.expanduser("~"), ".ros")
    return Path(home) / "wam_drivers" / f"jr3_calibration_{payload}.yaml"


def _set_wrench(wrench: Wrench, values: np.ndarray) -> None:
    f, t = wrench.force, wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = values.tolist()


class Jr3Node(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.log = LoopLogger(self)  # the 1 kHz processes: no rclpy caller lookup
        self.rejections = RejectionCounter()
        self.reject_log = LogThrottle()  # 1 kHz path: at most one warning a second
        self.status = {
            "published": 0,
            "unpaired_readings": 0,
            "duplicates": 0,
            "calibration_samples": 0,
        }
        self.diagnostics_timer = None
        self.compensator: ForceCompensator | None = None
        self.params = LiveParameters(
            self, PACKAGE, NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        self._load_calibration()
        self.calibrator: PayloadCalibrator | None = None  # collecting while not None
        self._collection = threading.Lock()  # the calibrator between loop and service thread
        self._collected = threading.Event()  # enough readings, exciting every parameter
        self._min_samples = 0
        self._still = False
        self._make_interfaces()
        log_interfaces(self)
        self._calibration_node = CalibrationServiceNode(self)

    def destroy_node(self) -> None:
        self._calibration_node.stop()
        super().destroy_node()

    # --- set-up ------------------------------------------------------------------------
    def _apply_parameters(self, values: dict[str, Any]) -> None:
        noise = finite_vector("noise_std", values["noise_std"], 6)
        defaults = PayloadCalibration(
            values["default_mass"], values["default_mass_com"], values["default_bias"]
        )
        window = int(values["calibration.still_window"])
        self.tolerance = float(values["stamp_tolerance"])
        self.noise_std = noise
        self.defaults = defaults
        self.stillness = Stillness(window, float(values["calibration.max_joint_speed"]))
        self.calibration_settings = {
            k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("calibration.")
        }
        if self.diagnostics_timer is not None:
            self.diagnostics_timer.timer_period_ns = round(values["diagnostics_period"] * 1e9)

    def _load_calibration(self) -> None:
        payload = self.params["payload"]
        self.calibration_path = Path(
            self.params["calibration_file"] or default_calibration_path(payload)
        )
        if self.calibration_path.exists():
            calibration = calibration_file.load(self.calibration_path, payload)  # InputError
            self.log.info(
                f"{CALIBRATION_LOADED} {self.calibration_path}: m = {calibration.mass:.4f} "
                f"kg, m·CoM = {np.round(calibration.mass_com, 6).tolist()} kg·m, "
                f"bias = {np.round(calibration.bias, 4).tolist()}"
            )
        else:
            calibration = self.defaults
            self.log.warning(
                f"{NO_CALIBRATION} {self.calibration_path}: using the default payload and "
                "bias parameters (the bias is not compensated); call wam/ft/calibrate"
            )
        self.compensator = ForceCompensator(shared_model(payload), calibration, gravity())

    def _make_interfaces(self) -> None:
        self.compensated_out = loop_messages.wrench(names.SENSOR_FRAME).writer()
        self.compensated = self.compensated_out.block("wrench.force.x", 6)
        self.contact_out = loop_messages.wrench(names.BASE_FRAME).writer()
        self.contact = self.contact_out.block("wrench.force.x", 6)
        pub = intra_process.publisher
        self.compensated_pub = pub(self, WrenchStamped, names.FT_COMPENSATED_TOPIC, PUBLISHED)
        self.contact_pub = pub(self, WrenchStamped, names.FT_CONTACT_WRENCH_TOPIC, PUBLISHED)
        subscribe(
            self, loop_messages.wrench(names.SENSOR_FRAME), names.FT_RAW_TOPIC, self.on_raw,
            RECEIVED,
        )  # fmt: skip
        subscribe(
            self, loop_messages.joint_states(), names.JOINT_STATES_TOPIC, self.on_joint_states,
            RECEIVED,
        )  # fmt: skip
        self.raw_stamps, self.state_stamps = StampOrder(math.inf), StampOrder(math.inf)
        self.q: np.ndarray | None = None
        self.q_stamp = -math.inf
        self.pending: tuple[np.ndarray, float, Any] | None = None  # raw reading awaiting q
        self.diagnostics_timer = publish_rejections_periodically(
            self, self.rejections, self.params["diagnostics_period"], {"jr3": self.status}
        )

    # --- readings ----------------------------------------------------------------------
    def reject(self, kind: str, err: InputError) -> None:
        total = self.rejections.count(kind)
        if self.reject_log():
            self.log.warning(f"rejected {kind} ({total} so far): {err}")

    def on_joint_states(self, msg: Any) -> None:
        try:
            q = joint_vector("joint_states.position", msg.name, msg.position)
            stamp = seconds(msg.header.stamp)
            self.state_stamps.check("joint_states", stamp)
        except DuplicateStampError:
            self.status["duplicates"] += 1
            return
        except InputError as err:
            self.reject("joint_states", err)
            return
        self.q, self.q_stamp = q, stamp
        if self.calibrator is not None:
            self._still = self.stillness.still(q)
        if self.pending is not None and abs(self.pending[1] - stamp) <= self.tolerance:
            raw, _, header = self.pending
            self.pending = None
            self.process(raw, header)

    def on_raw(self, msg: Any) -> None:
        w = msg.wrench
        try:
            if msg.header.frame_id not in ("", names.SENSOR_FRAME):
                raise InputError(
                    f"ft/raw.header.frame_id {msg.header.frame_id!r} is not {names.SENSOR_FRAME!r}"
                )
            raw = finite_vector(
                "ft/raw.wrench",
                [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z],
            )
            stamp = seconds(msg.header.stamp)
            self.raw_stamps.check("ft/raw", stamp)
        except DuplicateStampError:
            self.status["duplicates"] += 1
            return
        except InputError as err:
            self.reject("ft_raw", err)
            return
        if self.pending is not None:
            self.status["unpaired_readings"] += 1
            self.pending = None
        if self.q is not None and abs(self.q_stamp - stamp) <= self.tolerance:
            self.process(raw, msg.header)
        else:
            self.pending = (raw, stamp, msg.header)

    def process(self, raw: np.ndarray, header) -> None:
        compensated, contact = self.compensator.compensate(self.q, raw)
        stamp = header.stamp
        if self.compensated_pub.get_subscription_count():  # no message for nobody
            self.compensated_out.stamp(stamp.sec, stamp.nanosec)
            self.compensated[:] = compensated
            self.compensated_pub.publish(self.compensated_out.serialized())
        out = self.contact_out  # the controller's input: always, and last of the two
        out.stamp(stamp.sec, stamp.nanosec)
        self.contact[:] = contact
        self.contact_pub.publish(out.serialized())
        self.status["published"] += 1
        if self.calibrator is not None and self._still:
            self._add_reading(raw)

    def _add_reading(self, raw: np.ndarray) -> None:
        """One reading at rest into the running calibration; signals the service once
        enough readings excite every parameter (checked every EXCITATION_CHECK_EVERY)."""
        with self._collection:
            calibrator = self.calibrator
            if calibrator is None:
                return
            calibrator.add(self.compensator.gravity_sensor, raw)
            n = self.status["calibration_samples"] = calibrator.samples
            if (
                n >= self._min_samples
                and (n - self._min_samples) % EXCITATION_CHECK_EVERY == 0
                and calibrator.excitation()[0] <= calibrator.max_condition
            ):
                self._collected.set()

    # --- calibration -------------------------------------------------------------------
    def on_calibrate(self, request, response):
        """``wam/ft/calibrate`` (called on the companion node's thread): collect, then fit."""
        s = self.calibration_settings
        response.success = False
        if not (math.isfinite(request.timeout) and request.timeout >= 0.0):
            self.rejections.count("calibrate_request")
            response.message = f"timeout {request.timeout} must be a finite number >= 0"
            return response
        min_samples = int(request.min_samples or s["min_samples"])
        timeout = float(request.timeout or s["timeout"])
        calibrator = PayloadCalibrator(
            self.noise_std, float(s["max_condition"]), float(s["max_normalized_residual"])
        )
        self.log.info(
            f"calibrating: collecting {min_samples} readings at rest (timeout {timeout:g} s)"
        )
        with self._collection:
            self.stillness.reset()
            self._still = False
            self._collected.clear()
            self._min_samples = min_samples
            self.calibrator = calibrator
        end = time.monotonic() + timeout
        while not stop_requested() and (left := end - time.monotonic()) > 0.0:
            if self._collected.wait(min(left, STOP_POLL)):
                break
        with self._collection:
            self.calibrator = None
        return self._finish(calibrator, min_samples, response)

    def _finish(self, calibrator: PayloadCalibrator, min_samples: int, response):
        response.samples = calibrator.samples
        try:
            result = calibrator.result(min_samples)
        except CalibrationError as err:
            response.message = f"calibration failed: {err}"
            self.log.error(response.message)
            return response
        c = result.calibration
        try:
            calibration_file.save(self.calibration_path, result, self.params["payload"])
            saved = f"saved to {self.calibration_path}"
        except OSError as err:
            saved = f"NOT saved ({err})"
        self.compensator.calibration = c
        response.success = True
        response.mass = c.mass
        response.mass_com = Vector3(x=c.mass_com[0], y=c.mass_com[1], z=c.mass_com[2])
        _set_wrench(response.bias, c.bias)
        response.residual = float(np.sqrt(np.mean(result.residual_rms**2)))
        response.residual_rms = result.residual_rms.tolist()
        response.condition_number = float(result.condition_number)
        response.message = (
            f"m = {c.mass:.5f} kg, m·CoM = {np.round(c.mass_com, 6).tolist()} kg·m from "
            f"{result.samples} readings at rest, residual {result.normalized_residual:.2f} "
            f"sigma, condition {result.condition_number:.3g}; {saved}"
        )
        self.log.info(response.message)
        return response


class CalibrationServiceNode(Node):
    """``jr3_node_calibration``: serves ``wam/ft/calibrate`` for a :class:`Jr3Node` from a
    thread of its own (the reply waits for the whole collection; see the module docstring)."""

    def __init__(self, jr3: Jr3Node) -> None:
        super().__init__(CALIBRATION_NODE_NAME, namespace=jr3.get_namespace())
        self.create_service(
            CalibrateForceSensor, names.CALIBRATE_FORCE_SENSOR_SERVICE, jr3.on_calibrate
        )
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self)
        self._thread = threading.Thread(target=self._spin, name="jr3_calibration", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        """Serve requests until :meth:`stop`, blocked in the wait set in between. (Woken every
        0.1 s to poll for a stop, this thread took the GIL ten times a second from the 1 kHz
        loop sharing its process, for ~0.3 ms of executor bookkeeping each time.)"""
        with contextlib.suppress(ExternalShutdownException):  # the context shut down first
            self._executor.spin()

    def stop(self) -> None:
        """End the thread: the executor's shutdown wakes its wait (a waiting calibration
        returns once the process stops)."""
        self._executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.destroy_node()


def main() -> None:
    run_node(Jr3Node, executor_factory=EventsExecutor)
