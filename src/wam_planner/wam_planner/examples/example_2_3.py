"""Example 2.3: the WAM moving its end-effector on a sphere (Pr2.6, Figs. 2.10–2.12).

Sphere ‖r + p‖ = R with R = 0.3 m, r = (−0.6, 0, 0) (centre 0.6 m in front of the base),
α = 0.5, β = 2.5e-4, γ = 5e-7, alignment weight 1, joint limits on, T = 2 s, zero boundary
velocities. The thesis' poses are "arbitrarily chosen"; here both have the tip on the near
side of the sphere with link 4 pointing into it (cos(π − θ) = −0.85 and −0.98), the upper arm
turned to the robot's left (q₁ ≈ 1.4, q₃ ≈ −1.2…−1.6) and well inside the joint limits, away
from the shoulder singularity q₂ = 0. They are given as seeds and moved onto the sphere by
the service (``project_endpoints``).

``example_2_3 --output-dir DIR`` calls the running ``planner_node`` over DDS and exits
non-zero with a message if the service is not available or the plan fails. It prints the
reply's message (a summary and Newton's iteration log, which the node also logs) and saves
the figures.
"""

from __future__ import annotations

import sys

import numpy as np
from numpy.typing import NDArray

from wam_planner.examples.common import output_directory, plt, save
from wam_planner.planner import PlanRequest, Weights
from wam_planner.surfaces import Sphere

SPHERE_CENTER, SPHERE_RADIUS = np.array([0.6, 0.0, 0.0]), 0.3
START_SEED = np.array([1.3, 0.6, -1.2, 2.3])
GOAL_SEED = np.array([1.5, 1.7, -1.6, 2.3])
DURATION = 2.0
WEIGHTS = Weights(alignment=1.0, ee_speed=0.5, joint_speed=2.5e-4, joint_acceleration=5e-7)
PARTITIONS = 64
SAMPLE_PERIOD = 1e-3
SERVICE_TIMEOUT = 10.0  # s to wait for the service to appear
PLAN_TIMEOUT = 120.0  # s to wait for the reply


def sphere() -> Sphere:
    return Sphere(SPHERE_CENTER, SPHERE_RADIUS)


def plan_request(start: NDArray, goal: NDArray, partitions: int = PARTITIONS) -> PlanRequest:
    """The Example 2.3 problem between on-sphere configurations ``start`` and ``goal``."""
    zero = np.zeros(4)
    return PlanRequest(
        start, goal, zero, zero, DURATION, sphere(), WEIGHTS, True, partitions, SAMPLE_PERIOD
    )


def service_request():
    """The same problem as a ``PlanConstrainedTrajectory`` request (seeds projected)."""
    from wam_interfaces.srv import PlanConstrainedTrajectory

    request = PlanConstrainedTrajectory.Request()
    request.start_positions = START_SEED.tolist()
    request.goal_positions = GOAL_SEED.tolist()
    request.duration = DURATION
    request.constraint = "sphere"
    request.constraint_parameters = [*SPHERE_CENTER.tolist(), SPHERE_RADIUS]
    request.normal_alignment_weight = WEIGHTS.alignment
    request.ee_speed_weight = WEIGHTS.ee_speed
    request.joint_speed_weight = WEIGHTS.joint_speed
    request.joint_acceleration_weight = WEIGHTS.joint_acceleration
    request.enforce_joint_limits = True
    request.project_endpoints = True
    request.time_partitions = PARTITIONS
    request.sample_period = SAMPLE_PERIOD
    return request


def call_planner(request, timeout: float = PLAN_TIMEOUT):
    """Call the running planner_node; raise RuntimeError if it is absent or silent."""
    import rclpy

    from wam_description.names import PLAN_TRAJECTORY_SERVICE
    from wam_description.node_support import ServiceCallError, call_service
    from wam_interfaces.srv import PlanConstrainedTrajectory

    node = rclpy.create_node("example_2_3")
    try:
        return call_service(
            node,
            PlanConstrainedTrajectory,
            PLAN_TRAJECTORY_SERVICE,
            request,
            SERVICE_TIMEOUT,
            answer_timeout=timeout,
            attempts=2,  # planning is a pure function of the request
        )
    except ServiceCallError as err:
        raise RuntimeError(f"{err} (start it with: ros2 run wam_planner planner_node)") from None
    finally:
        node.destroy_node()


def _trajectory_arrays(trajectory) -> tuple[NDArray, NDArray]:
    from wam_description.node_support import seconds

    times = np.array([seconds(p.time_from_start) for p in trajectory.points])
    return times, np.array([p.positions for p in trajectory.points])


def joint_figures(reply, out) -> None:
    """Figs. 2.10 and 2.11: knots and interpolated joint trajectories."""
    t, q = _trajectory_arrays(reply.trajectory)
    tk, qk = _trajectory_arrays(reply.knots)
    for figure_name, joints in (
        ("fig_2_10_joints_1_2.png", (0, 1)),
        ("fig_2_11_joints_3_4.png", (2, 3)),
    ):
        figure, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, j in zip(axes, joints, strict=True):
            ax.plot(t, q[:, j], "b-", label="interpolated (A2.3)")
            ax.plot(tk, qk[:, j], "r.", label="discretized points")
            ax.set(xlabel="time (s)", ylabel=f"position of joint {j + 1} (rad)")
            ax.legend()
        save(figure, out / figure_name)


def path_figure(reply, out) -> None:
    """Fig. 2.12: end-effector path on the sphere, sphere normals (black), link 4 (red)."""
    from wam_description.model import shared_model
    from wam_planner.kinematics import WamKinematics

    kinematics = WamKinematics(shared_model("pawn"))
    _, q = _trajectory_arrays(reply.trajectory)
    _, qk = _trajectory_arrays(reply.knots)
    path = kinematics.position(q)
    p, _, _, axis = kinematics.first_order(qk)
    normals = sphere().normals(p)
    figure = plt.figure(figsize=(7, 7))
    ax = figure.add_subplot(projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
    ax.plot_wireframe(
        SPHERE_CENTER[0] + SPHERE_RADIUS * np.cos(u) * np.sin(v),
        SPHERE_CENTER[1] + SPHERE_RADIUS * np.sin(u) * np.sin(v),
        SPHERE_CENTER[2] + SPHERE_RADIUS * np.cos(v),
        color="0.85",
        linewidth=0.5,
    )
    ax.plot(*path.T, "b-", label="end-effector path")
    length = 0.08
    for point, normal, direction in zip(p, normals, axis, strict=True):
        ax.plot(*np.array([point, point + length * normal]).T, "k-", linewidth=0.8)
        ax.plot(*np.array([point - length * direction, point]).T, "r-", linewidth=0.8)
    middle, half = 0.5 * (path.min(0) + path.max(0)), 0.6 * float(np.ptp(path, 0).max()) + 0.05
    ax.set(xlim=(middle[0] - half, middle[0] + half), ylim=(middle[1] - half, middle[1] + half))
    ax.set(zlim=(middle[2] - half, middle[2] + half), box_aspect=(1, 1, 1))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="Fig. 2.12")
    ax.legend()
    save(figure, out / "fig_2_12_end_effector_path.png")


def run(argv: list[str]) -> None:
    out = output_directory(__doc__.splitlines()[0], argv)
    try:
        reply = call_planner(service_request())
    except RuntimeError as err:
        sys.exit(f"example_2_3: {err}")
    if not reply.success:
        sys.exit(f"example_2_3: planning failed: {reply.message}")
    print(reply.message)
    print(f"start used {np.round(reply.start_positions_used, 4).tolist()}")
    print(f"goal used  {np.round(reply.goal_positions_used, 4).tolist()}")
    print(
        f"cost J′ = {reply.cost:.10g}, Newton iterations {reply.iterations}, "
        f"solve time {reply.solve_time:.3f} s, samples {len(reply.trajectory.points)}, "
        f"max distance from the sphere {reply.max_constraint_violation:.2e} m"
    )
    print(f"duration {reply.duration:.4g} s (time scale {reply.time_scale:.4g})")
    joint_figures(reply, out)
    path_figure(reply, out)


def main() -> None:
    from wam_description.node_support import run_script

    run_script(run)
