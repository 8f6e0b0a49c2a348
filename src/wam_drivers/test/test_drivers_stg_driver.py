"""The driver's core without ROS: homing through the J2/J3 differential, torque → DAC codes
with clamps, the output safety and watchdog, and whole cycles on the emulated card."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_description.model import shared_model
from wam_description.parameters import node_defaults
from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_drivers.emulated_card import EmulatedServoToGo, SimulatedAmplifiers
from wam_drivers.homing import Homing
from wam_drivers.motor_output import MotorOutput, peak_currents
from wam_drivers.safety import OutputSafety, OutputState
from wam_drivers.servotogo import DAC_ZERO_CODE, VOLTS_PER_CODE, ServoToGoCard
from wam_drivers.stg_driver import StgDriver

TR = wam_transmission()
WAM = shared_model("pawn")
SPAN = 1 << 24
HOME = np.array(node_defaults("wam_drivers", "stg_driver_node")["home_positions"])


def sim_counts(q: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """What the simulator publishes: floor-quantized motor counts plus a power-up offset."""
    return (TR.encoder_counts(TR.motor_positions(q)) + offset) % SPAN


def make_driver(enabled: bool = True, watchdog_cycles: int = 5, gain: float = 1.0, fraction=1.0):
    emulator = EmulatedServoToGo(0x200, 2)
    card = ServoToGoCard(emulator, 0x200, 4)
    driver = StgDriver(
        card,
        Homing(TR, HOME),
        MotorOutput(TR, gain, fraction),
        OutputSafety(watchdog_cycles, enabled),
    )
    return driver, emulator, SimulatedAmplifiers(gain, 4)


def test_home_positions_default_is_the_simulators_start_pose():
    sim = node_defaults("wam_sim", "sim_node")["initial_positions"]
    assert HOME.tolist() == list(sim)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(
    st.lists(st.integers(0, SPAN - 1), min_size=4, max_size=4),
    st.integers(0, 2**31),
)
def test_joint_angles_within_one_quantum_through_the_differential(offset, seed):
    rng = np.random.default_rng(seed)
    driver, emulator, _ = make_driver()
    bound = driver.homing.joint_quantum()
    q = HOME.copy()
    path = HOME + np.cumsum(rng.normal(scale=0.02, size=(60, 4)), axis=0)
    path = np.clip(path, WAM.lower, WAM.upper)
    for k, q in enumerate([HOME, *path]):
        emulator.feed_encoder_counts(sim_counts(q, np.array(offset)))
        measured = driver.sample(k)
        assert np.all(np.abs(measured - q) < bound), (k, measured - q, bound)
        driver.miss("test: no controller")


def test_quantum_bound_is_one_count_per_motor_through_m2jp():
    bound = Homing(TR, HOME).joint_quantum()
    r = 2 * np.pi / 4096
    np.testing.assert_allclose(bound, [r / 42, 2 * r * 0.017699115, 2 * r * 0.02973447, r / 18])


def test_codes_reproduce_torques_within_dac_resolution():
    output = MotorOutput(TR, 1.0, 1.0)
    rng = np.random.default_rng(3)
    for _ in range(200):
        currents = rng.uniform(-0.95, 0.95, 4) * TR.current_limit
        tau = TR.joint_torques_from_currents(currents)
        codes = output.codes_for(output.validate(tau))
        assert np.all(np.abs(output.currents_of(codes) - currents) <= VOLTS_PER_CODE / 2 + 1e-12)
        assert np.all(np.abs(output.torques_of(codes) - tau) <= output.resolution() / 2 + 1e-9)
    assert not any(c.any() for c in output.clamps.values())


def test_cable_limit_clamps_are_counted_per_motor_and_never_exceeded():
    output = MotorOutput(TR, 1.0, 1.0)
    tau = TR.joint_torques_from_currents([5.0, -4.0, 0.1, 3.0])  # M1, M2 beyond 3.94 A
    codes = output.codes_for(output.validate(tau))
    currents = output.currents_of(codes)
    assert output.clamps["cable_limit"].tolist() == [1, 1, 0, 0]
    assert np.all(np.abs(currents) <= TR.current_limit)
    np.testing.assert_allclose(currents[:2], [TR.current_limit[0], -TR.current_limit[1]], atol=3e-3)


def test_dac_range_clamps_when_the_gain_makes_it_binding():
    output = MotorOutput(TR, 0.2, 1.0)  # +-10 V = +-2 A, below the cable limits
    codes = output.codes_for(TR.joint_torques_from_currents([3.0, -3.0, 1.0, 0.0]))
    assert output.clamps["dac_range"].tolist() == [1, 1, 0, 0]
    assert output.clamps["cable_limit"].sum() == 0
    assert codes[0] == 0 and codes[1] == DAC_ZERO_CODE + 4095  # both ends of the code range
    np.testing.assert_allclose(output.currents_of(codes)[:2], [2.0, -2.0 * 4095 / 4096])


def test_invalid_torque_commands_are_rejected():
    output = MotorOutput(TR, 1.0, 1.0)
    with pytest.raises(InputError, match="3 values"):
        output.validate([1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="not a finite"):
        output.validate([0.0, np.inf, 0.0, 0.0])
    beyond = TR.joint_torques_from_currents(peak_currents(TR) * [0, 0, 1.01, 0])
    with pytest.raises(InputError, match="beyond its peak"):
        output.validate(beyond)


def test_safety_latches_stop_and_watchdog_until_re_enabled():
    safety = OutputSafety(3, enabled=False)
    assert not safety.outputs_on and not safety.cycle_missed("x")
    safety.enable(True)
    assert not safety.cycle_missed("a") and not safety.cycle_missed("b")
    safety.command_applied()
    assert [safety.cycle_missed(str(i)) for i in range(3)] == [False, False, True]
    assert safety.state is OutputState.WATCHDOG_FAULT and "3 cycles" in safety.fault
    assert safety.last_miss == "2"
    safety.command_applied()
    assert not safety.outputs_on  # a late command does not clear the fault
    assert "cleared watchdog fault" in safety.enable(True)
    safety.emergency_stop("test")
    safety.command_applied()
    assert safety.state is OutputState.EMERGENCY_STOP
    safety.enable(True)
    assert safety.outputs_on and safety.counts == {
        "missed_cycles": 5,
        "watchdog_trips": 1,
        "emergency_stops": 1,
    }


def run_cycle(driver, emulator, amplifiers, k, q, torques=None):
    emulator.feed_encoder_counts(sim_counts(q, np.zeros(4, dtype=np.int64)))
    positions = driver.sample(k)
    if torques is not None and not driver.answered:
        driver.command(k, torques)
    return positions, amplifiers.currents(emulator)


def test_outputs_start_off_and_answer_zero_at_once():
    driver, emulator, amplifiers = make_driver(enabled=False)
    _, currents = run_cycle(driver, emulator, amplifiers, 0, HOME)
    assert driver.answered and not currents.any()
    assert not driver.command(0, [10.0, 10.0, 10.0, 10.0])
    assert driver.counts["ignored_while_off"] == 1


def test_cycle_applies_command_and_reports_it_as_next_effort():
    driver, emulator, amplifiers = make_driver()
    tau = np.array([2.0, -5.0, 3.0, 1.0])
    _, currents = run_cycle(driver, emulator, amplifiers, 0, HOME, tau)
    np.testing.assert_allclose(TR.joint_torques_from_currents(currents), tau, atol=0.05)
    run_cycle(driver, emulator, amplifiers, 1, HOME)
    np.testing.assert_allclose(driver.effort, TR.joint_torques_from_currents(currents))
    assert emulator.amplifiers_enabled


def test_stale_future_and_invalid_commands_never_reach_the_dacs():
    driver, emulator, amplifiers = make_driver()
    run_cycle(driver, emulator, amplifiers, 0, HOME, [1.0, 1.0, 1.0, 1.0])
    words = emulator.dac_words.copy()
    run_cycle(driver, emulator, amplifiers, 1, HOME)
    with pytest.raises(InputError, match="stale"):
        driver.command(0, [9.0, 9.0, 9.0, 9.0])
    with pytest.raises(InputError, match="ahead"):
        driver.command(2, [9.0, 9.0, 9.0, 9.0])
    assert not driver.answered
    with pytest.raises(InputError, match="not a finite"):
        driver.command(1, [np.nan, 0.0, 0.0, 0.0])
    assert driver.answered  # answered as missed: codes held
    assert (emulator.dac_words == words).all()
    with pytest.raises(InputError, match="stale"):
        driver.command(1, [9.0, 9.0, 9.0, 9.0])


def test_watchdog_zeroes_within_its_cycles_and_stays_off():
    driver, emulator, amplifiers = make_driver(watchdog_cycles=4)
    tau = [1.0, 5.0, -5.0, 1.0]
    for k in range(3):
        run_cycle(driver, emulator, amplifiers, k, HOME, tau)
    held = []
    for k in range(3, 10):
        run_cycle(driver, emulator, amplifiers, k, HOME)
        driver.miss("timeout")
        held.append(bool(amplifiers.currents(emulator).any()))
    assert held == [True, True, True, False, False, False, False]
    assert driver.safety.state is OutputState.WATCHDOG_FAULT
    assert not driver.command(10, tau)  # commands resuming do not re-power the arm
    driver.safety.enable(True)
    run_cycle(driver, emulator, amplifiers, 10, HOME, tau)
    assert amplifiers.currents(emulator).any()
    assert driver.status()["watchdog_trips"] == "1"


def test_dev_port_backend_reads_and_writes_bytes_at_port_offsets(tmp_path):
    """/dev/port semantics on a plain file: one byte per port, words little-endian."""
    from wam_drivers.port_io import DevPort, PortAccessError
    from wam_drivers.servotogo import CardError

    image = tmp_path / "port"
    image.write_bytes(bytes(0x800))
    io = DevPort(str(image))
    io.outw(0x1ABC, 0x210)
    io.outb(0x7F, 0x603)
    assert (io.inb(0x210), io.inb(0x211), io.inw(0x210), io.inb(0x603)) == (
        0xBC,
        0x1A,
        0x1ABC,
        0x7F,
    )
    with pytest.raises(CardError, match="no ServoToGo card at 0x200"):
        ServoToGoCard(io, 0x200, 4).initialize()  # BRDTST reads 0x7f: no serial sequence
    io.close()
    with pytest.raises(PortAccessError, match="CAP_SYS_RAWIO"):
        DevPort(str(tmp_path / "missing"))


def test_ripple_table_cancels_the_predicted_ripple_before_the_clamp():
    """With a table, the currents written make K_t I + f₁(θ) I + f₂(θ) the commanded motor
    torque at the homed rotor angles (Eq. C.1.1), within DAC resolution; clamps still act."""
    from wam_drivers.ripple import RippleTable

    n = TR.counts_per_revolution
    theta = (np.arange(n) + 0.5) * TR.radians_per_count
    f1 = np.tile(TR.torque_constant * 0.04 * np.sin(6 * theta), (4, 1))
    f2 = np.tile(0.005 * np.sin(24 * theta), (4, 1))
    rng = np.random.default_rng(5)
    driver, emulator, amplifiers = make_driver()
    driver.ripple = RippleTable(f1, f2, {"method": "table"})
    step = driver.output.gain * VOLTS_PER_CODE * TR.torque_constant  # N·m per code
    for k in range(20):
        q = HOME + rng.normal(scale=0.05, size=4)
        tau = rng.normal(scale=[5.0, 5.0, 3.0, 1.0])
        positions, currents = run_cycle(driver, emulator, amplifiers, k, q, tau)
        motor = TR.motor_positions(positions)
        produced = TR.torque_constant * currents + driver.ripple.ripple(motor, currents)
        np.testing.assert_allclose(produced, TR.motor_torques(tau), atol=step)
    driver.sample(20)
    driver.command(20, [120.0, 0.0, 0.0, 0.0])  # beyond M1's cable limit: clamped
    assert driver.output.clamps["cable_limit"][0] == 1


@settings(max_examples=300, derandomize=True, deadline=None)
@given(
    gain=st.floats(0.05, 10.0),
    fraction=st.floats(0.05, 1.0),
    scale=st.sampled_from([0.1, 1.0, 3.0, 30.0]),
    seed=st.integers(0, 2**32 - 1),
)
def test_codes_are_the_nearest_within_the_limits(gain, fraction, scale, seed):
    """For any gain, limit fraction and command (beyond the limits too): the code's current
    never exceeds the limit, and it is the code nearest the clamped current, or one step
    nearer zero where rounding would step over the limit."""
    output = MotorOutput(TR, gain, fraction)
    currents = np.random.default_rng(seed).normal(0.0, scale, 4) * output.current_limit
    codes = output.codes_for(TR.joint_torques_from_currents(currents))
    got, limit = output.currents_of(codes), output.current_limit
    step = gain * VOLTS_PER_CODE
    assert np.all(np.abs(got) <= limit)
    target = np.clip(currents, -limit, limit)
    nearest = np.abs(got - target) <= step / 2 + 1e-12
    stepped_back = (np.abs(target) + step / 2 > limit) & (np.abs(got - target) <= step + 1e-12)
    assert np.all(nearest | stepped_back)
