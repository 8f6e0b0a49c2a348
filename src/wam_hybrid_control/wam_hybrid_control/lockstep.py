"""A control law driving ``wam_sim.simulator.Simulator`` in one process, without ROS.

Each cycle ``k``: the law reads the simulator's state ``(q_k, q̇_k)`` (exact) and the contact
wrench at ``t_k`` (the simulator's contact forces under the torque still held, i.e. perfect
force sensing), computes ``τ_k``, which goes through the transmission as motor currents
(``Simulator.step``); the ground truth of cycle ``k`` (``q̈_k`` and the contact forces under
``τ_k``) is recorded with the reference and what the law commanded. Used by the closed-loop
tests (Eqs. 4.3.5, 4.3.24–4.3.25) and the benchmark.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wam_description import names
from wam_hybrid_control.contact import point_contact_basis
from wam_hybrid_control.hybrid_law import Reference, at_origin
from wam_sim.simulator import Simulator


@dataclass(frozen=True)
class Record:
    """Per-cycle arrays of a run (cycle index first)."""

    time: np.ndarray  # (K,)
    q: np.ndarray  # (K, nq) state at t_k
    v: np.ndarray
    acceleration: np.ndarray  # true q̈ at t_k under τ_k
    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    wrench_d: np.ndarray  # (K, 6) desired surface-on-probe wrench, moved to the base origin
    wrench: np.ndarray  # (K, 6) true contact wrench at t_k under τ_k, at the base origin
    forces: np.ndarray  # (K, m) true normal forces λ (N)
    commanded: np.ndarray  # (K, nq) the law's q̈_d + Ψ_mj (K_v ė + K_p e)
    force_feedback: np.ndarray  # (K, nq) the law's Ψ_fj K_i ∫ term (joint-space law)
    torque: np.ndarray  # (K, nq) commanded joint torque
    H: np.ndarray  # (K, nq, nq) the law's inertia
    J: np.ndarray  # (K, 6, nq) the law's Jacobian


def contact_wrench(sim: Simulator, forces: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """``Σ λᵢ [nᵢ; cᵢ × nᵢ]``: the simulator's contact forces as one wrench at the base origin
    (as ``wam/ft/contact_wrench`` gives it)."""
    if sim.environment.count == 0:
        return np.zeros(6)
    return point_contact_basis(centres, sim.dynamics.contacts.normals) @ forces


def run(sim: Simulator, law, reference: Callable[[float], Reference], cycles: int) -> Record:
    """Drive ``sim`` for ``cycles`` periods with ``law`` tracking ``reference(t)``."""
    dt = sim.config.period
    data = sim.wam.create_data()
    rows: dict[str, list] = {name: [] for name in Record.__dataclass_fields__}
    for _ in range(cycles):
        t = sim.time
        ref = reference(t)
        q, v = sim.q.copy(), sim.v.copy()
        tip = sim.wam.frame_position(q, names.TIP_FRAME, data)
        sample = sim.sample
        tau = law.torque(q, v, ref, contact_wrench(sim, sample.forces, sample.centres), dt)
        rows["H"].append(law.terms.H.copy())
        rows["J"].append(law.terms.J.copy())
        rows["commanded"].append(np.array(law.acceleration))
        rows["force_feedback"].append(np.array(getattr(law, "force_feedback", np.zeros(len(q)))))
        truth = sim.step(sim.transmission.currents_for(tau))
        wrench = contact_wrench(sim, truth.contact_forces, truth.contact_points)
        for name, value in (
            ("time", t),
            ("q", q),
            ("v", v),
            ("acceleration", truth.accelerations),
            ("q_d", ref.q),
            ("v_d", ref.v),
            ("a_d", ref.a),
            ("wrench_d", at_origin(ref.wrench, tip)),
            ("wrench", wrench),
            ("forces", truth.contact_forces),
            ("torque", tau),
        ):
            rows[name].append(value)
    return Record(**{name: np.array(values) for name, values in rows.items()})
