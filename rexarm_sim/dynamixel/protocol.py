"""Dynamixel packets, Protocol 1.0 and 2.0: framing, checksum, CRC-16, byte stuffing, parsing.

Written for the servo side (the virtual bus); the host side is dynamixel-sdk. Byte layouts from
the ROBOTIS e-manual, https://emanual.robotis.com/docs/en/dxl/protocol1/ and .../protocol2/:

- 1.0: FF FF ID LEN INST|ERR PARAMS... CHK, LEN = params + 2, CHK = ~(ID + LEN + ... ) & 0xFF.
  Worked example (e-manual, READ_DATA): read 1 byte at 0x2B from id 1 is
  FF FF 01 04 02 2B 01 CC; the status FF FF 01 03 00 20 DB (32 deg C).
- 2.0: FF FF FD 00 ID LEN_L LEN_H INST PARAMS... CRC_L CRC_H, LEN = params + 3 (after stuffing);
  CRC-16 (polynomial 0x8005, initial value 0, not reflected) over everything before the CRC,
  computed after byte stuffing; stuffing inserts FD after every FF FF FD between instruction
  and CRC. Worked example (e-manual, PING): FF FF FD 00 01 03 00 01 19 4E.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Inst",
    "Packet",
    "PacketParser",
    "checksum1",
    "crc16",
    "stuff",
    "unstuff",
    "instruction1",
    "instruction2",
    "status1",
    "status2",
    "BROADCAST_ID",
    "STATUS_INST",
    "MAX_P2_LENGTH",
]

BROADCAST_ID = 0xFE
STATUS_INST = 0x55  # 2.0 status packets carry this instruction byte
#: The longest 2.0 packet (its length field) a receiver takes; a longer one is not a packet: its
#: header is skipped like noise, and nothing answers it.
MAX_P2_LENGTH = 1024


class Inst:
    """Instruction codes (e-manual; the same numbers in both protocols where both have them)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08  # 2.0 only
    SYNC_READ = 0x82  # 2.0 only
    SYNC_WRITE = 0x83
    BULK_READ = 0x92
    BULK_WRITE = 0x93  # 2.0 only


def checksum1(body: bytes | bytearray) -> int:
    """Protocol 1.0 checksum of ID..last parameter."""
    return ~sum(body) & 0xFF


def _crc16_bitwise(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16/0x8005 bit by bit (the definition; builds the table below)."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


#: CRC of each leading byte value: one lookup per byte instead of eight shifts.
_CRC_TABLE = tuple(_crc16_bitwise(bytes([b])) for b in range(256))


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16/0x8005, init 0, MSB first, no reflection, no final xor (Protocol 2.0)."""
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0xFF00) ^ table[(crc >> 8) ^ byte]
    return crc


def stuff(region: bytes | bytearray) -> bytes:
    """Insert FD after every FF FF FD (the region from instruction to the last parameter)."""
    out = bytearray()
    for b in region:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(region: bytes | bytearray) -> bytes:
    """Remove the FD that stuffing added after each FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(region):
        b = region[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF and i + 1 < len(region) and region[i + 1] == 0xFD:
            i += 1  # skip the stuffed FD
        i += 1
    return bytes(out)


def _frame1(dxl_id: int, code: int, params: bytes) -> bytes:
    body = bytes([dxl_id, len(params) + 2, code]) + bytes(params)
    return b"\xff\xff" + body + bytes([checksum1(body)])


def _frame2(dxl_id: int, code: int, params: bytes) -> bytes:
    region = stuff(bytes([code]) + bytes(params))
    n = len(region) + 2
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, dxl_id, n & 0xFF, n >> 8]) + region
    c = crc16(head)
    return head + bytes([c & 0xFF, c >> 8])


def instruction1(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    return _frame1(dxl_id, inst, params)


def instruction2(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    return _frame2(dxl_id, inst, params)


def status1(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    return _frame1(dxl_id, error, params)


def status2(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    return _frame2(dxl_id, STATUS_INST, bytes([error]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """A received instruction packet. `valid` is False when the checksum / CRC failed."""

    protocol: int  # 1 or 2
    id: int
    instruction: int
    params: bytes
    valid: bool
    size: int  # bytes on the wire


class PacketParser:
    """Splits a byte stream that mixes both protocols into packets, resynchronising on noise."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def pending(self) -> int:
        return len(self._buf)

    def drop_partial(self) -> None:
        """Give up on an incomplete packet (the servo's receive timeout): skip one byte."""
        if self._buf:
            del self._buf[0]

    def feed(self, data: bytes) -> list[Packet]:
        self._buf += data
        out: list[Packet] = []
        buf = self._buf
        while True:
            i = buf.find(b"\xff\xff")
            if i < 0:
                del buf[: len(buf) - 1 if buf.endswith(b"\xff") else len(buf)]
                break
            del buf[:i]
            if len(buf) < 4:
                break
            if buf[2] == 0xFF:  # FF FF FF: the header starts one byte later
                del buf[0]
                continue
            if buf[2] == 0xFD and buf[3] == 0x00:
                if len(buf) < 7:
                    break
                n = buf[5] | (buf[6] << 8)
                if not 3 <= n <= MAX_P2_LENGTH:
                    del buf[0]
                    continue
                total = 7 + n
                if len(buf) < total:
                    break
                raw = bytes(buf[:total])
                ok = crc16(raw[:-2]) == (raw[-2] | (raw[-1] << 8))
                region = unstuff(raw[7:-2])
                out.append(Packet(2, raw[4], region[0], region[1:], ok, total))
                del buf[:total]
                continue
            n = buf[3]
            if n < 2:
                del buf[0]
                continue
            total = 4 + n
            if len(buf) < total:
                break
            raw = bytes(buf[:total])
            ok = checksum1(raw[2:-1]) == raw[-1]
            out.append(Packet(1, raw[2], raw[4], raw[5:-1], ok, total))
            del buf[:total]
        return out
