"""The ServoToGo 8-axis ISA servo I/O card (Model I and II) at register level: the WAM's
motion I/O (thesis §4.5.1, Fig. 4.11).

Written from the card's public documentation as recorded in LinuxCNC's ``hal_stg`` driver
(register map ``hal_stg.h``; protocol ``hal_stg.c``, itself based on the vendor's STGMEMBS
code) and CHAI 3D's ServoToGo driver. Facts used (offsets from the base address, which a
jumper sets to ``0x200 + 0x20 i``, i = 0..15):

* **Encoder counters**: one LSI LS7166 24-bit quadrature counter per axis; axis ``n`` has
  its data register at ``2n − n mod 2`` and its control register two bytes above
  (0x00/0x02 for axis 0, 0x01/0x03 for axis 1, 0x04/0x06 for axis 2, ...). A control byte
  selects one of four LS7166 registers by its top two bits: master control (MCR, ``00``),
  input control (ICR, ``01``), output/counter control (OCCR, ``10``) and quadrature (QR,
  ``11``). Initialisation: MCR master reset; ICR "enable inputs A/B" with the output latch
  loaded by command; OCCR binary counting; QR ×4 quadrature; MCR counter reset. Reading:
  MCR "transfer counter to output latch + reset byte pointer", then three reads of the data
  register give bytes 0, 1, 2 (least significant first). The count wraps modulo 2²⁴.
* **DACs**: eight 13-bit DACs, one 16-bit word each at ``0x10 + 2n``, ±10 V, offset binary
  with the slope reversed: code ``0x1000`` is 0 V, code 0 is +10 V, ``0x1FFF`` is
  −10 V · 4095/4096, i.e. ``V = (0x1000 − code) · 10/4096`` V (one code = 2.44 mV).
* **Board test** ``BRDTST`` at 0x403: the low nibble reads the address jumper; eight reads of
  the high nibble give a serial bit (bit 3) and its index (bits 0–2); the bits form 0x75 on
  a Model I card and 0x74 on a Model II.
* **Digital I/O**: port D at 0x401 (Model I, second 82C55) or 0x405 (Model II); the port
  direction register at 0x407 (0x82: port D output) resets the Model I interrupt control
  (INTC, 0x405) or the Model II CNTRL0 (0x401) register, which is saved and restored.

The WAM's amplifier-enable line is wired to port D bit 0 (high = amplifiers on) in this
suite; the thesis does not document the wiring, so this is our convention (README).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_drivers.port_io import PortIO

MAX_AXES = 8
COUNTER_BITS = 24
ADDRESS_SPAN = 0x420  # the card decodes base + 0x000 ... base + 0x41F

# --- DACs ------------------------------------------------------------------------------
DAC_BASE = 0x10
DAC_ZERO_CODE = 0x1000  # 0 V
DAC_MAX_CODE = 0x1FFF
DAC_FULL_SCALE = 10.0  # V
VOLTS_PER_CODE = DAC_FULL_SCALE / DAC_ZERO_CODE  # 2.44 mV

# --- LS7166 counter commands (control register) ------------------------------------------
MCR = 0x00
ICR = 0x40
OCCR = 0x80
QR = 0xC0
MCR_RESET_POINTER = 0x01
MCR_LATCH = 0x02  # transfer the counter to the output latch
MCR_RESET_COUNTER = 0x04
MCR_PRESET_TO_COUNTER = 0x08
MCR_MASTER_RESET = 0x20
ICR_ENABLE_INPUTS = 0x08
ICR_LATCH_ON_COMMAND = 0x20  # "OL load (P3)" in hal_stg: the latch loads on an MCR command
QR_X4 = 0x03
COUNTER_INIT = (
    MCR | MCR_MASTER_RESET | MCR_LATCH | MCR_RESET_POINTER,
    ICR | ICR_LATCH_ON_COMMAND | ICR_ENABLE_INPUTS,
    OCCR,
    QR | QR_X4,
    MCR | MCR_RESET_COUNTER,
)
LATCH_AND_RESET_POINTER = MCR | MCR_LATCH | MCR_RESET_POINTER

# --- board identification and digital I/O -------------------------------------------------
BRDTST = 0x403
MODEL_SERIAL = {0x75: 1, 0x74: 2}
PORT_D = {1: 0x401, 2: 0x405}
PORT_D_SAVED = {1: 0x405, 2: 0x401}  # INTC (Model I) / CNTRL0 (Model II), reset by 0x407
PORT_DIRECTION = 0x407
PORT_D_OUTPUT = 0x82
AMPLIFIER_ENABLE_BIT = 0x01


def counter_data_register(axis: int) -> int:
    """Offset of axis ``axis``'s LS7166 data register (0x00, 0x01, 0x04, 0x05, ...)."""
    return 2 * axis - axis % 2


def counter_control_register(axis: int) -> int:
    """Offset of axis ``axis``'s LS7166 control register (data register + 2)."""
    return counter_data_register(axis) + 2


def dac_register(axis: int) -> int:
    """Offset of axis ``axis``'s DAC word."""
    return DAC_BASE + 2 * axis


def dac_codes(volts: NDArray) -> tuple[NDArray, NDArray]:
    """DAC codes nearest to ``volts`` and which of them saturated at the ±10 V range."""
    ideal = DAC_ZERO_CODE - np.rint(np.asarray(volts, dtype=float) / VOLTS_PER_CODE)
    codes = np.clip(ideal, 0, DAC_MAX_CODE)
    return codes.astype(np.int64), codes != ideal


def dac_volts(codes: NDArray) -> NDArray:
    """Output voltage of DAC codes: ``(0x1000 − code) · 10/4096`` V."""
    return (DAC_ZERO_CODE - (np.asarray(codes, dtype=np.int64) & DAC_MAX_CODE)) * VOLTS_PER_CODE


class CardError(RuntimeError):
    """No ServoToGo card answers at the configured address, or it is not usable."""


class ServoToGoCard:
    """The card's register protocol over a :class:`~wam_drivers.port_io.PortIO` backend.

    ``axes`` channels are used (the WAM: 4, motors M1..M4 on axes 0..3).
    """

    def __init__(self, io: PortIO, base: int, axes: int) -> None:
        if base < 0x200 or base > 0x3E0 or base % 0x20:
            raise CardError(f"base address {base:#x} is not one of 0x200, 0x220, ..., 0x3e0")
        if not 1 <= axes <= MAX_AXES:
            raise CardError(f"axes must be 1..{MAX_AXES}, got {axes}")
        self.io, self.base, self.axes = io, base, axes
        self.model = 0
        self._data = [base + counter_data_register(n) for n in range(axes)]
        self._control = [base + counter_control_register(n) for n in range(axes)]
        self._dacs = [base + dac_register(n) for n in range(axes)]
        self._counts = np.zeros(axes, dtype=np.int64)
        self._port_d = 0

    # --- set-up ------------------------------------------------------------------------
    def identify(self) -> int:
        """The card model (1 or 2) from the BRDTST jumper and serial sequence."""
        io, port = self.io, self.base + BRDTST
        jumper = (self.base - 0x200) // 0x20
        if io.inb(port) & 0x0F != jumper:
            raise CardError(f"no ServoToGo card at {self.base:#x} (BRDTST jumper mismatch)")
        serial = 0
        for _ in range(8):
            nibble = io.inb(port) >> 4
            if nibble & 0x08:
                serial |= 1 << (nibble & 0x07)
        if serial not in MODEL_SERIAL:
            raise CardError(f"no ServoToGo card at {self.base:#x} (serial {serial:#04x})")
        return MODEL_SERIAL[serial]

    def initialize(self) -> None:
        """Identify the card, reset and configure the counters (×4 quadrature, count 0), set
        every DAC to 0 V and the amplifier-enable line low (outputs off)."""
        self.model = self.identify()
        for control in self._control:
            for command in COUNTER_INIT:
                self.io.outb(command, control)
        self.write_dac_codes(np.full(self.axes, DAC_ZERO_CODE))
        saved = self.base + PORT_D_SAVED[self.model]
        kept = self.io.inb(saved)
        self.io.outb(PORT_D_OUTPUT, self.base + PORT_DIRECTION)
        self.io.outb(kept, saved)
        self.set_amplifiers_enabled(False)

    # --- encoder counters --------------------------------------------------------------
    def latch_counters(self) -> None:
        """Transfer every counter to its output latch (one sampling instant for all axes)."""
        for control in self._control:
            self.io.outb(LATCH_AND_RESET_POINTER, control)

    def read_counters(self) -> NDArray:
        """The latched 24-bit counts, in [0, 2²⁴) (a view refilled at each call)."""
        io, counts = self.io, self._counts
        for n, data in enumerate(self._data):
            counts[n] = io.inb(data) | (io.inb(data) << 8) | (io.inb(data) << 16)
        return counts

    # --- outputs -----------------------------------------------------------------------
    def write_dac_codes(self, codes: NDArray) -> None:
        """Write one 13-bit code to each DAC (see :func:`dac_codes`)."""
        outw = self.io.outw
        for port, code in zip(self._dacs, np.asarray(codes, dtype=np.int64).tolist(), strict=True):
            outw(code & DAC_MAX_CODE, port)

    def set_amplifiers_enabled(self, enabled: bool) -> None:
        """Drive the amplifier-enable line (port D bit 0)."""
        if enabled:
            self._port_d |= AMPLIFIER_ENABLE_BIT
        else:
            self._port_d &= ~AMPLIFIER_ENABLE_BIT
        if not self.model:
            raise CardError("the card is not initialised")
        self.io.outb(self._port_d, self.base + PORT_D[self.model])
