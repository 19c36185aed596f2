"""The virtual bus's clock device: an extra Protocol 2.0 device (not a servo) whose registers
read the twin's simulated time and, when `target_time_us` is written, step the twin to that
absolute time before the status packet goes back (lockstep; see virtual_bus.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .servo import ServoError

if TYPE_CHECKING:
    from .virtual_bus import VirtualBus

__all__ = ["CLOCK_ID", "CLOCK_MODEL", "CLOCK_REGS", "ClockDevice"]

#: The clock device's id (Protocol 2.0) and model number (not a ROBOTIS model).
CLOCK_ID = 200
CLOCK_MODEL = 0x5C10
#: Clock device registers: name -> (address, size). target_time_us is the only writable one.
CLOCK_REGS = {"model_number": (0, 2), "firmware_version": (2, 1), "id": (3, 1),
              "sim_time_us": (8, 8), "target_time_us": (16, 8), "timestep_us": (24, 4)}
_CLOCK_SIZE = 28
#: Furthest one write may step the twin [s]: the bridge steps one control cycle (20 ms); a
#: stray write of a huge target would otherwise keep the bus busy for hours.
MAX_STEP_S = 1.0


class ClockDevice:
    """The clock device: reads the twin's time, steps it to a target on write."""

    protocol = 2
    status_return_level = 2
    return_delay_s = 0.0

    def __init__(self, bus: VirtualBus) -> None:
        self.bus = bus
        self.id = CLOCK_ID

    def _mem(self) -> bytearray:
        b = self.bus
        mem = bytearray(_CLOCK_SIZE)
        mem[0:2] = CLOCK_MODEL.to_bytes(2, "little")
        mem[2] = 1
        mem[3] = CLOCK_ID
        mem[8:16] = round(b.twin.time_s * 1e6).to_bytes(8, "little")
        mem[16:24] = round(b.target_s * 1e6).to_bytes(8, "little")
        mem[24:28] = round(b.twin.timestep_s * 1e6).to_bytes(4, "little")
        return mem

    def read(self, address: int, length: int) -> tuple[bytes, int]:
        if length < 1 or address + length > _CLOCK_SIZE:
            return b"", ServoError.LENGTH
        return bytes(self._mem()[address : address + length]), ServoError.NONE

    def write(self, address: int, data: bytes) -> int:
        if (address, len(data)) != (16, 8):
            return ServoError.ACCESS
        target_s = int.from_bytes(data, "little") / 1e6
        if target_s > self.bus.twin.time_s + MAX_STEP_S:
            return ServoError.RANGE
        self.bus.clock_written()
        self.bus.advance_to(target_s)
        return ServoError.NONE

    def has_alert(self) -> bool:
        return False
