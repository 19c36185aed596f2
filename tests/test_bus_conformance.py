"""The official dynamixel-sdk as a client of the virtual bus: every instruction, every register."""

import os

import pytest
from dynamixel_sdk import (
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from rexarm_sim.dynamixel.protocol import Inst, instruction1
from rexarm_sim.dynamixel.tables import TABLES
from rexarm_sim.dynamixel.virtual_bus import CLOCK_ID, CLOCK_MODEL, VirtualBus

P1, P2 = PacketHandler(1.0), PacketHandler(2.0)
IDS = {1: "MX-28", 2: "MX-28", 3: "MX-28", 4: "AX-12A", 5: "AX-12A", 6: "XL-320", 7: "XL-320"}
SKIP = {"id", "status_return_level"}  # changing them breaks the rest of the session; tested apart


@pytest.fixture(scope="module")
def bus():
    b = VirtualBus()
    b.start()
    yield b
    b.stop()


class _PatientPort(PortHandler):
    """The SDK's PortHandler with a 500 ms status timeout instead of ~34 ms: the SDK busy-waits
    for a status, so on a loaded 2-core machine the in-process bus thread can miss 34 ms (and,
    with three simulations running beside the suite, once missed 150 ms). A status that never
    comes still times out; only how long that takes changes."""

    def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = 500.0


@pytest.fixture
def port(bus):
    p = _PatientPort(os.ttyname(bus._slave))
    assert p.openPort()
    yield p
    p.closePort()


def ph(dxl_id):
    return P1 if TABLES[IDS[dxl_id]].protocol == 1.0 else P2


def test_ping_reports_the_real_model_numbers(port):
    for dxl_id, model in IDS.items():
        number, result, error = ph(dxl_id).ping(port, dxl_id)
        assert (number, result, error) == (TABLES[model].model_number, COMM_SUCCESS, 0)
    assert P1.ping(port, 6)[1] == COMM_RX_TIMEOUT  # an XL-320 ignores Protocol 1.0
    assert P2.ping(port, 2)[1] == COMM_RX_TIMEOUT  # an MX-28 ignores Protocol 2.0
    found, result = P2.broadcastPing(port)
    assert result == COMM_SUCCESS
    assert {k: v[0] for k, v in found.items()} == {6: 350, 7: 350, CLOCK_ID: CLOCK_MODEL}


def _read(port, dxl_id, r):
    data, result, error = ph(dxl_id).readTxRx(port, dxl_id, r.address, r.size)
    assert result == COMM_SUCCESS, (dxl_id, r.name)
    return int.from_bytes(bytes(data), "little"), error


def _write(port, dxl_id, r, value):
    return ph(dxl_id).writeTxRx(port, dxl_id, r.address, r.size, list(int(value).to_bytes(r.size, "little")))


@pytest.mark.parametrize("dxl_id", list(IDS))
def test_every_register_reads_and_writes_as_the_table_says(bus, port, dxl_id):
    servo = bus.servos[dxl_id]
    p1 = servo.protocol == 1
    for r in servo.table.registers:
        if r.name in SKIP:
            continue
        value, _ = _read(port, dxl_id, r)
        assert value == servo.get(r.name), r.name
        if not r.writable:
            result, error = _write(port, dxl_id, r, value)
            assert result == COMM_SUCCESS
            assert error == (0x08 if p1 else 7), r.name  # range bit / access error
            continue
        want = r.lo if r.name != "goal_position" else servo.get("cw_angle_limit") + 10
        want = want if want != value else min(r.maximum, want + 1)
        assert _write(port, dxl_id, r, want) == (COMM_SUCCESS, 0), r.name
        assert _read(port, dxl_id, r)[0] == want, r.name
        if r.maximum < (1 << 8 * r.size) - 1:
            result, error = _write(port, dxl_id, r, r.maximum + 1)
            assert error == (0x08 if p1 else 4), r.name  # range bit / data range error
            assert _read(port, dxl_id, r)[0] == want, r.name  # not applied
        assert _write(port, dxl_id, r, value)[1] in (0, 0x02), r.name  # restore (angle limit ok)
    tq = servo.table.reg("torque_enable")
    assert _write(port, dxl_id, tq, 0) == (COMM_SUCCESS, 0)


def test_sync_write_per_protocol_moves_the_goals(bus, port):
    for proto, ids in ((P1, [1, 2, 3, 4, 5]), (P2, [6, 7])):
        adr = TABLES[IDS[ids[0]]].reg("goal_position").address
        g = GroupSyncWrite(port, proto, adr, 4)  # goal position + moving speed
        for k, i in enumerate(ids):
            goal = bus.servos[i].joint.zero_ticks + 10 * (k + 1)
            assert g.addParam(i, list(goal.to_bytes(2, "little") + (100).to_bytes(2, "little")))
        assert g.txPacket() == COMM_SUCCESS
    assert P2.ping(port, 7)[1] == COMM_SUCCESS  # the bus has handled both
    for ids in ([1, 2, 3, 4, 5], [6, 7]):
        for k, i in enumerate(ids):
            assert bus.servos[i].get("goal_position") == bus.servos[i].joint.zero_ticks + 10 * (k + 1)
            assert bus.servos[i].get("moving_speed") == 100


def test_sync_read_and_bulk_read(bus, port):
    g = GroupSyncRead(port, P2, 37, 6)  # XL-320 present position, speed, load
    assert g.addParam(6) and g.addParam(7)
    assert g.txRxPacket() == COMM_SUCCESS
    assert g.getData(7, 37, 2) == bus.servos[7].get("present_position")
    # Protocol 1.0 bulk read (MX only): the handler's own calls (SDK 4.1's GroupBulkRead passes
    # a wrong argument count to the 1.0 handler).
    param = [2, 1, 36, 2, 3, 43]
    assert P1.bulkReadTx(port, param, len(param)) == COMM_SUCCESS
    d1, r1, _ = P1.readRx(port, 1, 2)
    d3, r3, _ = P1.readRx(port, 3, 2)
    assert (r1, r3) == (COMM_SUCCESS, COMM_SUCCESS)
    assert int.from_bytes(bytes(d1), "little") == bus.servos[1].get("present_position")
    assert int.from_bytes(bytes(d3), "little") == bus.servos[3].get("present_temperature") | bus.servos[3].get("registered") << 8
    assert P1.bulkReadTx(port, [2, 4, 36], 3) == COMM_SUCCESS  # an AX-12A does not answer bulk read
    assert P1.readRx(port, 4, 2)[1] == COMM_RX_TIMEOUT
    b = GroupBulkRead(port, P2)
    assert b.addParam(6, 37, 2) and b.addParam(7, 46, 1)
    assert b.txRxPacket() == COMM_SUCCESS
    assert b.getData(7, 46, 1) == bus.servos[7].get("present_temperature")


def test_reg_write_waits_for_action(bus, port):
    for dxl_id, adr in ((4, 30), (6, 30)):
        before = bus.servos[dxl_id].get("goal_position")
        assert ph(dxl_id).regWriteTxRx(port, dxl_id, adr, 2, [0x10, 0x02]) == (COMM_SUCCESS, 0)
        assert bus.servos[dxl_id].get("goal_position") == before
        assert _read(port, dxl_id, TABLES[IDS[dxl_id]].reg("registered"))[0] == 1
        ph(dxl_id).action(port, 0xFE)
        assert ph(dxl_id).ping(port, dxl_id)[1] == COMM_SUCCESS  # the bus has handled the action
        assert bus.servos[dxl_id].get("goal_position") == 0x210


def test_latched_faults_clear_by_torque_enable_on_1_0_and_by_reboot_on_2_0(bus, port):
    s2, s6 = bus.servos[2], bus.servos[6]
    with bus.lock:
        s2.latch("overload")
        s6.latch("overload")
    assert P1.ping(port, 2)[2] == 0x20  # overload bit
    assert P2.ping(port, 6)[2] == 0x80  # alert
    assert P2.read1ByteTxRx(port, 6, 50)[0] == 0x01  # hardware error status: overload
    assert P2.write1ByteTxRx(port, 6, 24, 1) == (COMM_SUCCESS, 0x80)
    assert P2.read1ByteTxRx(port, 6, 24)[0] == 0  # torque refused while latched
    assert P2.reboot(port, 6) == (COMM_SUCCESS, 0x80)
    assert P2.ping(port, 6)[2] == 0 and P2.read1ByteTxRx(port, 6, 50)[0] == 0
    assert P1.write1ByteTxRx(port, 2, 24, 1) == (COMM_SUCCESS, 0)
    assert P1.read1ByteTxRx(port, 2, 24) == (1, COMM_SUCCESS, 0)
    P1.write1ByteTxRx(port, 2, 24, 0)


def test_checksum_error_and_unknown_instruction_bits(port):
    bad = bytearray(instruction1(3, Inst.READ, bytes([36, 2])))
    bad[-1] ^= 0xFF
    port.clearPort()
    port.writePort(bytes(bad))
    port.setPacketTimeout(6)
    _, result, error = P1.readRx(port, 3, 0)
    assert result == COMM_SUCCESS and error & 0x10
    port.writePort(instruction1(3, 0x77))
    port.setPacketTimeout(6)
    assert P1.readRx(port, 3, 0)[2] & 0x40


def test_status_return_level(bus, port):
    for dxl_id, adr in ((5, 16), (7, 17)):
        assert ph(dxl_id).write1ByteTxOnly(port, dxl_id, adr, 0) == COMM_SUCCESS
        ping = [0] * 6 if dxl_id == 5 else [0] * 10  # a bare PING always gets its status ...
        ping[2 if dxl_id == 5 else 4], ping[3 if dxl_id == 5 else 5], ping[4 if dxl_id == 5 else 7] = dxl_id, 2 if dxl_id == 5 else 3, 1
        assert ph(dxl_id).txRxPacket(port, ping)[1] == COMM_SUCCESS
        # ... but the SDK's 1.0 ping() also reads the model number, which level 0 does not answer
        assert ph(dxl_id).ping(port, dxl_id)[1] == (COMM_RX_TIMEOUT if dxl_id == 5 else COMM_SUCCESS)
        assert ph(dxl_id).read1ByteTxRx(port, dxl_id, 3)[1] == COMM_RX_TIMEOUT
        ph(dxl_id).write1ByteTxOnly(port, dxl_id, adr, 1)
        assert ph(dxl_id).read1ByteTxRx(port, dxl_id, 3)[0] == dxl_id  # level 1: reads answer
        assert ph(dxl_id).write1ByteTxRx(port, dxl_id, 25, 1)[0] == COMM_RX_TIMEOUT  # writes don't
        ph(dxl_id).write1ByteTxOnly(port, dxl_id, adr, 2)
        assert ph(dxl_id).write1ByteTxRx(port, dxl_id, 25, 0) == (COMM_SUCCESS, 0)


def test_xl320_eeprom_is_locked_while_torque_is_on(port):
    assert P2.write1ByteTxRx(port, 7, 24, 1) == (COMM_SUCCESS, 0)
    assert P2.write1ByteTxRx(port, 7, 5, 10) == (COMM_SUCCESS, 7)  # access error
    assert P2.write1ByteTxRx(port, 7, 24, 0) == (COMM_SUCCESS, 0)
    assert P2.write1ByteTxRx(port, 7, 5, 10) == (COMM_SUCCESS, 0)


def test_clock_device_steps_the_twin(bus, port):
    t0 = bus.twin.time_s
    target = round((t0 + 0.25) * 1e6)
    assert P2.writeTxRx(port, CLOCK_ID, 16, 8, list(target.to_bytes(8, "little"))) == (COMM_SUCCESS, 0)
    assert bus.twin.time_s == pytest.approx(t0 + 0.25, abs=1e-9)
    data, result, _ = P2.readTxRx(port, CLOCK_ID, 8, 8)
    assert int.from_bytes(bytes(data), "little") == target
    assert P2.writeTxRx(port, CLOCK_ID, 16, 8, list(target.to_bytes(8, "little"))) == (COMM_SUCCESS, 0)
    assert bus.twin.time_s == pytest.approx(t0 + 0.25, abs=1e-9)  # absolute target: a retry is harmless


def test_wrong_baud_gets_no_answer(bus, port):
    assert port.setBaudRate(57600)
    n = bus.stats["wrong_baud"]
    assert P1.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert bus.stats["wrong_baud"] > n
    assert port.setBaudRate(1000000)
    assert P1.ping(port, 1)[1] == COMM_SUCCESS


def test_a_read_returns_the_same_bytes_as_a_refresh_of_every_register():
    """A read refreshes only the registers it returns; those must match a full refresh."""
    import numpy as np

    b = VirtualBus()
    for s in b.servos.values():
        s.write(s.table.reg("torque_enable").address, b"\x01")
        s.write(s.table.reg("goal_position").address, (s.get("cw_angle_limit") + 200).to_bytes(2, "little"))
    b.motors.step(40)  # moving: present position, speed, load and moving all non-trivial
    assert np.abs(b.motors.velocities()).max() > 0.1
    refreshed = ("present_position", "present_speed", "present_load", "present_voltage", "present_temperature",
                 "registered", "moving", "torque_enable", "hardware_error_status")
    for s in b.servos.values():
        s.refresh()
        want = bytes(s.mem)
        for r in s.table.registers:
            for name in refreshed:  # stale bytes where a refresh writes: the read must replace its own
                if s.table.has(name):
                    q = s.table.reg(name)
                    s.mem[q.address : q.address + q.size] = b"\x5a" * q.size
            data, err = s.read(r.address, r.size)
            assert err == 0 and data == want[r.address : r.address + r.size], (s.joint.name, r.name)
            s.mem[:] = want
