"""The JR3 calibration file: the payload and bias estimates ``jr3_node`` saves and loads.

A small YAML document (SI units, sensor frame), written after a successful
``wam/ft/calibrate`` and read when the node starts::

    mass: 0.2                      # kg
    mass_com: [0.0, 0.0, 0.00405]  # kg·m
    bias: [fx, fy, fz, tx, ty, tz] # N, N·m
    payload: pawn                  # the model the calibration was taken with
    samples: 5000                  # provenance of the fit
    residual_rms: [...]            # N, N·m
    condition_number: 12.3
    saved: '2026-01-01T00:00:00+00:00'

Loading validates every field (a hand-edited file is external input): a missing file is
reported as such, a malformed one raises :class:`InputError` naming the file and field.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path
from typing import Any

import yaml

from wam_description.rejections import InputError
from wam_drivers.calibration import CalibrationResult
from wam_drivers.gravity_compensation import PayloadCalibration


def save(path: Path, result: CalibrationResult, payload: str) -> None:
    """Write ``result`` to ``path`` atomically (a temporary file renamed over it)."""
    provenance = {
        "samples": result.samples,
        "residual_rms": result.residual_rms.tolist(),
        "condition_number": float(result.condition_number),
    }
    write(path, result.calibration, payload, provenance)


def write(path: Path, c: PayloadCalibration, payload: str, provenance: dict[str, Any]) -> None:
    """Write the calibration ``c`` of ``payload`` with its ``provenance`` fields to ``path``
    atomically (a temporary file renamed over it)."""
    document: dict[str, Any] = {
        "mass": c.mass,
        "mass_com": c.mass_com.tolist(),
        "bias": c.bias.tolist(),
        "payload": payload,
        **provenance,
        "saved": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(path.suffix + ".tmp")
    header = "# JR3 payload and bias calibration (thesis appendix C.3), written by jr3_node\n"
    temporary.write_text(header + yaml.safe_dump(document, sort_keys=False))
    os.replace(temporary, path)


def load(path: Path, payload: str) -> PayloadCalibration:
    """The calibration stored at ``path`` for ``payload``; :class:`InputError` if invalid."""
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise InputError(f"calibration file {path}: {err}") from None
    if not isinstance(document, dict):
        raise InputError(f"calibration file {path}: not a mapping")
    try:
        stored = document.get("payload", payload)
        if stored != payload:
            raise InputError(f"taken with the {stored!r} payload, the node has {payload!r}")
        return PayloadCalibration(float(document["mass"]), document["mass_com"], document["bias"])
    except KeyError as err:
        raise InputError(f"calibration file {path}: missing field {err}") from None
    except (InputError, TypeError, ValueError) as err:
        raise InputError(f"calibration file {path}: {err}") from None
