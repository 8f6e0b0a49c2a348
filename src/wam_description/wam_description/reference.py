"""The WAM's reference numbers: ``config/wam4.yaml`` and ``config/payloads.yaml``.

These two files are the one source of truth for the robot. ``wam4.yaml`` is Barrett's data
(kinematics, inertias, transmission, limits; its sources and conventions are described in
``config/wam4_README.md``); ``payloads.yaml`` describes the JR3 sensor and the two probes.
Everything else (the URDF, the Pinocchio model, the transmission) is built from them.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

PACKAGE = "wam_description"


def data_dir(kind: str) -> Path:
    """Installed ``share/wam_description/<kind>``, or the source folder when run from source."""
    source = Path(__file__).resolve().parents[1] / kind
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE)) / kind


@cache
def wam4() -> dict[str, Any]:
    """The parsed ``wam4.yaml`` (read once per process)."""
    return yaml.safe_load((data_dir("config") / "wam4.yaml").read_text())


@cache
def payloads() -> dict[str, Any]:
    """The parsed ``payloads.yaml`` (read once per process)."""
    return yaml.safe_load((data_dir("config") / "payloads.yaml").read_text())


def payload_names() -> tuple[str, ...]:
    return tuple(payloads()["payloads"])


def dh_rows() -> list[dict[str, float]]:
    """Standard (distal) DH rows ``a, alpha, d, theta_offset`` of joints 1..4."""
    return wam4()["kinematics"]["dh"]


def tool_row() -> dict[str, float]:
    """The fixed DH-form transform frame 4 → tool plate (``kinematics.tool_frame.chosen``)."""
    return wam4()["kinematics"]["tool_frame"]["chosen"]


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """A = Rz(theta) Tz(d) Tx(a) Rx(alpha), the standard DH link transform (4x4)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def gravity() -> np.ndarray:
    return np.asarray(wam4()["gravity"]["vector_world"], dtype=float)
