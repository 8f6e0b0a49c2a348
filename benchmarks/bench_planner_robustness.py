"""Robustness of the planner on seeded random tasks, against CasADi+IPOPT on the same NLP.

    python benchmarks/bench_planner_robustness.py [--per-kind 8] [--seed 0]

Tasks: :mod:`wam_planner.random_tasks` (sphere near/far/across, table, wall and tilted
planes, active joint limits; 4 s, Example 2.3 weights, n = 64, 1 kHz samples). Per task:

* ours: :meth:`Planner.plan` (all initial curves, continuation, refinements, the final
  usability check); usable = it returned a plan, which then passes
  :func:`wam_planner.usability.check` again here; Newton iterations and solve time;
* IPOPT: the same discretized P2.6 at n = 64 from the same initial curve (the straight line
  moved onto the surface, our first curve) at that n; solved = Solve_Succeeded.

Printed: one line per task, then the rates (usable, IPOPT solved, usable among the tasks
IPOPT solves), the median solve-time ratio ours/IPOPT on the tasks both solve, and the
median relative cost difference. A success=true reply that fails the checks is counted
as "unsafe" (must be 0). Not a test: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from wam_description.model import shared_model
from wam_planner.discretization import Discretization
from wam_planner.ipopt_reference import solve_with_ipopt
from wam_planner.planner import Planner, PlanningError
from wam_planner.projection import ProjectionError
from wam_planner.random_tasks import random_tasks
from wam_planner.usability import Expected, UnusablePlanError, check


def recheck(planner: Planner, request, plan) -> bool:
    """The usability checks, independently of the planner's own call."""
    model, s = planner.model, plan.samples
    expected = Expected(
        request.start,
        request.goal,
        request.start_velocity,
        request.goal_velocity,
        model.lower,
        model.upper,
        planner.settings.velocity_limit_fraction * model.velocity_limit,
    )
    try:
        check(planner.kinematics, request.surface, s.times, s.positions, s.velocities,
              s.accelerations, expected)  # fmt: skip
    except UnusablePlanError:
        return False
    return True


def ipopt(planner: Planner, request):
    """IPOPT from the straight-line curve at the final n (None if that curve fails)."""
    problem = planner.problem(request)
    disc = Discretization(problem, request.partitions)
    try:
        guess = planner.initial_guess(problem, request.surface)(disc.times[1:-1])
    except ProjectionError:
        return None
    return solve_with_ipopt(planner.model, request, guess)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-kind", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    planner = Planner(shared_model("pawn"))
    tasks = random_tasks(planner, args.per_kind, args.seed)
    rows = []
    print(f"{'task':>16} {'ours':>8} {'it':>4} {'solve s':>8} {'ipopt':>7} {'it':>5} {'s':>7} "
          f"{'dJ':>8}  stage")  # fmt: skip
    for task in tasks:
        request = task.request
        started = time.perf_counter()
        try:
            plan = planner.plan(request)
            usable, stage = True, ""
            unsafe = not recheck(planner, request, plan)
            solve_time, iterations, cost = (
                plan.solve_time,
                plan.solution.iterations,
                plan.solution.cost,
            )
        except PlanningError as err:
            usable, unsafe, stage = False, False, err.stage
            solve_time, iterations, cost = time.perf_counter() - started, 0, np.nan
        reference = ipopt(planner, request)
        solved = reference is not None and reference.status == "Solve_Succeeded"
        ref_time = reference.seconds if reference is not None else np.nan
        ref_it = reference.iterations if reference is not None else 0
        difference = abs(cost - reference.cost) / abs(reference.cost) if solved else np.nan
        rows.append((usable, unsafe, solved, solve_time, ref_time, difference))
        print(
            f"{task.kind + ' ' + str(task.index):>16} {'usable' if usable else 'failed':>8} "
            f"{iterations:4d} {solve_time:8.3f} {'solved' if solved else 'failed':>7} "
            f"{ref_it:5d} {ref_time:7.3f} {difference:8.1e}  {stage}",
            flush=True,
        )
    usable, unsafe, solved, ours_t, ref_t, diff = (np.array(c) for c in zip(*rows, strict=True))
    both = usable & solved
    print(f"\ntasks {len(rows)}: usable {usable.mean():.1%}, unsafe successes {int(unsafe.sum())}, "
          f"IPOPT solved {solved.mean():.1%}")  # fmt: skip
    if solved.any():
        print(f"usable among the {int(solved.sum())} tasks IPOPT solves: "
              f"{usable[solved].mean():.1%}")  # fmt: skip
    if both.any():
        print(
            f"on the {int(both.sum())} tasks both solve: median solve time ours "
            f"{np.median(ours_t[both]):.3f} s, IPOPT {np.median(ref_t[both]):.3f} s, "
            f"ratio of medians {np.median(ours_t[both]) / np.median(ref_t[both]):.2f}, "
            f"median per-task ratio {np.median(ours_t[both] / ref_t[both]):.2f}; "
            f"median |ΔJ′|/|J′| {np.nanmedian(diff[both]):.1e}"
        )


if __name__ == "__main__":
    main()
