"""The suite's main job on the simulator, end to end (``scripts/demo``).

Default: the compliant-motion task (``ros2 run wam_bringup run_task``): the whole node set,
JR3 calibration, a plan on the surface, hybrid execution, a rosbag2 bag, figures and
``summary.json`` in ``runs/task-<scenario>-<time>/``. Its options pass through, e.g.
``scripts/demo --scenario walls --law fisher --disturbances all``.

``scripts/demo --examples``: the thesis' examples one by one (each node in its own process,
from its installed executable), every figure under ``runs/demo-<time>/``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from wam_description.node_process import NodeProcess, installed_executable

WORKSPACE = Path(__file__).resolve().parents[1]
INSTALL = WORKSPACE / "install"

# (package, executable) of each node the examples talk to.
NODES = [
    ("wam_interp", "interp_node"),
    ("wam_planner", "planner_node"),
    ("wam_sim", "sim_node"),
]
# (package, executable, what it shows): each takes --output-dir and saves its figures there.
EXAMPLES = [
    ("wam_interp", "galileo_example", "thesis §3.4: Galileo satellite orientation (A3.1)"),
    ("wam_planner", "example_2_1", "thesis example 2.1: cubic spline by Newton's method"),
    ("wam_planner", "example_2_2", "thesis example 2.2: minimum tangential acceleration on S²"),
    ("wam_planner", "example_2_3", "thesis example 2.3: WAM tip on a sphere, via the service"),
    ("wam_sim", "sim_figures", "simulator: gravity swing and rigid plane contact"),
    ("wam_sim", "closed_loop_example", "sim_node driven over DDS by a controller process"),
]
# Runs that bring their own simulator, each in its own namespace so that its lockstep loop
# does not meet the examples' sim_node: (namespace, nodes, examples), an example being
# (package, executable, extra arguments, what it shows).
NAMESPACED = [
    (
        "/demo_drivers",
        [("wam_sim", "sim_node"), ("wam_drivers", "stg_driver_node")],
        [
            (
                "wam_drivers",
                "pose_sequence",
                ["--move-time", "1.0", "--dwell-time", "0.5"],
                "drivers: the arm through the calibration poses via stg_driver_node",
            ),
        ],
    ),
]


def run_example(
    package: str, executable: str, output_dir: Path, log_dir: Path, extra: Sequence[str] = ()
) -> bool:
    log = log_dir / f"{package}.{executable}.log"
    command = [
        str(installed_executable(INSTALL, package, executable)),
        "--output-dir",
        str(output_dir),
        *extra,
    ]
    started = time.monotonic()
    with log.open("w") as out:
        result = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT, timeout=900)
    elapsed = time.monotonic() - started
    status = "ok" if result.returncode == 0 else f"FAILED (exit {result.returncode}, see {log})"
    print(f"  {package}/{executable}: {status} in {elapsed:.1f} s")
    return result.returncode == 0


def run_task(arguments: Sequence[str]) -> int:
    """The main job, its output folder under runs/ unless the arguments name another."""
    command = [str(installed_executable(INSTALL, "wam_bringup", "run_task"))]
    if "--output-dir" not in arguments:
        command += ["--output-dir", str(WORKSPACE / "runs")]
    try:
        return subprocess.run([*command, *arguments]).returncode
    except KeyboardInterrupt:  # run_task got the Ctrl-C too: it stops its nodes and reports
        return 130


def main() -> int:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if "--examples" not in sys.argv[1:]:
        return run_task(sys.argv[1:])
    return examples()


def examples() -> int:
    run_dir = WORKSPACE / "runs" / time.strftime("demo-%Y%m%d-%H%M%S")
    log_dir = run_dir / "logs"
    log_dir.mkdir(parents=True)
    print(f"demo: output in {run_dir}")
    nodes = [NodeProcess(INSTALL, pkg, exe, [], log_dir) for pkg, exe in NODES]
    ok = True
    try:
        for package, executable, what in EXAMPLES:
            print(f"- {what}")
            ok &= run_example(package, executable, run_dir / package, log_dir)
    finally:
        for node in nodes:
            node.stop()
    for namespace, stage_nodes, examples in NAMESPACED:
        in_namespace = ["--ros-args", "-r", f"__ns:={namespace}"]
        nodes = [NodeProcess(INSTALL, p, e, in_namespace, log_dir) for p, e in stage_nodes]
        try:
            for package, executable, extra, what in examples:
                print(f"- {what}")
                output = run_dir / package
                ok &= run_example(package, executable, output, log_dir, [*extra, *in_namespace])
        finally:
            for node in nodes:
                node.stop()
    figures = sorted(run_dir.rglob("*.png"))
    print(f"demo: {len(figures)} figures saved:")
    for figure in figures:
        print(f"  {figure.relative_to(WORKSPACE)}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
