"""compare_laws' table from run summaries (no ROS: the summaries are given)."""

import math

from wam_bringup.compare_laws import COLUMNS, MISMATCH, markdown, row


def summary(completed: bool, rms_joint: float, rms_force: float, max_force: float) -> dict:
    segments = {
        "approach": {"success": True, "message": "", "rms_position_error": 9.0},
        "§4.4 plane task": {"success": completed, "message": "contact lost: x",
                            "rms_position_error": 5e-4},
    }  # fmt: skip
    return {
        "completed": completed,
        "segments": segments,
        "analysis": {
            "rms_joint_error": rms_joint,
            "max_joint_error": 2 * rms_joint,
            "rms_force_error": rms_force,
            "max_force_error": max_force,
            "min_true_normal_force": 1.0,
        },
    }


def test_rows_and_markdown():
    rows = [
        row("plane", "joint_space", summary(True, 1e-3, 0.2, 0.9)),
        row("plane_stretched", "operational_space", summary(False, 4e-3, 0.5, 3.0)),
        row("plane", "fisher", {"completed": False, "log_tail": "boom"}),
    ]
    assert rows[0]["rms_joint_error_mrad"] == 1.0 and rows[0]["max_force_error"] == 0.9
    assert rows[1]["cond_H"] > 1.5 * rows[0]["cond_H"]  # the stretched pose is ill-conditioned
    assert rows[1]["failure"] == "§4.4 plane task: contact lost: x"
    assert math.isnan(rows[2]["rms_force_error"]) and rows[2]["failure"] == "boom"
    text = markdown(rows, {"mismatch": MISMATCH["thesis"]})
    lines = text.splitlines()
    assert lines[0].count("|") == len(COLUMNS) + 1
    assert rows[0]["contact_rms_joint_error_mrad"] == 0.5  # the contact goal's, not approach's
    assert "| plane | 10.9 | joint_space | True | 1 | 2 | 0.5 | 0.2 | 0.9 | 1 |" in lines
    assert "* plane / fisher failed: boom" in text
