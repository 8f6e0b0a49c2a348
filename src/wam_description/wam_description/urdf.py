"""Generate the WAM URDF from the reference numbers (``wam4.yaml``, ``payloads.yaml``).

Frames follow the recipe of ``config/wam4_README.md`` §3: each standard DH transform is split
as ``A_i = Rz(q_i) · B_i`` with ``B_i = Tz(d_i) Tx(a_i) Rx(alpha_i)``. URDF joint ``wam_j{i+1}``
sits at ``B_i`` in link ``wam_link{i}``'s frame and turns about its z axis, so the URDF frame
of link i is DH frame i times ``B_i⁻¹``. Link inertias, given in DH frame i, are placed through
``B_i``. After link 4 come the tool plate (``B_4 · T_tool``), the JR3 sensor (its robot-side
half is rigid with link 4), the probe beyond the sensing reference, the tip ``wam_tip`` and,
for the dumbbell, one frame per contact sphere.

Run ``generate_urdf`` (console script) to rewrite ``urdf/wam_<payload>.urdf``; a test checks the
committed files are up to date.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from wam_description import names
from wam_description.reference import (
    data_dir,
    dh_rows,
    dh_transform,
    payload_names,
    payloads,
    tool_row,
    wam4,
)

# Radius (m) of the tubes drawn for the arm links (display only).
_LINK_RADIUS = 0.06


def _rpy(rotation: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (URDF convention R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = np.arctan2(-rotation[2, 0], np.hypot(rotation[0, 0], rotation[1, 0]))
    roll = np.arctan2(rotation[2, 1], rotation[2, 2])
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    return np.array([roll, pitch, yaw])


def _num(value: float) -> str:
    """Shortest text that reads back as exactly ``value``."""
    value = float(value)
    return repr(0.0 if abs(value) < 1e-15 else value)


def _fmt(values: np.ndarray | list[float]) -> str:
    return " ".join(_num(v) for v in np.asarray(values, dtype=float))


def _origin(parent: ET.Element, transform: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(transform[:3, 3]), rpy=_fmt(_rpy(transform[:3, :3])))


def _inertial(parent: ET.Element, mass: float, transform: np.ndarray, inertia: np.ndarray) -> None:
    """<inertial>: mass, COM frame ``transform`` (axes of ``inertia``), inertia about the COM."""
    inertial = ET.SubElement(parent, "inertial")
    _origin(inertial, transform)
    ET.SubElement(inertial, "mass", value=_num(mass))
    keys = {
        "ixx": (0, 0),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyy": (1, 1),
        "iyz": (1, 2),
        "izz": (2, 2),
    }
    ET.SubElement(inertial, "inertia", {k: _num(inertia[i, j]) for k, (i, j) in keys.items()})


def _fixed_joint(robot: ET.Element, name: str, parent: str, child: str, tf: np.ndarray) -> None:
    joint = ET.SubElement(robot, "joint", name=name, type="fixed")
    _origin(joint, tf)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)


def _translation(p: list[float]) -> np.ndarray:
    tf = np.eye(4)
    tf[:3, 3] = p
    return tf


def part_inertia(part: dict) -> np.ndarray:
    """Inertia about its centre of a solid cylinder (along z; x for ``cylinder_x``) or sphere."""
    m, r = part["mass"], part["radius"]
    if part["shape"] == "sphere":
        return np.eye(3) * 0.4 * m * r**2
    axial, transverse = 0.5 * m * r**2, m * (3 * r**2 + part["length"] ** 2) / 12.0
    axis = {"cylinder": 2, "cylinder_x": 0}[part["shape"]]
    diag = np.full(3, transverse)
    diag[axis] = axial
    return np.diag(diag)


def combine_parts(parts: list[dict]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it of rigid parts (parallel-axis theorem)."""
    masses = np.array([p["mass"] for p in parts])
    centers = np.array([p["center"] for p in parts], dtype=float)
    mass = masses.sum()
    com = masses @ centers / mass
    inertia = np.zeros((3, 3))
    for part, m, c in zip(parts, masses, centers, strict=True):
        d = c - com
        inertia += part_inertia(part) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return float(mass), com, inertia


def _b_transform(row: dict) -> np.ndarray:
    """B_i = Tz(d) Tx(a) Rx(alpha): the q-independent part of DH row ``row``."""
    return dh_transform(row["a"], row["alpha"], row["d"], row.get("theta_offset", 0.0))


def build_urdf(payload: str) -> str:
    """The URDF (XML text) of the 4-DOF WAM carrying the JR3 sensor and probe ``payload``."""
    if payload not in payload_names():
        raise ValueError(f"unknown payload {payload!r}; choose one of {payload_names()}")
    ref = wam4()
    limits, links = ref["limits"], ref["dynamics"]["links"]
    robot = ET.Element("robot", name=f"wam4_{payload}")
    ET.SubElement(robot, "link", name=names.BASE_FRAME)
    parent, parent_b = names.BASE_FRAME, np.eye(4)
    for i, (row, link) in enumerate(zip(dh_rows(), links, strict=True)):
        child = names.LINK_FRAMES[i]
        joint = ET.SubElement(robot, "joint", name=names.JOINT_NAMES[i], type="revolute")
        _origin(joint, parent_b)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(
            joint,
            "limit",
            lower=_num(limits["position"]["lower"][i]),
            upper=_num(limits["position"]["upper"][i]),
            effort=_num(limits["torque"]["derived_joint_level_single_joint"]["cable_limited"][i]),
            velocity=_num(limits["velocity"]["derived_no_load_joint_speed"]["joint"][i]),
        )
        damping = ref["dynamics"]["friction"]["derived_joint_viscous_diag"][i]
        ET.SubElement(joint, "dynamics", damping=_num(damping), friction="0")
        b = _b_transform(row)
        body = ET.SubElement(robot, "link", name=child)
        com_frame = b @ _translation(link["com"])
        _inertial(body, link["mass"], com_frame, np.asarray(link["inertia"], dtype=float))
        _link_geometry(body, b[:3, 3] if i < 3 else (b @ _tool_transform())[:3, 3])
        parent, parent_b = child, b
    _add_end_effector(robot, payload, parent_b)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _tool_transform() -> np.ndarray:
    tool = tool_row()
    return dh_transform(tool["a"], tool["alpha"], tool["d"], tool["theta"])


def _segment_transform(end: np.ndarray) -> tuple[np.ndarray, float]:
    """Frame at the middle of the segment 0 → ``end`` with z along it, and its length."""
    length = float(np.linalg.norm(end))
    z = end / length
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    tf = np.eye(4)
    tf[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    tf[:3, 3] = end / 2
    return tf, length


def _shape(parent: ET.Element, kind: str, transform: np.ndarray, geometry: ET.Element) -> None:
    element = ET.SubElement(parent, kind)
    _origin(element, transform)
    element.append(geometry)


def _geometry(tag: str, **size: float) -> ET.Element:
    geometry = ET.Element("geometry")
    ET.SubElement(geometry, tag, {k: _num(v) for k, v in size.items()})
    return geometry


def _link_geometry(body: ET.Element, next_joint: np.ndarray) -> None:
    """Visual and collision shapes of an arm link: a joint housing and a tube to the next joint.

    Simple primitives sized to the WAM's links (for display and coarse collision checks only;
    the dynamics use the inertial data).
    """
    for kind in ("visual", "collision"):
        _shape(body, kind, np.eye(4), _geometry("sphere", radius=_LINK_RADIUS))
        if np.linalg.norm(next_joint) > 1e-9:
            tf, length = _segment_transform(next_joint)
            _shape(body, kind, tf, _geometry("cylinder", radius=_LINK_RADIUS, length=length))


def _part_geometry(body: ET.Element, parts: list[dict]) -> None:
    """Visual and collision shapes of rigid parts (cylinders along z or x, spheres)."""
    along_x = np.eye(4)
    along_x[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    for kind in ("visual", "collision"):
        for part in parts:
            tf = _translation(part["center"])
            if part["shape"] == "sphere":
                geometry = _geometry("sphere", radius=part["radius"])
            else:
                geometry = _geometry("cylinder", radius=part["radius"], length=part["length"])
                if part["shape"] == "cylinder_x":
                    tf = tf @ along_x
            _shape(body, kind, tf, geometry)


def _add_end_effector(robot: ET.Element, payload: str, b4: np.ndarray) -> None:
    _fixed_joint(
        robot,
        "wam_tool_plate_joint",
        names.LINK_FRAMES[3],
        names.TOOL_PLATE_FRAME,
        b4 @ _tool_transform(),
    )
    ET.SubElement(robot, "link", name=names.TOOL_PLATE_FRAME)
    sensor = payloads()["jr3_sensor"]
    _fixed_joint(
        robot,
        "jr3_sensor_joint",
        names.TOOL_PLATE_FRAME,
        names.SENSOR_FRAME,
        _translation(sensor["offset_from_tool_plate"]),
    )
    _rigid_body(robot, names.SENSOR_FRAME, sensor["robot_side"]["parts"])
    spec = payloads()["payloads"][payload]
    _fixed_joint(robot, "wam_probe_joint", names.SENSOR_FRAME, names.PROBE_FRAME, np.eye(4))
    _rigid_body(robot, names.PROBE_FRAME, spec["parts"])
    _fixed_joint(
        robot, "wam_tip_joint", names.PROBE_FRAME, names.TIP_FRAME, _translation(spec["tip"])
    )
    ET.SubElement(robot, "link", name=names.TIP_FRAME)
    for frame, sphere in zip(names.DUMBBELL_SPHERE_FRAMES, spec["contact_spheres"], strict=False):
        _fixed_joint(
            robot, frame + "_joint", names.PROBE_FRAME, frame, _translation(sphere["center"])
        )
        ET.SubElement(robot, "link", name=frame)


def _rigid_body(robot: ET.Element, name: str, parts: list[dict]) -> None:
    mass, com, inertia = combine_parts(parts)
    body = ET.SubElement(robot, "link", name=name)
    _inertial(body, mass, _translation(list(com)), inertia)
    _part_geometry(body, parts)


def urdf_path(payload: str) -> Path:
    """Installed (or source) ``urdf/wam_<payload>.urdf``."""
    return data_dir("urdf") / f"wam_{payload}.urdf"


def run(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description="Write urdf/wam_<payload>.urdf from the reference")
    parser.add_argument(
        "--output-dir", type=Path, default=Path(__file__).resolve().parents[1] / "urdf"
    )
    args = parser.parse_args(argv)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    for payload in payload_names():
        path = args.output_dir / f"wam_{payload}.urdf"
        path.write_text(build_urdf(payload))
        print(f"wrote {path}")


def main() -> None:
    from wam_description.node_support import run_script

    run_script(run)
