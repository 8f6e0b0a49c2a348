"""Motor torque ripple over DDS (thesis §C.1): identify_ripple against sim_node (ripple on) and
stg_driver_node, judged against the simulator's model; the driver's compensation reduces the
slow-speed tracking error; a bad table file is refused and the driver runs uncompensated."""

from __future__ import annotations

import itertools
import json
import math
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.parameters import node_defaults
from wam_description.transmission import wam_transmission
from wam_drivers import ripple
from wam_sim.actuators import TorqueRipple

TR = wam_transmission()
N = TR.counts_per_revolution
THETA = (np.arange(N) + 0.5) * TR.radians_per_count
SIM = node_defaults("wam_sim", "sim_node")
MODEL = TorqueRipple(
    SIM["ripple.fluctuation_fraction"],
    SIM["ripple.fluctuation_periods"],
    SIM["ripple.cogging_torque"],
    SIM["ripple.cogging_periods"],
)
RIPPLE_ON = ("--ros-args", "-p", "disturbances.torque_ripple:=true")
PATIENT = ("--ros-args", "-p", "command_timeout:=5.0")  # a loaded machine delays the tool
FAST = {
    "table": ("--positions", "64", "--step-time", "0.015", "--settle-time", "0.04",
              "--average-time", "0.02"),
    "iterative": ("--iterations", "2", "--fraction", "0.8", "--revolutions", "1.5"),
}  # fmt: skip


def exact_table(path, **change):
    """The simulator's own ripple as a table (the test may use the simulator's parameters)."""
    f1 = TR.torque_constant * MODEL.fluctuation_fraction * np.sin(MODEL.fluctuation_periods * THETA)
    f2 = MODEL.cogging_torque * np.sin(MODEL.cogging_periods * THETA)
    ripple.RippleTable(np.tile(f1, (4, 1)), np.tile(f2, (4, 1)), {"method": "table"}).save(path)
    return path


@pytest.mark.parametrize("method", ["table", "iterative"])
def test_identified_table_matches_the_simulators_ripple(
    start_node, run_executable, tmp_path, method
):
    start_node("wam_sim", "sim_node", *RIPPLE_ON)
    start_node("wam_drivers", "stg_driver_node", *PATIENT)
    result = run_executable(
        "wam_drivers", "identify_ripple", "--methods", method, "--motors", "1",
        *FAST[method], "--output-dir", str(tmp_path), timeout=240.0,
    )  # fmt: skip
    print(result.stdout)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "M1 pose 1/1" in result.stdout  # progress shown
    table = ripple.load(tmp_path / f"ripple_{method}.npz", 4, N)
    assert table.metadata["method"] == method
    info = table.metadata["identified"]["M1"]
    for current in info["mean_currents"]:
        estimate = table.fluctuation[0] * current + table.cogging[0]
        truth = MODEL.motor_torque(THETA, np.full(N, current), TR.torque_constant)
        corr = float(np.corrcoef(estimate, truth)[0, 1])
        amplitude = ripple.rms(estimate) / ripple.rms(truth)
        print(f"{method}: M1 at {current:.3f} A: correlation {corr:.3f}, amplitude {amplitude:.3f}")
        assert corr >= 0.9 and abs(amplitude - 1.0) <= 0.2
    assert not table.fluctuation[1:].any() and not table.cogging[1:].any()  # not identified
    if method == "iterative":
        for residuals in info["residual_rms"]:
            assert all(b < a for a, b in itertools.pairwise(residuals)), residuals


def test_compensation_reduces_slow_speed_tracking_error(run_executable, tmp_path):
    exact = exact_table(tmp_path / "exact.npz")
    out = tmp_path / "out"
    result = run_executable(
        "wam_bringup", "compare_ripple", "--tables", f"exact={exact}", "--duration", "3.0",
        "--output-dir", str(out), timeout=240.0,
    )  # fmt: skip
    print(result.stdout)
    assert result.returncode == 0, result.stdout + result.stderr
    rows = {
        r["configuration"]: r for r in json.loads((out / "comparison.json").read_text())["rows"]
    }
    assert rows["exact"]["compensated"] and not rows["off"]["compensated"]
    assert rows["exact"]["rms_total_mrad"] < rows["off"]["rms_total_mrad"], rows
    assert (out / "tracking.png").is_file() and (out / "tables.png").is_file()


def bad_tables(tmp_path):
    good = ripple.load(exact_table(tmp_path / "good.npz"), 4, N)
    meta = {k: v for k, v in good.metadata.items() if k not in ("motors", "counts_per_revolution")}
    three = tmp_path / "three_motors.npz"
    ripple.RippleTable(good.fluctuation[:3], good.cogging[:3], meta).save(three)
    coarse = tmp_path / "coarse.npz"
    ripple.RippleTable(good.fluctuation[:, ::4], good.cogging[:, ::4], meta).save(coarse)
    nan = tmp_path / "nan.npz"
    f2 = good.cogging.copy()
    f2[2, 100] = math.nan
    metadata = {**good.metadata}
    np.savez(nan, fluctuation=good.fluctuation, cogging=f2, metadata=np.array(json.dumps(metadata)))
    return {
        "motors": (three, "3 motors, the driver has 4"),
        "counts": (coarse, "1024 counts per revolution, the encoders have 4096"),
        "nan": (nan, "non-finite values"),
    }


@pytest.mark.parametrize("kind", ["motors", "counts", "nan"])
def test_bad_table_is_refused_and_the_driver_runs_uncompensated(
    start_node, ros_node, tmp_path, kind
):
    path, message = bad_tables(tmp_path)[kind]
    start_node("wam_sim", "sim_node", *RIPPLE_ON)
    driver = start_node(
        "wam_drivers", "stg_driver_node",
        "--ros-args", "-p", f"ripple_table_file:={path}", "-p", "diagnostics_period:=0.2",
    )  # fmt: skip
    states, status = [], {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if "stg_driver_node: " in s.name:  # input validation, outputs
                status.update({v.key: v.value for v in s.values})

    ros_node.create_subscription(JointState, names.JOINT_STATES_TOPIC, states.append, 100)
    ros_node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, on_diagnostics, 100)
    deadline = time.monotonic() + 90.0
    while (len(states) < 50 or "rejected.ripple_table_file" not in status) and (
        time.monotonic() < deadline
    ):
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    output = driver.output()
    assert f"ripple compensation off: ripple table {path}: {message}" in output, output
    assert status.get("rejected.ripple_table_file") == "1", status
    assert status.get("ripple_compensation", "").startswith("off (rejected"), status
    assert len(states) >= 50 and driver.alive()  # keeps running, uncompensated
