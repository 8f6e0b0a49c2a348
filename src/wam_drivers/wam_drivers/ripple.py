"""Motor torque ripple (thesis §C.1): the ripple table, its file, its identification.

Eq. C.1.1 models the ripple of a brushless motor as ``τ_ripple = f₁(θ) I + f₂(θ)``: ``f₁`` the
electromagnetic torque fluctuation (N·m/A, load dependent), ``f₂`` the cogging torque (N·m),
``θ`` the rotor angle, ``I`` the drive current. A :class:`RippleTable` holds both per motor,
indexed by the rotor position in encoder counts, ``⌊θ / δ⌋ mod counts_per_revolution``
(``δ = 2π / counts_per_revolution``; ``θ`` the homed motor angle ``m = j2mp · q`` the driver
knows, ``wam_drivers.homing``, so a table is valid for the home pose it was taken with).

Identification: both procedures of §C.1 reduce a run to a ripple curve over one revolution
per load (:class:`RippleCurve`: ripple and mean current per count, a least-squares Fourier
series over the rotor angle, :func:`periodic_fit`); curves at two or more
current levels give ``f₁`` and ``f₂`` per count by least squares (:func:`separate`).

* Barrett's table method (:func:`hold_curve`): the steady-state torque needed to hold the
  motor at each position, in both directions, averaged (Coulomb friction changes sign with the
  direction and cancels) and filtered (harmonics up to a limit, :func:`periodic_fit`).
  *Adaptation to the WAM:* the motors drive links, so the holding torque is taken beyond the
  model's gravity (motor level), and its mean over the revolution, which holds any remaining
  load, is removed: the ripple is taken as the zero-mean part. "Unloaded" becomes "at the
  load the pose gives": poses with different gravity loads are the current levels.
* The thesis' open-loop method (:func:`acceleration_curve`, steps 2–4): a constant torque,
  the recorded position differentiated, Gaussian-filtered (``scipy.ndimage.gaussian_filter1d``),
  differentiated again and multiplied by the inertia. *Adaptation to the WAM:* the "nominal
  motor inertia" is the inertia the motor drives with the other three motors held, the
  diagonal element ``(m2jpᵀ H(q) m2jp)ᵢᵢ`` of the motor-space inertia (rotor, drive train and
  links, ``wam_description.model``); the constant torque comes on top of the model's gravity;
  the slow part of the acceleration (friction, load changes) is removed by a wide Gaussian in
  time before the acceleration is fitted over the rotor angle. Step 5, the iteration with a
  fraction fed forward, is :func:`iterate_curve`: the curve of the next run, made with the
  compensation on, is the residual ripple, which falls by ``(1 − fraction)`` per iteration
  when the inertia is right.
"""

from __future__ import annotations

import datetime
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d

from wam_description.rejections import InputError

FORMAT: Final = "wam_drivers/ripple_table"
VERSION: Final = 1
METHODS: Final = ("table", "iterative")


@dataclass(frozen=True)
class RippleTable:
    """``f₁`` (N·m/A) and ``f₂`` (N·m) of Eq. C.1.1 per motor and rotor count.

    ``fluctuation`` and ``cogging`` have shape ``(motors, counts_per_revolution)``;
    ``metadata`` records method, date and parameters (stored in the file).
    """

    fluctuation: NDArray
    cogging: NDArray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        f1, f2 = np.asarray(self.fluctuation, dtype=float), np.asarray(self.cogging, dtype=float)
        if f1.ndim != 2 or f1.shape != f2.shape or f1.shape[1] < 2:
            raise InputError(
                f"ripple table: fluctuation {f1.shape} and cogging {f2.shape} must both be "
                "(motors, counts_per_revolution)"
            )
        if not (np.all(np.isfinite(f1)) and np.all(np.isfinite(f2))):
            raise InputError("ripple table: non-finite values")
        object.__setattr__(self, "fluctuation", f1)
        object.__setattr__(self, "cogging", f2)
        object.__setattr__(self, "_rows", np.arange(f1.shape[0]))

    @property
    def motors(self) -> int:
        return self.fluctuation.shape[0]

    @property
    def counts_per_revolution(self) -> int:
        return self.fluctuation.shape[1]

    def indices(self, motor_angles: NDArray) -> NDArray:
        """Rotor positions (counts in [0, counts_per_revolution)) of motor angles (rad)."""
        n = self.counts_per_revolution
        return np.floor(np.asarray(motor_angles) * (n / (2.0 * math.pi))).astype(np.int64) % n

    def ripple(self, motor_angles: NDArray, currents: NDArray) -> NDArray:
        """Eq. C.1.1, ``f₁(θ) I + f₂(θ)`` (N·m), for one angle and current per motor."""
        i = self.indices(motor_angles)
        return self.fluctuation[self._rows, i] * currents + self.cogging[self._rows, i]

    def compensated_torques(
        self, motor_angles: NDArray, motor_torques: NDArray, torque_constant: float
    ) -> NDArray:
        """Motor torques ``K_t I`` to command so the motors give ``motor_torques`` with ripple.

        The current solves ``K_t I + f₁(θ) I + f₂(θ) = τ_m``: ``I = (τ_m − f₂)/(K_t + f₁)``
        (the predicted ripple subtracted from the command, at the current that results).
        """
        i = self.indices(motor_angles)
        f1, f2 = self.fluctuation[self._rows, i], self.cogging[self._rows, i]
        return torque_constant * (motor_torques - f2) / (torque_constant + f1)

    def save(self, path: Path) -> None:
        """Write the table and its metadata as ``.npz`` (arrays plus a JSON metadata string)."""
        metadata = {
            "format": FORMAT,
            "version": VERSION,
            "motors": self.motors,
            "counts_per_revolution": self.counts_per_revolution,
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            **{k: v for k, v in self.metadata.items() if k not in ("format", "version")},
        }
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as file:
            np.savez_compressed(
                file,
                fluctuation=self.fluctuation,
                cogging=self.cogging,
                metadata=np.array(json.dumps(metadata)),
            )


def load(path: Path, motors: int, counts_per_revolution: int) -> RippleTable:
    """The table stored at ``path``; :class:`InputError` naming the file and the fault for a
    missing or unreadable file, another format, motor count or counts per revolution, or
    non-finite values."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            arrays = {k: data[k] for k in ("fluctuation", "cogging", "metadata")}
    except KeyError as err:
        raise InputError(f"ripple table {path}: missing {err}") from None
    except (OSError, ValueError, EOFError) as err:
        raise InputError(f"ripple table {path}: unreadable ({err})") from None
    try:
        metadata = json.loads(str(arrays["metadata"]))
        if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
            raise InputError(f"not a {FORMAT} file")
        if metadata.get("version") != VERSION:
            raise InputError(f"version {metadata.get('version')}, expected {VERSION}")
        if metadata.get("method") not in METHODS:
            raise InputError(f"method {metadata.get('method')!r}, expected one of {METHODS}")
        table = RippleTable(arrays["fluctuation"], arrays["cogging"], metadata)
        stored = (metadata.get("motors"), metadata.get("counts_per_revolution"))
        if stored != (table.motors, table.counts_per_revolution):
            raise InputError(f"metadata says {stored}, arrays are {table.fluctuation.shape}")
        if table.motors != motors:
            raise InputError(f"{table.motors} motors, the driver has {motors}")
        if table.counts_per_revolution != counts_per_revolution:
            raise InputError(
                f"{table.counts_per_revolution} counts per revolution, the encoders have "
                f"{counts_per_revolution}"
            )
    except (InputError, ValueError, TypeError) as err:
        reason = str(err).removeprefix("ripple table: ")
        raise InputError(f"ripple table {path}: {reason}") from None
    return table


# --- identification ---------------------------------------------------------------------
@dataclass(frozen=True)
class RippleCurve:
    """One motor's ripple over one revolution at one load: ``ripple`` (N·m) and the mean
    ``current`` (A) per count (both ``(counts_per_revolution,)``)."""

    ripple: NDArray
    current: NDArray


def periodic_fit(
    motor_angles: NDArray, values: NDArray, counts_per_revolution: int, harmonics: int
) -> NDArray:
    """The least-squares Fourier series of ``values`` over the rotor angle, harmonics
    0..``harmonics`` per revolution, at the centre of every count: averages over revolutions
    and directions, interpolates between samples and low-pass filters in ``θ`` in one step."""
    theta = np.asarray(motor_angles, dtype=float)
    if theta.size < 2 * harmonics + 1:
        raise InputError(f"{theta.size} samples cannot fix {harmonics} harmonics")
    h = np.arange(1, harmonics + 1)
    basis = lambda a: np.hstack(  # noqa: E731
        [np.ones((a.size, 1)), np.cos(np.outer(a, h)), np.sin(np.outer(a, h))]
    )
    coefficients, *_ = np.linalg.lstsq(basis(theta), np.asarray(values, dtype=float), rcond=None)
    n = counts_per_revolution
    return basis((np.arange(n) + 0.5) * (2.0 * math.pi / n)) @ coefficients


def hold_curve(
    directions: list[tuple[NDArray, NDArray, NDArray]],
    counts_per_revolution: int,
    harmonics: int,
) -> RippleCurve:
    """Barrett's table method for one motor at one load.

    ``directions``: per sweep direction (forward and reverse), the hold angles (rad), the
    mean torque needed to hold there beyond the model's gravity (N·m, motor level) and the
    mean current (A). The holding torque cancels the ripple, ``u = −τ_ripple + load``; both
    directions are fitted together (averaged: Coulomb friction changes sign with the
    direction), filtered to ``harmonics`` per revolution, and the mean (the load) removed.
    """
    n = counts_per_revolution
    angles = np.concatenate([a for a, _, _ in directions])
    torque = periodic_fit(angles, np.concatenate([u for _, u, _ in directions]), n, harmonics)
    current = periodic_fit(angles, np.concatenate([i for _, _, i in directions]), n, harmonics)
    return RippleCurve(-(torque - torque.mean()), current)


def acceleration_ripple(
    times: NDArray, motor_angles: NDArray, inertia: float, sigma: float, trend_sigma: float
) -> NDArray:
    """§C.1 steps 3–4: the ripple torque (N·m) per sample from a constant-torque run.

    The angle is differentiated (``np.gradient``), the velocity Gaussian-filtered (``sigma``
    samples), differentiated again and multiplied by ``inertia`` (kg·m² at the motor); the
    slow part (a Gaussian of ``trend_sigma`` samples: friction, load, the mean acceleration) is
    removed, leaving the torque ripple.
    """
    t = np.asarray(times, dtype=float)
    velocity = gaussian_filter1d(np.gradient(np.asarray(motor_angles, dtype=float), t), sigma)
    torque = inertia * gaussian_filter1d(np.gradient(velocity, t), sigma)
    return torque - gaussian_filter1d(torque, trend_sigma, mode="nearest")


def acceleration_curve(
    runs: list[tuple[NDArray, NDArray, NDArray]],
    inertia: float,
    counts_per_revolution: int,
    sigma: float,
    trend_sigma: float,
    harmonics: int,
) -> RippleCurve:
    """§C.1 steps 2–4 for one motor at one load: ``runs`` of (times, angles, currents), each
    a constant-torque run; ``3 trend_sigma`` samples are dropped at both ends of each run
    (filter transients), the ripple fitted over the rotor angle (:func:`periodic_fit`)."""
    angles, ripple, current = [], [], []
    edge = int(3 * trend_sigma)
    for t, a, i in runs:
        if len(t) <= 2 * edge:
            raise InputError(f"a run of {len(t)} samples is shorter than 2 x {edge} edge samples")
        keep = slice(edge, len(t) - edge)
        angles.append(np.asarray(a)[keep])
        ripple.append(acceleration_ripple(t, a, inertia, sigma, trend_sigma)[keep])
        current.append(np.asarray(i)[keep])
    a, n = np.concatenate(angles), counts_per_revolution
    r = periodic_fit(a, np.concatenate(ripple), n, harmonics)
    return RippleCurve(r - r.mean(), periodic_fit(a, np.concatenate(current), n, harmonics))


def iterate_curve(compensation: NDArray, residual: RippleCurve, fraction: float) -> NDArray:
    """§C.1 step 5: the next compensation, the current one plus ``fraction`` of the residual
    ripple identified with it on."""
    if not 0.0 < fraction <= 1.0:
        raise InputError(f"fraction {fraction} outside (0, 1]")
    return compensation + fraction * residual.ripple


def rms(values: NDArray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def separate(curves: list[RippleCurve], min_current_span: float) -> tuple[NDArray, NDArray]:
    """``f₁`` and ``f₂`` per count from curves at different loads: the least-squares line
    ``τ_ripple = f₁ I + f₂`` through the curves at each count (Eq. C.1.1).

    If the currents span less than ``min_current_span`` (A) at a count (one load, or loads of
    similar current: ``f₁`` is not observable there), ``f₁ = 0`` and ``f₂`` is the mean ripple.
    """
    r = np.array([c.ripple for c in curves])
    i = np.array([c.current for c in curves])
    di, dr = i - i.mean(axis=0), r - r.mean(axis=0)
    spread = np.ptp(i, axis=0)
    observable = spread >= max(min_current_span, 1e-12)
    f1 = np.where(
        observable, (di * dr).sum(axis=0) / np.maximum((di * di).sum(axis=0), 1e-300), 0.0
    )
    f2 = r.mean(axis=0) - f1 * i.mean(axis=0)
    return f1, f2
