"""The §4.5 cross-coupling analysis on synthetic signals: known amplitudes are recovered."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_bringup.coupling import amplitude_spectrum, cross_coupling, sinusoid_amplitudes

F_FORCE, F_MOTION = 0.8, 1.0  # Hz: Eq. 4.5.1 with z_freq = 1.25 f₁_freq
T = np.arange(0.0, 5.0, 1e-3)


def tone(amplitude: float, frequency: float, phase: float) -> np.ndarray:
    return amplitude * np.sin(2.0 * np.pi * frequency * T + phase)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    st.floats(0.0, 5.0),
    st.floats(0.0, 5.0),
    st.floats(-np.pi, np.pi),
    st.floats(-np.pi, np.pi),
    st.floats(-3.0, 3.0),
    st.floats(-0.5, 0.5),
)
def test_fit_recovers_amplitudes_with_offset_and_drift(a1, a2, p1, p2, offset, slope):
    x = offset + slope * T + tone(a1, F_FORCE, p1) + tone(a2, F_MOTION, p2)
    at_force, at_motion = sinusoid_amplitudes(T, x, (F_FORCE, F_MOTION))
    assert abs(at_force - a1) < 1e-9 and abs(at_motion - a2) < 1e-9


def test_fit_under_noise_and_other_tones_per_column():
    rng = np.random.default_rng(7)
    x = np.column_stack([
        tone(2e-3, F_FORCE, 0.3) + tone(5e-4, F_MOTION, 1.0) + tone(1e-3, 7.0, 0.0),
        tone(0.0, F_FORCE, 0.0) + tone(0.25, F_MOTION, -2.0),
    ]) + rng.normal(0.0, 1e-4, (len(T), 2))  # fmt: skip
    amplitudes = sinusoid_amplitudes(T, x, (F_FORCE, F_MOTION))
    assert amplitudes.shape == (2, 2)
    np.testing.assert_allclose(amplitudes[:, 0], [2e-3, 5e-4], atol=2e-5)
    np.testing.assert_allclose(amplitudes[:, 1], [0.0, 0.25], atol=2e-5)


def test_spectrum_shows_a_bin_centred_tone_at_its_amplitude():
    freq, amplitude = amplitude_spectrum(tone(3.0, 1.0, 0.4) + 2.0, 1e-3)
    k = int(np.argmax(amplitude))
    assert freq[k] == 1.0
    assert abs(amplitude[k] - 3.0) < 1e-9


def test_cross_coupling_table_reports_both_frequencies_and_ratios():
    motion = {"z": tone(0.02, F_MOTION, 0.0) + tone(2e-4, F_FORCE, 0.5)}
    force = {"f1": tone(3.0, F_FORCE, 0.0) + tone(0.3, F_MOTION, 1.0), "f2": 0.0 * T}
    table = cross_coupling(T, motion, force, F_FORCE, F_MOTION)
    z, f1 = table["motion"]["z"], table["force"]["f1"]
    assert abs(z["at_motion_frequency"] - 0.02) < 1e-9
    assert abs(z["at_force_frequency"] - 2e-4) < 1e-9
    assert abs(z["coupling"] - 0.01) < 1e-6  # motion error at the force frequency / own
    assert abs(f1["at_force_frequency"] - 3.0) < 1e-9
    assert abs(f1["coupling"] - 0.1) < 1e-9
    assert table["force"]["f2"]["coupling"] == float("inf")  # no own-frequency content
    assert table["samples"] == len(T) and table["separable"]  # 5 s = 1 / (1 - 0.8 Hz)
    cut = {name: x[:2000] for name, x in motion.items()}
    short = cross_coupling(T[:2000], cut, cut, F_FORCE, F_MOTION)  # 2 s: not separable
    assert not short["separable"]
