"""Instruction semantics of the virtual bus, Protocol 1.0 and 2.0 (ROBOTIS e-manual):
PING, READ, WRITE, REG_WRITE / ACTION, SYNC_WRITE, BULK_READ (MX only on 1.0), SYNC_READ and
REBOOT (2.0); status return level; error bits (1.0) and error numbers + alert (2.0). A chained
read (bulk / sync) stops at the first id that does not answer, as the next servo would wait for
its status forever. Not emulated: FACTORY_RESET and BULK_WRITE (answered with an instruction
error), broadcast PING on 1.0 (the SDK does not offer it either).
"""

from __future__ import annotations

from .clock_device import CLOCK_ID, ClockDevice
from .protocol import BROADCAST_ID, Inst, Packet, status1, status2
from .servo import ServoError, VirtualServo

__all__ = ["InstructionSet", "Reply"]

#: One status packet to send: (id, bytes, return delay [s]).
Reply = tuple[int, bytes, float]


class InstructionSet:
    """Mixed into VirtualBus: needs .servos, .clock, .stats and ._log_torque()."""

    servos: dict[int, VirtualServo]
    clock: ClockDevice | None
    stats: dict[str, int]

    def _log_torque(self) -> None: ...

    def _servo_at(self, dxl_id: int, protocol: int) -> VirtualServo | None:
        """The servo speaking `protocol` whose ID register holds dxl_id now (a client may have
        written it; a servo of the other protocol at the same id does not hear the packet)."""
        for s in self.servos.values():
            if s.protocol == protocol and s.id == dxl_id:
                return s
        return None

    def _device(self, dxl_id: int, protocol: int) -> VirtualServo | ClockDevice | None:
        dev = self._servo_at(dxl_id, protocol)
        if dev is None and self.clock is not None and dxl_id == CLOCK_ID and protocol == 2:
            dev = self.clock
        return dev

    def _targets(self, dxl_id: int, protocol: int) -> list[VirtualServo]:
        if dxl_id == BROADCAST_ID:
            return [s for s in self.servos.values() if s.protocol == protocol]
        dev = self._servo_at(dxl_id, protocol)
        return [dev] if dev is not None else []

    def handle(self, pkt: Packet) -> list[Reply]:
        """Execute one instruction packet; returns the status packets (id, bytes, delay [s])."""
        self.stats["packets"] += 1
        try:
            return self._handle1(pkt) if pkt.protocol == 1 else self._handle2(pkt)
        finally:
            self._log_torque()

    # Protocol 1.0 -------------------------------------------------------------------------
    def _action(self, dxl_id: int, protocol: int, unicast: bool, reply) -> list[Reply]:
        """ACTION (both protocols): apply each addressed servo's registered write."""
        out: list[Reply] = []
        for s in self._targets(dxl_id, protocol):
            if s.registered:
                adr, data = s.registered
                s.registered = None
                s.write(adr, data)
            if unicast and s.status_return_level == 2:
                out.append(reply(s, 0))
        return out

    def _reply1(self, dev: VirtualServo, err: int, params: bytes = b"") -> Reply:
        bits = dev.p1_error_bits()
        bits |= {ServoError.RANGE: 0x08, ServoError.ACCESS: 0x08, ServoError.LENGTH: 0x08,
                 ServoError.ANGLE: 0x02}.get(err, 0)
        return (dev.id, status1(dev.id, bits, params), dev.return_delay_s)

    def _handle1(self, pkt: Packet) -> list[Reply]:
        unicast = pkt.id != BROADCAST_ID
        dev = self._servo_at(pkt.id, 1) if unicast else None
        if dev is not None and dev.protocol != 1:
            dev = None
        if not pkt.valid:
            self.stats["bad_checksum"] += 1
            return [(dev.id, status1(dev.id, dev.p1_error_bits() | 0x10), dev.return_delay_s)] if dev else []
        inst, p = pkt.instruction, pkt.params
        out: list[Reply] = []
        if inst == Inst.PING:
            return [self._reply1(dev, 0)] if dev else []
        if inst == Inst.READ and dev and len(p) == 2:
            data, err = dev.read(p[0], p[1])
            return [self._reply1(dev, err, data)] if dev.status_return_level >= 1 else []
        if inst in (Inst.WRITE, Inst.REG_WRITE) and len(p) >= 2:
            for s in self._targets(pkt.id, 1):
                if inst == Inst.WRITE:
                    err = s.write(p[0], p[1:])
                else:
                    err = s.check_write(p[0], p[1:])
                    if not err:
                        s.registered = (p[0], bytes(p[1:]))
                if unicast and s.status_return_level == 2:
                    out.append(self._reply1(s, err))
            return out
        if inst == Inst.ACTION:
            return self._action(pkt.id, 1, unicast, self._reply1)
        if inst == Inst.SYNC_WRITE and not unicast and len(p) >= 2:
            adr, n = p[0], p[1]
            for k in range(2, len(p) - n, n + 1):
                s = self._servo_at(p[k], 1)
                if s is not None and s.protocol == 1:
                    s.write(adr, p[k + 1 : k + 1 + n])
            return []
        if inst == Inst.BULK_READ and not unicast and len(p) >= 4:
            for k in range(1, len(p) - 2, 3):
                n, dxl_id, adr = p[k], p[k + 1], p[k + 2]
                s = self._servo_at(dxl_id, 1)
                if s is None or s.protocol != 1 or not s.table.bulk_read:
                    break  # the next servo waits for this one's status forever
                data, err = s.read(adr, n)
                out.append(self._reply1(s, err, data))
            return out
        return [(dev.id, status1(dev.id, dev.p1_error_bits() | 0x40), dev.return_delay_s)] if dev else []

    # Protocol 2.0 -------------------------------------------------------------------------
    def _reply2(self, dev: VirtualServo | ClockDevice, err: int, params: bytes = b"") -> Reply:
        code = {ServoError.RANGE: 4, ServoError.ACCESS: 7, ServoError.LENGTH: 5}.get(err, 0)
        alert = 0x80 if dev.has_alert() else 0
        return (dev.id, status2(dev.id, alert | code, params), dev.return_delay_s)

    def _handle2(self, pkt: Packet) -> list[Reply]:
        unicast = pkt.id != BROADCAST_ID
        dev = self._device(pkt.id, 2) if unicast else None
        inst, p = pkt.instruction, pkt.params
        if not pkt.valid:
            self.stats["bad_checksum"] += 1
            return [(dev.id, status2(dev.id, 3), dev.return_delay_s)] if dev else []
        out: list[Reply] = []
        if inst == Inst.PING:
            devs: list = [dev] if dev else ([] if unicast else sorted(self._targets(BROADCAST_ID, 2), key=lambda s: s.id))
            if not unicast and self.clock is not None:
                devs.append(self.clock)
            for d in devs:
                model, _ = d.read(0, 3)
                out.append(self._reply2(d, 0, model))
            return out
        if inst == Inst.READ and dev and len(p) == 4:
            data, err = dev.read(_u16(p, 0), _u16(p, 2))
            return [self._reply2(dev, err, data)] if dev.status_return_level >= 1 else []
        if inst in (Inst.WRITE, Inst.REG_WRITE) and len(p) >= 3:
            targets = [dev] if dev else ([] if unicast else self._targets(BROADCAST_ID, 2))
            for s in targets:
                adr, data = _u16(p, 0), p[2:]
                if inst == Inst.WRITE:
                    err = s.write(adr, data)
                elif isinstance(s, VirtualServo):
                    err = s.check_write(adr, data)
                    if not err:
                        s.registered = (adr, bytes(data))
                else:
                    err = ServoError.ACCESS
                if unicast and s.status_return_level == 2:
                    out.append(self._reply2(s, err))
            return out
        if inst == Inst.ACTION:
            return self._action(pkt.id, 2, unicast, self._reply2)
        if inst == Inst.REBOOT:
            for s in self._targets(pkt.id, 2):
                if unicast and s.status_return_level == 2:
                    out.append(self._reply2(s, 0))
                s.reboot()
            return out
        if inst == Inst.SYNC_WRITE and not unicast and len(p) >= 4:
            adr, n = _u16(p, 0), _u16(p, 2)
            for k in range(4, len(p) - n, n + 1):
                s = self._device(p[k], 2)
                if s is not None:
                    s.write(adr, p[k + 1 : k + 1 + n])
            return []
        if inst == Inst.SYNC_READ and not unicast and len(p) >= 5:
            adr, n = _u16(p, 0), _u16(p, 2)
            for dxl_id in p[4:]:
                s = self._device(dxl_id, 2)
                if s is None:
                    break  # the next id waits for this one's status
                data, err = s.read(adr, n)
                out.append(self._reply2(s, err, data))
            return out
        if inst == Inst.BULK_READ and not unicast and len(p) >= 5:
            for k in range(0, len(p) - 4, 5):
                s = self._device(p[k], 2)
                if s is None:
                    break
                data, err = s.read(_u16(p, k + 1), _u16(p, k + 3))
                out.append(self._reply2(s, err, data))
            return out
        return [(dev.id, status2(dev.id, 2), dev.return_delay_s)] if dev else []


def _u16(p: bytes, k: int) -> int:
    return p[k] | (p[k + 1] << 8)
