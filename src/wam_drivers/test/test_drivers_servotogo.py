"""The ServoToGo card layer against the emulated card, at register level: identification,
counter latch and wrap, DAC code saturation and resolution, the amplifier-enable line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_drivers.emulated_card import LS7166, EmulatedServoToGo, SimulatedAmplifiers
from wam_drivers.servotogo import (
    DAC_MAX_CODE,
    DAC_ZERO_CODE,
    VOLTS_PER_CODE,
    CardError,
    ServoToGoCard,
    counter_control_register,
    counter_data_register,
    dac_codes,
    dac_register,
    dac_volts,
)

SPAN = 1 << 24


def card_on_emulator(model: int = 2, base: int = 0x200, axes: int = 4):
    emulator = EmulatedServoToGo(base, model)
    card = ServoToGoCard(emulator, base, axes)
    card.initialize()
    return card, emulator


def test_register_map_matches_the_documented_layout():
    assert [counter_data_register(n) for n in range(8)] == [0, 1, 4, 5, 8, 9, 12, 13]
    assert [counter_control_register(n) for n in range(8)] == [2, 3, 6, 7, 10, 11, 14, 15]
    assert [dac_register(n) for n in range(8)] == list(range(0x10, 0x20, 2))


@pytest.mark.parametrize("model", [1, 2])
@pytest.mark.parametrize("base", [0x200, 0x260, 0x3E0])
def test_identifies_the_model_at_its_jumpered_address(model, base):
    card, _ = card_on_emulator(model, base)
    assert card.model == model


def test_no_card_at_another_address_is_an_error():
    emulator = EmulatedServoToGo(0x200, 2)
    with pytest.raises(CardError, match="no ServoToGo card at 0x220"):
        ServoToGoCard(emulator, 0x220, 4).initialize()
    with pytest.raises(CardError, match="base address"):
        ServoToGoCard(emulator, 0x210, 4)


def test_initialisation_leaves_counters_at_zero_in_x4_quadrature_and_outputs_off():
    card, emulator = card_on_emulator()
    emulator.feed_encoder_counts([123456, 5, 16_000_000, 77])  # wherever the arm stood
    emulator.feed_encoder_counts([123456 + 9, 5 - 3, 16_000_000, 77 + 4096])
    card.latch_counters()
    assert card.read_counters().tolist() == [9, SPAN - 3, 0, 4096]
    assert all(c.inputs_enabled and c.edges_per_count == 1 for c in emulator.counters[:4])
    assert not emulator.amplifiers_enabled
    assert (emulator.dac_words[:4] == DAC_ZERO_CODE).all()


def test_counts_are_sampled_at_the_latch_not_at_the_read():
    card, emulator = card_on_emulator()
    emulator.feed_encoder_counts([0, 0, 0, 0])
    emulator.feed_encoder_counts([10, 20, 30, 40])
    card.latch_counters()
    emulator.feed_encoder_counts([1000, 2000, 3000, 4000])  # moves after the latch
    assert card.read_counters().tolist() == [10, 20, 30, 40]
    card.latch_counters()
    assert card.read_counters().tolist() == [1000, 2000, 3000, 4000]


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    st.integers(0, SPAN - 1),
    st.lists(st.integers(-3000, 3000), min_size=1, max_size=30),
)
def test_counter_wraps_modulo_2_to_the_24_through_the_simulators_wrap(offset, steps):
    """Whatever the simulator's offset, the card counts the motion, modulo 2²⁴."""
    card, emulator = card_on_emulator()
    sim = offset
    emulator.feed_encoder_counts([sim] * 4)
    moved = 0
    for step in steps:
        sim, moved = (sim + step) % SPAN, moved + step
        emulator.feed_encoder_counts([sim] * 4)
        card.latch_counters()
        assert card.read_counters()[0] == moved % SPAN


def test_byte_pointer_preset_and_x1_mode_of_one_ls7166():
    chip = LS7166()
    chip.command(0x40 | 0x08)  # ICR: enable inputs
    chip.command(0xC0 | 0x01)  # QR: x1
    chip.move(7)  # 7 edges: one full quadrature cycle plus 3
    chip.command(0x03)
    assert [chip.read(), chip.read(), chip.read()] == [1, 0, 0]
    chip.command(0x01)
    for byte in (0x56, 0x34, 0x12):
        chip.write(byte)
    chip.command(0x08 | 0x02 | 0x01)  # preset -> counter -> latch
    assert [chip.read(), chip.read(), chip.read(), chip.read()] == [0x56, 0x34, 0x12, 0x56]
    chip.command(0x20)  # master reset: inputs off
    chip.move(100)
    chip.command(0x03)
    assert chip.read() == 0


def test_dac_codes_follow_the_reversed_offset_binary_scale():
    codes, saturated = dac_codes(np.array([0.0, 10.0, -10.0, 5.0, -5.0, 20.0, -20.0]))
    assert codes.tolist() == [0x1000, 0x0000, 0x1FFF, 0x0800, 0x1800, 0x0000, 0x1FFF]
    assert saturated.tolist() == [False, False, True, False, False, True, True]
    assert dac_volts(codes[:3]).tolist() == [0.0, 10.0, -10.0 * 4095 / 4096]


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.floats(-9.99, 9.99))
def test_dac_resolution_is_half_a_code_within_the_range(volts):
    codes, saturated = dac_codes(np.array([volts]))
    assert not saturated[0]
    assert abs(dac_volts(codes)[0] - volts) <= VOLTS_PER_CODE / 2 + 1e-12


def test_dac_words_and_amplifier_line_reach_the_emulated_amplifiers():
    card, emulator = card_on_emulator(model=1)
    amplifiers = SimulatedAmplifiers(gain=1.0, motors=4)
    codes = np.array([0x1000 - 400, 0x1000 + 4095, 0, DAC_MAX_CODE])
    card.write_dac_codes(codes)
    assert (emulator.dac_words[:4] == codes).all()
    assert amplifiers.currents(emulator).tolist() == [0.0] * 4  # enable line still low
    card.set_amplifiers_enabled(True)
    expected = [400 * VOLTS_PER_CODE, -4095 * VOLTS_PER_CODE, 10.0, -4095 * VOLTS_PER_CODE]
    np.testing.assert_allclose(amplifiers.currents(emulator), expected, rtol=0, atol=1e-15)
    card.set_amplifiers_enabled(False)
    assert not emulator.amplifiers_enabled


def test_accesses_outside_the_card_do_not_reach_it():
    emulator = EmulatedServoToGo(0x200, 2)
    assert emulator.inb(0x1FF) == 0xFF and emulator.inb(0x620) == 0xFF
    emulator.outw(0x1234, 0x1F0)
    assert (emulator.dac_words == DAC_ZERO_CODE).all()


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 0x1F), st.integers(0, 0xFFFF), st.booleans()),
        min_size=1,
        max_size=40,
    )
)
def test_word_and_byte_accesses_give_the_same_registers(accesses):
    """The emulator's one-look-up paths (counter registers, DAC words by ``outw``) answer as
    byte-wise ISA accesses do: a word is its low byte at the port, then its high byte at the
    next; any mix of word and byte writes and reads leaves the same DAC words and reads."""
    words, pairs = EmulatedServoToGo(), EmulatedServoToGo()
    for offset, value, read in accesses:
        port = 0x200 + offset
        if read:
            assert words.inb(port) == pairs.inb(port)
            continue
        words.outw(value, port)
        pairs.outb(value & 0xFF, port)
        pairs.outb(value >> 8, port + 1)
        assert words.dac_words.tolist() == pairs.dac_words.tolist()
    np.testing.assert_array_equal(words.dac_voltages(4), pairs.dac_voltages()[:4])
