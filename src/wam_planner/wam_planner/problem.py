"""The constrained variational problem P2.5 and the derivative contract of its terms.

A problem is a curve y: [t₀, tₙ] → ℝᵖ with boundary positions and velocities (Eq. 2.3.2),
the Lagrangian L₁(t, y, ẏ) + L₂(t, y, ÿ) (Eq. 2.3.1), holonomic equality constraints
Cᵢ(y) = 0 (Eq. 2.3.3) and inequality constraints C′ⱼ(y) < 0 (§2.4.1, Eq. 2.4.7).

Every term is evaluated on a batch of N points at once and returns its value, gradient and
Hessian (a :class:`Derivatives`), exactly — the Newton iteration needs the exact Hessian:

* a Lagrangian term ``term(t (N,), y (N, p), z (N, p))`` with z = ẏ for L₁ and z = ÿ for L₂
  returns value (N,), gradient (N, 2p) and Hessian (N, 2p, 2p) in the variables (y, z);
* a constraint ``constraint(y (N, p))`` returns value (N,), gradient (N, p), Hessian (N, p, p).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray


class Derivatives(NamedTuple):
    """Value, gradient and Hessian of a term on a batch of points."""

    value: NDArray
    gradient: NDArray
    hessian: NDArray


class LagrangianTerm(Protocol):
    def __call__(self, t: NDArray, y: NDArray, z: NDArray) -> Derivatives: ...


class Constraint(Protocol):
    def __call__(self, y: NDArray) -> Derivatives: ...


class ConstraintViolationError(ValueError):
    """A boundary point violates an equality or inequality constraint."""


def sum_derivatives(parts: Sequence[Derivatives]) -> Derivatives:
    """Σ of several terms evaluated on the same batch."""
    return Derivatives(
        sum(d.value for d in parts),
        sum(d.gradient for d in parts),
        sum(d.hessian for d in parts),
    )


@dataclass
class VariationalProblem:
    """P2.5: minimise ∫ L₁(t, y, ẏ) + L₂(t, y, ÿ) dt s.t. Cᵢ(y) = 0, C′ⱼ(y) < 0, Eq. 2.3.2.

    ``velocity_terms`` are summed into L₁ (midpoint rule, Eq. 2.3.24), ``acceleration_terms``
    into L₂ (trapezoidal rule, Eq. 2.3.25). Empty term lists contribute nothing.
    """

    t0: float
    tn: float
    y0: NDArray
    yn: NDArray
    xi0: NDArray
    xin: NDArray
    velocity_terms: list[LagrangianTerm] = field(default_factory=list)
    acceleration_terms: list[LagrangianTerm] = field(default_factory=list)
    equalities: list[Constraint] = field(default_factory=list)
    inequalities: list[Constraint] = field(default_factory=list)
    # what y₀, yₙ must satisfy instead of ``inequalities`` (None: the same), e.g. the joint
    # limits when the knots' bounds are tightened inside them (the ends are data, not knots)
    end_inequalities: list[Constraint] | None = None

    def __post_init__(self) -> None:
        self.y0, self.yn, self.xi0, self.xin = (
            np.asarray(v, dtype=float).reshape(-1) for v in (self.y0, self.yn, self.xi0, self.xin)
        )
        p = self.y0.size
        for name in ("yn", "xi0", "xin"):
            if getattr(self, name).size != p:
                raise ValueError(f"{name} has {getattr(self, name).size} entries, y0 has {p}")
        if not all(np.all(np.isfinite(v)) for v in (self.y0, self.yn, self.xi0, self.xin)):
            raise ValueError("boundary values must be finite")
        if not (np.isfinite(self.t0) and np.isfinite(self.tn) and self.tn > self.t0):
            raise ValueError(f"need finite t0 < tn, got t0={self.t0}, tn={self.tn}")

    @property
    def dimension(self) -> int:
        """p, the dimension of y."""
        return self.y0.size

    def check_boundary(self, tolerance: float) -> None:
        """Raise :class:`ConstraintViolationError` if y₀ or yₙ violates a constraint.

        Equalities must hold within ``tolerance``; inequalities (``end_inequalities`` if
        given) must satisfy C′ ≤ 0.
        """
        ends = np.vstack([self.y0, self.yn])
        for i, constraint in enumerate(self.equalities):
            value = constraint(ends).value
            for label, v in zip(("start", "goal"), value, strict=True):
                if abs(v) > tolerance:
                    raise ConstraintViolationError(
                        f"{label} violates equality constraint {i} by {abs(v):.3g} "
                        f"(tolerance {tolerance:.3g})"
                    )
        inequalities = self.inequalities if self.end_inequalities is None else self.end_inequalities
        for j, constraint in enumerate(inequalities):
            value = constraint(ends).value
            for label, v in zip(("start", "goal"), value, strict=True):
                if v > 0.0:
                    raise ConstraintViolationError(
                        f"{label} violates inequality constraint {j} by {v:.3g}"
                    )
