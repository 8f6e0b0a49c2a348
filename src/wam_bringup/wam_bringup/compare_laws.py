"""``compare_laws``: the three hybrid laws on the same task under joint-level disturbances.

The thesis claims (§4.1, Fig. 4.2) that the joint-space law resists joint-level disturbances —
motor torque ripple (Eq. C.1.1), joint friction — and model errors better than the
operational-space law, "especially when the robot's inertia matrix is ill-conditioned" (the
arm stretched out). This script measures that claim: for each pose (``plane``: the §4.4 task
at ``Q_PLANE``, cond(H) ≈ 11; ``plane_stretched``: the same task stretched out, cond(H) ≈ 19)
and each law (``joint_space`` Eq. 4.3.6, ``fisher`` Eq. 4.3.17, ``operational_space`` §4.1)
it runs the main job (``run_task``, one process per run: the one pipeline of the suite) with
``--disturbances all`` (torque ripple, Coulomb and viscous friction, torque noise, JR3 noise)
and the simulator's model mismatch (``--sim-param model_mismatch.*``: the plant's link masses,
inertias and armatures differ from the model the controllers use), then tabulates, from the
runs' ``summary.json`` (simulator ground truth), RMS joint error (all goals, free motion
included), RMS joint error of the contact goal alone (the action's result), RMS and max
normal-force error per law, and writes ``comparison.json`` and ``comparison.md`` in the
output folder.

Usage: ``compare_laws [--poses plane plane_stretched] [--laws ...] [--duration S]
[--output-dir DIR] [--mismatch none|thesis]``; a run that fails (e.g. a law whose loop
diverges and trips a safety abort) is reported as not completed, with what it recorded.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from wam_bringup import scenarios
from wam_bringup.launcher import workspace_install
from wam_description.model import shared_model
from wam_description.node_process import NodeProcess
from wam_description.node_support import run_script

RUN_TASK_STOP_TIMEOUT = 60.0  # s for an interrupted run_task to stop its nodes
LAWS = ("joint_space", "fisher", "operational_space")
POSES = ("plane", "plane_stretched")
# The plant differs from the controllers' model: heavier links (+10 … +20 %), larger rotational
# inertias (+20 %), lighter drive-train armature (−20 %); the probe is exact (the JR3 node
# gets the simulator's own probe and bias, --calibration exact).
MISMATCH = {
    "none": {},
    "thesis": {
        "model_mismatch.link_mass_scale": "[1.1, 1.1, 1.15, 1.2]",
        "model_mismatch.link_inertia_scale": "[1.2, 1.2, 1.2, 1.2]",
        "model_mismatch.armature_scale": "[0.8, 0.8, 0.8, 0.8]",
    },
}
COLUMNS = (
    ("pose", "pose"),
    ("cond_H", "cond(H)"),
    ("law", "law"),
    ("completed", "completed"),
    ("rms_joint_error_mrad", "RMS joint error (mrad)"),
    ("max_joint_error_mrad", "max joint error (mrad)"),
    ("contact_rms_joint_error_mrad", "in contact: RMS joint error (mrad)"),
    ("rms_force_error", "RMS force error (N)"),
    ("max_force_error", "max force error (N)"),
    ("min_true_normal_force", "min normal force (N)"),
)


def run_once(pose: str, law: str, args: argparse.Namespace, ros_args: list[str]) -> dict:
    """One ``run_task`` run; its summary (``completed`` False and the log tail if none)."""
    out = args.output_dir / "runs" / f"{pose}-{law}"
    command = [
        "--scenario", pose, "--law", law, "--disturbances", args.disturbances,
        "--calibration", "exact", "--duration", str(args.duration), "--output-dir", str(out),
        *(f"--sim-param={name}:={value}" for name, value in MISMATCH[args.mismatch].items()),
        *ros_args,
    ]  # fmt: skip
    print(f"== {pose} / {law}: run_task {' '.join(command)}", flush=True)
    return run_task_summary(command, out)


def run_task_summary(command: list[str], out: Path) -> dict:
    """Run ``run_task`` with ``command`` (its output under ``out``) in a process of its own;
    its summary (``completed`` False and the log tail if none), wall time and status."""
    started = time.monotonic()
    task = NodeProcess(workspace_install(), "wam_bringup", "run_task", command, out)
    try:
        returncode = task.process.wait()
    finally:  # also on Ctrl-C: run_task is interrupted in turn and stops the nodes it started
        task.stop(timeout=RUN_TASK_STOP_TIMEOUT)
    summaries = sorted(out.glob("task-*/summary.json"))
    summary = json.loads(summaries[-1].read_text()) if summaries else {"completed": False}
    summary["wall_time_total"] = time.monotonic() - started
    summary["returncode"] = returncode
    if returncode != 0:
        summary["log_tail"] = task.output()[-2000:]
    print(f"   done in {summary['wall_time_total']:.0f} s, status {returncode}", flush=True)
    return summary


def row(pose: str, law: str, summary: dict) -> dict:
    """The comparison numbers of one run (NaN where the run recorded nothing)."""
    a = summary.get("analysis", {})
    nan = float("nan")
    wam = shared_model(scenarios.SCENARIOS[pose].payload)
    return {
        "pose": pose,
        "cond_H": float(np.linalg.cond(wam.mass_matrix(scenarios.SCENARIOS[pose].start))),
        "law": law,
        "completed": bool(summary.get("completed")),
        "rms_joint_error_mrad": a.get("rms_joint_error", nan) * 1e3,
        "max_joint_error_mrad": a.get("max_joint_error", nan) * 1e3,
        "contact_rms_joint_error_mrad": _contact_statistic(summary, "rms_position_error") * 1e3,
        "rms_force_error": a.get("rms_force_error", nan),
        "max_force_error": a.get("max_force_error", nan),
        "min_true_normal_force": a.get("min_true_normal_force", nan),
        "failure": "" if summary.get("completed") else _failure(summary),
    }


def _contact_statistic(summary: dict, key: str) -> float:
    """``key`` of the contact goal's result (the controller's own statistics, against its
    estimated state; the free-motion approach and leave excluded)."""
    contact = [s for name, s in summary.get("segments", {}).items()
               if name not in ("approach", "leave contact", "calibration")]  # fmt: skip
    return float(contact[0][key]) if contact else float("nan")


def _failure(summary: dict) -> str:
    failed = [f"{name}: {s['message']}" for name, s in summary.get("segments", {}).items()
              if not s.get("success")]  # fmt: skip
    return "; ".join(failed) or summary.get("log_tail", "")[-300:]


def markdown(rows: list[dict], settings: dict) -> str:
    """The comparison as a Markdown table (with the settings and any failures below it)."""

    def cell(value) -> str:
        return f"{value:.3g}" if isinstance(value, float) else str(value)

    lines = [
        "| " + " | ".join(title for _, title in COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
        *("| " + " | ".join(cell(r[key]) for key, _ in COLUMNS) + " |" for r in rows),
        "",
        f"Settings: {json.dumps(settings)}",
    ]
    lines += [f"* {r['pose']} / {r['law']} failed: {r['failure']}" for r in rows if r["failure"]]
    return "\n".join(lines) + "\n"


def run(argv: list[str], ros_args: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", nargs="+", default=list(POSES), choices=POSES)
    parser.add_argument("--laws", nargs="+", default=list(LAWS), choices=LAWS)
    parser.add_argument("--duration", type=float, default=4.0, help="task motion time (s)")
    parser.add_argument("--disturbances", default="all", choices=("none", "thesis", "all"))
    parser.add_argument("--mismatch", default="thesis", choices=sorted(MISMATCH))
    parser.add_argument("--output-dir", type=Path, default=None,
                        help="default: runs/compare-<time>")  # fmt: skip
    args = parser.parse_args(argv)
    args.output_dir = args.output_dir or Path(time.strftime("runs/compare-%Y%m%d-%H%M%S"))
    args.output_dir.mkdir(parents=True, exist_ok=True)
    settings = {"duration": args.duration, "disturbances": args.disturbances,
                "mismatch": MISMATCH[args.mismatch]}  # fmt: skip
    rows = []
    for pose in args.poses:
        for law in args.laws:
            rows.append(row(pose, law, run_once(pose, law, args, ros_args)))
            (args.output_dir / "comparison.json").write_text(
                json.dumps({"settings": settings, "rows": rows}, indent=2)
            )
    table = markdown(rows, settings)
    (args.output_dir / "comparison.md").write_text(table)
    print(table)
    print(f"written: {args.output_dir / 'comparison.json'}, {args.output_dir / 'comparison.md'}")


def main() -> None:
    ros_args = sys.argv[sys.argv.index("--ros-args") :] if "--ros-args" in sys.argv else []
    run_script(lambda argv: run(argv, ros_args))
