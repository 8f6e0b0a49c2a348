"""Galileo satellite example of thesis §3.4, computed by calling the running ``interp_node``.

    ros2 run wam_interp interp_node &
    ros2 run wam_interp galileo_example [--output-dir runs/] [--timeout 10]

It requests the curve through R₀, R₁ (at T/2), Rₙ with ω₀ = 5 e_x, ωₙ = 5 e_z, T = 1
(Eqs. 3.4.1–3.4.2) for both charts and saves ``galileo_snapshots.png`` (body frames at
equally spaced times, like Figs. 3.4–3.6; exp chart left, Gram-Schmidt right) and
``galileo_rates.png`` (ω(t) and ω̇(t)). Exits with status 1 if the service does not appear.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import Quaternion, Vector3
from scipy.spatial.transform import Rotation

from wam_description.names import INTERPOLATE_ORIENTATION_SERVICE
from wam_description.node_support import ServiceCallError, call_service, run_script
from wam_interfaces.srv import InterpolateOrientation

S2 = np.sqrt(2) / 2
KEYFRAMES = np.array(
    [np.eye(3), [[S2, 0, S2], [0, 1, 0], [-S2, 0, S2]], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]]
)
TIMES = [0.0, 0.5, 1.0]
OMEGA_0, OMEGA_N = (5.0, 0.0, 0.0), (0.0, 0.0, 5.0)
CHARTS = ("exp", "gram_schmidt")
SNAPSHOTS = 15  # γ(0), γ(T/14), …, γ(T) as in Figs. 3.4–3.6


def make_request(chart: str, sample_times: np.ndarray) -> InterpolateOrientation.Request:
    request = InterpolateOrientation.Request()
    request.orientations = [
        Quaternion(x=x, y=y, z=z, w=w) for x, y, z, w in Rotation.from_matrix(KEYFRAMES).as_quat()
    ]
    request.times = TIMES
    request.initial_angular_velocity = Vector3(x=OMEGA_0[0], y=OMEGA_0[1], z=OMEGA_0[2])
    request.final_angular_velocity = Vector3(x=OMEGA_N[0], y=OMEGA_N[1], z=OMEGA_N[2])
    request.chart = chart
    request.sample_times = [float(t) for t in sample_times]
    return request


def call(node, request, timeout: float) -> InterpolateOrientation.Response:
    try:
        response = call_service(
            node,
            InterpolateOrientation,
            INTERPOLATE_ORIENTATION_SERVICE,
            request,
            timeout,
            attempts=2,  # idempotent
        )
    except ServiceCallError as err:
        sys.exit(f"galileo_example: {err} (start it with 'ros2 run wam_interp interp_node')")
    if not response.success:
        sys.exit(f"galileo_example: request rejected: {response.message}")
    return response


def as_arrays(response: InterpolateOrientation.Response) -> tuple[np.ndarray, ...]:
    quats = [[q.x, q.y, q.z, q.w] for q in response.orientations]
    vectors = [
        [[v.x, v.y, v.z] for v in vs]
        for vs in (response.angular_velocities, response.angular_accelerations)
    ]
    return Rotation.from_quat(quats).as_matrix(), np.array(vectors[0]), np.array(vectors[1])


def plot_frame(axes, R: np.ndarray, title: str) -> None:
    """Body frame of R (x red, y green, z blue) over the grey world frame."""
    for axis, colour in zip(np.eye(3), ("0.8",) * 3, strict=True):
        axes.quiver(0, 0, 0, *axis, color=colour, linewidth=0.8)
    for axis, colour in zip(R.T, "rgb", strict=True):
        axes.quiver(0, 0, 0, *axis, color=colour, linewidth=1.8)
    for limits in (axes.set_xlim, axes.set_ylim, axes.set_zlim):
        limits(-0.75, 0.75)
    axes.set_box_aspect((1, 1, 1), zoom=1.5)
    axes.set_axis_off()
    axes.set_title(title, fontsize=8)


def save_figures(results: dict, dense: np.ndarray, snapshot_times: np.ndarray, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, columns = 3, SNAPSHOTS // 3  # each chart's snapshots on a 3 x 5 grid, side by side
    fig = plt.figure(figsize=(3.2 * columns, 3.0 * rows))
    for c, chart in enumerate(CHARTS):
        for k, (t, R) in enumerate(zip(snapshot_times, results[chart]["snapshots"], strict=True)):
            index = (k // columns) * 2 * columns + c * columns + k % columns + 1
            axes = fig.add_subplot(rows, 2 * columns, index, projection="3d")
            plot_frame(axes, R, f"t = {t:.3f}")
    for c, chart in enumerate(CHARTS):
        fig.text((c + 0.5) / 2, 0.93, f"chart {chart}", ha="center", fontsize=12)
    fig.suptitle("Galileo example (§3.4): γ(kT/14); left φ (exp), right φ_GS (Gram-Schmidt)")
    fig.subplots_adjust(wspace=0.0, hspace=0.05)
    fig.savefig(out / "galileo_snapshots.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, chart in enumerate(CHARTS):
        _, w, w_dot = results[chart]["dense"]
        for k, label in enumerate("xyz"):
            axes[0, col].plot(dense, w[:, k], label=f"ω_{label}")
            axes[1, col].plot(dense, w_dot[:, k], label=f"ω̇_{label}")
        axes[0, col].set_title(f"chart {chart}: cost ∫‖ω̇‖²dt = {results[chart]['cost']:.1f}")
        axes[0, col].set_ylabel("ω (rad/s)")
        axes[1, col].set_ylabel("ω̇ (rad/s²)")
        axes[1, col].set_xlabel("t (s)")
        for ax in axes[:, col]:
            ax.grid(True)
            ax.legend(loc="upper right", fontsize=8)
            for knot in TIMES:
                ax.axvline(knot, color="0.7", linewidth=0.8)
    fig.tight_layout()
    fig.savefig(out / "galileo_rates.png", dpi=120)
    plt.close(fig)


def run(argv: list[str]) -> None:
    """The example; rclpy is initialised by :func:`main` (``run_script``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=Path("runs"))
    parser.add_argument("--timeout", type=float, default=10.0, help="service wait (s)")
    args = parser.parse_args(argv)
    args.output_dir.mkdir(parents=True, exist_ok=True)

    snapshot_times = np.linspace(TIMES[0], TIMES[-1], SNAPSHOTS)
    dense = np.linspace(TIMES[0], TIMES[-1], 401)
    node = rclpy.create_node("galileo_example")
    try:
        results = {}
        for chart in CHARTS:
            snapshots = as_arrays(call(node, make_request(chart, snapshot_times), args.timeout))
            response = call(node, make_request(chart, dense), args.timeout)
            results[chart] = {
                "snapshots": snapshots[0],
                "dense": as_arrays(response),
                "cost": response.angular_acceleration_cost,
            }
            w = results[chart]["dense"][1]
            print(
                f"{chart}: ω(0) = {np.round(w[0], 9)}, ω(T) = {np.round(w[-1], 9)}, "
                f"∫‖ω̇‖²dt = {response.angular_acceleration_cost:.4f}"
            )
    finally:
        node.destroy_node()
    save_figures(results, dense, snapshot_times, args.output_dir)
    print(f"figures saved in {args.output_dir}/: galileo_snapshots.png, galileo_rates.png")


def main() -> None:
    run_script(run)
