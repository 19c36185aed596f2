"""Control tables as data: every register of the three servo models on the rexarm.

Addresses, sizes, access, defaults and ranges from the ROBOTIS e-manual pages of the MX-28
(Protocol 1.0 firmware), AX-12A and XL-320 (shared/REFERENCE.md section 1 lists the subset the
arm uses). Nothing here knows about radians: registers hold raw unsigned integers.

Bus code looks registers up by name (``table.reg("goal_position")``); the virtual bus uses the
same tables to serve reads and writes, so the two sides cannot disagree about an address.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Register", "ControlTable", "TABLES", "table_for", "MODEL_NUMBERS"]


@dataclass(frozen=True)
class Register:
    """One control-table entry: address, size [bytes], access, EEPROM or RAM, default, range."""

    name: str
    address: int
    size: int
    writable: bool
    eeprom: bool
    default: int = 0
    lo: int = 0
    hi: int | None = None  # None: the full unsigned range of `size` bytes

    @property
    def maximum(self) -> int:
        return self.hi if self.hi is not None else (1 << (8 * self.size)) - 1


@dataclass(frozen=True)
class ControlTable:
    """The registers of one servo model, and which bus features it supports."""

    model: str
    model_number: int
    protocol: float
    registers: tuple[Register, ...]
    firmware: int
    bulk_read: bool  # answers BULK_READ (MX on 1.0; every 2.0 servo)
    sync_read: bool  # answers SYNC_READ (2.0 only)

    # Lookups by name and by byte span (built once: the bus looks registers up per packet).
    _by_name: dict[str, Register] = field(init=False, repr=False, compare=False)
    _spans: dict[tuple[int, int], tuple[Register, ...]] = field(init=False, repr=False, compare=False)
    size: int = field(init=False, repr=False, compare=False)  # bytes of the table (last register's end)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_name", {r.name: r for r in self.registers})
        object.__setattr__(self, "_spans", {})
        object.__setattr__(self, "size", max(r.address + r.size for r in self.registers))

    def reg(self, name: str) -> Register:
        try:
            return self._by_name[name]
        except KeyError:
            names = ", ".join(r.name for r in self.registers)
            raise KeyError(f"{self.model} has no register {name!r}; registers: {names}") from None

    def has(self, name: str) -> bool:
        return name in self._by_name

    def overlapping(self, address: int, end: int) -> tuple[Register, ...]:
        """The registers that share a byte with [address, end), in table order."""
        key = (address, end)
        regs = self._spans.get(key)
        if regs is None:
            regs = tuple(r for r in self.registers if r.address < end and r.address + r.size > address)
            self._spans[key] = regs
        return regs

    def at(self, address: int) -> Register | None:
        """The register that covers byte `address`, if any."""
        for r in self.registers:
            if r.address <= address < r.address + r.size:
                return r
        return None


def _R(name: str, adr: int, size: int, rw: bool, eeprom: bool, default: int = 0, lo: int = 0, hi: int | None = None) -> Register:
    return Register(name, adr, size, rw, eeprom, default, lo, hi)


# MX-28, Protocol 1.0 firmware (e-manual "MX-28(Protocol 1.0)", control table). Baud register
# value 1 = 1 Mbps (2 Mbps / (value + 1)), the course's setting.
_MX28 = ControlTable(
    "MX-28", 29, 1.0,
    (
        _R("model_number", 0, 2, False, True, 29),
        _R("firmware_version", 2, 1, False, True, 36),
        _R("id", 3, 1, True, True, 1, 0, 252),
        _R("baud_rate", 4, 1, True, True, 1, 0, 254),
        _R("return_delay_time", 5, 1, True, True, 250, 0, 254),
        _R("cw_angle_limit", 6, 2, True, True, 0, 0, 4095),
        _R("ccw_angle_limit", 8, 2, True, True, 4095, 0, 4095),
        _R("temperature_limit", 11, 1, True, True, 80, 0, 100),
        _R("min_voltage_limit", 12, 1, True, True, 60, 50, 160),
        _R("max_voltage_limit", 13, 1, True, True, 160, 50, 160),
        _R("max_torque", 14, 2, True, True, 1023, 0, 1023),
        _R("status_return_level", 16, 1, True, True, 2, 0, 2),
        _R("alarm_led", 17, 1, True, True, 36, 0, 127),
        _R("shutdown", 18, 1, True, True, 36, 0, 127),
        _R("multi_turn_offset", 20, 2, True, True, 0),
        _R("resolution_divider", 22, 1, True, True, 1, 1, 4),
        _R("torque_enable", 24, 1, True, False, 0, 0, 1),
        _R("led", 25, 1, True, False, 0, 0, 1),
        _R("d_gain", 26, 1, True, False, 0, 0, 254),
        _R("i_gain", 27, 1, True, False, 0, 0, 254),
        _R("p_gain", 28, 1, True, False, 32, 0, 254),
        _R("goal_position", 30, 2, True, False, 0, 0, 4095),
        _R("moving_speed", 32, 2, True, False, 0, 0, 1023),
        _R("torque_limit", 34, 2, True, False, 1023, 0, 1023),
        _R("present_position", 36, 2, False, False),
        _R("present_speed", 38, 2, False, False),
        _R("present_load", 40, 2, False, False),
        _R("present_voltage", 42, 1, False, False),
        _R("present_temperature", 43, 1, False, False),
        _R("registered", 44, 1, False, False),
        _R("moving", 46, 1, False, False),
        _R("lock", 47, 1, True, False, 0, 0, 1),
        _R("punch", 48, 2, True, False, 0, 0, 1023),
        _R("goal_acceleration", 73, 1, True, False, 0, 0, 254),
    ),
    firmware=36, bulk_read=True, sync_read=False,
)

# AX-12A (e-manual "AX-12/AX-12A", control table): the MX addresses, with compliance margins and
# slopes at 26..29 instead of PID gains; no bulk read.
_AX12A = ControlTable(
    "AX-12A", 12, 1.0,
    (
        _R("model_number", 0, 2, False, True, 12),
        _R("firmware_version", 2, 1, False, True, 24),
        _R("id", 3, 1, True, True, 1, 0, 252),
        _R("baud_rate", 4, 1, True, True, 1, 0, 254),
        _R("return_delay_time", 5, 1, True, True, 250, 0, 254),
        _R("cw_angle_limit", 6, 2, True, True, 0, 0, 1023),
        _R("ccw_angle_limit", 8, 2, True, True, 1023, 0, 1023),
        _R("temperature_limit", 11, 1, True, True, 70, 0, 99),
        _R("min_voltage_limit", 12, 1, True, True, 60, 50, 250),
        _R("max_voltage_limit", 13, 1, True, True, 140, 50, 250),
        _R("max_torque", 14, 2, True, True, 1023, 0, 1023),
        _R("status_return_level", 16, 1, True, True, 2, 0, 2),
        _R("alarm_led", 17, 1, True, True, 36, 0, 127),
        _R("shutdown", 18, 1, True, True, 36, 0, 127),
        _R("torque_enable", 24, 1, True, False, 0, 0, 1),
        _R("led", 25, 1, True, False, 0, 0, 1),
        _R("cw_compliance_margin", 26, 1, True, False, 1, 0, 255),
        _R("ccw_compliance_margin", 27, 1, True, False, 1, 0, 255),
        _R("cw_compliance_slope", 28, 1, True, False, 32, 0, 254),
        _R("ccw_compliance_slope", 29, 1, True, False, 32, 0, 254),
        _R("goal_position", 30, 2, True, False, 0, 0, 1023),
        _R("moving_speed", 32, 2, True, False, 0, 0, 1023),
        _R("torque_limit", 34, 2, True, False, 1023, 0, 1023),
        _R("present_position", 36, 2, False, False),
        _R("present_speed", 38, 2, False, False),
        _R("present_load", 40, 2, False, False),
        _R("present_voltage", 42, 1, False, False),
        _R("present_temperature", 43, 1, False, False),
        _R("registered", 44, 1, False, False),
        _R("moving", 46, 1, False, False),
        _R("lock", 47, 1, True, False, 0, 0, 1),
        _R("punch", 48, 2, True, False, 32, 0, 1023),
    ),
    firmware=24, bulk_read=False, sync_read=False,
)

# XL-320, Protocol 2.0 (e-manual "XL-320", control table). Baud register 3 = 1 Mbps. EEPROM
# (addresses < 24) is write-protected while torque is on. Hardware error status at 50.
_XL320 = ControlTable(
    "XL-320", 350, 2.0,
    (
        _R("model_number", 0, 2, False, True, 350),
        _R("firmware_version", 2, 1, False, True, 29),
        _R("id", 3, 1, True, True, 1, 0, 252),
        _R("baud_rate", 4, 1, True, True, 3, 0, 3),
        _R("return_delay_time", 5, 1, True, True, 250, 0, 254),
        _R("cw_angle_limit", 6, 2, True, True, 0, 0, 1023),
        _R("ccw_angle_limit", 8, 2, True, True, 1023, 0, 1023),
        _R("control_mode", 11, 1, True, True, 2, 1, 2),
        _R("temperature_limit", 12, 1, True, True, 65, 0, 150),
        _R("min_voltage_limit", 13, 1, True, True, 60, 50, 250),
        _R("max_voltage_limit", 14, 1, True, True, 90, 50, 250),
        _R("max_torque", 15, 2, True, True, 1023, 0, 1023),
        _R("status_return_level", 17, 1, True, True, 2, 0, 2),
        _R("shutdown", 18, 1, True, True, 3, 0, 7),
        _R("torque_enable", 24, 1, True, False, 0, 0, 1),
        _R("led", 25, 1, True, False, 0, 0, 7),
        _R("d_gain", 27, 1, True, False, 0, 0, 254),
        _R("i_gain", 28, 1, True, False, 0, 0, 254),
        _R("p_gain", 29, 1, True, False, 32, 0, 254),
        _R("goal_position", 30, 2, True, False, 0, 0, 1023),
        _R("moving_speed", 32, 2, True, False, 0, 0, 2047),
        _R("torque_limit", 35, 2, True, False, 1023, 0, 1023),
        _R("present_position", 37, 2, False, False),
        _R("present_speed", 39, 2, False, False),
        _R("present_load", 41, 2, False, False),
        _R("present_voltage", 45, 1, False, False),
        _R("present_temperature", 46, 1, False, False),
        _R("registered", 47, 1, False, False),
        _R("moving", 49, 1, False, False),
        _R("hardware_error_status", 50, 1, False, False),
        _R("punch", 51, 2, True, False, 32, 0, 1023),
    ),
    firmware=29, bulk_read=True, sync_read=True,
)

#: Control tables by model name (the names used in robot.SERVO_MODELS and hw/rexarm.toml).
TABLES: dict[str, ControlTable] = {t.model: t for t in (_MX28, _AX12A, _XL320)}
#: Model name by model number, as a ping reports it.
MODEL_NUMBERS: dict[int, str] = {t.model_number: t.model for t in TABLES.values()}


def table_for(model: str) -> ControlTable:
    try:
        return TABLES[model]
    except KeyError:
        raise KeyError(f"no control table for servo model {model!r}; known: {', '.join(TABLES)}") from None
