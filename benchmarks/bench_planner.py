"""Benchmark the Newton solver of P2.6 on Example 2.3 against CasADi+IPOPT and scipy SLSQP,
and the planner's robustness on seeded random tasks against IPOPT.

    python benchmarks/bench_planner.py [--partitions 16 32 64 128 256] [--repeats 3]
                                       [--slsqp-max 128]
    python benchmarks/bench_planner.py --robustness PER_KIND [--seed 0]

Example 2.3 table (the first form):

For each n, all solve the identical discretized problem (Eqs. 2.3.14–2.3.29 for Eq. 2.5.8
on the sphere, joint limits on) from the same initial curve (straight joint-space knots
moved onto the sphere at A2.2's first n, linearly interpolated): our banded Newton with
A2.2 (:func:`wam_planner.newton.solve`) and without it (Newton at the final n only), IPOPT
through CasADi (exact Hessian; its symbolic set-up is timed separately) and SLSQP with our
exact gradients. It prints the solve times (best of ``--repeats``, measured in one run) and
their ratios, the iteration counts, our time per Newton iteration at the final n (and per
n, to show the at most linear growth), and the relative cost differences. SLSQP (dense) is
skipped above ``--slsqp-max``.

Robustness (``--robustness``): tasks from :mod:`wam_planner.random_tasks` (sphere
near/far/across, table, wall and tilted planes, active joint limits; 4 s, Example 2.3
weights, n = 64, 1 kHz samples). Per task:

* ours: :meth:`Planner.plan` (all initial curves, continuation, refinements, the final
  usability check); usable = it returned a plan, which then passes
  :func:`wam_planner.usability.check` again here; Newton iterations, solve time (the time
  in :meth:`Planner.solve`: initial curves and Newton, all attempts and rounds) and plan time
  (the whole call);
* IPOPT: the same discretized P2.6 at n = 64 (the planner's bounds, joint limits and the
  start's piece, and its velocity penalty) from the same initial curve (the straight line
  moved onto the surface, our first curve) at that n, the curve computed outside the timing;
  solved = Solve_Succeeded; "jump" = two of its consecutive knots are farther apart than
  :meth:`Planner.jump` allows (no trajectory near it); "A2.3" = its knots can be
  interpolated on the surface by A2.3 (no change of self-motion branch between two knots),
  the first condition of a usable plan.

A task the planner refuses as infeasible (:class:`~wam_planner.planner.InfeasibleTaskError`:
a joint would have to pass a value where no on-surface configuration of the start's piece
lies within the joint limits, certified by interval bounds) is counted separately, with the
reason; IPOPT still "solves" its discrete problem, with knots that jump.

Printed: one line per task, then the rates (usable, IPOPT solved, IPOPT solutions A2.3 can
interpolate), the certified-infeasible count, the usable rate among the tasks IPOPT solves,
among those not certified infeasible, among those it solves without a jump and among those
it solves with interpolable knots, the median solve-time ratio ours/IPOPT on the tasks both
solve, the median relative cost difference and the median plan time. A success=true reply
that fails the checks is counted as "unsafe" (must be 0). Not a test: timings depend on the
machine.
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
from wam_planner.interpolation import Interpolant, InterpolationError
from wam_planner.ipopt_reference import solve_with_ipopt
from wam_planner.newton import NewtonSettings, Solution, partition_schedule, solve
from wam_planner.planner import InfeasibleTaskError, Planner, PlanningError
from wam_planner.projection import ProjectionError
from wam_planner.random_tasks import random_tasks
from wam_planner.usability import Expected, UnusablePlanError, check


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
    parser.add_argument("--robustness", type=int, metavar="PER_KIND", help="random tasks per kind")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.robustness:
        robustness(args.robustness, args.seed)
        return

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
    same = {"limits": planner.bounds(request), "velocity_penalty": planner.velocity_penalty()}
    runs = [solve_with_ipopt(model, request, guess, **same)]
    setup = time.perf_counter() - started - runs[0].seconds
    runs += [solve_with_ipopt(model, request, guess, **same) for _ in range(args.repeats - 1)]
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


def interpolable(planner: Planner, request, knots: np.ndarray) -> bool:
    """Whether A2.3 interpolates IPOPT's knots (all n + 1, equally spaced)."""
    times = np.linspace(0.0, request.duration, len(knots))
    try:
        Interpolant(planner.kinematics, request.surface, times, knots,
                    request.start_velocity, request.goal_velocity)  # fmt: skip
    except InterpolationError:
        return False
    return True


def ipopt_solution(request, reference) -> Solution:
    """IPOPT's knots as a :class:`Solution` (for :meth:`Planner.jump`)."""
    times = np.linspace(0.0, request.duration, len(reference.knots))
    return Solution(times, reference.knots, np.zeros((0, 0)), np.zeros((0, 0)),
                    reference.cost, 0.0, reference.iterations)  # fmt: skip


def ipopt(planner: Planner, request):
    """IPOPT from the straight-line curve at the final n (None if that curve fails)."""
    problem = planner.problem(request)
    disc = Discretization(problem, request.partitions)
    try:
        guess = planner.initial_guess(problem, request.surface)(disc.times[1:-1])
    except ProjectionError:
        return None
    return solve_with_ipopt(
        planner.model,
        request,
        guess,
        limits=planner.bounds(request),
        velocity_penalty=planner.velocity_penalty(),
    )


def robustness(per_kind: int, seed: int) -> None:
    """The robustness table of the module docstring."""
    planner = Planner(shared_model("pawn"))
    tasks = random_tasks(planner, per_kind, seed)
    rows = []
    print(f"{'task':>16} {'ours':>8} {'it':>4} {'solve s':>8} {'plan s':>7} {'ipopt':>7} "
          f"{'it':>5} {'s':>7} {'jump':>5} {'A2.3':>5} {'dJ':>8}  stage")  # fmt: skip
    for task in tasks:
        request = task.request
        started = time.perf_counter()
        try:
            plan = planner.plan(request)
            total = time.perf_counter() - started
            usable, infeasible, stage = True, False, ""
            unsafe = not recheck(planner, request, plan)
            solve_time, iterations, cost = (
                plan.solve_time,
                plan.solution.iterations,
                plan.solution.cost,
            )
        except PlanningError as err:
            total = time.perf_counter() - started
            usable, unsafe, stage = False, False, err.stage
            infeasible = isinstance(err, InfeasibleTaskError)
            if infeasible:
                stage = f"{err.stage} (infeasible, certified: {str(err).split(': ', 2)[2][:60]}…)"
            solve_time, iterations, cost = planner.solve_seconds, 0, np.nan
        reference = ipopt(planner, request)
        solved = reference is not None and reference.status == "Solve_Succeeded"
        smooth = solved and interpolable(planner, request, reference.knots)
        steady = solved and planner.jump(ipopt_solution(request, reference)) is None
        ref_time = reference.seconds if reference is not None else np.nan
        ref_it = reference.iterations if reference is not None else 0
        difference = abs(cost - reference.cost) / abs(reference.cost) if solved else np.nan
        rows.append(
            (usable, unsafe, solved, smooth, solve_time, ref_time, difference, total, steady,
             infeasible)
        )  # fmt: skip
        print(
            f"{task.kind + ' ' + str(task.index):>16} {'usable' if usable else 'failed':>8} "
            f"{iterations:4d} {solve_time:8.3f} {total:7.3f} {'solved' if solved else 'failed':>7} "
            f"{ref_it:5d} {ref_time:7.3f} {'no' if steady else 'yes':>5} "
            f"{'yes' if smooth else 'no':>5} {difference:8.1e}  "
            f"{stage}",
            flush=True,
        )
    usable, unsafe, solved, smooth, ours_t, ref_t, diff, plan_t, steady, infeasible = (
        np.array(c) for c in zip(*rows, strict=True)
    )
    both = usable & solved
    print(f"\ntasks {len(rows)}: usable {usable.mean():.1%}, unsafe successes {int(unsafe.sum())}, "
          f"IPOPT solved {solved.mean():.1%}, with knots A2.3 interpolates "
          f"{smooth.mean():.1%}")  # fmt: skip
    print(f"certified infeasible (refused before Newton: a joint would have to pass a value "
          f"where the tip cannot be on the surface): {int(infeasible.sum())}, of which IPOPT's "
          f"knots jump on {int((infeasible & solved & ~steady).sum())}")  # fmt: skip
    for name, among in (
        ("solves", solved),
        ("solves, not certified infeasible", solved & ~infeasible),
        ("solves without a jump between knots", steady),
        ("solves with interpolable knots", smooth),
    ):
        if among.any():
            print(f"usable among the {int(among.sum())} tasks IPOPT {name}: "
                  f"{usable[among].mean():.1%}")  # fmt: skip
    if both.any():
        print(
            f"on the {int(both.sum())} tasks both solve: median solve time ours "
            f"{np.median(ours_t[both]):.3f} s, IPOPT {np.median(ref_t[both]):.3f} s, "
            f"ratio of medians {np.median(ours_t[both]) / np.median(ref_t[both]):.2f}, "
            f"median per-task ratio {np.median(ours_t[both] / ref_t[both]):.2f}; "
            f"median |ΔJ′|/|J′| {np.nanmedian(diff[both]):.1e}; median plan time (with "
            f"A2.3, time scaling and the checks) {np.median(plan_t[both]):.3f} s"
        )


if __name__ == "__main__":
    main()
