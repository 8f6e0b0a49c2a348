"""The ripple core (thesis §C.1): table file round trip and validation, Eq. C.1.1 evaluation and
compensation, and both identification procedures on synthetic ripple with seeded noise."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_description.model import shared_model
from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_drivers import ripple

N = 4096
THETA = (np.arange(N) + 0.5) * (2 * math.pi / N)
K_T = 0.457


def true_f1(theta):
    return K_T * 0.04 * np.sin(6 * theta)


def true_f2(theta):
    return 0.005 * np.sin(24 * theta + 0.3)


def true_ripple(theta, current):
    return true_f1(theta) * current + true_f2(theta)


def judge(estimate, truth) -> tuple[float, float]:
    return float(np.corrcoef(estimate, truth)[0, 1]), ripple.rms(estimate) / ripple.rms(truth)


def exact_table(**metadata) -> ripple.RippleTable:
    f1 = np.tile(true_f1(THETA), (4, 1))
    f2 = np.tile(true_f2(THETA), (4, 1))
    return ripple.RippleTable(f1, f2, {"method": "table", **metadata})


# --- file -------------------------------------------------------------------------------
def test_round_trip_keeps_values_and_metadata(tmp_path):
    table = exact_table(parameters={"positions": 96})
    table.save(tmp_path / "t.npz")
    loaded = ripple.load(tmp_path / "t.npz", 4, N)
    np.testing.assert_array_equal(loaded.fluctuation, table.fluctuation)
    np.testing.assert_array_equal(loaded.cogging, table.cogging)
    assert loaded.metadata["method"] == "table"
    assert loaded.metadata["parameters"] == {"positions": 96}
    assert loaded.metadata["motors"] == 4 and loaded.metadata["counts_per_revolution"] == N
    assert loaded.metadata["date"].startswith("20")


def write_raw(path, f1, f2, metadata):
    np.savez(path, fluctuation=f1, cogging=f2, metadata=np.array(json.dumps(metadata)))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda f1, f2, m: (f1[:3], f2[:3], {**m, "motors": 3}), "3 motors, the driver has 4"),
        (
            lambda f1, f2, m: (f1[:, :1024], f2[:, :1024], {**m, "counts_per_revolution": 1024}),
            "1024 counts per revolution, the encoders have 4096",
        ),
        (lambda f1, f2, m: (np.where(f1 > 0.018, np.nan, f1), f2, m), "non-finite"),
        (lambda f1, f2, m: (f1, np.where(f2 > 0, np.inf, f2), m), "non-finite"),
        (lambda f1, f2, m: (f1, f2[:, :100], m), "must both be"),
        (lambda f1, f2, m: (f1, f2, {**m, "format": "other"}), "not a wam_drivers"),
        (lambda f1, f2, m: (f1, f2, {**m, "method": "guess"}), "method 'guess'"),
        (lambda f1, f2, m: (f1, f2, {**m, "motors": 5}), "metadata says"),
    ],
)
def test_bad_files_are_refused_with_a_clear_message(tmp_path, change, message):
    table = exact_table()
    metadata = {
        "format": ripple.FORMAT,
        "version": ripple.VERSION,
        "motors": 4,
        "counts_per_revolution": N,
        "method": "table",
    }
    path = tmp_path / "bad.npz"
    write_raw(path, *change(table.fluctuation.copy(), table.cogging.copy(), metadata))
    with pytest.raises(InputError, match=message) as err:
        ripple.load(path, 4, N)
    assert str(path) in str(err.value)


def test_missing_and_garbage_files_are_refused(tmp_path):
    with pytest.raises(InputError, match="unreadable"):
        ripple.load(tmp_path / "none.npz", 4, N)
    (tmp_path / "junk.npz").write_text("not a table")
    with pytest.raises(InputError, match="unreadable"):
        ripple.load(tmp_path / "junk.npz", 4, N)
    np.savez(tmp_path / "partial.npz", fluctuation=np.zeros((4, N)))
    with pytest.raises(InputError, match="missing"):
        ripple.load(tmp_path / "partial.npz", 4, N)


# --- evaluation -------------------------------------------------------------------------
@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    st.lists(st.floats(-200.0, 200.0), min_size=4, max_size=4),
    st.lists(st.floats(-4.0, 4.0), min_size=4, max_size=4),
)
def test_ripple_is_eq_c11_at_the_count_and_compensation_cancels_it(angles, currents):
    table = exact_table()
    angles, currents = np.array(angles), np.array(currents)
    counts = np.floor(angles / (2 * math.pi / N))
    centre = (np.mod(counts, N) + 0.5) * (2 * math.pi / N)
    np.testing.assert_allclose(table.ripple(angles, currents), true_ripple(centre, currents))
    wanted = currents * K_T
    commanded = table.compensated_torques(angles, wanted, K_T)
    current = commanded / K_T
    produced = K_T * current + table.ripple(angles, current)  # the motor of Eq. C.1.1
    np.testing.assert_allclose(produced, wanted, atol=1e-12)


# --- identification ---------------------------------------------------------------------
def test_separate_recovers_f1_and_f2_from_two_loads_and_refuses_one():
    rng = np.random.default_rng(1)
    currents = (0.6, -0.3)
    curves = [
        ripple.RippleCurve(true_ripple(THETA, i) + 2e-4 * rng.standard_normal(N), np.full(N, i))
        for i in currents
    ]
    f1, f2 = ripple.separate(curves, 0.2)
    for estimate, truth in ((f1, true_f1(THETA)), (f2, true_f2(THETA))):
        corr, amplitude = judge(estimate, truth)
        assert corr >= 0.95 and abs(amplitude - 1) < 0.1, (corr, amplitude)
    f1, f2 = ripple.separate(curves[:1], 0.2)  # one load: f1 not observable
    assert not f1.any()
    np.testing.assert_allclose(f2, curves[0].ripple)


def test_periodic_fit_averages_revolutions_and_interpolates():
    rng = np.random.default_rng(2)
    angles = rng.uniform(-20.0, 20.0, 3000)
    values = true_f2(angles) + 0.002 * rng.standard_normal(angles.size)
    fitted = ripple.periodic_fit(angles, values, N, 30)
    corr, amplitude = judge(fitted, true_f2(THETA))
    assert corr > 0.99 and abs(amplitude - 1) < 0.05
    with pytest.raises(InputError, match="cannot fix"):
        ripple.periodic_fit(angles[:10], values[:10], N, 30)


def test_table_method_on_synthetic_holds_with_friction_and_noise():
    """Holding torque u = −ripple + Coulomb friction (sign of the sweep) + load + noise."""
    rng = np.random.default_rng(3)
    current, load = 0.4, 0.02
    angles = np.linspace(0.0, 2 * math.pi, 97) + 1.7
    directions = []
    for sign in (1.0, -1.0):
        r = true_ripple(angles, current)
        u = -r + sign * 0.004 + load + 3e-4 * rng.standard_normal(angles.size)
        directions.append((angles, u, np.full(angles.size, current)))
    curve = ripple.hold_curve(directions, N, 40)
    corr, amplitude = judge(curve.ripple, true_ripple(THETA, current))
    assert corr >= 0.9 and abs(amplitude - 1) <= 0.2, (corr, amplitude)
    np.testing.assert_allclose(curve.current, current, atol=1e-9)


def simulate_open_loop(torque, compensation, inertia, rng, seconds=2.5, period=1e-3):
    """One motor, J θ̈ = τ + ripple(θ, I) − comp(θ) − b θ̇ − c sign θ̇, encoder-quantized."""
    theta, velocity = 0.3, 0.0
    current = torque / K_T
    n_steps = int(seconds / period)
    times = np.arange(n_steps) * period
    measured = np.empty(n_steps)
    quantum = 2 * math.pi / N
    for k in range(n_steps):
        measured[k] = (math.floor(theta / quantum) + 0.5) * quantum
        index = math.floor(theta / quantum) % N
        drive = torque + true_ripple(theta, current) - compensation[index]
        drive -= 7e-4 * velocity + 0.004 * math.tanh(velocity / 0.01)
        drive += 2e-5 * rng.standard_normal()
        for _ in range(4):  # sub-steps of the "plant"
            velocity += drive / inertia * period / 4
            theta += velocity * period / 4
    return times, measured, np.full(n_steps, current)


def test_iterative_method_on_synthetic_runs_converges():
    rng = np.random.default_rng(4)
    inertia = 6e-4
    compensation = np.zeros(N)
    residuals = []
    for _ in range(3):
        runs = [simulate_open_loop(tau, compensation, inertia, rng) for tau in (0.012, -0.012)]
        curve = ripple.acceleration_curve(runs, inertia, N, 2.0, 60.0, 40)
        residuals.append(ripple.rms(curve.ripple))
        compensation = ripple.iterate_curve(compensation, curve, 0.7)
    assert residuals[1] < 0.6 * residuals[0] and residuals[2] < residuals[1], residuals
    corr, amplitude = judge(compensation, true_ripple(THETA, 0.0))
    assert corr >= 0.9 and abs(amplitude - 1) <= 0.2, (corr, amplitude, residuals)
    with pytest.raises(InputError, match="fraction"):
        ripple.iterate_curve(compensation, curve, 1.5)


def test_motor_space_inertia_is_what_the_experiment_uses():
    """The 'nominal motor inertia' of step 4 on the WAM: rotor, drive train and links."""
    from wam_drivers.ripple_experiment import ExperimentSettings, MotorSpacePD

    wam, tr = shared_model("pawn"), wam_transmission()
    q = np.array([0.1, 0.9, 0.2, 1.5])
    inertia = MotorSpacePD(wam, tr, ExperimentSettings()).tune(q)
    m2jp = tr.m2jp
    np.testing.assert_allclose(inertia, np.diag(m2jp.T @ wam.mass_matrix(q) @ m2jp))
    assert np.all(inertia > 9.293e-5)  # more than the rotor alone


# --- the experiments against the simulator core (no ROS) ---------------------------------
def run_on_simulator(motor: int, poses, settings):
    """A RippleExperiment closing the loop on wam_sim's Simulator as the driver would see it:
    homed, count-quantized angles; DAC-quantized currents; applied torques as effort."""
    from wam_drivers.ripple_experiment import RippleExperiment
    from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig

    tr, wam = wam_transmission(), shared_model("pawn")
    sim = Simulator(SimulatorConfig(coulomb_friction=(0.3, 0.3, 0.2, 0.1)))
    sim.reset(np.array(poses[0]))
    sim.set_disturbances(Disturbances(torque_ripple=True, joint_friction=True))
    experiment = RippleExperiment(wam, tr, motor, poses, settings, progress=lambda _: None)
    home = tr.motor_positions(np.array(poses[0]))
    start = np.floor(home / tr.radians_per_count)
    effort, k = np.zeros(4), 0
    while not experiment.done:
        counts = np.floor(tr.motor_positions(sim.q) / tr.radians_per_count)
        q = tr.joint_positions(home + (counts - start) * tr.radians_per_count)
        currents = tr.currents_for(experiment.step(k * 1e-3, q, effort))
        currents = np.round(currents / (10.0 / 4096)) * (10.0 / 4096)  # DAC codes at 1 A/V
        sim.step(currents)
        effort, k = tr.joint_torques_from_currents(currents), k + 1
    return experiment, sim.config.ripple


def test_table_method_separates_f1_and_f2_with_two_gravity_loads():
    """M4 (elbow) held at two poses whose gravity loads differ by ~0.35 A (Eq. C.1.1)."""
    from wam_drivers.ripple_experiment import ExperimentSettings

    settings = ExperimentSettings(
        positions=64, step_time=0.015, settle_time=0.04, average_time=0.02, move_time=0.5
    )
    experiment, model = run_on_simulator(3, [[0.1, 0.3, 0.0, 1.2], [0.1, 1.2, 0.0, 2.4]], settings)
    currents = [float(c.current.mean()) for c in experiment.curves]
    assert currents[0] - currents[1] > 0.3, currents
    f1, f2 = ripple.separate(experiment.curves, 0.2)
    truth_f1 = K_T * model.fluctuation_fraction * np.sin(model.fluctuation_periods * THETA)
    truth_f2 = model.cogging_torque * np.sin(model.cogging_periods * THETA)
    for name, estimate, truth in (("f1", f1, truth_f1), ("f2", f2, truth_f2)):
        corr, amplitude = judge(estimate, truth)
        print(f"M4 {name}: correlation {corr:.3f}, amplitude {amplitude:.3f}")
        assert corr >= 0.9 and abs(amplitude - 1) <= 0.2


def test_iterative_method_on_the_simulator_raises_a_stalled_torque_and_converges():
    """M2 moves J2 and J3 (the differential): friction stalls it at 0.012 N·m."""
    from wam_drivers.ripple_experiment import ExperimentSettings

    settings = ExperimentSettings(
        method="iterative", iterations=3, fraction=0.7, revolutions=1.5, move_time=0.5
    )
    experiment, model = run_on_simulator(1, [[0.1, 0.9, 0.2, 1.5]], settings)
    assert experiment.torques[0] > settings.torque  # raised until it turned
    residuals = experiment.residuals[0]
    assert all(b < a for a, b in itertools.pairwise(residuals)), residuals
    curve = experiment.curves[0]
    truth = model.motor_torque(THETA, curve.current, K_T)
    corr, amplitude = judge(curve.ripple, truth)
    print(f"M2 iterative: correlation {corr:.3f}, amplitude {amplitude:.3f}, {residuals}")
    assert corr >= 0.9 and abs(amplitude - 1) <= 0.2
