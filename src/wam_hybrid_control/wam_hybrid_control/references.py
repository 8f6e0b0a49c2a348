"""Hybrid references that comply with a contact model (Eqs. 4.3.22–4.3.23).

A joint reference on the contact manifold ``φᵢ(q) = nᵢᵀ pᵢ(q) − dᵢ = 0`` (one row per point
contact): the caller moves some joints freely, the others (as many as contacts) are solved by
Newton's method on ``φ(q) = 0``, and velocities and accelerations by differentiating the
constraint, ``N_jᵀ q̇ = 0`` and ``N_jᵀ q̈ + Ṅ_jᵀ q̇ = 0`` (Eqs. 4.2.7, 4.2.18). The desired wrench
is ``Σ λᵢ [nᵢ; (pᵢ − p_tip) × nᵢ]`` (Eq. 4.2.6, surface on probe, moment about the tip as
``Reference`` takes it), so ``Jᵀ ŵ_d ∈ 𝒩_j`` (Eq. 4.3.23).
Used to exercise the controller without the planner (tests, benchmark).
"""

from __future__ import annotations

import numpy as np

from wam_description import names
from wam_description.model import WamModel
from wam_hybrid_control.contact import point_contact_basis
from wam_hybrid_control.hybrid_law import PointContacts, Reference

NEWTON_TOLERANCE = 1e-13  # m
NEWTON_ITERATIONS = 30


class ConstrainedReference:
    """Joint references keeping ``contacts`` on planes through ``surface_points``: the contact
    frames' origins (sphere centres) stay ``radii`` above the planes (default 0, a point tip)."""

    def __init__(
        self,
        wam: WamModel,
        contacts: PointContacts,
        surface_points: np.ndarray,
        solved_joints: tuple[int, ...],
        radii: tuple[float, ...] = (),
    ) -> None:
        if len(solved_joints) != len(contacts.frames):
            raise ValueError("solve one joint per contact")
        self.wam = wam
        self.contacts = contacts
        radii = np.zeros(len(contacts.frames)) if len(radii) == 0 else np.asarray(radii)
        normals, points = contacts.normals, np.atleast_2d(surface_points)
        self.offsets = np.einsum("ij,ij->i", normals, points) + radii
        self.solved = list(solved_joints)
        self.free = [j for j in range(wam.nq) if j not in solved_joints]
        self.data = wam.create_data()

    def _gap_rows_drift(self, q: np.ndarray, v: np.ndarray):
        wam, data, normals = self.wam, self.data, self.contacts.normals
        points = np.array([wam.frame_position(q, f, data) for f in self.contacts.frames])
        gaps = np.einsum("ij,ij->i", normals, points) - self.offsets
        rows = np.array(
            [
                n @ wam.frame_jacobian(q, f, data=data)[:3]
                for n, f in zip(normals, self.contacts.frames, strict=True)
            ]
        )
        drift = np.array(
            [
                n @ wam.frame_acceleration_drift(q, v, f, data)
                for n, f in zip(normals, self.contacts.frames, strict=True)
            ]
        )
        return points, gaps, rows, drift

    def project(self, q: np.ndarray) -> np.ndarray:
        """``q`` with the solved joints moved so that every gap is zero (Newton)."""
        q = np.array(q, dtype=float)
        zero = np.zeros_like(q)
        for _ in range(NEWTON_ITERATIONS):
            _, gaps, rows, _ = self._gap_rows_drift(q, zero)
            if np.max(np.abs(gaps)) < NEWTON_TOLERANCE:
                return q
            q[self.solved] -= np.linalg.solve(rows[:, self.solved], gaps)
        raise ValueError("the contact points cannot reach the surfaces near this configuration")

    def sample(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, forces: np.ndarray) -> Reference:
        """The reference whose free joints have ``q, q̇, q̈`` as given (the solved joints' entries
        are initial guesses / ignored) and whose contacts carry normal ``forces`` (N)."""
        q = self.project(q)
        v, a = np.array(v, dtype=float), np.array(a, dtype=float)
        s, f = self.solved, self.free
        _, _, rows, _ = self._gap_rows_drift(q, v)
        v[s] = -np.linalg.solve(rows[:, s], rows[:, f] @ v[f])
        points, _, rows, drift = self._gap_rows_drift(q, v)
        a[s] = -np.linalg.solve(rows[:, s], rows[:, f] @ a[f] + drift)
        tip = self.wam.frame_position(q, names.TIP_FRAME, self.data)
        relative = point_contact_basis(points - tip, self.contacts.normals)
        return Reference(q, v, a, relative @ np.asarray(forces, dtype=float))
