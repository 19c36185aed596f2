"""Faults of the wire mid-move: the port vanishing (the pty of the bus closed, a USB cable
pulled) and one servo going silent. Each ends the move with one line naming what failed,
torque off wherever something still listens."""

import dataclasses
import math
import os
import threading
import time
import tty

import numpy as np
import pytest

from rexarm_sim.arm import make_arm
from rexarm_sim.control.follow import follow
from rexarm_sim.dynamixel.checks import fast_profile
from rexarm_sim.dynamixel.transport import PORT_ERRORS, PortLost, open_port
from rexarm_sim.dynamixel.virtual_bus import VirtualBus
from rexarm_sim.errors import HardwareError
from rexarm_sim.trajectory import plan_segment
from rexarm_sim.twin import Twin

# More tries than fast_profile's 10: a loaded CI machine may starve the in-process bus thread
# through ten 14 ms status timeouts at connect; a lost port fails every try at once anyway.
PROFILE = dataclasses.replace(fast_profile(), retries=40)
FAR = np.radians([60, 20, 20, 0, 30, 0])


def _move_until(arm, event: threading.Event, action) -> tuple[BaseException, float]:
    """Follow a long segment; once `event` is set by the first cycles, run `action` in another
    thread. Returns the error that ended the move and the seconds from action to error."""
    t_action = []

    def act():
        event.wait()
        time.sleep(0.05)
        t_action.append(time.monotonic())
        action()

    threading.Thread(target=act, daemon=True).start()
    seg = plan_segment(arm.feedback().positions_rad[:6], FAR, math.radians(10))
    with pytest.raises(HardwareError) as e:
        follow(arm, seg, abort=lambda: event.set())  # abort() is asked before each sample: never True
    return e.value, time.monotonic() - t_action[0]


def test_the_port_vanishing_mid_move_is_one_line_naming_it_and_the_last_good_cycle():
    bus = VirtualBus(Twin(), PROFILE)
    path = bus.start()
    arm = make_arm("hw", port=path, profile=PROFILE)
    try:
        err, dt = _move_until(arm, threading.Event(), bus.stop)
    finally:
        arm.close()  # a second release on the dead port: must not raise
    msg = str(err)
    assert isinstance(err, PortLost) and "\n" not in msg
    assert msg.startswith(f"port {path} lost (") and "; last good cycle " in msg and "torque off tried" in msg, msg
    assert dt < PROFILE.retry_window_s + 0.5, dt  # found within the retry window (plus a loaded machine's slack)


def test_a_servo_that_goes_silent_mid_move_is_named_and_the_others_lose_torque():
    bus = VirtualBus(Twin(), PROFILE)
    path = bus.start()
    arm = make_arm("hw", port=path, profile=PROFILE)

    def unplug_wrist2():
        with bus.lock:
            bus.servos.pop(5)  # wrist2's cable: it hears and answers nothing from now on

    try:
        err, _ = _move_until(arm, threading.Event(), unplug_wrist2)
        assert "wrist2 (id 5)" in str(err) and "\n" not in str(err), str(err)
        with bus.lock:
            others = [s.index for s in bus.servos.values()]
            assert not bus.motors.enabled[others].any()  # torque off on every servo still answering
    finally:
        arm.close()
        bus.stop()


def test_the_port_reads_what_has_arrived_and_fails_with_a_port_error_once_the_pty_is_gone():
    master, slave = os.openpty()
    tty.setraw(slave)
    port = open_port(os.ttyname(slave), 1_000_000, 1.0)
    try:
        assert port.readPort(6) == b""  # nothing has arrived
        status = bytes.fromhex("FFFF010200FC")
        os.write(master, status)
        got = b""
        for _ in range(1000):  # the pty delivers when the kernel gets to it
            got += port.readPort(6 - len(got))
            if len(got) == 6:
                break
        assert got == status
        assert port.writePort([0xFF, 0xFF, 1]) == 3 and os.read(master, 3) == b"\xff\xff\x01"
        os.close(master)
        with pytest.raises(PORT_ERRORS):
            port.readPort(6)
        with pytest.raises(PORT_ERRORS):
            port.writePort([1])
    finally:
        port.closePort()
    with pytest.raises(PORT_ERRORS):  # closed: pyserial's "port not open"
        port.readPort(6)
