"""`rexarm bus serve` behaves like a real bus for a client that knows nothing of the clock device
(the twin follows the wall clock), and switches to lockstep when a client writes the clock."""

import os
import subprocess
import sys
import time

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from rexarm_sim.dynamixel.virtual_bus import CLOCK_ID, VirtualBus

P1, P2 = PacketHandler(1.0), PacketHandler(2.0)
# MX-28 (protocol 1.0) control table: torque_enable 24, goal_position 30, moving_speed 32, present_position 36.
BASE_ID, TORQUE, GOAL, SPEED, PRESENT = 1, 24, 30, 32, 36


class _PatientPort(PortHandler):
    """500 ms status timeout: the SDK's ~34 ms can be missed on a loaded 2-core machine."""

    def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = 500.0


def _ok(result):
    comm, err = result[-2:] if len(result) == 3 else result
    assert comm == COMM_SUCCESS and err == 0, result
    return result[0] if len(result) == 3 else None


def _present(port) -> int:
    return _ok(P1.read2ByteTxRx(port, BASE_ID, PRESENT))


def _move_base_like_a_plain_sdk_client(port) -> tuple[int, int]:
    """Torque on, a goal 400 ticks (35 deg) away at speed 200; (start, after 0.6 s wall)."""
    start = _present(port)
    _ok(P1.write2ByteTxRx(port, BASE_ID, SPEED, 200))
    _ok(P1.write1ByteTxRx(port, BASE_ID, TORQUE, 1))
    _ok(P1.write2ByteTxRx(port, BASE_ID, GOAL, start + 400))
    time.sleep(0.6)
    return start, _present(port)


def _write_clock(port, t_s: float) -> None:
    _ok(P2.writeTxRx(port, CLOCK_ID, 16, 8, list(round(t_s * 1e6).to_bytes(8, "little"))))


def test_bus_serve_moves_a_plain_sdk_clients_servo_then_goes_lockstep_on_a_clock_write():
    proc = subprocess.Popen([sys.executable, "-m", "rexarm_sim", "bus", "serve"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
    try:
        path = proc.stdout.readline().strip()
        assert "wall clock until a client writes the clock device" in proc.stdout.readline()
        port = _PatientPort(path)
        assert port.openPort()
        start, moved = _move_base_like_a_plain_sdk_client(port)
        assert moved - start > 100, (start, moved)  # it moved on the wall clock, no --realtime needed
        data, comm, _ = P2.readTxRx(port, CLOCK_ID, 8, 8)
        assert comm == COMM_SUCCESS
        _write_clock(port, int.from_bytes(bytes(data), "little") / 1e6 + 0.01)
        port.closePort()
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0
    assert f"bus: a client wrote the clock device (id {CLOCK_ID})" in err and "lockstep from now on" in err, err


@pytest.fixture
def auto_bus():
    bus = VirtualBus(clock_mode="auto")
    switched = []
    bus.on_lockstep = switched.append
    path = bus.start()
    port = _PatientPort(path)
    assert port.openPort()
    yield bus, port, switched
    port.closePort()
    bus.stop()


def test_after_the_first_clock_write_the_twin_stands_still_between_writes(auto_bus):
    bus, port, switched = auto_bus
    time.sleep(0.1)
    t_wall = bus.twin.time_s
    assert t_wall > 0.05 and not switched  # running on the wall clock
    _write_clock(port, t_wall + 0.5)
    assert len(switched) == 1 and bus.clock_mode == "auto" and not bus.realtime
    t0 = bus.twin.time_s
    assert t0 == pytest.approx(t_wall + 0.5, abs=0.05)
    time.sleep(0.2)
    assert bus.twin.time_s == t0  # lockstep: wall time no longer moves it
    _write_clock(port, t0 + 0.1)
    assert bus.twin.time_s == pytest.approx(t0 + 0.1, abs=1e-9) and len(switched) == 1


def test_the_other_clock_modes_are_unchanged():
    assert VirtualBus(realtime=True).clock is None
    lock = VirtualBus()
    assert lock.clock_mode == "lockstep" and lock.clock is not None and not lock.realtime
    with pytest.raises(ValueError, match="accepted: lockstep, realtime, auto"):
        VirtualBus(clock_mode="fast")
