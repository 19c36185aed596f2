"""The bus layer: dynamixel-sdk transactions for the rexarm's mixed 1.0 / 2.0 bus.

Above the SDK's PortHandler / PacketHandler: sync write of goal + moving speed per protocol,
register reads and writes, torque and its release; every transaction retried within a
bounded wall-clock window; status and hardware-error bits decoded into named faults. The
cycle's state read is in reads.py, the port and clocks in transport.py, the connect sequence
in connect.py. Values cross this module's interface in SI units; ticks are made and read back
only through units.JointUnits.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

from dynamixel_sdk import COMM_RX_CORRUPT, COMM_SUCCESS, GroupSyncWrite, PacketHandler

from ..errors import HardwareError
from .faults import FATAL, P2_ALERT, P2_ERRORS, ServoFault, decode_p1, decode_xl_hardware
from .profile import HardwareProfile, JointProfile
from .connect import JointStatus, connect
from .tables import ControlTable, table_for
from .transport import PORT_ERRORS, BusClock, Port, PortLost, WallClock, open_port, port_error_reason
from .clock_device import CLOCK_ID, CLOCK_MODEL
from .reads import State, present_fields, read_state

__all__ = ["Bridge", "ServoFault", "State"]

T = TypeVar("T")
_P1_RETRY_BITS = 0x10  # checksum: our instruction arrived corrupted, send it again
_P2_RETRY_ERRORS = {3}  # CRC


class Bridge:
    """The servos of a hardware profile on one port."""

    def __init__(self, profile: HardwareProfile, port: str) -> None:
        self.profile = profile
        self.port_name = port
        self.joints = profile.joints
        self.tables: list[ControlTable] = [table_for(j.model) for j in self.joints]
        self.port: Port | None = None
        self.ph1 = PacketHandler(1.0)
        self.ph2 = PacketHandler(2.0)
        self.clock: WallClock | BusClock = WallClock()
        self.stats = {"transactions": 0, "retries": 0}
        self.retry_log: list[str] = []  # what was retried and why (the latest 100)
        self.warnings: list[str] = []
        self._srl: dict[int, int] = {}
        self.port_lost: str | None = None  # why the port failed in the latest transaction
        # One transaction at a time: the E-stop sends its torque-off from its own thread,
        # between two packet exchanges of the control loop.
        self.lock = threading.RLock()
        self.estopped = False  # after emergency_off() only torque release goes out
        self._releasing: int | None = None  # the thread releasing torque (it may transact)
        self._emergency_sent = threading.Event()
        self._mx = [i for i, (j, t) in enumerate(zip(self.joints, self.tables)) if t.protocol == 1.0 and t.bulk_read]
        self._p1_plain = [i for i, (j, t) in enumerate(zip(self.joints, self.tables)) if t.protocol == 1.0 and not t.bulk_read]
        self._p2 = [i for i, t in enumerate(self.tables) if t.protocol == 2.0]
        # Where each present register sits in a block read from present_position, per servo.
        self._fields = [present_fields(t) for t in self.tables]

    # --- port -----------------------------------------------------------------------------
    def open(self) -> list[JointStatus]:
        """Open the port, ping every id, check models, clear safe latched faults; returns the report."""
        self.port = open_port(self.port_name, self.profile.baud, self.profile.latency_timer_ms)
        try:
            return connect(self)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        with self.lock:  # not in the middle of another thread's transaction
            if self.port is not None and self.port.is_open:
                self.port.is_using = False
                try:
                    self.port.closePort()
                except PORT_ERRORS:  # the port is already gone
                    pass
            self.port = None

    # --- transactions ---------------------------------------------------------------------
    def _transact(self, what: str, attempt: Callable[[], tuple[bool, T, str]], max_tries: int | None = None) -> T:
        assert self.port is not None, "bridge is not open"
        t0 = time.monotonic()
        tries, last = 0, ""
        while True:
            if self.estopped and self._releasing != threading.get_ident():
                raise HardwareError("E-stop: torque released")
            tries += 1
            self.stats["transactions"] += 1
            try:
                with self.lock:
                    if self.port is None:  # closed by another thread meanwhile
                        raise HardwareError(f"{what}: the port {self.port_name} was closed")
                    self.port.is_using = False  # an interrupted transaction must not leave the port "busy"
                    ok, value, last = attempt()
            except PORT_ERRORS as e:  # the port itself failed: retried in the window, then PortLost
                self.port_lost = f"{port_error_reason(e)}"
                ok, value, last = False, None, f"port error: {self.port_lost}"
                if tries >= (max_tries or self.profile.retries) or time.monotonic() - t0 > self.profile.retry_window_s:
                    raise PortLost(f"port {self.port_name} lost ({self.port_lost}) during {what}, "
                                   f"after {tries} tries in {time.monotonic() - t0:.2f} s") from e
            if ok:
                self.port_lost = None
                return value  # type: ignore[return-value]
            self.stats["retries"] += 1
            self.retry_log = self.retry_log[-99:] + [f"{what}: {last}"]
            if tries >= (max_tries or self.profile.retries) or time.monotonic() - t0 > self.profile.retry_window_s:
                raise HardwareError(f"{what}: no valid status after {tries} tries in {time.monotonic() - t0:.2f} s ({last})")

    def _ph(self, i: int):
        return self.ph1 if self.tables[i].protocol == 1.0 else self.ph2

    def _status_ok(self, protocol: float, result: int, error: int, data: list[int] | None = None, n: int = 0) -> tuple[bool, str]:
        ph = self.ph1 if protocol == 1.0 else self.ph2
        if result != COMM_SUCCESS:
            return False, ph.getTxRxResult(result)
        if data is not None and len(data) != n:  # a late status of an earlier instruction
            return False, f"status carried {len(data)} bytes, expected {n}"
        if protocol == 1.0 and error & _P1_RETRY_BITS:
            return False, "servo saw a bad checksum"
        if protocol == 2.0 and (error & 0x7F) in _P2_RETRY_ERRORS:
            return False, "servo saw a bad CRC"
        return True, ""

    def _ping(self, ph, dxl_id: int) -> tuple[int, int, int]:
        """The SDK's ping (model, result, error). Its protocol 1.0 ping reads the model number
        after the status and indexes the reply unchecked: a short, late status (seen once in
        ~10 suite runs against the virtual bus under load) raises IndexError there. That counts
        as a corrupt reply, which the caller retries."""
        try:
            return ph.ping(self.port, dxl_id)
        except IndexError:
            return 0, COMM_RX_CORRUPT, 0

    def ping(self, j: JointProfile, tries: int | None = None) -> int | None:
        ph = self.ph1 if j.protocol == 1.0 else self.ph2

        def attempt() -> tuple[bool, int | None, str]:
            model, result, error = self._ping(ph, j.id)
            ok, msg = self._status_ok(j.protocol, result, error)
            return ok, (model if ok else None), msg

        try:
            return self._transact(f"ping {j.label()}", attempt, tries)
        except HardwareError:
            return None

    def ping_clock(self) -> bool:
        assert self.port is not None
        self.port.is_using = False
        model, result, _ = self._ping(self.ph2, CLOCK_ID)
        return result == COMM_SUCCESS and model == CLOCK_MODEL

    def read2(self, dxl_id: int, address: int, length: int, what: str) -> list[int]:
        def attempt() -> tuple[bool, list[int], str]:
            data, result, error = self.ph2.readTxRx(self.port, dxl_id, address, length)
            ok, msg = self._status_ok(2.0, result, error, data, length)
            return ok, data, msg

        return self._transact(f"read {what}", attempt)

    def write2(self, dxl_id: int, address: int, data: bytes, what: str, timeout_ms: float | None = None) -> None:
        def attempt() -> tuple[bool, None, str]:
            result = self.ph2.writeTxOnly(self.port, dxl_id, address, len(data), list(data))
            if result != COMM_SUCCESS:
                return False, None, self.ph2.getTxRxResult(result)
            if timeout_ms is not None:
                self.port.setPacketTimeoutMillis(timeout_ms)
            else:
                self.port.setPacketTimeout(11)
            _, result, error = self.ph2.readRx(self.port, dxl_id, 0)
            ok, msg = self._status_ok(2.0, result, error)
            return ok, None, msg

        self._transact(f"write {what}", attempt)

    def read_reg(self, i: int, name: str) -> int:
        j, r = self.joints[i], self.tables[i].reg(name)
        ph = self._ph(i)

        def attempt() -> tuple[bool, int, str]:
            data, result, error = ph.readTxRx(self.port, j.id, r.address, r.size)
            ok, msg = self._status_ok(j.protocol, result, error, data, r.size)
            return ok, (int.from_bytes(bytes(data), "little") if ok else 0), msg

        return self._transact(f"read {name} of {j.label()}", attempt)

    def write_reg(self, i: int, name: str, value: int) -> None:
        j, r = self.joints[i], self.tables[i].reg(name)
        ph = self._ph(i)
        data = list(int(value).to_bytes(r.size, "little"))

        def attempt() -> tuple[bool, None, str]:
            if self._srl.get(j.id, 2) < 2:
                result = ph.writeTxOnly(self.port, j.id, r.address, r.size, data)
                return result == COMM_SUCCESS, None, ph.getTxRxResult(result)
            result, error = ph.writeTxRx(self.port, j.id, r.address, r.size, data)
            ok, msg = self._status_ok(j.protocol, result, error)
            return ok, None, msg

        self._transact(f"write {name} of {j.label()}", attempt)

    def _sync_write(self, idx: Sequence[int], name: str, values: dict[int, bytes], max_tries: int | None = None) -> None:
        """One SYNC_WRITE per protocol of register `name` (may span the next registers)."""
        for ids, ph in ((self._p1_ids(idx), self.ph1), (self._p2_ids(idx), self.ph2)):
            if not ids:
                continue
            first = ids[0]
            r = self.tables[first].reg(name)
            n = len(values[first])
            group = GroupSyncWrite(self.port, ph, r.address, n)
            for i in ids:
                group.addParam(self.joints[i].id, list(values[i]))

            def attempt() -> tuple[bool, None, str]:
                result = group.txPacket()
                return result == COMM_SUCCESS, None, ph.getTxRxResult(result)

            self._transact(f"sync write {name}", attempt, max_tries)

    def _p1_ids(self, idx: Sequence[int]) -> list[int]:
        return [i for i in idx if self.tables[i].protocol == 1.0]

    def _p2_ids(self, idx: Sequence[int]) -> list[int]:
        return [i for i in idx if self.tables[i].protocol == 2.0]

    # --- commands (SI in) -----------------------------------------------------------------
    def write_goals(self, idx: Sequence[int], q_rad: Sequence[float], speed_rad_s: Sequence[float]) -> None:
        """Goal position and moving speed together: 4 bytes from goal_position, sync write."""
        vals = {}
        for i, q, v in zip(idx, q_rad, speed_rad_s):
            u = self.joints[i].units
            vals[i] = u.q_to_ticks(q).to_bytes(2, "little") + u.speed_to_units(v).to_bytes(2, "little")
        self._sync_write(list(idx), "goal_position", vals)

    def write_speeds(self, idx: Sequence[int], speed_rad_s: Sequence[float]) -> None:
        vals = {i: self.joints[i].units.speed_to_units(v).to_bytes(2, "little") for i, v in zip(idx, speed_rad_s)}
        self._sync_write(list(idx), "moving_speed", vals)

    def write_torque_limits(self, idx: Sequence[int], fraction: Sequence[float]) -> None:
        from .units import JointUnits

        vals = {i: JointUnits.fraction_to_units(f).to_bytes(2, "little") for i, f in zip(idx, fraction)}
        self._sync_write(list(idx), "torque_limit", vals)

    def set_torque(self, idx: Sequence[int] | range, on: bool, *, verify: bool = True) -> None:
        """Torque enable by sync write, then read back (and re-send) until every servo agrees."""
        idx = list(idx)
        want = b"\x01" if on else b"\x00"
        for _ in range(self.profile.retries):
            self._sync_write(idx, "torque_enable", {i: want for i in idx})
            if not verify:
                return
            wrong = [i for i in idx if self.read_reg(i, "torque_enable") != want[0]]
            if not wrong:
                return
            if on:  # a latched fault refuses torque: say which
                faults = {self.joints[i].label(): self.latched_faults(i) for i in wrong}
                if any(faults.values()):
                    raise ServoFault("; ".join(f"{k}: {', '.join(v)}" for k, v in faults.items() if v))
            idx = wrong
        raise HardwareError(f"torque {'enable' if on else 'release'} not confirmed by {', '.join(self.joints[i].label() for i in idx)}")

    def emergency_off(self) -> None:
        """E-stop, from any thread: end the status wait in flight, then one unverified torque-off
        sync write per protocol before anything else goes out; the control loop sends nothing
        after it but the (verified) release_torque()."""
        port = self.port
        if port is None:
            return
        self.estopped = True
        port.abort.set()
        try:
            with self.lock:
                port.abort.clear()
                if self.port is None:  # closed meanwhile
                    return
                idx = list(range(len(self.joints)))
                self._releasing = threading.get_ident()
                try:
                    self._sync_write(idx, "torque_enable", {i: b"\x00" for i in idx}, max_tries=2)
                except HardwareError:
                    pass  # release_torque() tries again, verified
                finally:
                    self._releasing = None
        finally:
            self._emergency_sent.set()

    def release_torque(self) -> None:
        """Best effort, never raises: torque off on every servo (used on E-stop, exit, errors)."""
        if self.port is None:
            return
        if self.estopped:  # let the E-stop's own torque-off go out first: it is the fast one
            self._emergency_sent.wait(0.5)
        with self.lock:  # the whole release, so no other thread's packet goes out in between
            self._releasing = threading.get_ident()
            try:
                self._release_torque()
            finally:
                self._releasing = None

    def _release_torque(self) -> None:
        try:
            if self.port_lost is None:  # a lost port gets one unverified try, not a retry window
                self.set_torque(range(len(self.joints)), False)
                return
        except HardwareError:
            pass
        try:
            idx = list(range(len(self.joints)))
            self._sync_write(idx, "torque_enable", {i: b"\x00" for i in idx}, max_tries=1 if self.port_lost else None)
        except HardwareError:
            pass

    # --- reads (SI out; the group reads are in reads.py) ----------------------------------
    def read_state(self, telemetry: bool = False) -> State:
        """Present position, speed, load (+ voltage, temperature) of every servo, and faults."""
        return read_state(self, telemetry)

    # --- faults ---------------------------------------------------------------------------
    def _decode(self, i: int, error: int) -> list[str]:
        if self.tables[i].protocol == 1.0:
            names = decode_p1(error)
        else:
            names = [P2_ERRORS[error & 0x7F]] if error & 0x7F in P2_ERRORS else []
            if error & P2_ALERT:
                names += decode_xl_hardware(self.read_reg(i, "hardware_error_status")) or ["alert"]
        for n in names:
            if n not in FATAL:
                self.warnings.append(f"{self.joints[i].label()}: {n}")
        return names

    def latched_faults(self, i: int) -> list[str]:
        if self.tables[i].protocol == 2.0:
            return decode_xl_hardware(self.read_reg(i, "hardware_error_status"))
        j = self.joints[i]

        def attempt() -> tuple[bool, int, str]:
            _, result, error = self._ping(self.ph1, j.id)
            ok, msg = self._status_ok(1.0, result, error)
            return ok, error, msg

        return [n for n in decode_p1(self._transact(f"ping {j.label()}", attempt)) if n in FATAL]

    def reboot(self, i: int) -> None:
        """Protocol 2.0 REBOOT of servo i."""
        j = self.joints[i]

        def attempt() -> tuple[bool, None, str]:
            result, error = self.ph2.reboot(self.port, j.id)
            return result == COMM_SUCCESS, None, self.ph2.getTxRxResult(result)

        self._transact(f"reboot {j.label()}", attempt)

    def describe_faults(self, faults: dict[str, list[str]]) -> str:
        return "; ".join(f"{self.profile.joint(n).label()}: {', '.join(v)}" for n, v in faults.items())
