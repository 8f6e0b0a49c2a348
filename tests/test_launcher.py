"""wam_bringup.launcher over DDS: the node set's processes start in their namespace from the
installed executables, the loop's processes under SCHED_FIFO when a real-time priority is
asked for (and permitted), and everything stops by PID with status 0."""

from __future__ import annotations

import os

import pytest

from wam_bringup.launcher import (
    realtime_permitted,
    realtime_prefix,
    start_processes,
    stop_processes,
)
from wam_bringup.system import loop_nodes, node_set, processes

PRIORITY = 10


def launches(executables: set[str]):
    return [p for p in processes(node_set(), "separate") if p.nodes[0].executable in executables]


def test_no_priority_asked_is_no_prefix():
    assert realtime_prefix(0, say=pytest.fail) == ()


def test_an_unpermitted_priority_warns_and_runs_at_normal_priority(monkeypatch):
    said: list[str] = []
    monkeypatch.setattr("wam_bringup.launcher.realtime_permitted", lambda _: False)
    assert realtime_prefix(PRIORITY, say=said.append) == ()
    assert "not permitted" in said[0] and "README" in said[0]


def test_the_loop_processes_run_under_sched_fifo(namespace, tmp_path):
    if not realtime_permitted(PRIORITY):
        pytest.skip("SCHED_FIFO not permitted for this user (README: real-time priority)")
    prefix = realtime_prefix(PRIORITY, say=pytest.fail)
    assert {"sim_node", "controller_node"} <= loop_nodes() and "interp_node" not in loop_nodes()
    started = start_processes(
        launches({"sim_node", "interp_node"}), namespace, tmp_path, 120.0, lambda _: None, prefix
    )
    try:
        policies = {p.name: os.sched_getscheduler(p.pid) for p in started}
        priorities = {p.name: os.sched_getparam(p.pid).sched_priority for p in started}
    finally:
        notes = stop_processes(started)
    assert policies == {"wam_sim/sim_node": os.SCHED_FIFO, "wam_interp/interp_node": os.SCHED_OTHER}
    assert priorities["wam_sim/sim_node"] == PRIORITY
    assert notes == []  # both exited with status 0
