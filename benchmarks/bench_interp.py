"""Benchmark A3.1 (both charts) against scipy RotationSpline and piecewise Slerp.

    python benchmarks/bench_interp.py [--samples 100000] [--repeats 5]

For the Galileo keyframes (§3.4) and for a random set of keyframes it prints the
angular-acceleration cost ∫‖ω̇‖²dt, the max ‖ω̇‖ and the end-velocity error of each
method, and the evaluation throughput (orientations per second, best of ``--repeats``) as a
ratio against RotationSpline measured in the same run. A3.1 returns rotation matrices,
RotationSpline a ``Rotation`` (quaternions): each is timed producing its native output.
Not a test: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from wam_interp import so3
from wam_interp.baselines import RotationSplineBaseline, SlerpBaseline
from wam_interp.interpolation import RollingInterpolator, acceleration_cost

S2 = np.sqrt(2) / 2


def galileo() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rotations = np.array(
        [np.eye(3), [[S2, 0, S2], [0, 1, 0], [-S2, 0, S2]], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]]
    )
    return rotations, np.array([0.0, 0.5, 1.0]), np.array([5.0, 0, 0]), np.array([0, 0, 5.0])


def random_keyframes(seed: int = 7, count: int = 8):
    rng = np.random.default_rng(seed)
    R0 = Rotation.random(random_state=rng).as_matrix()
    steps = so3.exp(0.6 * rng.normal(size=(count - 1, 3)))
    rotations = [R0]
    for step in steps:
        rotations.append(step @ rotations[-1])
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, count - 1))])
    return np.array(rotations), times, rng.normal(size=3), rng.normal(size=3)


def throughput(evaluate, t: np.ndarray, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        evaluate(t)
        best = min(best, time.perf_counter() - start)
    return t.size / best


def report(name: str, problem, samples: int, repeats: int) -> None:
    rotations, times, w0, wn = problem
    methods = {
        "A3.1 exp": RollingInterpolator(rotations, times, w0, wn, chart="exp"),
        "A3.1 gram_schmidt": RollingInterpolator(rotations, times, w0, wn, chart="gram_schmidt"),
        "RotationSpline": RotationSplineBaseline(rotations, times),
        "Slerp": SlerpBaseline(rotations, times),
    }
    t = np.linspace(times[0], times[-1], samples)
    native = {
        "RotationSpline": methods["RotationSpline"].spline,
        "Slerp": methods["Slerp"].slerp,
    }
    rates = {k: throughput(native.get(k, m), t, repeats) for k, m in methods.items()}
    print(f"\n{name}: {len(times)} keyframes, {samples} samples")
    print(f"{'method':18s} {'∫|dω/dt|²dt':>12s} {'max|dω/dt|':>11s} {'end |Δω|':>9s} "
          f"{'samples/s':>11s} {'vs RotSpline':>12s}")  # fmt: skip
    for key, curve in methods.items():
        ends = curve(times[[0, -1]], 1)
        end_error = max(np.linalg.norm(ends[0] - w0), np.linalg.norm(ends[1] - wn))
        if key == "Slerp":
            jumps = curve.velocity_jumps()
            cost = "inf"
            peak = f"inf ({jumps.max(initial=0):.2f} rad/s ω jump)" if jumps.size else "0"
        else:
            cost = f"{acceleration_cost(lambda s, c=curve: c(s, 2), times):.4g}"
            peak = f"{np.linalg.norm(curve(t, 2), axis=-1).max():.4g}"
        ratio = rates[key] / rates["RotationSpline"]
        print(f"{key:18s} {cost:>12s} {peak:>11s} {end_error:9.2e} {rates[key]:11.3g} "
              f"{ratio:11.2f}x")  # fmt: skip
    for key in ("A3.1 exp", "A3.1 gram_schmidt"):
        with_rates = throughput(methods[key].evaluate, t, repeats)
        ratio = with_rates / rates["RotationSpline"]
        print(f"{key} with ω, ω̇ (evaluate): {with_rates:.3g} samples/s, {ratio:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    report("Galileo (§3.4)", galileo(), args.samples, args.repeats)
    report("random keyframes (seed 7)", random_keyframes(), args.samples, args.repeats)


if __name__ == "__main__":
    main()
