"""The hw backend end to end over the virtual bus: same controller, same results as the sim
backend; faults named, torque released; every bad input one line and exit 2.

Time: the bridge runs in lockstep with the bus's twin (clock device), so nothing here depends
on the machine's speed; the short latency timer of fast_profile() only shortens the wait for dropped packets.
"""

import dataclasses
import json
import math
import os
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.arm import make_arm
from rexarm_sim.cli import main
from rexarm_sim.control.follow import follow
from rexarm_sim.dynamixel.checks import fast_profile, pick_and_carry, virtual_arm
from rexarm_sim.dynamixel.faults import parse_faults
from rexarm_sim.dynamixel.virtual_bus import VirtualBus
from rexarm_sim.errors import FileFormatError, HardwareError
from rexarm_sim.trajectory import plan_segment
from rexarm_sim.twin import Block, Twin

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "course_waypoints.toml"
FAST = fast_profile()


@contextmanager
def serving(bus_profile=FAST, faults: str = ""):
    bus = VirtualBus(Twin(), bus_profile, faults=parse_faults(faults))
    path = bus.start()
    try:
        yield bus, path
    finally:
        bus.stop()


def all_torque_off(bus: VirtualBus) -> bool:
    return not bus.motors.enabled.any() and not bus.twin.model.actuator_forcerange[bus.twin.actuator_ids].any()


# --- end to end ----------------------------------------------------------------------------
def test_execute_through_the_bridge_tracks_like_the_sim_backend(tmp_path, capsys):
    out_sim, out_hw = tmp_path / "sim.json", tmp_path / "hw.json"
    assert main(["execute", str(EXAMPLE), "--json", str(out_sim)]) == 0
    with serving() as (bus, path):
        assert main(["execute", str(EXAMPLE), "--backend", "hw", "--port", path, "--json", str(out_hw)]) == 0
        assert all_torque_off(bus)  # released on exit
    text = capsys.readouterr().out
    assert any(line.startswith("backend: hw (dynamixel-sdk on /dev/") for line in text.splitlines())
    sim, hw = json.loads(out_sim.read_text()), json.loads(out_hw.read_text())
    assert hw["samples"] == sim["samples"]
    assert hw["sim_time_s"] == pytest.approx(sim["sim_time_s"], abs=0.02)
    for j in sim["joints"]:
        # Same servo model, plus whole-tick quantisation of goal and present position (0.29 deg AX/XL).
        assert hw["joints"][j]["max_abs_deg"] == pytest.approx(sim["joints"][j]["max_abs_deg"], abs=0.3), j
        assert hw["joints"][j]["rms_deg"] == pytest.approx(sim["joints"][j]["rms_deg"], abs=0.2), j
        assert abs(hw["joints"][j]["final_deg"]) < 0.3, j


def test_pick_and_carry_through_the_bridge_with_and_without_lost_packets():
    results = {}
    for faults in ("", "drop=0.02,corrupt=0.005,seed=1"):
        with virtual_arm(faults, blocks=[Block("cube", (0.15, 0.0, 0.0))]) as (bus, arm):
            lifted, xyz = pick_and_carry(arm, bus.twin)
            assert lifted > 0.05  # carried, not dragged
            assert np.linalg.norm(xyz[:2] - (-0.05, 0.15)) < 0.01  # put down where asked
            assert xyz[2] < 0.02  # on the board
            results[faults] = (xyz, dict(bus.stats), dict(arm.bridge.stats))
    _, stats, bridge = results["drop=0.02,corrupt=0.005,seed=1"]
    assert stats["dropped"] > 50 and stats["corrupted"] > 10 and bridge["retries"] >= stats["dropped"]
    # Lockstep: lost packets cost retries, never simulated time, so the world ends up the same.
    np.testing.assert_allclose(results[""][0], results["drop=0.02,corrupt=0.005,seed=1"][0], atol=1e-9)


def test_shoulder_overload_mid_move_stops_names_the_fault_and_releases_torque():
    with virtual_arm("inject=overload@2:1.0") as (bus, arm):
        q_goal = np.radians([40.0, 60.0, 30.0, 0.0, 0.0, 0.0])
        with pytest.raises(HardwareError, match=r"^shoulder \(id 2\): overload$"):
            follow(arm, plan_segment(arm.feedback().positions_rad[:6], q_goal, math.radians(60)))
        t_fault = bus.twin.time_s
        assert 1.0 <= t_fault <= 1.0 + 2 * arm.profile.cycle_s  # noticed within the cycle it happened
        assert all_torque_off(bus)
        with pytest.raises(HardwareError, match="overload"):  # the run is over: no more commands
            arm.set_positions(q_goal)
        q_stop = bus.twin.joint_positions()
    assert np.abs(q_stop[:6] - q_goal).max() > math.radians(10)  # it did not finish the move


def test_load_above_the_torque_limit_raises_overload():
    with virtual_arm("overload,overload_hold_s=0.3") as (bus, arm):
        arm.set_speeds(np.full(6, 1.0))
        arm.set_positions(np.radians([0, 90, 0, 0, 0, 0]))  # horizontal: the shoulder's largest load
        arm.wait(3.0)
        with pytest.raises(HardwareError, match=r"shoulder \(id 2\): overload"):
            arm.set_torque_limits([0.5, 0.05, 0.5, 0.5, 0.5, 0.5, 0.5])  # too weak to hold it
            arm.wait(2.0)
        assert all_torque_off(bus)


def test_overheating_from_the_thermal_model():
    with virtual_arm("thermal,heat=2000") as (bus, arm):
        arm.set_speeds(np.full(6, 1.0))
        arm.set_positions(np.radians([0, 90, 0, 0, 0, 0]))  # holding the arm out heats the shoulder
        arm.wait(2.0)
        assert 30 < arm.temperatures_c[1] < 35
        arm.bridge.write_reg(1, "temperature_limit", 32)  # a low limit instead of hours of heating
        with pytest.raises(HardwareError, match=r"shoulder \(id 2\): overheating"):
            arm.wait(10.0)
        assert bus.servos[2].temperature_c > bus.servos[2].get("temperature_limit")
        assert all_torque_off(bus)


def test_estop_releases_torque_within_one_control_cycle():
    with virtual_arm() as (bus, arm):
        fired = threading.Event()

        def press() -> None:  # another thread, as an E-stop button would be
            while arm.now() < 1.0 and not fired.is_set():
                threading.Event().wait(0.001)
            arm.estop()
            fired.set()

        t = threading.Thread(target=press, daemon=True)
        t.start()
        with pytest.raises(HardwareError, match="E-stop"):
            arm.set_speeds(np.full(6, 0.5))
            arm.set_positions(np.radians([90, 45, 45, 0, 0, 0]))
            arm.wait(5.0)
        fired.set()
        t.join(1.0)
        (t_req, t_rel), = arm.estop_log
        offs = [ts for ts, _, on in bus.torque_log if not on and ts >= t_req - 1e-9]
        assert len(offs) == 7 and all_torque_off(bus)
        assert max(offs) - t_req <= arm.profile.cycle_s + 1e-9
        assert t_rel - t_req <= arm.profile.cycle_s + 1e-9


def test_ctrl_c_and_unhandled_errors_release_torque():
    for exc in (KeyboardInterrupt, RuntimeError):
        with serving() as (bus, path):
            with pytest.raises(exc):
                with make_arm("hw", port=path, profile=FAST) as arm:
                    arm.set_positions(np.radians([20, 20, 0, 0, 0, 0]))
                    arm.wait(0.2)
                    assert bus.motors.enabled.all()
                    raise exc()
            assert all_torque_off(bus)


# --- bad input -----------------------------------------------------------------------------
def test_missing_port_is_one_line_exit_2(capsys):
    assert main(["execute", str(EXAMPLE), "--backend", "hw", "--port", "/dev/nope-rexarm"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "port /dev/nope-rexarm not found (expected the arm's adapter, /dev/ttyACM0" in err


def test_not_a_serial_device():
    with pytest.raises(HardwareError, match=r"^port /dev/null is not a serial device \(expected a tty"):
        make_arm("hw", port="/dev/null", profile=FAST)


def test_busy_port():
    with serving() as (bus, path):
        with make_arm("hw", port=path, profile=FAST):
            with pytest.raises(HardwareError, match=f"port {path} is busy"):
                make_arm("hw", port=path, profile=FAST)


def test_no_servo_answering():
    master, slave = os.openpty()
    try:
        with pytest.raises(HardwareError, match=r"no servo answered on /dev/\S+ at 1000000 baud \(expected ids 1, 2, 3, 4, 5, 6, 7\)"):
            make_arm("hw", port=os.ttyname(slave), profile=FAST)
    finally:
        os.close(master)
        os.close(slave)


def test_wrong_baud():
    with serving() as (bus, path):
        with pytest.raises(HardwareError, match="no servo answered on .* at 57600 baud"):
            make_arm("hw", port=path, profile=dataclasses.replace(FAST, baud=57600))
        assert all_torque_off(bus)


def test_wrong_model_number_at_an_id():
    joints = tuple(dataclasses.replace(j, model="MX-28", zero_ticks=2048) if j.name == "wrist1" else j for j in FAST.joints)
    with serving(dataclasses.replace(FAST, joints=joints)) as (bus, path):
        with pytest.raises(HardwareError, match=r"wrist1 \(id 4\): model number 29 \(MX-28\), profile expects 12 \(AX-12A\)"):
            make_arm("hw", port=path, profile=FAST)
        assert all_torque_off(bus)


def test_port_option_only_for_hw_and_malformed_profile(tmp_path, capsys):
    assert main(["execute", str(EXAMPLE), "--port", "/dev/ttyACM0"]) == 2
    assert "--port is only for --backend hw" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "hw" / "rexarm.toml").read_text().replace("upper_deg = 125.0", "upper_deg = 131.0"))
    assert main(["hw", "check", "--profile", str(bad), "--port", "/dev/null"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "shoulder: upper limit 131 deg, model says 125" in err
    with pytest.raises(FileFormatError):
        make_arm("hw", port="/dev/null", profile=bad)


# --- the stand-alone bus and bring-up ---------------------------------------------------------
def test_bus_serve_prints_its_pty_first_and_hw_check_reads_it(capsys):
    proc = subprocess.Popen([sys.executable, "-m", "rexarm_sim", "bus", "serve"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/")
        assert main(["hw", "check", "--port", path]) == 0
        out = capsys.readouterr().out
        assert "all 7 servos answered with the expected model numbers; clock: lockstep" in out
        for name in ("base", "shoulder", "elbow", "wrist1", "wrist2", "wrist3", "gripper"):
            assert any(line.startswith(name) for line in out.splitlines())
    finally:
        proc.terminate()
        proc.wait(10)
    assert proc.returncode == 0


def test_latched_faults_from_an_earlier_run_are_cleared_at_connect_when_safe():
    with serving() as (bus, path):
        with bus.lock:
            bus.servos[2].latch("overload")  # 1.0: cleared by enabling torque
            bus.servos[7].latch("overload")  # 2.0: needs a reboot
        with make_arm("hw", port=path, profile=FAST) as arm:
            st = {s.joint.name: s for s in arm.connect_report}
            assert st["gripper"].rebooted and st["gripper"].found == ["overload"] and st["gripper"].faults == []
            assert st["shoulder"].cleared and not st["shoulder"].rebooted and st["shoulder"].faults == []
            assert not st["base"].cleared
            assert bus.motors.enabled.all() and not bus.servos[7].latched and not bus.servos[2].latched
        with bus.lock:
            bus.servos[6].latch("overheating")
            bus.servos[6].temperature_c = 70.0  # limit 65 C: still hot
        with pytest.raises(HardwareError, match=r"wrist3 \(id 6\): overheating latched at 70 C \(limit 65 C\): let it cool"):
            make_arm("hw", port=path, profile=FAST)
        assert all_torque_off(bus)


def test_without_the_clock_device_the_bridge_runs_on_the_wall_clock():
    bus = VirtualBus(Twin(), FAST, realtime=True)  # what a real bus looks like: nobody at id 200
    path = bus.start()
    try:
        with make_arm("hw", port=path, profile=FAST) as arm:
            assert arm.clock.kind == "wall clock" and "wall clock" in arm.describe()
    finally:
        bus.stop()


def test_twin_and_faults_need_the_in_process_virtual_bus():
    from rexarm_sim.errors import BackendError

    with pytest.raises(BackendError, match=r"twin= and faults= need port='virtual'"):
        make_arm("hw", port="/dev/ttyACM0", twin=Twin())
    twin = Twin()
    with make_arm("hw", port="virtual", twin=twin, profile=FAST) as arm:  # the camera's Twin, moved by the bus
        arm.set_positions([0.3, 0, 0, 0, 0, 0])
        arm.wait(1.5)
        assert twin.joint_positions()[0] == pytest.approx(0.3, abs=0.01)
        assert twin.time_s == pytest.approx(arm.now())
    assert arm.bus is not None and arm.bus._thread is not None and not arm.bus._thread.is_alive()


def test_a_short_reply_inside_the_sdks_ping_counts_as_corrupt_and_is_retried():
    """The SDK's protocol 1.0 ping indexes its model-number reply unchecked; a short, late status
    raises IndexError there. The bridge reports it as a corrupt reply (retried), not a crash."""
    from types import SimpleNamespace

    from dynamixel_sdk import COMM_RX_CORRUPT

    from rexarm_sim.dynamixel.bridge import Bridge

    class ShortReply:
        def ping(self, port, dxl_id):
            return [][1]

    assert Bridge._ping(SimpleNamespace(port=None), ShortReply(), 4) == (0, COMM_RX_CORRUPT, 0)
