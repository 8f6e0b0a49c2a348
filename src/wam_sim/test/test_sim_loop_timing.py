"""loop_timing.CommandLatency: percentiles over the newest answers, preallocated ring."""

from __future__ import annotations

import math

import numpy as np

from wam_sim.loop_timing import CommandLatency


def test_no_answer_yet_reports_nan():
    summary = CommandLatency(window=8).summary()
    assert all(math.isnan(v) for v in summary.values())


def test_percentiles_of_the_newest_window_only():
    rng = np.random.default_rng(7)
    latency = CommandLatency(window=100)
    for seconds in rng.uniform(0.5, 0.9, 250) * 1e-3:  # 150 older ones are overwritten
        latency.add(float(seconds))
    newest = rng.uniform(1.0, 2.0, 100) * 1e-3
    for seconds in newest:
        latency.add(float(seconds))
    summary = latency.summary()
    assert summary["latency_p50_ms"] == round(float(np.percentile(newest, 50) * 1e3), 3)
    assert summary["latency_p99_ms"] == round(float(np.percentile(newest, 99) * 1e3), 3)
    assert summary["latency_max_ms"] == round(float(newest.max() * 1e3), 3)


def test_partial_window_uses_the_answers_so_far():
    latency = CommandLatency(window=1000)
    for ms in (0.2, 0.4, 0.6):
        latency.add(ms * 1e-3)
    assert latency.summary() == {
        "latency_p50_ms": 0.4,
        "latency_p99_ms": round(float(np.percentile([0.2, 0.4, 0.6], 99)), 3),
        "latency_max_ms": 0.6,
    }
