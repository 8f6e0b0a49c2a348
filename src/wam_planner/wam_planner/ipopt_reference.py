"""The same discretized problem P2.6 for the WAM, written in CasADi and solved by IPOPT.

An independent reference (benchmark and test only; needs the benchmark-only dependency
casadi): the forward kinematics is rebuilt symbolically from the Pinocchio model's joint
placements (a serial chain of revolute z joints), and the finite objective is written out
again from Eqs. 2.3.14–2.3.25 for Eq. 2.5.8 — midpoint rule for α‖J q̇‖² + β‖q̇‖², trapezoidal
rule for the alignment term (Eq. 2.5.9) and γ‖q̈‖² with ÿ at the ends from ξ₀, ξₙ
(Eq. 2.3.16) — with the sphere or plane constraint at the interior knots and the joint limits
as bounds. IPOPT uses CasADi's exact Hessian.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from wam_description import names
from wam_description.model import WamModel
from wam_planner.planner import PlanRequest
from wam_planner.surfaces import Plane, Sphere


class IpoptResult(NamedTuple):
    knots: NDArray  # (n+1, p)
    cost: float
    iterations: int
    seconds: float
    status: str


def _rotation_z(angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def tip_kinematics(model: WamModel, frame: str = names.TIP_FRAME) -> ca.Function:
    """q ↦ (p, o): tip position and link-4 z axis, symbolically from the joint placements."""
    pm = model.model
    q = ca.SX.sym("q", pm.nq)
    rotation, translation = ca.SX.eye(3), ca.SX.zeros(3)
    for j in range(1, pm.njoints):
        if pm.joints[j].shortname() != "JointModelRZ" or pm.parents[j] != j - 1:
            raise ValueError("the CasADi reference handles serial chains of RZ joints only")
        placement = pm.jointPlacements[j]
        translation = translation + rotation @ placement.translation
        rotation = rotation @ placement.rotation @ _rotation_z(q[pm.joints[j].idx_q])
    tip = pm.frames[model.frame_id(frame)]
    if tip.parentJoint != pm.njoints - 1:
        raise ValueError(f"frame {frame} is not on the last link")
    p = translation + rotation @ tip.placement.translation
    o = (rotation @ tip.placement.rotation)[:, 2]
    return ca.Function("tip", [q], [p, o])


def _surface_terms(surface: Plane | Sphere, p: ca.SX, o: ca.SX) -> tuple[ca.SX, ca.SX]:
    """C(p) and cos(π − θ) = oᵀν(p) for the surface."""
    if isinstance(surface, Sphere):
        d = p - surface.center
        r = ca.sqrt(ca.dot(d, d))
        return r - surface.radius, ca.dot(o, d) / r
    return ca.dot(surface.normal, p) - surface.offset, ca.dot(o, surface.normal)


def solve_with_ipopt(
    model: WamModel,
    request: PlanRequest,
    guess: NDArray,
    tolerance: float = 1e-10,
    limits: tuple[NDArray, NDArray] | None = None,
    velocity_penalty: tuple[float, NDArray] | None = None,
) -> IpoptResult:
    """Solve P2.6 for ``request`` on its ``partitions`` from interior knots ``guess``.

    ``limits`` (lower, upper) replace the model's joint limits when given;
    ``velocity_penalty`` (w, u) adds w Σⱼ max(0, |q̇ⱼ|/uⱼ − 1)³ to L₁ (the planner's
    :class:`~wam_planner.lagrangians.VelocityPenalty`).
    """
    n, nq = request.partitions, model.nq
    h = request.duration / n
    w = request.weights
    kinematics = tip_kinematics(model)
    q, v = ca.SX.sym("q", nq), ca.SX.sym("v", nq)
    p, _ = kinematics(q)
    pd = ca.jacobian(p, q) @ v
    l1 = w.ee_speed * ca.dot(pd, pd) + w.joint_speed * ca.dot(v, v)
    if velocity_penalty is not None:
        weight, speeds = velocity_penalty
        excess = ca.fmax(0.0, ca.fabs(v) / ca.DM(speeds) - 1.0)
        l1 += weight * ca.sum1(excess**3)
    velocity_term = ca.Function("l1", [q, v], [l1])
    x = ca.SX.sym("x", nq * (n - 1))
    y = [ca.DM(request.start)] + [x[k * nq : (k + 1) * nq] for k in range(n - 1)]
    y.append(ca.DM(request.goal))
    cost = 0
    for k in range(n):
        cost += h * velocity_term(0.5 * (y[k] + y[k + 1]), (y[k + 1] - y[k]) / h)
    constraints = []
    for k in range(n + 1):
        if k == 0:
            a = 2.0 * (y[1] - y[0]) / h**2 - 2.0 * ca.DM(request.start_velocity) / h
        elif k == n:
            a = 2.0 * (y[n - 1] - y[n]) / h**2 + 2.0 * ca.DM(request.goal_velocity) / h
        else:
            a = (y[k - 1] - 2.0 * y[k] + y[k + 1]) / h**2
        weight = 0.5 * h if k in (0, n) else h
        term = w.joint_acceleration * ca.dot(a, a)
        if request.surface is not None:
            pk, ok = kinematics(y[k])
            value, cosine = _surface_terms(request.surface, pk, ok)
            term += w.alignment * cosine
            if 0 < k < n:
                constraints.append(value)
        cost += weight * term
    bounds = {}
    if request.enforce_joint_limits:
        lower, upper = limits or (model.lower, model.upper)
        bounds = {"lbx": np.tile(lower, n - 1), "ubx": np.tile(upper, n - 1)}
    solver = ca.nlpsol(
        "p26",
        "ipopt",
        {"x": x, "f": cost, "g": ca.vertcat(*constraints)},
        {
            "ipopt.tol": tolerance,
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.max_iter": 3000,
        },
    )
    started = time.perf_counter()
    result = solver(x0=guess.reshape(-1), lbg=0.0, ubg=0.0, **bounds)
    seconds = time.perf_counter() - started
    stats = solver.stats()
    knots = np.vstack([request.start, np.asarray(result["x"]).reshape(n - 1, nq), request.goal])
    return IpoptResult(
        knots, float(result["f"]), int(stats["iter_count"]), seconds, stats["return_status"]
    )


def solve_example_2_2_with_ipopt(partitions: int, tolerance: float = 1e-10) -> IpoptResult:
    """Example 2.2's P2.6 (Eq. 2.5.4 on S², trapezoidal rule, ÿ at the ends from ξ₀, ξₙ).

    Written out again in CasADi from Eqs. 2.3.16, 2.3.25 with the constraints ‖y_k‖² = 1 at
    the interior knots, solved by IPOPT from the geodesic guess of the example.
    """
    from wam_planner.examples import example_2_2

    n = partitions
    h = 1.0 / n
    x = ca.SX.sym("x", 3 * (n - 1))
    y = [ca.DM(example_2_2.START)] + [x[3 * k : 3 * k + 3] for k in range(n - 1)]
    y.append(ca.DM(example_2_2.GOAL))
    cost = 0
    for k in range(n + 1):
        if k == 0:
            a = 2.0 * (y[1] - y[0]) / h**2 - 2.0 * ca.DM(example_2_2.START_VELOCITY) / h
        elif k == n:
            a = 2.0 * (y[n - 1] - y[n]) / h**2 + 2.0 * ca.DM(example_2_2.GOAL_VELOCITY) / h
        else:
            a = (y[k - 1] - 2.0 * y[k] + y[k + 1]) / h**2
        tangential = ca.dot(a, a) - ca.dot(y[k], a) ** 2 / ca.dot(y[k], y[k])
        cost += (0.5 * h if k in (0, n) else h) * tangential
    constraints = [ca.dot(y[k], y[k]) - 1.0 for k in range(1, n)]
    solver = ca.nlpsol(
        "example_2_2",
        "ipopt",
        {"x": x, "f": cost, "g": ca.vertcat(*constraints)},
        {"ipopt.tol": tolerance, "ipopt.print_level": 0, "print_time": False},
    )
    times = np.linspace(0.0, 1.0, n + 1)[1:-1]
    started = time.perf_counter()
    result = solver(x0=example_2_2.geodesic(times).reshape(-1), lbg=0.0, ubg=0.0)
    seconds = time.perf_counter() - started
    stats = solver.stats()
    knots = np.vstack(
        [example_2_2.START, np.asarray(result["x"]).reshape(n - 1, 3), example_2_2.GOAL]
    )
    return IpoptResult(
        knots, float(result["f"]), int(stats["iter_count"]), seconds, stats["return_status"]
    )
