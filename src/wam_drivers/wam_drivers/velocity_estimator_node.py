"""``velocity_estimator_node``: joint velocities from the driver's quantized joint angles (§C.2).

Subscribes ``wam/joint_states`` (the driver's measured positions), publishes
``wam/joint_states_estimated`` (``sensor_msgs/JointState``: estimated positions and
velocities, the input's effort passed through, NaN if it has none), same header stamp as the
input, from the input callback (event-driven, no timer on the 1 kHz path; both topics in the
fixed layouts of :mod:`wam_description.loop_messages`). The mathematics is
:mod:`wam_drivers.velocity_estimation` (per-motor filters, J2/J3 differential); the filter is
discretized at the actual period between stamps.

Rejected and counted on /diagnostics, never filtered: positions of the wrong length or not
finite, joint names other than the WAM's, stamps before the newest accepted one (stale, out
of order). A repeat of the newest stamp (the driver answering sim_node's resend) is dropped
and counted as a duplicate. A gap longer than ``max_gap`` restarts the filter (counted as a
restart). All parameters are live; changing the estimator or its tuning restarts it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from wam_description import intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.node_support import (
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
from wam_description.rejections import InputError, RejectionCounter
from wam_description.transmission import wam_transmission
from wam_description.validation import joint_vector
from wam_drivers.kalman import MEASUREMENT_NOISE
from wam_drivers.stamps import DuplicateStampError, StampOrder
from wam_drivers.velocity_estimation import (
    ESTIMATORS,
    EstimatorSettings,
    JointVelocityEstimator,
)

NODE_NAME = "velocity_estimator_node"
PACKAGE = "wam_drivers"
PUBLISHED = LOOP_PUBLISHED
RECEIVED = loop_received(10)
PARAMETERS = {
    "estimator": Spec(
        "kalman_cv: Eqs. C.2.1-C.2.2 (white acceleration); kalman_ca: constant acceleration "
        "(white jerk); polynomial_fit: causal sliding least-squares fit.",
        choices=ESTIMATORS,
    ),
    "measurement_noise": Spec(
        "Kalman R per motor: quantization = q^2/12 (count centres reported); thesis = "
        "theta_m^2/3 (the thesis' 'theta_m/3').",
        choices=tuple(MEASUREMENT_NOISE),
    ),
    "kalman_cv.process_noise": Spec(
        "Per motor, intensity Q of the white acceleration (rad^2/s^3).", low=1e-6, high=1e12
    ),
    "kalman_ca.process_noise": Spec(
        "Per motor, intensity of the white jerk (rad^2/s^5).", low=1e-6, high=1e16
    ),
    "polynomial_fit.window": Spec("Samples in the fit window.", low=2, high=1000),
    "polynomial_fit.degree": Spec("Degree of the fitted polynomial.", low=1, high=3),
    "nominal_period": Spec(
        "Sample period (s) assumed before the second sample.", low=1e-5, high=1.0
    ),
    "max_gap": Spec(
        "A gap between stamps longer than this (s) restarts the filter.", low=1e-4, high=10.0
    ),
    "diagnostics_period": Spec("Period (s) of the counts on /diagnostics.", low=0.01, high=3600.0),
}


def settings_from(values: dict[str, Any]) -> EstimatorSettings:
    """The estimator settings of the parameters (cross-field checks included)."""
    estimator = values["estimator"]
    intensity = values[
        "kalman_ca.process_noise" if estimator == "kalman_ca" else "kalman_cv.process_noise"
    ]
    if len(intensity) != len(names.JOINT_NAMES):
        raise InputError(f"process_noise: {len(intensity)} values, one per motor (4) expected")
    window, degree = values["polynomial_fit.window"], values["polynomial_fit.degree"]
    if window <= degree:
        raise InputError(f"polynomial_fit.window ({window}) must exceed the degree ({degree})")
    return EstimatorSettings(
        estimator,
        tuple(float(x) for x in intensity),
        values["measurement_noise"],
        int(window),
        int(degree),
        float(values["nominal_period"]),
    )


NO_EFFORT = np.full(len(names.JOINT_NAMES), np.nan)  # the input had none: unknown


class VelocityEstimatorNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.log = LoopLogger(self)  # the 1 kHz processes: no rclpy caller lookup
        self.rejections = RejectionCounter()
        self.reject_log = LogThrottle()  # 1 kHz path: at most one warning a second
        self.status = {"estimates": 0, "restarts": 0, "duplicates": 0}
        self.transmission = wam_transmission()
        self.estimator: JointVelocityEstimator | None = None
        self.stamps = StampOrder(max_gap=1.0)
        self.diagnostics_timer = None
        self.params = LiveParameters(
            self, PACKAGE, NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        self.out = loop_messages.joint_states_full().writer()
        self.pub = intra_process.publisher(
            self, JointState, names.JOINT_STATES_ESTIMATED_TOPIC, PUBLISHED
        )
        subscribe(
            self, loop_messages.joint_states(), names.JOINT_STATES_TOPIC, self.on_joint_states,
            RECEIVED,
        )  # fmt: skip
        self.diagnostics_timer = publish_rejections_periodically(
            self,
            self.rejections,
            self.params["diagnostics_period"],
            {"velocity estimation": self.status},
        )
        log_interfaces(self)
        self.log.info(
            f"estimator {self.estimator.settings.estimator}, per motor, filters before the "
            "J2/J3 differential"
        )

    def _apply_parameters(self, values: dict[str, Any]) -> None:
        estimator = JointVelocityEstimator(self.transmission, settings_from(values))
        self.estimator = estimator  # a fresh filter: restarts at the next sample
        self.stamps.max_gap = float(values["max_gap"])
        self.nominal_period = float(values["nominal_period"])
        if self.diagnostics_timer is not None:
            self.diagnostics_timer.timer_period_ns = round(values["diagnostics_period"] * 1e9)

    def reject(self, err: InputError) -> None:
        total = self.rejections.count("joint_states")
        if self.reject_log():
            self.log.warning(f"rejected joint_states ({total} so far): {err}")

    def on_joint_states(self, msg: JointState) -> None:
        try:
            q = joint_vector("joint_states.position", msg.name, msg.position)
            effort = (
                joint_vector("joint_states.effort", msg.name, msg.effort)
                if len(msg.effort)
                else NO_EFFORT
            )
            elapsed = self.stamps.check("joint_states", seconds(msg.header.stamp))
        except DuplicateStampError:
            self.status["duplicates"] += 1
            return
        except InputError as err:
            self.reject(err)
            return
        if elapsed == float("inf"):
            if self.status["estimates"]:
                self.status["restarts"] += 1
            self.estimator.reset()
            elapsed = self.nominal_period
        q_hat, v_hat = self.estimator.step(q, elapsed)
        out, stamp = self.out, msg.header.stamp
        out.stamp(stamp.sec, stamp.nanosec)
        out["position"][:], out["velocity"][:], out["effort"][:] = q_hat, v_hat, effort
        self.pub.publish(out.serialized())
        self.status["estimates"] += 1


def main() -> None:
    run_node(VelocityEstimatorNode, executor_factory=EventsExecutor)
