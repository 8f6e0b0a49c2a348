"""The motor-level loop over DDS: sim_node and a controller process, in lockstep.

``closed_loop_example`` (installed) decodes encoder counts, runs a gravity-compensated PD and
answers each cycle with motor currents; the simulator's ground truth must show it tracking.
"""

import re

from wam_description.parameters import node_defaults


def test_controller_process_tracks_through_counts_and_currents(
    start_node, run_executable, tmp_path
):
    sim = start_node("wam_sim", "sim_node")
    result = run_executable(
        "wam_sim", "closed_loop_example", "--seconds", "1.5", "--output-dir", str(tmp_path)
    )
    assert result.returncode == 0, result.stdout + result.stderr + sim.output()
    rms = float(re.search(r"RMS joint tracking error ([0-9.]+) mrad", result.stdout).group(1))
    assert 0.1 < rms < 30.0  # gravity compensated and tracking, not perfect
    assert (tmp_path / "closed_loop_tracking.png").stat().st_size > 10_000
    assert "rejected" not in sim.output()  # every command was valid and in range
    assert node_defaults("wam_sim", "sim_node")["timing_mode"] == "lockstep"
