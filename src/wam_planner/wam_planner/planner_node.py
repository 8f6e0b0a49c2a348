"""``planner_node``: the planner of ch. 2 as ``wam_interfaces/srv/PlanConstrainedTrajectory``.

The node translates messages and parameters only: validation is in
:mod:`wam_planner.plan_request`, the mathematics in :mod:`wam_planner.planner`. A malformed
or infeasible request is answered with ``success=false``, ``failed_stage`` ("request" for a
bad field, else the planner's stage: projection, newton, interpolation, time scaling,
check), ``best_residual`` and a message naming the problem; it is logged, counted and the
counts are published on /diagnostics. ``success=true`` only for a trajectory that passed the
planner's usability checks (:mod:`wam_planner.usability`); ``duration`` and ``time_scale``
state the returned trajectory's actual length and the stretch factor. A request may carry
an initial trajectory (warm start).

Planning takes up to seconds. The service callback runs in its own mutually exclusive
callback group on a multi-threaded executor, so the node serves one plan at a time (requests
queue) while its other callbacks (diagnostics) keep running.
"""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Duration
from numpy.typing import NDArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wam_description.model import shared_model
from wam_description.names import BASE_FRAME, JOINT_NAMES, PLAN_TRAJECTORY_SERVICE
from wam_description.node_support import (
    log_interfaces,
    publish_rejections_periodically,
    run_node,
    seconds,
)
from wam_description.parameters import LiveParameters, Spec
from wam_description.reference import payload_names
from wam_description.rejections import InputError, RejectionCounter
from wam_interfaces.srv import PlanConstrainedTrajectory
from wam_planner.newton import NewtonSettings, format_log
from wam_planner.plan_request import RequestFields, RequestLimits, plan_request
from wam_planner.planner import Plan, Planner, PlannerSettings, PlanningError

NODE_NAME = "planner_node"
PARAMETERS = {
    "payload": Spec(
        "Robot model: the wam_description payload on the JR3 sensor.",
        choices=payload_names(),
        read_only=True,
    ),
    "default_time_partitions": Spec(
        "n of the final Newton round when a request leaves time_partitions at 0.",
        low=2,
        high=4096,
    ),
    "max_time_partitions": Spec(
        "Largest n a request may ask for (A2.2 doubles n up to it).", low=2, high=4096
    ),
    "default_sample_period": Spec(
        "Sample period (s) when a request leaves sample_period at 0.", low=1e-5, high=1.0
    ),
    "max_samples": Spec("Largest number of samples one reply may hold.", low=2, high=10_000_000),
    "surface_tolerance": Spec(
        "Start/goal may be this far (m) off the surface without project_endpoints.",
        low=0.0,
        high=0.1,
    ),
    "normal_tolerance": Spec(
        "A plane normal whose length differs from 1 by at most this is normalised.",
        low=0.0,
        high=0.5,
    ),
    "tangent_tolerance": Spec(
        "Largest end-effector speed (m/s) normal to the surface allowed in the boundary "
        "velocities.",
        low=0.0,
        high=1.0,
    ),
    "newton_tolerance": Spec("Newton: ‖∇J̃′‖ tolerance at the final n.", low=1e-14, high=1e-2),
    "newton_max_iterations": Spec(
        "Newton: iteration budget per solve of A2.2 (from n = 16 doubling).", low=1, high=10_000
    ),
    "newton_direct_max_iterations": Spec(
        "Newton: iteration budget of the fallback solves at the final n (other initial "
        "curves, continuation in the weights).",
        low=1,
        high=100_000,
    ),
    "interpolation_tolerance": Spec(
        "Eq. 2.4.10 correction: stop when every sample is this close (m) to the surface path.",
        low=1e-14,
        high=1e-3,
    ),
    "velocity_limit_fraction": Spec(
        "Time scaling keeps joint speeds within this fraction of the model's velocity limits.",
        low=0.01,
        high=1.0,
    ),
    "diagnostics_period": Spec(
        "Period (s) of the rejection counts on /diagnostics.", low=0.01, high=3600.0
    ),
}


def request_fields(request: PlanConstrainedTrajectory.Request) -> RequestFields:
    """The request's fields as plain values (the warm start as times and positions)."""
    plain = {
        name: getattr(request, name)
        for name in RequestFields.__dataclass_fields__
        if not name.startswith("initial_")
    }
    points = request.initial_trajectory.points
    return RequestFields(
        **plain,
        initial_times=[seconds(p.time_from_start) for p in points],
        initial_positions=[list(p.positions) for p in points],
    )


def _duration(seconds: float) -> Duration:
    nanoseconds = round(seconds * 1e9)
    return Duration(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def _points(times: NDArray, *columns: NDArray) -> list[JointTrajectoryPoint]:
    """Trajectory points with positions (and velocities, accelerations if given)."""
    fields = ("positions", "velocities", "accelerations")
    return [
        JointTrajectoryPoint(
            time_from_start=_duration(float(t)),
            **{name: column[k].tolist() for name, column in zip(fields, columns, strict=False)},
        )
        for k, t in enumerate(times)
    ]


class PlannerNode(Node):
    """Service /wam/plan_trajectory (one plan at a time, see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.rejections = RejectionCounter()
        self.diagnostics_timer = None
        self.params = LiveParameters(
            self, "wam_planner", NODE_NAME, PARAMETERS, self._apply_parameters, self.rejections
        )
        self.diagnostics_timer = publish_rejections_periodically(
            self, self.rejections, self.params["diagnostics_period"]
        )
        self.create_service(
            PlanConstrainedTrajectory,
            PLAN_TRAJECTORY_SERVICE,
            self.on_request,
            callback_group=MutuallyExclusiveCallbackGroup(),
        )
        log_interfaces(self)

    def _apply_parameters(self, p: dict[str, Any]) -> None:
        """All but the payload are live: the next request uses the new limits and settings
        (a plan in progress finishes with the old ones)."""
        if p["default_time_partitions"] > p["max_time_partitions"]:
            raise InputError("parameter default_time_partitions: above max_time_partitions")
        limits = RequestLimits(
            p["default_time_partitions"],
            p["max_time_partitions"],
            p["default_sample_period"],
            p["max_samples"],
            p["surface_tolerance"],
            p["normal_tolerance"],
            p["tangent_tolerance"],
        )
        settings = PlannerSettings(
            newton=NewtonSettings(
                tolerance=p["newton_tolerance"], max_iterations=p["newton_max_iterations"]
            ),
            interpolation_tolerance=p["interpolation_tolerance"],
            velocity_limit_fraction=p["velocity_limit_fraction"],
            direct_iterations=p["newton_direct_max_iterations"],
            max_partitions=p["max_time_partitions"],
        )
        self.limits, self.planner = limits, Planner(shared_model(p["payload"]), settings)
        if self.diagnostics_timer is not None:
            self.diagnostics_timer.timer_period_ns = round(p["diagnostics_period"] * 1e9)

    def on_request(
        self,
        request: PlanConstrainedTrajectory.Request,
        response: PlanConstrainedTrajectory.Response,
    ) -> PlanConstrainedTrajectory.Response:
        response.best_residual = float("inf")
        planner, limits = self.planner, self.limits  # a live change applies to the next one
        try:
            plan_input = plan_request(request_fields(request), planner, limits)
        except InputError as err:
            response.failed_stage = "request"
            return self.reject(response, str(err), str(err).split(":", 1)[0].split("[", 1)[0])
        try:
            plan = planner.plan(plan_input)
        except PlanningError as err:
            response.failed_stage, response.best_residual = err.stage, err.residual
            message = f"planning failed at {err}; best residual ‖∇J̃′‖ = {err.residual:.3e}"
            return self.reject(response, message, f"planning failed ({err.stage})")
        except Exception as err:  # a bug must not take the service down: report it
            self.get_logger().error(f"planning failed: {err!r}")
            response.success, response.message = False, f"internal error: {err}"
            response.failed_stage = "internal"
            return response
        log = "Newton iteration log:\n" + format_log(plan.solution.log)
        self.get_logger().info(log)
        self.fill(response, plan_input.start, plan_input.goal, plan)
        response.success = True
        response.message = (
            f"ok: n={plan.solution.partitions}, ‖∇J̃′‖={plan.solution.residual:.2e}, "
            f"duration {plan.duration:.4g} s (time scale {plan.time_scale:.4g})\n{log}"
        )
        return response

    def fill(
        self,
        response: PlanConstrainedTrajectory.Response,
        start: NDArray,
        goal: NDArray,
        plan: Plan,
    ) -> None:
        stamp = self.get_clock().now().to_msg()
        s = plan.samples
        response.trajectory = JointTrajectory(
            joint_names=list(JOINT_NAMES),
            points=_points(s.times, s.positions, s.velocities, s.accelerations),
        )
        solution = plan.solution
        response.knots = JointTrajectory(
            joint_names=list(JOINT_NAMES),
            points=_points(solution.times * plan.time_scale, solution.knots),
        )
        for trajectory in (response.trajectory, response.knots):
            trajectory.header.stamp, trajectory.header.frame_id = stamp, BASE_FRAME
        response.start_positions_used = start.tolist()
        response.goal_positions_used = goal.tolist()
        response.cost = float(solution.cost)
        response.max_constraint_violation = float(s.max_violation)
        response.iterations = int(solution.iterations)
        response.solve_time = float(plan.solve_time)
        response.duration = plan.duration
        response.time_scale = float(plan.time_scale)
        response.failed_stage = ""
        response.best_residual = float(solution.residual)

    def reject(
        self, response: PlanConstrainedTrajectory.Response, reason: str, kind: str
    ) -> PlanConstrainedTrajectory.Response:
        self.rejections.count(kind)
        self.get_logger().warning(f"rejected request: {reason}")
        response.success, response.message = False, reason
        return response


def main() -> None:
    run_node(PlannerNode, executor_factory=MultiThreadedExecutor)
