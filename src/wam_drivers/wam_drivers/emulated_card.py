"""The ServoToGo card emulated at register level: the simulated backend of the card layer.

:class:`EmulatedServoToGo` implements :class:`~wam_drivers.port_io.PortIO`, so the same
:class:`~wam_drivers.servotogo.ServoToGoCard` code that would drive the real card runs on it.
Its two sides:

* the **bus side** (``inb``/``outb``/``inw``/``outw``) answers like the card: eight LS7166
  counters (output latch, preset register, byte pointer, input enable, quadrature mode,
  master reset), eight 13-bit DAC words, the BRDTST identification sequence, and the
  digital port D with its direction register; everything else reads back what was written.
* the **wiring side**: :meth:`EmulatedServoToGo.feed_encoder_counts` drives the counters'
  quadrature inputs from the simulator's encoder counts (``wam/motors/encoder_counts``, only
  the motion between samples counts, as on the real inputs: the card's counters start from
  wherever the arm stood at their reset, whatever offset the simulator's counts carry), and
  :class:`SimulatedAmplifiers` turns the DAC voltages into motor currents through the
  amplifier gain while the amplifier-enable line is high (``wam/motors/current_command``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_drivers.servotogo import (
    ADDRESS_SPAN,
    AMPLIFIER_ENABLE_BIT,
    BRDTST,
    COUNTER_BITS,
    DAC_BASE,
    DAC_ZERO_CODE,
    ICR,
    ICR_ENABLE_INPUTS,
    MAX_AXES,
    MCR,
    MCR_LATCH,
    MCR_MASTER_RESET,
    MCR_PRESET_TO_COUNTER,
    MCR_RESET_COUNTER,
    MCR_RESET_POINTER,
    PORT_D,
    PORT_D_OUTPUT,
    PORT_D_SAVED,
    PORT_DIRECTION,
    QR,
    dac_volts,
)

COUNTER_SPAN = 1 << COUNTER_BITS


def _reads_zero() -> int:
    """A read of an LS7166 control register (write-only): the bus reads 0."""
    return 0


SERIAL = {1: 0x75, 2: 0x74}
EDGES_PER_COUNT = {1: 4, 2: 2, 3: 1}  # QR mode bits: ×1, ×2, ×4 quadrature


class LS7166:
    """One LSI LS7166 24-bit quadrature counter, binary counting mode."""

    def __init__(self) -> None:
        self.master_reset()
        self._edges = 0  # quadrature edges seen on inputs A/B (×4 resolution)

    def master_reset(self) -> None:
        self.counter = self.latch = self.preset = self.pointer = 0
        self.inputs_enabled = False
        self.edges_per_count = 0  # 0: not in quadrature mode (A/B would be up/down clocks)

    def command(self, byte: int) -> None:
        """A byte written to the control register."""
        register = byte & 0xC0
        if register == MCR:
            if byte & MCR_MASTER_RESET:
                self.master_reset()
            if byte & MCR_RESET_COUNTER:
                self.counter = 0
            if byte & MCR_PRESET_TO_COUNTER:
                self.counter = self.preset
            if byte & MCR_LATCH:
                self.latch = self.counter
            if byte & MCR_RESET_POINTER:
                self.pointer = 0
        elif register == ICR:
            self.inputs_enabled = bool(byte & ICR_ENABLE_INPUTS)
        elif register == QR:
            self.edges_per_count = EDGES_PER_COUNT.get(byte & 0x03, 0)
        # OCCR: binary counting, normal mode, is the only mode emulated

    def read(self) -> int:
        """A read of the data register: the output latch, byte by byte."""
        value = (self.latch >> (8 * self.pointer)) & 0xFF
        self.pointer = (self.pointer + 1) % 3
        return value

    def write(self, byte: int) -> None:
        """A write to the data register: the preset register, byte by byte."""
        shift = 8 * self.pointer
        self.preset = (self.preset & ~(0xFF << shift)) | ((byte & 0xFF) << shift)
        self.pointer = (self.pointer + 1) % 3

    def move(self, edges: int) -> None:
        """The encoder turned by ``edges`` quadrature edges (signed)."""
        before, self._edges = self._edges, self._edges + edges
        if self.inputs_enabled and self.edges_per_count:
            step = self._edges // self.edges_per_count - before // self.edges_per_count
            self.counter = (self.counter + step) % COUNTER_SPAN


class EmulatedServoToGo:
    """A ServoToGo card (Model I or II) at ``base``, emulated behind the port I/O interface."""

    def __init__(self, base: int = 0x200, model: int = 2) -> None:
        if model not in SERIAL:
            raise ValueError(f"model must be 1 or 2, got {model}")
        self.base, self.model = base, model
        self.counters = [LS7166() for _ in range(MAX_AXES)]
        self._dac_words = [DAC_ZERO_CODE] * MAX_AXES
        # the registers of every cycle (counters, DAC words) as one look-up per access
        self._readers: dict[int, Callable[[], int]] = {}
        self._writers: dict[int, Callable[[int], None]] = {}
        for offset in range(DAC_BASE):
            counter, is_control = self._counter_register(offset)
            self._readers[base + offset] = _reads_zero if is_control else counter.read
            self._writers[base + offset] = counter.command if is_control else counter.write
        self._dac_ports = {base + DAC_BASE + 2 * axis: axis for axis in range(MAX_AXES)}
        self._bytes: dict[int, int] = {}
        self._serial_bit = 0
        self._port_d_is_output = False
        self._last_counts: list[int] | None = None

    # --- bus side ----------------------------------------------------------------------
    @property
    def dac_words(self) -> NDArray:
        """The 16-bit words written to the eight DACs."""
        return np.array(self._dac_words, dtype=np.int64)

    def _counter_register(self, offset: int) -> tuple[LS7166, bool]:
        """(counter, is_control) of a counter offset 0x00..0x0F."""
        pair, within = divmod(offset, 4)
        return self.counters[2 * pair + within % 2], within >= 2

    def inb(self, port: int) -> int:
        reader = self._readers.get(port)
        if reader is not None:  # a counter register
            return reader()
        offset = port - self.base
        if not 0 <= offset < ADDRESS_SPAN:
            return 0xFF  # nothing drives the ISA bus
        if offset < DAC_BASE + 2 * MAX_AXES:
            return 0xFF  # the DACs are write-only
        if offset == BRDTST:
            index = self._serial_bit
            self._serial_bit = (index + 1) % 8
            serial = (SERIAL[self.model] >> index) & 1
            jumper = (self.base - 0x200) // 0x20
            return jumper | (((serial << 3) | index) << 4)
        return self._bytes.get(offset, 0)

    def outb(self, value: int, port: int) -> None:
        writer = self._writers.get(port)
        if writer is not None:  # a counter register
            writer(value & 0xFF)
            return
        offset = port - self.base
        if not 0 <= offset < ADDRESS_SPAN:
            return
        value &= 0xFF
        if DAC_BASE <= offset < DAC_BASE + 2 * MAX_AXES:
            axis, high = divmod(offset - DAC_BASE, 2)
            shift = 8 * high
            word = self._dac_words[axis]
            self._dac_words[axis] = (word & ~(0xFF << shift)) | (value << shift)
        elif offset == PORT_DIRECTION:
            self._port_d_is_output = value == PORT_D_OUTPUT
            self._bytes[PORT_D[self.model]] = 0  # a mode set clears the outputs...
            self._bytes[PORT_D_SAVED[self.model]] = 0  # ...and the shared control register
            self._bytes[offset] = value
        else:
            self._bytes[offset] = value

    def inw(self, port: int) -> int:
        return self.inb(port) | (self.inb(port + 1) << 8)

    def outw(self, value: int, port: int) -> None:
        axis = self._dac_ports.get(port)
        if axis is not None:  # a DAC word: its two bytes at once (what the two writes give)
            self._dac_words[axis] = value & 0xFFFF
            return
        self.outb(value & 0xFF, port)
        self.outb((value >> 8) & 0xFF, port + 1)

    # --- wiring side -------------------------------------------------------------------
    def feed_encoder_counts(self, counts: NDArray, counter_bits: int = COUNTER_BITS) -> None:
        """Move the encoders to the simulator's (wrapped) counts of motors 0..len-1.

        Only the change since the previous call reaches the counters (the first call only
        sets the reference), so an offset in the simulator's counts never shows up here.
        """
        counts = [int(c) for c in np.asarray(counts).tolist()]  # 4 numbers: Python ints
        previous, self._last_counts = self._last_counts, counts
        if previous is None:
            return
        span = 1 << counter_bits
        for counter, now, before in zip(self.counters, counts, previous, strict=False):
            delta = (now - before) % span  # the shortest way round the wrap
            counter.move(delta - span if delta >= span // 2 else delta)

    def dac_voltages(self, count: int = MAX_AXES) -> NDArray:
        """Output voltages of the first ``count`` DACs (all eight by default)."""
        return dac_volts(np.array(self._dac_words[:count]))

    @property
    def amplifiers_enabled(self) -> bool:
        """The amplifier-enable line (port D bit 0) is driven high."""
        port_d = self._bytes.get(PORT_D[self.model], 0)
        return self._port_d_is_output and bool(port_d & AMPLIFIER_ENABLE_BIT)


@dataclass(frozen=True)
class SimulatedAmplifiers:
    """Current amplifiers driven by the card's DACs: ``I = gain · V`` while enabled, else 0."""

    gain: float  # A/V
    motors: int

    def currents(self, card: EmulatedServoToGo) -> NDArray:
        if not card.amplifiers_enabled:
            return np.zeros(self.motors)
        return self.gain * card.dac_voltages(self.motors)
