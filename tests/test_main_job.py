"""The main job (run_task) end to end over DDS, short: the §4.4 plane task through every node.

Lockstep, so the numbers do not depend on the machine's load. Checks the run folder (bag,
summary.json, figures), that the bag holds every per-cycle message (no gaps), that the task
kept the contact and tracked, and that analyze_run regenerates the summary from the bag.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from wam_bringup.bag import topic_counts


def test_plane_task_runs_end_to_end(run_executable, tmp_path: Path, calibrated_ros_home):
    result = run_executable(
        "wam_bringup",
        "run_task",
        "--calibration",
        "skip",
        "--disturbances",
        "none",
        "--output-dir",
        str(tmp_path),
        timeout=1200,
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    (run_dir,) = tmp_path.glob("task-plane-*")
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["completed"], summary
    for name in ("approach", "§4.4 plane task", "leave contact"):
        assert summary["segments"][name]["success"], summary["segments"][name]
    analysis = summary["analysis"]
    assert all(gaps == 0 for gaps in analysis["recording_gaps"].values()), analysis
    assert analysis["contact_cycles"] > 4000
    assert analysis["min_true_normal_force"] > 0.0  # the contact held at every cycle
    assert analysis["rms_joint_error_in_contact"] < 5e-3
    assert analysis["rms_joint_error"] < 5e-3  # all goals, the seat's pressing included
    assert analysis["rms_force_error"] < 0.1 * analysis["mean_desired_force"]
    assert analysis["tip_height_spread"] < 1e-5  # seated: the tip never leaves the plane
    sim_timing = analysis["simulator_timing"]  # the simulator's last report in the bag
    assert sim_timing["steps"] > 1000 and sim_timing["stale_command_steps"] == 0  # lockstep
    assert 0.0 < sim_timing["latency_p50_ms"] <= sim_timing["latency_p99_ms"]
    assert "stale-command steps (sim)" in result.stdout
    home = calibrated_ros_home / "wam_drivers" / "jr3_calibration_pawn.yaml"
    assert f"JR3 calibration skipped: payload calibration from {home}" in result.stdout
    for figure in ("joints", "contact_force", "tip_path", "velocity_estimate"):
        assert (run_dir / f"{figure}.png").stat().st_size > 10_000
    assert "RMS joint error" in result.stdout and "real-time factor" in result.stdout
    assert sum(topic_counts(run_dir / "bag").values()) > 10 * analysis["contact_cycles"] // 2

    again = run_executable(
        "wam_bringup", "analyze_run", str(run_dir / "bag"), "--output-dir", str(tmp_path / "re")
    )
    assert again.returncode == 0, again.stderr
    regenerated = json.loads((tmp_path / "re" / "analysis.json").read_text())
    for key, value in analysis.items():
        if key != "figures" and isinstance(value, float) and not math.isnan(value):
            assert regenerated[key] == pytest.approx(value, rel=1e-12), key
