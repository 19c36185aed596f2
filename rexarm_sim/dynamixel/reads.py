"""Reading the servos' state in one cycle: a bulk read of the MX-28s (one instruction, three
status packets; the SDK 4.1 GroupBulkRead passes a wrong argument count to the 1.0 handler, so
the 1.0 handler is called directly), plain reads of the other 1.0 servos and a sync read of the
XL-320s, each a retried transaction of the bridge; the registers decoded into SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from dynamixel_sdk import COMM_SUCCESS

from .tables import ControlTable

if TYPE_CHECKING:
    from .bridge import Bridge

__all__ = ["State", "present_fields", "read_state"]


@dataclass
class State:
    """One read of every servo, profile order; telemetry is NaN when not read this cycle."""

    positions_rad: np.ndarray
    speeds_rad_s: np.ndarray
    loads: np.ndarray
    voltages_v: np.ndarray
    temperatures_c: np.ndarray
    faults: dict[str, list[str]]


def read_state(bridge: Bridge, telemetry: bool = False) -> State:
    """Present position, speed, load (+ voltage, temperature) of every servo, and faults."""
    n = len(bridge.joints)
    raw: dict[int, tuple[bytes, int]] = {}
    _bulk_read_mx(bridge, telemetry, raw)
    for i in bridge._p1_plain:
        raw[i] = _read_block(bridge, i, telemetry)
    _sync_read_p2(bridge, telemetry, raw)
    pos, vel, load = np.zeros(n), np.zeros(n), np.zeros(n)
    volt, temp = np.full(n, math.nan), np.full(n, math.nan)
    faults: dict[str, list[str]] = {}
    for i, (data, error) in raw.items():
        u, f = bridge.joints[i].units, bridge._fields[i]
        pos[i] = u.ticks_to_q(int.from_bytes(data[f["present_position"]], "little"))
        vel[i] = u.present_speed(int.from_bytes(data[f["present_speed"]], "little"))
        load[i] = u.present_load(int.from_bytes(data[f["present_load"]], "little"))
        if telemetry:
            volt[i] = u.voltage_v(int.from_bytes(data[f["present_voltage"]], "little"))
            temp[i] = float(int.from_bytes(data[f["present_temperature"]], "little"))
        names = bridge._decode(i, error) if error else []  # 0: no fault in either protocol
        if names:
            faults[bridge.joints[i].name] = names
    return State(pos, vel, load, volt, temp, faults)


def _span(bridge: Bridge, i: int, telemetry: bool) -> tuple[int, int]:
    t = bridge.tables[i]
    first = t.reg("present_position").address
    last = t.reg("present_temperature" if telemetry else "present_load")
    return first, last.address + last.size - first


def _read_block(bridge: Bridge, i: int, telemetry: bool) -> tuple[bytes, int]:
    j, (adr, n) = bridge.joints[i], _span(bridge, i, telemetry)

    def attempt() -> tuple[bool, tuple[bytes, int], str]:
        data, result, error = bridge.ph1.readTxRx(bridge.port, j.id, adr, n)
        ok, msg = bridge._status_ok(1.0, result, error, data, n)
        return ok, (bytes(data), error), msg

    return bridge._transact(f"read {j.label()}", attempt)


def _bulk_read_mx(bridge: Bridge, telemetry: bool, out: dict[int, tuple[bytes, int]]) -> None:
    if not bridge._mx:
        return
    param: list[int] = []
    for i in bridge._mx:
        adr, n = _span(bridge, i, telemetry)
        param += [n, bridge.joints[i].id, adr]

    def attempt() -> tuple[bool, dict[int, tuple[bytes, int]], str]:
        result = bridge.ph1.bulkReadTx(bridge.port, param, len(param))
        if result != COMM_SUCCESS:
            return False, {}, bridge.ph1.getTxRxResult(result)
        got: dict[int, tuple[bytes, int]] = {}
        for k, i in enumerate(bridge._mx):
            data, result, error = bridge.ph1.readRx(bridge.port, bridge.joints[i].id, param[3 * k])
            ok, msg = bridge._status_ok(1.0, result, error, data, param[3 * k])
            if not ok:
                return False, {}, f"{bridge.joints[i].label()}: {msg}"
            got[i] = (bytes(data), error)
        return True, got, ""

    out.update(bridge._transact("bulk read MX-28", attempt))


def _sync_read_p2(bridge: Bridge, telemetry: bool, out: dict[int, tuple[bytes, int]]) -> None:
    if not bridge._p2:
        return
    adr, n = _span(bridge, bridge._p2[0], telemetry)
    ids = [bridge.joints[i].id for i in bridge._p2]

    def attempt() -> tuple[bool, dict[int, tuple[bytes, int]], str]:
        result = bridge.ph2.syncReadTx(bridge.port, adr, n, ids, len(ids), False)
        if result != COMM_SUCCESS:
            return False, {}, bridge.ph2.getTxRxResult(result)
        got: dict[int, tuple[bytes, int]] = {}
        for i in bridge._p2:
            data, result, error = bridge.ph2.readRx(bridge.port, bridge.joints[i].id, n)
            ok, msg = bridge._status_ok(2.0, result, error, data, n)
            if not ok:
                return False, {}, f"{bridge.joints[i].label()}: {msg}"
            got[i] = (bytes(data), error)
        return True, got, ""

    out.update(bridge._transact("sync read XL-320", attempt))


def present_fields(t: ControlTable) -> dict[str, slice]:
    """Byte slices of the present registers in a block read from present_position."""
    base = t.reg("present_position").address
    regs = (t.reg(n) for n in ("present_position", "present_speed", "present_load", "present_voltage", "present_temperature"))
    return {r.name: slice(r.address - base, r.address - base + r.size) for r in regs}
