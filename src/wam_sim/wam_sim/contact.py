"""Frictionless point contacts of the probe with surfaces (thesis §4.2.1, §4.4, §4.5).

A contact is a sphere of radius ``r`` centred on a frame of the probe (``r = 0`` for the pawn's
tip ``wam_tip``; the dumbbell spheres ``wam_dumbbell_sphere1/2``) touching a plane through
``p_s`` with unit outward normal ``n`` (pointing into free space). Its gap is

    φ(q) = nᵀ (p(q) − p_s) − r   (≥ 0 in free space),

and, with the surface fixed, the contact's row of the joint-space constraint matrix of
Eq. 4.2.7 is ``N_jᵀ = nᵀ J_p(q)`` (``J_p`` the linear Jacobian of the sphere centre, base
axes; equal to ``Nᵀ J`` with ``N = [n; p × n]`` of Eq. 4.2.6). Its drift term of Eq. 4.2.18 is
``Ṅ_jᵀ q̇ = nᵀ J̇_p q̇``, the normal part of the centre's classical acceleration at ``q̈ = 0``.

Sign convention: ``λ`` is the normal force the surface exerts on the robot along ``+n``
(``λ ≥ 0`` for a unilateral contact); the thesis' ``α'`` (robot on environment) is ``−λ``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import pinocchio as pin

from wam_description import names
from wam_description.geometry import cross_rows
from wam_description.reference import payloads
from wam_description.rejections import InputError

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class EnvironmentType(IntEnum):
    """Values of ``wam_interfaces/ContactModel.type``."""

    NONE = 0
    PLANE = 1
    DUAL_WALLS = 2


class ContactKind(IntEnum):
    """Values of ``wam_interfaces/SetEnvironment.contact_kind``."""

    RIGID = 0
    COMPLIANT = 1


#: payload each environment needs, and the probe frames that touch its surfaces (in order)
ENVIRONMENT_PAYLOAD = {EnvironmentType.PLANE: "pawn", EnvironmentType.DUAL_WALLS: "dumbbell"}
ENVIRONMENT_FRAMES = {
    EnvironmentType.NONE: (),
    EnvironmentType.PLANE: (names.TIP_FRAME,),
    EnvironmentType.DUAL_WALLS: names.DUMBBELL_SPHERE_FRAMES,
}


@dataclass(frozen=True)
class Surface:
    """A plane through ``point`` with unit outward ``normal`` (base frame)."""

    point: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class Environment:
    """The contact environment: surfaces touched by the probe frames, and the contact law."""

    type: EnvironmentType = EnvironmentType.NONE
    surfaces: tuple[Surface, ...] = ()
    kind: ContactKind = ContactKind.RIGID
    stiffness: float = 0.0  # N/m, compliant only
    damping: float = 0.0  # N·s/m, compliant only
    frames: tuple[str, ...] = field(default=())
    radii: tuple[float, ...] = field(default=())

    @property
    def count(self) -> int:
        return len(self.surfaces)


def _surface(point, normal, index: int) -> Surface:
    point, normal = np.asarray(point, dtype=float), np.asarray(normal, dtype=float)
    if point.shape != (3,) or normal.shape != (3,):
        raise InputError(f"surface {index}: point and normal must have 3 components")
    if not (np.all(np.isfinite(point)) and np.all(np.isfinite(normal))):
        raise InputError(f"surface {index}: point and normal must be finite")
    length = float(np.linalg.norm(normal))
    if length < 1e-9:
        raise InputError(f"surface {index}: normal must be non-zero")
    if abs(length - 1.0) > 1e-3:
        raise InputError(f"surface {index}: normal must be a unit vector (|n| = {length:.6g})")
    return Surface(point, normal / length)


def make_environment(
    env_type: int,
    points,
    normals,
    payload: str,
    kind: int = ContactKind.RIGID,
    stiffness: float = 0.0,
    damping: float = 0.0,
) -> Environment:
    """Validated :class:`Environment`; raises :class:`InputError` with the reason otherwise."""
    try:
        env_type = EnvironmentType(env_type)
    except ValueError:
        raise InputError(
            f"unknown environment type {env_type}; use 0 NONE, 1 PLANE, 2 DUAL_WALLS"
        ) from None
    try:
        kind = ContactKind(kind)
    except ValueError:
        raise InputError(f"unknown contact kind {kind}; use 0 RIGID or 1 COMPLIANT") from None
    frames = ENVIRONMENT_FRAMES[env_type]
    if len(points) != len(frames) or len(normals) != len(frames):
        raise InputError(
            f"{env_type.name} needs {len(frames)} surface point(s) and normal(s), "
            f"got {len(points)} and {len(normals)}"
        )
    needed = ENVIRONMENT_PAYLOAD.get(env_type)
    if needed is not None and needed != payload:
        raise InputError(f"{env_type.name} needs the {needed} payload; the simulator has {payload}")
    if kind is ContactKind.COMPLIANT and env_type is not EnvironmentType.NONE:
        if not (np.isfinite(stiffness) and stiffness > 0.0):
            raise InputError(f"compliant contact needs stiffness > 0 N/m, got {stiffness}")
        if not (np.isfinite(damping) and damping >= 0.0):
            raise InputError(f"compliant contact needs damping >= 0 N·s/m, got {damping}")
    surfaces = tuple(
        _surface(p, n, i) for i, (p, n) in enumerate(zip(points, normals, strict=True))
    )
    spheres = payloads()["payloads"][payload]["contact_spheres"]
    radii = (0.0,) if env_type is EnvironmentType.PLANE else tuple(s["radius"] for s in spheres)
    return Environment(
        env_type, surfaces, kind, float(stiffness), float(damping), frames, radii[: len(frames)]
    )


def walls_through(centres: np.ndarray, radius: float, opening: np.ndarray) -> list[Surface]:
    """Two perpendicular walls (the "V-shape" of Fig. 4.12) touching spheres at ``centres``.

    ``centres`` (2×3) are the sphere centres, ``opening`` the unit direction in which the V
    opens (perpendicular to the beam direction ``u = (c₁ − c₂)/|c₁ − c₂|``). The wall normals
    lie in the plane of ``u`` and ``w = opening``: ``n₁ = (w − u)/√2`` and ``n₂ = (w + u)/√2``
    (perpendicular, each at 45° to the beam), so pushing the dumbbell along ``−w`` presses
    both spheres on their walls. With ``u`` and ``w`` horizontal the walls are vertical.
    """
    u = centres[0] - centres[1]
    u /= np.linalg.norm(u)
    if abs(float(u @ opening)) > 1e-9:
        raise InputError("the V's opening direction must be perpendicular to the beam")
    normals = ((opening - u) / np.sqrt(2.0), (opening + u) / np.sqrt(2.0))
    return [Surface(c - radius * n, n) for c, n in zip(centres, normals, strict=True)]


def _placement_map(local_centres: np.ndarray) -> np.ndarray:
    """``3m × 12`` matrix taking ``[vec(R); o]`` (a placement's rotation, row-major, and
    origin) to the points ``R pᵢ + o`` of the local points ``pᵢ`` (rows of ``local_centres``),
    stacked."""
    m = len(local_centres)
    blocks = np.zeros((3 * m, 12))
    for i, p in enumerate(local_centres):
        for a in range(3):
            blocks[3 * i + a, 3 * a : 3 * a + 3] = p
            blocks[3 * i + a, 9 + a] = 1.0
    return blocks


class ContactKinematics:
    """Gaps, constraint rows ``N_jᵀ`` and drifts ``Ṅ_jᵀ q̇`` of an environment's contacts.

    Preallocated for the environment; :meth:`evaluate` fills :attr:`gap` (m), :attr:`gap_rate`
    (m/s), :attr:`rows` (m×4, Eq. 4.2.7), :attr:`drift` (m/s², Eq. 4.2.18) and
    :attr:`centres` (m×3) at ``(q, q̇)`` using the Pinocchio ``data`` given. The rows are the
    contact wrenches ``Nᵢᵀ = [nᵢ; cᵢ × nᵢ]ᵀ`` (Eq. 4.2.6) times the probe's Jacobian in the
    WORLD convention: a few small products per call, which is what a 1 kHz step can afford.
    """

    def __init__(self, model: pin.Model, environment: Environment) -> None:
        self.model = model
        self.environment = environment
        self.frame_ids = [model.getFrameId(f) for f in environment.frames]
        m = environment.count
        self.normals = np.array([s.normal for s in environment.surfaces]).reshape(m, 3)
        self.normals.setflags(write=False)  # shared by every cycle's ground truth
        #: the impulses of a cycle without impacts (read-only, shared)
        self.no_impulses = np.zeros(m)
        self.no_impulses.setflags(write=False)
        self.offsets = np.array(
            [
                s.normal @ s.point + r
                for s, r in zip(environment.surfaces, environment.radii, strict=True)
            ]
        )
        self._offsets = self.offsets.tolist()
        self._parent = self._common_parent(model)
        # the centres in the parent joint's frame
        local_centres = np.array(
            [model.frames[f].placement.translation for f in self.frame_ids]
        ).reshape(m, 3)
        # The points [vec(R), o, c̈₁ … c̈_m, 1] (the parent joint's placement, the centres'
        # accelerations at q̈ = 0, a 1) map in one product to the terms [c₁ … c_m,
        # N₁ᵀ … N_mᵀ, φ, Ṅ_jᵀ q̇]: the centres cᵢ = R pᵢ + o, the contact wrenches
        # Nᵢᵀ = [nᵢ; cᵢ × nᵢ]ᵀ (Eq. 4.2.6), whose products with the frames' Jacobian in the
        # WORLD convention are the rows N_jᵀ, the gaps φᵢ = nᵢᵀ cᵢ − offsetᵢ and the drifts
        # nᵢᵀ c̈ᵢ. The terms end with φ̇ = N_jᵀ q̇.
        self._points = np.ones(12 + 3 * m + 1)
        self._rotation = self._points[:9].reshape(3, 3)
        self._origin = self._points[9:12]
        self._accelerations = self._points[12:-1].reshape(m, 3)
        centres = _placement_map(local_centres)
        point_map = np.zeros((12 * m, len(self._points)))
        point_map[: 3 * m, :12] = centres
        for i, (n, offset) in enumerate(zip(self.normals, self.offsets, strict=True)):
            centre = centres[3 * i : 3 * i + 3]
            point_map[3 * m + 6 * i : 3 * m + 6 * i + 3, -1] = n
            point_map[3 * m + 6 * i + 3 : 3 * m + 6 * i + 6, :12] = pin.skew(n).T @ centre
            point_map[9 * m + i, :12], point_map[9 * m + i, -1] = n @ centre, -offset
            point_map[10 * m + i, 12 + 3 * i : 15 + 3 * i] = n
        self._point_map = point_map[: 11 * m]
        self._terms = np.zeros(12 * m)
        self.centres = self._terms[: 3 * m].reshape(m, 3)
        self._wrench_rows = self._terms[3 * m : 9 * m].reshape(m, 6)
        self._mapped = self._terms[: 11 * m]
        self._data: pin.Data | None = None
        self._placement = self._jacobian = np.zeros(0)
        self.rows = np.zeros((m, model.nv))
        #: [φ; Ṅ_jᵀ q̇; φ̇] in one vector (for linear combinations of all three)
        self.state = self._terms[9 * m :]
        self.gap, self.drift, self.gap_rate = (self.state[k * m : (k + 1) * m] for k in range(3))

    @property
    def count(self) -> int:
        return len(self.frame_ids)

    def _common_parent(self, model: pin.Model) -> int:
        """The frames' parent joint. The frames' Jacobian in the WORLD convention is
        ``data.J`` (filled by ``computeAllTerms``) as they share a parent joint that every
        joint supports: the WAM's serial chain with the contact spheres on the probe."""
        parents = {model.frames[f].parentJoint for f in self.frame_ids}
        if len(parents) > 1 or any(len(model.supports[j]) != model.njoints for j in parents):
            raise ValueError(
                f"contact frames {self.environment.frames} must share a parent joint at the "
                "end of the chain"
            )
        return parents.pop() if parents else 0

    def _bind(self, data: pin.Data) -> None:
        """Views of ``data``'s Jacobian and parent joint placement (``computeAllTerms``
        refills them in place)."""
        placement = data.oMi[self._parent]
        self._data, self._jacobian = data, data.J
        self._placement = (placement.rotation, placement.translation)

    def evaluate(self, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        """Also leaves ``data`` as :func:`pinocchio.computeAllTerms` at ``(q, q̇)`` does (``H``,
        ``C`` and the kinematics), ready for the KKT solve of ``pinocchio.forwardDynamics``."""
        model = self.model
        pin.computeAllTerms(model, data, q, v)
        if data is not self._data:
            self._bind(data)
        self._rotation[...], self._origin[...] = self._placement
        for i, fid in enumerate(self.frame_ids):
            self._accelerations[i] = pin.getFrameClassicalAcceleration(
                model, data, fid, LOCAL_WORLD_ALIGNED
            ).linear
        self._point_map.dot(self._points, out=self._mapped)
        self._wrench_rows.dot(self._jacobian, out=self.rows)
        self.rows.dot(v, out=self.gap_rate)

    def gaps_at(self, data: pin.Data, q: np.ndarray) -> list[float]:
        """Gaps ``φ`` (m) at ``q`` by forward kinematics only (cheaper than :meth:`evaluate`;
        leaves :attr:`gap` and :attr:`centres` unchanged). Python floats: at most two."""
        model = self.model
        pin.forwardKinematics(model, data, q)
        return [
            float(n.dot(pin.updateFramePlacement(model, data, f).translation)) - offset
            for n, f, offset in zip(self.normals, self.frame_ids, self._offsets, strict=True)
        ]

    def wrench_at_centres(self, forces: np.ndarray) -> np.ndarray:
        """``Σᵢ λᵢ Nᵢ`` (Eq. 4.2.6) through the centres last evaluated, as ``[f; τ]`` at the
        base origin, base axes (zero without contacts)."""
        return forces.dot(self._wrench_rows)

    def wrench(self, forces: np.ndarray, centres: np.ndarray) -> pin.Force:
        """``Σᵢ λᵢ Nᵢ`` with ``Nᵢ = [nᵢ; cᵢ × nᵢ]`` (Eq. 4.2.6): the contact forces ``λ`` acting
        through the centres ``c``, as one wrench ``[f; τ]`` at the base origin, base axes."""
        rows = np.hstack([self.normals, cross_rows(np.reshape(centres, (-1, 3)), self.normals)])
        return pin.Force(np.asarray(forces).dot(rows))
