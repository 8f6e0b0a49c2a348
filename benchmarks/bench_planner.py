"""Benchmark the Newton solver of P2.6 on Example 2.3 against CasADi+IPOPT and scipy SLSQP.

    python benchmarks/bench_planner.py [--partitions 16 32 64 128 256] [--repeats 3]
                                       [--slsqp-max 128]

For each n, all solve the identical discretized problem (Eqs. 2.3.14–2.3.29 for Eq. 2.5.8
on the sphere, joint limits on) from the same initial curve (straight joint-space knots
moved onto the sphere at A2.2's first n, linearly interpolated): our banded Newton with
A2.2 (:func:`wam_planner.newton.solve`) and without it (Newton at the final n only), IPOPT
through CasADi (exact Hessian; its symbolic set-up is timed separately) and SLSQP with our
exact gradients. It prints the solve times (best of ``--repeats``, measured in one run) and
their ratios, the iteration counts, our time per Newton iteration at the final n (and per
n, to show the at most linear growth), and the relative cost differences. SLSQP (dense) is
skipped above ``--slsqp-max``. Not a test: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.optimize
import scipy.sparse as sp
from scipy.interpolate import interp1d

from wam_description.model import shared_model
from wam_planner.discretization import Discretization
from wam_planner.examples import example_2_3
from wam_planner.ipopt_reference import solve_with_ipopt
from wam_planner.newton import NewtonSettings, partition_schedule, solve
from wam_planner.planner import Planner


def best_of(repeats: int, run):
    """(best wall time, result of the last run)."""
    best, result = np.inf, None
    for _ in range(repeats):
        started = time.perf_counter()
        result = run()
        best = min(best, time.perf_counter() - started)
    return best, result


def slsqp(problem, n: int, guess: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """SLSQP on the same J′ with its exact gradient and the exact constraint Jacobian."""
    disc = Discretization(problem, n)
    constraint = problem.equalities[0]
    p = problem.dimension

    def cost(x):
        ev = disc.evaluate(x)
        return ev.cost, ev.gradient

    def jacobian(x):
        gradient = constraint(x.reshape(-1, p)).gradient
        return sp.block_diag(list(gradient[:, None, :])).toarray()

    return scipy.optimize.minimize(
        cost,
        guess.reshape(-1),
        jac=True,
        method="SLSQP",
        bounds=list(zip(np.tile(lower, n - 1), np.tile(upper, n - 1), strict=True)),
        constraints=[
            {"type": "eq", "fun": lambda x: constraint(x.reshape(-1, p)).value, "jac": jacobian}
        ],
        options={"ftol": 1e-12, "maxiter": 1000},
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--partitions", type=int, nargs="+", default=[16, 32, 64, 128, 256])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--slsqp-max", type=int, default=128)
    args = parser.parse_args()

    model = shared_model("pawn")
    planner = Planner(model)
    sphere = example_2_3.sphere()
    start = planner.project(example_2_3.START_SEED, sphere)
    goal = planner.project(example_2_3.GOAL_SEED, sphere)
    print(f"Example 2.3: start {np.round(start, 4).tolist()}, goal {np.round(goal, 4).tolist()}")
    print(
        f"{'n':>4} {'ours s':>7} {'it':>3} {'direct s':>8} {'it':>3} {'ms/it':>6} {'us/it/n':>7} "
        f"{'ipopt s':>7} {'setup s':>7} {'it':>3} {'ours/ip':>7} {'dir/ip':>6} {'slsqp s':>7} "
        f"{'it':>4} {'ours/sq':>7} {'dJ ipopt':>8} {'dJ slsqp':>8}"
    )
    for n in args.partitions:
        print(row(n, args, model, planner, start, goal), flush=True)
    print(
        f"ours: A2.2 from n={NewtonSettings().initial_partitions} doubling, Newton iterations over "
        "all levels; direct: Newton at the "
        "final n only (no A2.2), ms/it its mean time per iteration.\nipopt s: the solve call "
        "only (setup s: CasADi graph and nlpsol set-up, first call). "
        "dJ: |J′ ours − J′ other| / |J′ other|."
    )


def row(n: int, args, model, planner: Planner, start: np.ndarray, goal: np.ndarray) -> str:
    """One line of the table: the three solvers on the problem with n partitions."""
    sphere = example_2_3.sphere()
    request = example_2_3.plan_request(start, goal, n)
    problem = planner.problem(request)
    first = Discretization(problem, partition_schedule(n, NewtonSettings().initial_partitions)[0])
    knots = planner.initial_guess(problem, sphere)(first.times[1:-1])
    curve = interp1d(first.times, np.vstack([start, knots, goal]), axis=0)
    direct_settings = NewtonSettings(initial_partitions=n)
    ours_time, ours = best_of(args.repeats, lambda: solve(problem, n, initial_guess=curve))
    direct_time, direct = best_of(
        args.repeats, lambda: solve(problem, n, direct_settings, initial_guess=curve)
    )
    per_iteration = float(np.mean([r.seconds for r in direct.log if r.step > 0]))
    guess = curve(Discretization(problem, n).times[1:-1])
    started = time.perf_counter()
    runs = [solve_with_ipopt(model, request, guess)]
    setup = time.perf_counter() - started - runs[0].seconds
    runs += [solve_with_ipopt(model, request, guess) for _ in range(args.repeats - 1)]
    ipopt_time = min(run.seconds for run in runs)
    line = (
        f"{n:4d} {ours_time:7.3f} {ours.iterations:3d} {direct_time:8.3f} "
        f"{direct.iterations:3d} {1e3 * per_iteration:6.2f} {1e6 * per_iteration / n:7.1f} "
        f"{ipopt_time:7.3f} {setup:7.3f} {runs[-1].iterations:3d} "
        f"{ours_time / ipopt_time:7.2f} {direct_time / ipopt_time:6.2f} "
    )
    ipopt_diff = abs(ours.cost - runs[-1].cost) / abs(runs[-1].cost)
    if n > args.slsqp_max:
        return line + f"{'skipped':>7} {'':>4} {'':>7} {ipopt_diff:8.1e}"
    slsqp_time, reference = best_of(1, lambda: slsqp(problem, n, guess, model.lower, model.upper))
    slsqp_diff = abs(ours.cost - reference.fun) / abs(reference.fun)
    return line + (
        f"{slsqp_time:7.2f} {reference.nit:4d} {ours_time / slsqp_time:7.3f} "
        f"{ipopt_diff:8.1e} {slsqp_diff:8.1e}"
    )


if __name__ == "__main__":
    main()
