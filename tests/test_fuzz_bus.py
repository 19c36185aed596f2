"""The virtual bus, fuzzed at the byte level: random bytes, truncated and oversized packets,
wrong checksums, unknown instructions, ids outside the chain, both protocols interleaved. It
never raises, and answers as a servo would: a well-formed status packet from the addressed
servo (error bits where due), or silence."""

from __future__ import annotations

import pytest
from fuzzing import examples, tally
from hypothesis import given
from hypothesis import strategies as st

from rexarm_sim.dynamixel.clock_device import CLOCK_ID
from rexarm_sim.dynamixel.protocol import (
    BROADCAST_ID,
    MAX_P2_LENGTH,
    STATUS_INST,
    Inst,
    PacketParser,
    instruction1,
    instruction2,
)
from rexarm_sim.dynamixel.servo import AMBIENT_C
from rexarm_sim.dynamixel.virtual_bus import VirtualBus

KNOWN = {1: {Inst.PING, Inst.READ, Inst.WRITE, Inst.REG_WRITE, Inst.ACTION, Inst.SYNC_WRITE, Inst.BULK_READ},
         2: {Inst.PING, Inst.READ, Inst.WRITE, Inst.REG_WRITE, Inst.ACTION, Inst.REBOOT, Inst.SYNC_WRITE,
             Inst.SYNC_READ, Inst.BULK_READ}}
IDS = st.one_of(st.integers(0, 8), st.just(BROADCAST_ID), st.just(CLOCK_ID), st.integers(0, 255))
INSTS = st.one_of(st.sampled_from(sorted(KNOWN[2] | {Inst.FACTORY_RESET, Inst.BULK_WRITE})), st.integers(0, 255))


@st.composite
def params(draw) -> bytes:
    """Parameters shaped like real ones often enough to reach the register code."""
    kind = draw(st.sampled_from(["read1", "read2", "write1", "write2", "raw", "big"]))
    adr, n = draw(st.integers(0, 80)), draw(st.integers(0, 8))
    if kind == "read1":
        return bytes([adr, n])
    if kind == "read2":
        return adr.to_bytes(2, "little") + n.to_bytes(2, "little") + draw(st.binary(max_size=6))
    if kind == "write1":
        return bytes([adr]) + draw(st.binary(min_size=1, max_size=4))
    if kind == "write2":
        return adr.to_bytes(2, "little") + draw(st.binary(min_size=1, max_size=8))
    if kind == "big":  # past the 1.0 length byte / the 2.0 parser's limit
        return draw(st.binary(min_size=250, max_size=1100))
    return draw(st.binary(max_size=24))


@st.composite
def chunk(draw) -> tuple[str, int, int, int, bytes]:
    """(kind, protocol, id, instruction, bytes on the wire)."""
    protocol = draw(st.sampled_from([1, 2]))
    dxl_id, inst, p = draw(IDS), draw(INSTS), draw(params())
    if protocol == 1:
        p = p[:252]
    pkt = (instruction1 if protocol == 1 else instruction2)(dxl_id, inst, p)
    kind = draw(st.sampled_from(["valid", "valid", "valid", "bad checksum", "truncated", "noise"]))
    if protocol == 2 and int.from_bytes(pkt[5:7], "little") > MAX_P2_LENGTH and kind != "noise":
        kind = "oversized"  # longer than a receiver takes: its header is skipped like noise
    if protocol == 1 and dxl_id == 0xFF and kind != "noise":
        kind = "misread"  # FF FF FF: a receiver takes the id as the header's, a byte later
    if kind == "bad checksum":
        b = bytearray(pkt)
        b[-1] ^= draw(st.integers(1, 255))
        pkt = bytes(b)
    elif kind == "truncated":
        pkt = pkt[: draw(st.integers(0, len(pkt) - 1))]
    elif kind == "noise":
        pkt = draw(st.binary(min_size=1, max_size=40))
    return kind, protocol, dxl_id, inst, pkt


@pytest.fixture(scope="module")
def bus():
    return VirtualBus()  # lockstep, no pty: bytes go straight into its parser


def _reset(bus: VirtualBus) -> None:
    """Every servo as after power-on (ids, EEPROM, latches), an empty receive buffer."""
    for s in bus.servos.values():
        s.temperature_c = AMBIENT_C
        s._power_on()
    bus._parser = PacketParser()


def _status(reply: bytes) -> tuple[int, int, int, bytes]:
    """(protocol, id, error, params) of a status packet; fails unless it is one, well formed."""
    pkts = PacketParser().feed(reply)
    assert len(pkts) == 1 and pkts[0].valid and pkts[0].size == len(reply), reply.hex()
    p = pkts[0]
    if p.protocol == 2:
        assert p.instruction == STATUS_INST and len(p.params) >= 1, reply.hex()
        return 2, p.id, p.params[0], p.params[1:]
    return 1, p.id, p.instruction, p.params


def _devices(bus: VirtualBus) -> set[tuple[int, int]]:
    """(id, protocol) of everything that may answer now (ids as their registers say)."""
    return {(s.id, s.protocol) for s in bus.servos.values()} | {(CLOCK_ID, 2)}


def _check(bus, replies, kind, protocol, dxl_id, inst, after_gap):
    devs = _devices(bus)  # after the packet: a WRITE to the ID register answers from the new id
    for r in replies:
        rp, rid, _, _ = _status(r)
        assert (rid, rp) in devs, (rid, rp)
    if not after_gap or kind in ("truncated", "noise", "oversized", "misread"):
        return
    if dxl_id == BROADCAST_ID:
        if inst not in (Inst.PING, Inst.SYNC_READ, Inst.BULK_READ) or kind != "valid":
            assert replies == [], [r.hex() for r in replies]
        return
    if (dxl_id, protocol) not in devs:
        assert replies == [], [r.hex() for r in replies]  # not on this chain, or deaf to this protocol
        return
    assert len(replies) <= 1
    if kind == "bad checksum":
        assert len(replies) == 1
        err = _status(replies[0])[2]
        assert (err & 0x10) if protocol == 1 else (err & 0x7F) == 3  # checksum / CRC error
    elif inst not in KNOWN[protocol] and inst != Inst.SYNC_READ:
        assert len(replies) == 1
        err = _status(replies[0])[2]
        assert (err & 0x40) if protocol == 1 else (err & 0x7F) == 2  # instruction error
    elif inst == Inst.PING:
        assert len(replies) == 1 and _status(replies[0])[2] & 0x7F in (0, 0x20)


@examples(400)
@given(chunks=st.lists(chunk(), min_size=1, max_size=16), gaps=st.lists(st.booleans(), min_size=16, max_size=16))
def test_the_bus_answers_any_bytes_as_servos_would(bus, chunks, gaps):
    _reset(bus)
    for (kind, protocol, dxl_id, inst, data), gap in zip(chunks, gaps):
        after_gap = bus._parser.pending() == 0
        replies: list[bytes] = []
        bus.on_reply = replies.append
        bus._handle_bytes(data, 0.0)
        if gap:  # the line goes quiet: the servos' receive timeout drops a partial packet
            while bus._parser.pending():
                bus._parser.drop_partial()
                bus._handle_bytes(b"", 0.0)
        _check(bus, replies, kind, protocol, dxl_id, inst, after_gap and gap)
        tally("virtual bus", kind)


def test_a_servo_answers_at_the_id_written_to_it_and_only_in_its_protocol(bus):
    _reset(bus)
    replies: list[bytes] = []
    bus.on_reply = replies.append
    bus._handle_bytes(instruction2(6, Inst.WRITE, bytes([3, 0, 1])), 0.0)  # wrist3 (XL-320): id := 1
    assert [_status(r)[:3] for r in replies] == [(2, 1, 0)]  # the status already carries the new id
    replies.clear()
    bus._handle_bytes(instruction2(1, Inst.PING) + instruction1(1, Inst.PING) + instruction2(6, Inst.PING), 0.0)
    assert [_status(r)[:2] for r in replies] == [(2, 1), (1, 1)]  # XL-320 at 1 on 2.0, MX-28 at 1 on 1.0; none at 6
    _reset(bus)


def test_a_clock_target_far_ahead_is_a_range_error_not_hours_of_stepping(bus):
    replies: list[bytes] = []
    bus.on_reply = replies.append
    t0 = bus.twin.time_s
    bus._handle_bytes(instruction2(CLOCK_ID, Inst.WRITE, bytes([16, 0]) + (2**63).to_bytes(8, "little")), 0.0)
    assert [_status(r)[:3] for r in replies] == [(2, CLOCK_ID, 4)] and bus.twin.time_s == t0  # 4: data range error
