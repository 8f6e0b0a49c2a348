"""Cross-coupling of the motion and force subsystems (§4.5, Eq. 4.5.1), from error signals.

The §4.5 experiment drives the motion (rod-centre height ``z`` and twist ``θ``) at
``z_freq = θ_freq = 1.25 f₁_freq`` and the force ``f₁`` at ``f₁_freq``, so that "the
cross-coupling between the force/motion reference trajectories and the actual tracking
errors" can be read off the errors' spectra: with the decoupling of Eq. 4.3.5 the motion
errors carry nothing at the force frequency and the force errors nothing at the motion
frequency. :func:`sinusoid_amplitudes` measures the amplitude of a signal at given
frequencies by a least-squares fit of ``c₀ + c₁ (t − t̄) + Σ_f (a_f sin 2πft + b_f cos 2πft)``
(amplitude ``√(a_f² + b_f²)``; the trend absorbs slow drift); :func:`amplitude_spectrum` is
the one-sided FFT amplitude spectrum for the figure (no ROS, no bag: plain arrays).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def sinusoid_amplitudes(t: NDArray, x: NDArray, frequencies: Sequence[float]) -> NDArray:
    """Amplitudes of ``x(t)`` (N, or N×m: per column) at ``frequencies`` (Hz), jointly
    least-squares fitted with an offset and a linear trend; shape (len(frequencies),) or
    (len(frequencies), m). Two frequencies are separated only over a window of at least
    ``1 / |f_a − f_b|`` (5 s for Eq. 4.5.1's 0.8 and 1 Hz); over a shorter one their sinusoids
    are nearly collinear and the fit splits a tone between them (see
    :func:`cross_coupling`'s ``separable``)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    columns = [np.ones_like(t), t - t.mean()]
    for f in frequencies:
        w = 2.0 * np.pi * f * t
        columns += [np.sin(w), np.cos(w)]
    design = np.column_stack(columns)
    coefficients, *_ = np.linalg.lstsq(design, x, rcond=None)
    pairs = coefficients[2:].reshape(len(frequencies), 2, *x.shape[1:])
    return np.hypot(pairs[:, 0], pairs[:, 1])


def amplitude_spectrum(x: NDArray, period: float) -> tuple[NDArray, NDArray]:
    """(frequencies in Hz, one-sided amplitude) of ``x`` (N or N×m) sampled every ``period``
    s, mean removed: a sinusoid of amplitude A on a bin shows as A."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean(axis=0)
    n = len(x)
    spectrum = np.abs(np.fft.rfft(x, axis=0)) * 2.0 / n
    return np.fft.rfftfreq(n, period), spectrum


def cross_coupling(t: NDArray, motion_errors: dict[str, NDArray], force_errors: dict[str, NDArray],
                   force_frequency: float, motion_frequency: float) -> dict:  # fmt: skip
    """The §4.5 cross-coupling table: the amplitude of every motion error at the force and
    at the motion frequency, and of every force error at both, with the ratio
    ``coupling = amplitude at the other subsystem's frequency / amplitude at its own``
    (small: decoupled); ``separable`` tells whether the window (s) is long enough,
    ``≥ 1 / |z_freq − f₁_freq|``, for the two amplitudes to be told apart."""
    frequencies = (force_frequency, motion_frequency)
    window = float(t[-1] - t[0] + np.median(np.diff(t))) if len(t) > 1 else 0.0  # N samples
    result: dict = {"force_frequency": force_frequency, "motion_frequency": motion_frequency,
                    "samples": len(t), "window": window,
                    "separable": window * abs(motion_frequency - force_frequency) >= 1.0 - 1e-9,
                    "motion": {}, "force": {}}  # fmt: skip
    for group, errors, own in (("motion", motion_errors, 1), ("force", force_errors, 0)):
        for name, x in errors.items():
            at_force, at_motion = sinusoid_amplitudes(t, x, frequencies)
            amplitudes = (at_force, at_motion)
            result[group][name] = {
                "at_force_frequency": float(at_force),
                "at_motion_frequency": float(at_motion),
                "coupling": float(amplitudes[1 - own] / amplitudes[own])
                if amplitudes[own] > 0.0
                else float("inf"),
            }
    return result


def coupling_figure(t: NDArray, motion_errors: dict[str, NDArray],
                    force_errors: dict[str, NDArray], table: dict, path: Path,
                    units: dict[str, str]) -> Path:  # fmt: skip
    """Amplitude spectra of the motion errors (top) and force errors (bottom) with the force
    and motion frequencies marked and the fitted amplitudes as dots (PNG at ``path``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    period = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    f_force, f_motion = table["force_frequency"], table["motion_frequency"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    for ax, group, errors in (
        (axes[0], "motion", motion_errors),
        (axes[1], "force", force_errors),
    ):
        for name, x in errors.items():
            freq, amplitude = amplitude_spectrum(x, period)
            shown = (freq > 0.0) & (freq <= 4.0 * max(f_force, f_motion))  # no DC bin
            line = ax.semilogy(freq[shown], amplitude[shown], label=name)[0]
            fit = table[group][name]
            ax.plot([f_force, f_motion], [fit["at_force_frequency"], fit["at_motion_frequency"]],
                    "o", color=line.get_color())  # fmt: skip
        for f, text in ((f_force, "f₁_freq (force)"), (f_motion, "z_freq = θ_freq (motion)")):
            ax.axvline(f, color="k", ls=":", lw=1)
            ax.annotate(text, (f, 1.0), xycoords=("data", "axes fraction"), fontsize=8,
                        rotation=90, va="top", ha="right")  # fmt: skip
        ax.set_ylabel(f"{group} error amplitude ({units[group]})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, ncol=3)
    axes[1].set_xlabel("frequency (Hz)")
    fig.suptitle("§4.5 cross-coupling: error spectra over the contact motion (dots: LS fit)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
