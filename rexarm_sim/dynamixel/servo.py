"""One virtual servo: its control-table memory, read/write rules and latched faults.

Reads and writes work on raw bytes of the model's control table (tables.py); the registers the
motor acts on (goal, moving speed, torque limit, torque enable) are handed to TwinServos in SI
units through the joint's JointUnits, and the present registers a read returns are refreshed
from the twin just before it.
"""

from __future__ import annotations

from ..robot import JOINTS
from .faults import P1_BIT_OF, XL_BIT_OF, AMBIENT_C
from .profile import JointProfile
from .tables import ControlTable, table_for
from .twin_servos import TwinServos

__all__ = ["VirtualServo", "ServoError"]

# Nominal supply voltages [V] (datasheets: MX-28 / AX-12A 12 V, XL-320 7.4 V).
_SUPPLY_V = {"MX-28": 12.0, "AX-12A": 12.0, "XL-320": 7.4}


class ServoError:
    """Protocol error codes a read/write can end with (mapped per protocol on the reply)."""

    NONE = 0
    RANGE = 1  # value out of range / read-only target  (1.0: range bit; 2.0: data range / access)
    ACCESS = 2
    LENGTH = 3
    ANGLE = 4  # goal outside the angle limits (1.0 angle-limit bit; clamped)


class VirtualServo:
    """A servo at one id on the virtual bus, mounted on one joint of the twin."""

    def __init__(self, joint: JointProfile, motors: TwinServos) -> None:
        self.joint = joint
        self.table: ControlTable = table_for(joint.model)
        self.protocol = 2 if self.table.protocol == 2.0 else 1
        self.index = JOINTS.index(joint.name)
        self.motors = motors
        self.units = joint.units
        self.mem = bytearray(self.table.size)
        self.latched: set[str] = set()  # fault names currently latched (overload, overheating, ...)
        self.temperature_c = AMBIENT_C
        self.registered: tuple[int, bytes] | None = None
        self._id_adr = self.table.reg("id").address  # one byte: the bus looks ids up per packet
        self._power_on()

    @property
    def id(self) -> int:
        return self.mem[self._id_adr]

    # --- memory -------------------------------------------------------------------------
    def get(self, name: str) -> int:
        r = self.table.reg(name)
        return int.from_bytes(self.mem[r.address : r.address + r.size], "little")

    def _set(self, name: str, value: int) -> None:
        r = self.table.reg(name)
        self.mem[r.address : r.address + r.size] = int(value).to_bytes(r.size, "little")

    def _power_on(self, keep_eeprom: bool = False) -> None:
        """Defaults for every register (RAM only on reboot); angle limits from the profile."""
        for r in self.table.registers:
            if keep_eeprom and r.eeprom:
                continue
            self._set(r.name, r.default)
        if not keep_eeprom:
            self._set("id", self.joint.id)
            lo, hi = sorted(self.units.q_to_ticks(q) for q in (self.joint.lower_rad, self.joint.upper_rad))
            self._set("cw_angle_limit", lo)
            self._set("ccw_angle_limit", hi)
        self._set("torque_limit", self.get("max_torque"))
        self._set("goal_position", self.units.q_to_ticks(self.motors.present()[self.index]))
        self.motors.set_goal(self.index, self.units.ticks_to_q(self.get("goal_position")))
        self.latched.clear()
        self.registered = None
        self.motors.set_enabled(self.index, False)
        self.motors.set_limit(self.index, self.get("torque_limit") / 1023.0)
        self.motors.set_speed(self.index, 0.0)
        self.refresh()

    def reboot(self) -> None:
        """Protocol 2.0 REBOOT: RAM back to defaults, latched hardware errors cleared."""
        self._power_on(keep_eeprom=True)

    @property
    def status_return_level(self) -> int:
        return self.get("status_return_level")

    @property
    def return_delay_s(self) -> float:
        return 2e-6 * self.get("return_delay_time")

    def refresh(self, address: int = 0, end: int | None = None) -> None:
        """Copy the simulated state into the present-value registers that share a byte with
        [address, end) (all of them by default): a read refreshes what it returns."""
        names = {r.name for r in self.table.overlapping(address, self.table.size if end is None else end)}
        i, u, m = self.index, self.units, self.motors
        if "present_position" in names:
            self._set("present_position", u.q_to_ticks(m.present_at(i)))
        if "present_speed" in names:
            self._set("present_speed", u.present_speed_raw(m.velocity_at(i)))
        if "present_load" in names:
            self._set("present_load", u.present_load_raw(m.load_at(i)))
        if "present_voltage" in names:
            self._set("present_voltage", u.voltage_raw(_SUPPLY_V[self.joint.model]))
        if "present_temperature" in names:
            self._set("present_temperature", u.temperature_raw(self.temperature_c))
        if "registered" in names:
            self._set("registered", 1 if self.registered else 0)
        if "moving" in names:
            self._set("moving", int(bool(m.moving()[i])))
        if "torque_enable" in names:
            self._set("torque_enable", int(bool(m.enabled[i])))
        if "hardware_error_status" in names:
            self._set("hardware_error_status", sum(XL_BIT_OF[f] for f in self.latched))

    # --- error byte ---------------------------------------------------------------------
    def p1_error_bits(self) -> int:
        return sum(P1_BIT_OF[f] for f in self.latched)

    def has_alert(self) -> bool:
        return bool(self.latched)

    # --- access -------------------------------------------------------------------------
    def read(self, address: int, length: int) -> tuple[bytes, int]:
        if length < 1 or address + length > self.table.size:
            return b"", ServoError.LENGTH
        self.refresh(address, address + length)
        return bytes(self.mem[address : address + length]), ServoError.NONE

    def check_write(self, address: int, data: bytes) -> int:
        """Whether a write may proceed (no side effects)."""
        end = address + len(data)
        if not data or end > self.table.size:
            return ServoError.LENGTH
        scratch = bytearray(self.mem)
        scratch[address:end] = data
        for r in self.table.overlapping(address, end):
            if not r.writable:
                return ServoError.ACCESS
            if r.eeprom and self.protocol == 2 and self.motors.enabled[self.index]:
                return ServoError.ACCESS  # XL-320: EEPROM locked while torque is on
            v = int.from_bytes(scratch[r.address : r.address + r.size], "little")
            if not r.lo <= v <= r.maximum:
                return ServoError.RANGE
        return ServoError.NONE

    def write(self, address: int, data: bytes) -> int:
        err = self.check_write(address, data)
        if err:
            return err
        end = address + len(data)
        self.mem[address:end] = data
        result = ServoError.NONE
        touched = {r.name for r in self.table.overlapping(address, end)}
        i, u, m = self.index, self.units, self.motors
        if "torque_limit" in touched or "max_torque" in touched:
            m.set_limit(i, min(self.get("torque_limit"), self.get("max_torque")) / 1023.0)
        if "moving_speed" in touched:
            m.set_speed(i, u.units_to_speed(self.get("moving_speed")) if self.get("moving_speed") & 0x3FF else 0.0)
        if "torque_enable" in touched:
            on = bool(self.get("torque_enable"))
            if on and self.latched:
                if self.protocol == 1:
                    # 1.0: re-enabling torque clears a latched overload, and an overheating once
                    # the servo is back under its temperature limit.
                    self.latched.discard("overload")
                    if self.temperature_c <= self.get("temperature_limit"):
                        self.latched.discard("overheating")
                if self.latched:
                    on = False  # still latched: torque stays off (2.0 needs a REBOOT)
            m.set_enabled(i, on)
        if "goal_position" in touched:
            ticks = self.get("goal_position")
            lo, hi = self.get("cw_angle_limit"), self.get("ccw_angle_limit")
            if not lo <= ticks <= hi:
                ticks = min(max(ticks, lo), hi)
                self._set("goal_position", ticks)
                result = ServoError.ANGLE
            m.set_goal(i, u.ticks_to_q(ticks))
        return result

    # --- faults -------------------------------------------------------------------------
    def latch(self, fault: str) -> None:
        """Raise a fault; if the shutdown register says so, the torque drops and stays off."""
        self.latched.add(fault)
        bit = P1_BIT_OF[fault] if self.protocol == 1 else XL_BIT_OF[fault]
        if self.get("shutdown") & bit:
            self.motors.set_enabled(self.index, False)
