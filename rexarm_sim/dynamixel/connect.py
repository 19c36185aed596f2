"""The connect sequence: ping every id, check model numbers against the profile, find the clock
device of a virtual bus, start with torque off, read limits / telemetry / latched faults, and
clear a latched fault where it is safe (XL-320: REBOOT; 1.0: torque re-enable); a report per joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..errors import HardwareError
from .faults import ServoFault
from .profile import JointProfile
from .tables import MODEL_NUMBERS, table_for
from .transport import BusClock

if TYPE_CHECKING:
    from .bridge import Bridge

__all__ = ["JointStatus", "connect"]


@dataclass
class JointStatus:
    """What connect found at one joint's id."""

    joint: JointProfile
    model_number: int | None = None
    cw_limit_rad: float | None = None
    ccw_limit_rad: float | None = None
    temperature_c: float | None = None
    voltage_v: float | None = None
    return_delay_us: int | None = None
    status_return_level: int | None = None
    faults: list[str] = field(default_factory=list)  # latched at connect (empty once cleared)
    rebooted: bool = False  # 2.0 servo rebooted to clear a latched fault
    cleared: bool = False  # a latched fault was found and cleared
    found: list[str] = field(default_factory=list)  # what was latched before clearing

    @property
    def expected_model_number(self) -> int:
        return table_for(self.joint.model).model_number



def connect(bridge: Bridge) -> list[JointStatus]:
    report = [JointStatus(j) for j in bridge.joints]
    for st in report:  # one quick pass first: a dead bus (or wrong baud) fails fast
        st.model_number = bridge.ping(st.joint, tries=1)
    if any(st.model_number is not None for st in report):
        for st in report:
            if st.model_number is None:
                st.model_number = bridge.ping(st.joint)
    answered = [s for s in report if s.model_number is not None]
    ids = ", ".join(str(j.id) for j in bridge.joints)
    if not answered:
        raise HardwareError(
            f"no servo answered on {bridge.port_name} at {bridge.profile.baud} baud (expected ids {ids}); "
            "check the 12 V supply, the wiring and that the servos run at this baud rate"
        )
    missing = [s.joint.label() for s in report if s.model_number is None]
    if missing:
        raise HardwareError(f"no answer from {', '.join(missing)} on {bridge.port_name} (expected ids {ids} to answer)")
    wrong = [
        f"{s.joint.label()}: model number {s.model_number} ({MODEL_NUMBERS.get(s.model_number, 'unknown')}), "
        f"profile expects {s.expected_model_number} ({s.joint.model})"
        for s in report if s.model_number != s.expected_model_number
    ]
    if wrong:
        raise HardwareError("wrong servo model: " + "; ".join(wrong))
    if bridge.ping_clock():
        bridge.clock = BusClock(bridge)
    bridge.set_torque(range(len(bridge.joints)), False)
    for i, st in enumerate(report):
        j = bridge.joints[i]
        st.status_return_level = bridge.read_reg(i, "status_return_level")
        bridge._srl[j.id] = st.status_return_level
        delay = 2 * bridge.read_reg(i, "return_delay_time")
        want = bridge.profile.return_delay_us
        if want is not None and delay != want:
            bridge.write_reg(i, "return_delay_time", want // 2)
            delay = 2 * bridge.read_reg(i, "return_delay_time")
        st.return_delay_us = delay
        u = j.units
        st.cw_limit_rad, st.ccw_limit_rad = sorted(u.ticks_to_q(bridge.read_reg(i, r)) for r in ("cw_angle_limit", "ccw_angle_limit"))
        st.temperature_c = float(bridge.read_reg(i, "present_temperature"))
        st.voltage_v = u.voltage_v(bridge.read_reg(i, "present_voltage"))
        st.faults = bridge.latched_faults(i)
        if st.faults:
            st.found = list(st.faults)
            _clear_latched(bridge, i, st)
    return report


def _clear_latched(bridge: Bridge, i: int, st: JointStatus) -> None:
    """A fault latched from an earlier run: clear it if its cause is gone, else refuse."""
    j = bridge.joints[i]
    limit = bridge.read_reg(i, "temperature_limit")
    temp = bridge.read_reg(i, "present_temperature")
    if temp >= limit - 5:
        raise ServoFault(f"{j.label()}: {', '.join(st.faults)} latched at {temp} C (limit {limit} C): let it cool, then retry")
    if bridge.tables[i].protocol == 2.0:
        # Safe: torque is off on every servo (connect released it) and the servo is cool.
        bridge.reboot(i)
        st.rebooted = True
    else:
        # 1.0: the latch clears when torque is enabled again; hold the present position
        # (goal := present) so that the moment of torque does not move the joint.
        bridge.write_reg(i, "goal_position", bridge.read_reg(i, "present_position"))
        bridge.write_reg(i, "torque_enable", 1)
        bridge.write_reg(i, "torque_enable", 0)
        st.rebooted = False
    st.faults = bridge.latched_faults(i)
    if st.faults:
        raise ServoFault(f"{j.label()}: {', '.join(st.faults)} stays latched after clearing it")
    st.cleared = True
