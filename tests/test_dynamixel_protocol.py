"""Byte-level tests of the servo-side packets, the control tables and the unit conversions."""

import math
import random

import pytest
from dynamixel_sdk import Protocol2PacketHandler

from rexarm_sim.dynamixel.protocol import (
    MAX_P2_LENGTH,
    Inst,
    PacketParser,
    checksum1,
    crc16,
    instruction1,
    instruction2,
    status1,
    status2,
    stuff,
    unstuff,
)
from rexarm_sim.dynamixel.tables import TABLES
from rexarm_sim.dynamixel.units import JointUnits, signed11, unsigned11
from rexarm_sim.robot import SERVO_MODELS

H = bytes.fromhex

# Worked examples of the ROBOTIS e-manual (Protocol 1.0 READ_DATA / PING pages; Protocol 2.0
# Ping, Read and Write instruction and status examples): https://emanual.robotis.com/docs/en/dxl/
P1_EXAMPLES = [
    ("instruction", 1, Inst.READ, H("2B01"), H("FFFF0104022B01CC")),  # read temperature of id 1
    ("status", 1, 0x00, H("20"), H("FFFF01030020DB")),  # its status: 32 C
    ("instruction", 1, Inst.PING, b"", H("FFFF010201FB")),
    ("status", 1, 0x00, b"", H("FFFF010200FC")),  # its status, no error
]
P2_EXAMPLES = [
    ("instruction", 1, Inst.PING, b"", H("FFFFFD0001030001194E")),
    ("status", 1, 0x00, H("060426"), H("FFFFFD000107005500060426655D")),  # XM430 ping status
    ("instruction", 1, Inst.READ, H("84000400"), H("FFFFFD0001070002840004001D15")),
    ("instruction", 1, Inst.WRITE, H("740000020000"), H("FFFFFD0001090003740000020000CA89")),
]


@pytest.mark.parametrize("kind, dxl_id, code, params, expected", P1_EXAMPLES)
def test_protocol1_packets_match_the_emanual(kind, dxl_id, code, params, expected):
    build = instruction1 if kind == "instruction" else status1
    assert build(dxl_id, code, params) == expected
    assert checksum1(expected[2:-1]) == expected[-1]


@pytest.mark.parametrize("kind, dxl_id, code, params, expected", P2_EXAMPLES)
def test_protocol2_packets_match_the_emanual(kind, dxl_id, code, params, expected):
    if kind == "instruction":
        assert instruction2(dxl_id, code, params) == expected
    else:
        assert status2(dxl_id, code, params) == expected
    assert crc16(expected[:-2]) == expected[-2] | expected[-1] << 8


def test_crc_agrees_with_the_sdk_table_on_random_data():
    sdk = Protocol2PacketHandler()
    rng = random.Random(3)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60)))
        assert crc16(data) == sdk.updateCRC(0, data, len(data))


def test_byte_stuffing_round_trips_and_counts_in_the_length():
    region = H("55") + H("00FFFFFD01FFFFFDFD")
    st = stuff(region)
    assert st == H("55") + H("00FFFFFDFD01FFFFFDFDFD")
    assert unstuff(st) == region
    pkt = status2(7, 0, H("FFFFFD"))
    n = pkt[5] | pkt[6] << 8
    assert n == len(pkt) - 7 == 1 + 1 + 4 + 2  # inst, error, 3 params + 1 stuffed FD, CRC
    assert Protocol2PacketHandler().removeStuffing(list(pkt))[7:10] == [0x55, 0x00, 0xFF]  # the SDK unstuffs it
    parsed = PacketParser().feed(instruction2(7, Inst.WRITE, H("1E00FFFFFD")))
    assert parsed[0].valid and parsed[0].params == H("1E00FFFFFD")


def test_parser_splits_a_mixed_noisy_stream_and_flags_bad_checksums():
    good1 = instruction1(3, Inst.READ, H("2402"))
    good2 = instruction2(6, Inst.READ, H("25000200"))
    bad = bytearray(instruction1(4, Inst.PING))
    bad[-1] ^= 0x55
    stream = H("00FF13") + good1 + H("FFFFFF") + good2 + bytes(bad) + good1
    p = PacketParser()
    pkts = []
    for k in range(0, len(stream), 5):  # arrives in pieces
        pkts += p.feed(stream[k : k + 5])
    assert [(x.protocol, x.id, x.valid) for x in pkts] == [(1, 3, True), (2, 6, True), (1, 4, False), (1, 3, True)]
    assert pkts[1].instruction == Inst.READ and pkts[1].params == H("25000200")



def test_parser_skips_a_header_longer_than_a_receiver_takes_and_reads_ff_ids_a_byte_later():
    """Two cases a fuzzed stream found: a 2.0 length field past MAX_P2_LENGTH is no packet (its
    header is skipped like noise, so nothing answers it, not even with a CRC error); and a 1.0
    packet to id 0xFF reads as FF FF FF, so a receiver takes the next bytes as the packet."""
    oversized = bytearray(instruction2(1, 0x7E, bytes(MAX_P2_LENGTH)))  # length field MAX + 3
    oversized[-1] ^= 0x01
    good = instruction2(6, Inst.PING)
    assert [(x.id, x.valid) for x in PacketParser().feed(bytes(oversized) + good)] == [(6, True)]
    misread = PacketParser().feed(H("FFFFFF04024E2477"))  # "id 255, length 4": id 4, length 2 to a servo
    assert [(x.protocol, x.id, x.valid) for x in misread] == [(1, 4, False)]

def test_tables_have_the_reference_addresses_and_no_overlaps():
    ref = {  # shared/REFERENCE.md section 1
        "MX-28": {"torque_enable": 24, "goal_position": 30, "moving_speed": 32, "torque_limit": 34,
                  "present_position": 36, "present_load": 40, "present_voltage": 42, "present_temperature": 43},
        "AX-12A": {"cw_compliance_margin": 26, "goal_position": 30, "present_position": 36, "punch": 48},
        "XL-320": {"control_mode": 11, "max_torque": 15, "torque_limit": 35, "present_position": 37,
                   "present_voltage": 45, "present_temperature": 46, "hardware_error_status": 50, "punch": 51},
    }
    for model, regs in ref.items():
        t = TABLES[model]
        assert t.model_number == SERVO_MODELS[model].model_number
        assert t.protocol == SERVO_MODELS[model].protocol
        for name, adr in regs.items():
            assert t.reg(name).address == adr, (model, name)
        spans = sorted((r.address, r.address + r.size) for r in t.registers)
        assert all(a_end <= b for (_, a_end), (b, _) in zip(spans, spans[1:])), model
    assert TABLES["MX-28"].bulk_read and not TABLES["AX-12A"].bulk_read and TABLES["XL-320"].sync_read
    with pytest.raises(KeyError, match="registers: model_number"):
        TABLES["AX-12A"].reg("p_gain")


@pytest.mark.parametrize("model, direction, zero", [("MX-28", 1, 2048), ("AX-12A", -1, 512), ("XL-320", 1, 512)])
def test_units_round_trip_and_clip(model, direction, zero):
    u = JointUnits(model, direction, zero)
    rng = random.Random(1)
    half = SERVO_MODELS[model].range_rad / 2 * 0.99
    for _ in range(100):
        q = rng.uniform(-half, half)
        assert abs(u.ticks_to_q(u.q_to_ticks(q)) - q) <= u.rad_per_tick / 2 + 1e-12
        v = rng.uniform(-5, 5)
        assert abs(u.present_speed(u.present_speed_raw(v)) - v) <= u.servo.speed_unit_rad_s / 2 + 1e-12
        f = rng.uniform(-1, 1)
        assert abs(u.present_load(u.present_load_raw(f)) - f) <= 0.5 / 1023 + 1e-12
    assert u.q_to_ticks(10.0) in (0, u.max_ticks) and u.q_to_ticks(-10.0) in (0, u.max_ticks)
    assert u.speed_to_units(0.0) == 1  # 0 would mean "no speed control"
    assert u.units_to_speed(0) == pytest.approx(1023 * u.servo.speed_unit_rad_s)
    assert u.q_to_ticks(0.0) == zero


def test_eleven_bit_sign_magnitude():
    assert signed11(1024 + 100) == -100 and signed11(100) == 100
    assert unsigned11(-100) == 1124 and unsigned11(5000) == 1023
    assert math.isclose(JointUnits.units_to_fraction(1023), 1.0)
