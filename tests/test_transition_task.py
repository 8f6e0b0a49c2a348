"""run_task's free-motion → contact → free-motion transition over DDS (lockstep, short),
with the exact JR3 calibration (``--calibration exact``).

The approach ends in a plastic impact on the rigid plane at about 1 cm/s, so the impulse is
that of the probe's effective mass at that speed and the contact forces stay bounded: the
peak during the contact goal is the regulated force plus its transient, not a spike.
"""

from __future__ import annotations

import json
from pathlib import Path

from wam_bringup.scenarios import SCENARIOS


def test_transition_keeps_force_bounded(run_executable, tmp_path: Path, calibrated_ros_home):
    result = run_executable(
        "wam_bringup", "run_task", "--scenario", "transition", "--calibration", "exact",
        "--disturbances", "none", "--output-dir", str(tmp_path), timeout=1200,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    (run_dir,) = tmp_path.glob("task-transition-*")
    exact = run_dir / "jr3_calibration_pawn_exact.yaml"  # the simulator's probe and bias
    assert f"payload calibration from {exact}: m = 0.2000 kg" in result.stdout, result.stdout
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["completed"], summary
    for name in ("approach", "approach to contact", "force regulation", "leave contact"):
        assert summary["segments"][name]["success"], summary["segments"][name]
    scenario = SCENARIOS["transition"]
    transition = summary["analysis"]["transition"]
    assert transition["impacts"] >= 1  # contact was made by an impact, in free motion
    # the impulse of about 1 cm/s into about 1 kg of effective mass (measured 0.0115 N·s)
    assert 0.0 < transition["max_impulse"] < 0.05
    assert transition["peak_force_before_contact_goal"] < scenario.force
    # measured 5.03 N for 5 N desired (lockstep, no disturbances): regulated, no spike
    assert 0.9 * scenario.force < transition["peak_force_in_contact_goal"] < 1.5 * scenario.force
    assert transition["peak_force_after_contact_goal"] < scenario.force
    analysis = summary["analysis"]
    assert analysis["rms_force_error"] < 0.1 * analysis["mean_desired_force"]
