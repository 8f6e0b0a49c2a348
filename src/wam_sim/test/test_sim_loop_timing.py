"""loop_timing: CommandLatency (percentiles over the newest answers, preallocated ring) and
CommandAge (the torques' ages, binned)."""

from __future__ import annotations

import math

import numpy as np

from wam_sim.loop_timing import AGE_KEYS, OLDEST_AGE, CommandAge, CommandLatency, age_percentile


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


def test_command_age_bins_and_percentile():
    """Ages 1 (own answer) … OLDEST_AGE and more (last bin); the percentile is the smallest
    age with that share of the cycles at or below it, as numpy's inverted-CDF percentile."""
    rng = np.random.default_rng(5)
    ages = rng.geometric(0.6, size=5000)  # 1, 2, 3, … with a long tail
    counter = CommandAge()
    for age in ages:
        counter.add(int(age))
    counts = list(counter.summary().values())
    assert list(counter.summary()) == list(AGE_KEYS)
    assert sum(counts) == ages.size
    assert counts[:-1] == [int(np.sum(ages == a)) for a in range(1, OLDEST_AGE)]
    assert counts[-1] == int(np.sum(ages >= OLDEST_AGE))
    clipped = np.minimum(ages, OLDEST_AGE)
    for percent in (50.0, 90.0, 99.0, 99.9):
        expected = int(np.percentile(clipped, percent, method="inverted_cdf"))
        assert age_percentile(counts, percent) == expected
    assert age_percentile([0] * OLDEST_AGE, 99.0) is None
    assert age_percentile([99, 1] + [0] * (OLDEST_AGE - 2), 99.0) == 1
    assert age_percentile([98, 2] + [0] * (OLDEST_AGE - 2), 99.0) == 2
