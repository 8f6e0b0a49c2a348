"""``interp_node``: serves A3.1 as ``wam_interfaces/srv/InterpolateOrientation``.

The node only translates messages and validates requests; the mathematics is in
:mod:`wam_interp.interpolation`. A malformed request is answered with ``success=false`` and
a message naming the offending field; it is logged as a warning, counted, and the counts are
published on /diagnostics. Angular velocities are world-frame (ξ = hat(ω) R, Eq. 3.4.1).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import Quaternion, Vector3
from numpy.typing import NDArray
from rclpy.node import Node
from scipy.spatial.transform import Rotation

from wam_description.names import INTERPOLATE_ORIENTATION_SERVICE
from wam_description.node_support import (
    log_interfaces,
    publish_rejections_periodically,
    run_node,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.rejections import InputError, RejectionCounter
from wam_description.validation import finite_vector
from wam_interfaces.srv import InterpolateOrientation
from wam_interp.charts import CHARTS
from wam_interp.interpolation import RollingInterpolator
from wam_interp.so3 import OutsideDomainError

NODE_NAME = "interp_node"
PARAMETERS = {
    "quaternion_norm_tolerance": Spec(
        "Quaternions whose norm differs from 1 by more than this are rejected; closer ones "
        "are normalised.",
        low=0.0,
        high=0.5,
    ),
    "max_sample_times": Spec("Upper bound on sample_times per request.", low=1, high=10_000_000),
    "diagnostics_period": Spec(
        "Period (s) of the rejection counts on /diagnostics.", low=0.01, high=3600.0
    ),
}


def _vector(name: str, v: Vector3) -> NDArray:
    return finite_vector(name, [v.x, v.y, v.z])


def keyframe_rotations(quaternions: Sequence[Quaternion], tolerance: float) -> Rotation:
    """Keyframes from quaternions within ``tolerance`` of unit norm (normalised)."""
    if len(quaternions) < 2:
        raise InputError(f"orientations: at least 2 keyframes are needed, got {len(quaternions)}")
    q = np.array([[m.x, m.y, m.z, m.w] for m in quaternions])
    for k, row in enumerate(q):
        if not np.all(np.isfinite(row)):
            raise InputError(f"orientations[{k}]: not finite")
        norm = float(np.linalg.norm(row))
        if abs(norm - 1.0) > tolerance:
            raise InputError(f"orientations[{k}]: quaternion norm {norm:.6g} is not 1")
    return Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True))


def knot_times(times: Sequence[float], count: int) -> NDArray:
    if len(times) != count:
        raise InputError(f"times: {len(times)} times for {count} orientations")
    t = finite_vector("times", times)
    if np.any(np.diff(t) <= 0.0):
        raise InputError("times: not strictly increasing")
    return t


def sample_times(samples: Sequence[float], knots: NDArray, limit: int) -> NDArray:
    if len(samples) > limit:
        raise InputError(f"sample_times: {len(samples)} samples exceed max_sample_times={limit}")
    t = finite_vector("sample_times", samples)
    outside = np.flatnonzero((t < knots[0]) | (t > knots[-1]))
    if outside.size:
        k = outside[0]
        raise InputError(f"sample_times[{k}]: {t[k]} outside [{knots[0]}, {knots[-1]}]")
    return t


def chart_name(chart: str) -> str:
    name = chart or "exp"
    if name not in CHARTS:
        raise InputError(f"chart: unknown {chart!r}, expected one of {sorted(CHARTS)}")
    return name


def _vectors(array: NDArray) -> list[Vector3]:
    return [Vector3(x=float(x), y=float(y), z=float(z)) for x, y, z in array]


class InterpNode(Node):
    """Service wam/interpolate_orientation: orientations, ω and ω̇ at sample times."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.rejections = RejectionCounter()
        self.diagnostics_timer = None
        self.params = LiveParameters(
            self, "wam_interp", NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        self.diagnostics_timer = publish_rejections_periodically(
            self, self.rejections, self.params["diagnostics_period"]
        )
        self.create_service(
            InterpolateOrientation, INTERPOLATE_ORIENTATION_SERVICE, self.on_request
        )
        log_interfaces(self)

    def _apply_parameters(self, values: dict[str, Any]) -> None:
        """Every parameter is live: the request checks read ``self.params`` per request."""
        if self.diagnostics_timer is not None:
            self.diagnostics_timer.timer_period_ns = round(values["diagnostics_period"] * 1e9)

    def on_request(
        self, request: InterpolateOrientation.Request, response: InterpolateOrientation.Response
    ) -> InterpolateOrientation.Response:
        try:
            self.fill(request, response)
        except (InputError, OutsideDomainError) as err:
            return self.reject(response, err)
        except Exception as err:  # a bug must not take the service down: report it
            self.get_logger().error(f"interpolation failed: {err!r}")
            response.success, response.message = False, f"internal error: {err}"
            return response
        response.success, response.message = True, "ok"
        return response

    def fill(
        self, request: InterpolateOrientation.Request, response: InterpolateOrientation.Response
    ) -> None:
        rotations = keyframe_rotations(
            request.orientations, self.params["quaternion_norm_tolerance"]
        )
        times = knot_times(request.times, len(rotations))
        w0 = _vector("initial_angular_velocity", request.initial_angular_velocity)
        wn = _vector("final_angular_velocity", request.final_angular_velocity)
        chart = chart_name(request.chart)
        t = sample_times(request.sample_times, times, self.params["max_sample_times"])
        try:
            curve = RollingInterpolator(rotations, times, w0, wn, chart=chart)
        except OutsideDomainError as err:
            raise InputError(f"orientations: {err} (chart {chart})") from None
        R, w, w_dot = curve.evaluate(t)
        response.orientations = [
            Quaternion(x=float(x), y=float(y), z=float(z), w=float(s))
            for x, y, z, s in Rotation.from_matrix(R).as_quat().reshape(-1, 4)
        ]
        response.angular_velocities = _vectors(w.reshape(-1, 3))
        response.angular_accelerations = _vectors(w_dot.reshape(-1, 3))
        response.angular_acceleration_cost = curve.acceleration_cost()

    def reject(
        self, response: InterpolateOrientation.Response, err: Exception
    ) -> InterpolateOrientation.Response:
        reason = str(err)
        self.rejections.count(reason.split(":", 1)[0].split("[", 1)[0])
        self.get_logger().warning(f"rejected request: {reason}")
        response.success, response.message = False, reason
        return response


def main() -> None:
    run_node(InterpNode)
