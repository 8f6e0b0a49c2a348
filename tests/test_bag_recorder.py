"""bag_recorder over DDS: a lockstep run recorded into a rosbag2 MCAP bag, read back."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import yaml

from wam_bringup.bag import read_bag, topic_counts, typestore
from wam_description import names

TOPICS = [
    names.ENCODER_COUNTS_TOPIC,
    names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC,
    names.CLOCK_TOPIC,
]


def test_lockstep_run_is_recorded_completely(start_node, run_executable, tmp_path, namespace):
    bag = tmp_path / "bag"
    start_node("wam_sim", "sim_node")
    recorder = start_node(
        "wam_bringup",
        "bag_recorder",
        "--ros-args",
        "-p",
        f"output:={bag}",
        "-p",
        f"topics:=[{', '.join(TOPICS)}]",
    )
    deadline = time.monotonic() + 30.0
    while "subscribed to every topic" not in recorder.output() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)  # endpoint matching
    result = run_executable(
        "wam_sim", "closed_loop_example", "--seconds", "0.5", "--no-figure", timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert recorder.stop() == 0
    assert "Traceback" not in recorder.log_path.read_text()

    counts = topic_counts(bag)
    truth = [m for m in read_bag(bag) if m.topic.endswith("ground_truth/joint_states")]
    cycles = [m.message.header.stamp.nanosec // 1_000_000 for m in truth]
    clock = [m.message.clock for m in read_bag(bag, (names.CLOCK_TOPIC,))]
    # every integrated cycle is in the bag, in order, from the first (the example's last
    # command may go out as it exits, so the simulator integrates 499 or 500 cycles)
    assert cycles == list(range(len(truth))) and len(truth) >= 499
    assert np.all(np.diff([c.sec * 10**9 + c.nanosec for c in clock]) >= 0)
    assert counts[f"{namespace}/{names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC}"] == len(truth)

    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["storage_identifier"] == "mcap"
    topics = {
        t["topic_metadata"]["name"]: t["topic_metadata"]
        for t in metadata["topics_with_message_count"]
    }
    encoder = topics[f"{namespace}/{names.ENCODER_COUNTS_TOPIC}"]
    assert encoder["type"] == "wam_interfaces/msg/EncoderCounts"
    rosidl = json.loads(
        (
            Path(__file__).resolve().parents[1]
            / "install/wam_interfaces/share/wam_interfaces/msg"
            / "EncoderCounts.json"
        ).read_text()
    )["type_hashes"][0]["hash_string"]
    assert encoder["type_description_hash"] == rosidl
    # rosbags computes the same hash from the definition as rosidl did (types match stock ROS)
    assert typestore().hash_rihs01("wam_interfaces/msg/EncoderCounts") == rosidl
