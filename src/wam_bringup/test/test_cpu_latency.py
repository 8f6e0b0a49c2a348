"""cpu_latency: the PM QoS CPU latency request, held while its file stays open."""

from __future__ import annotations

import argparse
import struct
import subprocess
from pathlib import Path

import pytest

from wam_bringup import cpu_latency
from wam_bringup.cpu_latency import NO_REQUEST, CpuLatencyRequest, latency_bound, request_for
from wam_bringup.launcher import workspace_install
from wam_bringup.run_task import MainJob
from wam_bringup.system import cpu_latency_us
from wam_description.node_process import installed_executable
from wam_description.rejections import InputError


def test_request_writes_the_bound_and_holds_it_until_released(tmp_path):
    device = tmp_path / "cpu_dma_latency"  # stands in for the character device
    device.write_bytes(b"")
    said: list[str] = []
    request = CpuLatencyRequest(7, said.append, device)
    assert not request.held
    with request as held:
        assert held is request and request.held
        assert struct.unpack("i", device.read_bytes()) == (7,)  # a 32-bit bound, in µs
        fd = request._fd
        request.acquire()  # already held: the same file
        assert request._fd == fd
    assert not request.held and not said
    link = Path(f"/proc/self/fd/{fd}")  # closed: the kernel dropped the request
    assert not link.exists() or link.resolve() != device.resolve()


def test_missing_or_refused_device_warns_and_holds_nothing(tmp_path):
    said: list[str] = []
    missing = CpuLatencyRequest(0, said.append, tmp_path / "absent").acquire()
    assert not missing.held
    assert len(said) == 1 and "no CPU latency request" in said[0] and "README" in said[0]
    missing.release()  # nothing to release
    read_only = tmp_path / "read_only"
    read_only.write_bytes(b"")
    read_only.chmod(0o444)
    said.clear()
    request = CpuLatencyRequest(0, said.append, read_only).acquire()
    if cpu_latency.os.geteuid() != 0:  # (root may write it anyway)
        assert not request.held and len(said) == 1
    request.release()


def test_bounds_are_checked():
    with pytest.raises(ValueError, match=">= 0 us"):
        CpuLatencyRequest(-3)
    assert [latency_bound(v) for v in (0, "12", " 3 ", -1, "-1")] == [0, 12, 3, -1, -1]
    for bad in (-2, "-7", 1.5, "1e3", "fast", "", True, None):
        with pytest.raises(InputError, match="must be an integer >= -1"):
            latency_bound(bad)
    assert request_for(NO_REQUEST) is None
    assert request_for(0).microseconds == 0
    assert cpu_latency_us() >= NO_REQUEST  # system.yaml's value, validated


def test_holder_executable_rejects_a_negative_bound():
    holder = installed_executable(workspace_install(), "wam_bringup", "hold_cpu_latency")
    result = subprocess.run([str(holder), "--microseconds", "-1"], capture_output=True,
                            text=True, timeout=60)  # fmt: skip
    assert result.returncode == 2 and "--microseconds must be >= 0" in result.stderr


@pytest.mark.parametrize(("timing_mode", "bound", "held"),
                         [("real_time", 0, True), ("real_time", NO_REQUEST, False),
                          ("lockstep", 0, False)])  # fmt: skip
def test_main_job_holds_the_request_while_the_loop_runs_in_real_time(
    tmp_path, monkeypatch, timing_mode, bound, held
):
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    monkeypatch.setattr(cpu_latency, "DEVICE", device)
    args = argparse.Namespace(
        scenario="plane", law="joint_space", timing_mode=timing_mode, disturbances="none",
        layout="single", cpu_latency_us=bound,
    )  # fmt: skip
    job = MainJob(args, tmp_path)
    job.hold_cpu_latency()
    assert (job.cpu_latency is not None and job.cpu_latency.held) == held
    assert job.summary.get("cpu_latency_us") == (bound if held else None)
    assert device.read_bytes() == (struct.pack("i", bound) if held else b"")
    job.stop_nodes()  # no processes: releases the request
    assert job.cpu_latency is None or not job.cpu_latency.held


def test_main_job_rejects_a_bad_bound_on_its_command_line(tmp_path):
    run_task = installed_executable(workspace_install(), "wam_bringup", "run_task")
    command = [str(run_task), "--cpu-latency-us", "-5", "--output-dir", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "argument --cpu-latency-us: the bound must be an integer >= -1" in result.stderr
    assert "Traceback" not in result.stderr
