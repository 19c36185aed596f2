"""Ctrl-C or SIGTERM in the middle of a motion command: torque released, every output file
complete or absent, one line on stderr, exit 130."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
SLOW = """[settings]
speed_deg_s = 10
pause_s = 0

[[waypoint]]
q_deg = [60, 20, 20, 0, 30, 0]

[[waypoint]]
q_deg = [-60, 20, 20, 0, 30, 0]
"""


def _rexarm(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "rexarm_sim", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV, **kw)


def _wait_for(stream, text: str, limit_s: float = 60) -> str:
    end, seen = time.monotonic() + limit_s, []
    while time.monotonic() < end:
        line = stream.readline()
        seen.append(line)
        if text in line or not line:
            return "".join(seen)
    return "".join(seen)


def test_sigterm_during_rehearse_leaves_no_output_file_and_exits_130(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    p = _rexarm("rehearse", str(ROOT / "tasks" / "pick_n_stack.toml"), "--seed", "0",
                "--json", str(out / "runs.json"), "--record", str(out / "run.rrd"))
    assert "seed" in _wait_for(p.stdout, " seed  ok")
    time.sleep(1.0)  # mid-run: it takes several seconds
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1] == "rexarm rehearse: interrupted by SIGTERM, torque released", err
    assert "Traceback" not in err
    assert sorted(os.listdir(out)) == []  # neither the JSON nor the recording, nor a temporary file


class _PatientPort(PortHandler):
    def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = 500.0


def _torque(path: str) -> list[int]:
    port = _PatientPort(path)
    assert port.openPort()
    try:
        out = []
        for dxl_id, proto in ((1, 1.0), (2, 1.0), (3, 1.0), (4, 1.0), (5, 1.0), (6, 2.0), (7, 2.0)):
            value, comm, _ = PacketHandler(proto).read1ByteTxRx(port, dxl_id, 24)  # torque_enable
            assert comm == COMM_SUCCESS
            out.append(value)
        return out
    finally:
        port.closePort()


def test_sigterm_mid_move_through_the_bridge_releases_torque_and_exits_130(tmp_path):
    """(Ctrl-C takes the same path from the KeyboardInterrupt on: tests/test_estop.py.)"""
    bus = _rexarm("bus", "serve", "--lockstep")
    try:
        path = bus.stdout.readline().strip()
        wp = tmp_path / "slow.toml"
        wp.write_text(SLOW)
        p = _rexarm("execute", str(wp), "--backend", "hw", "--port", path, "--json", str(tmp_path / "r.json"))
        _wait_for(p.stderr, "[1/2]")
        time.sleep(0.5)
        assert p.poll() is None  # still moving: 120 deg at 10 deg/s
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=30)
        assert p.returncode == 130, err
        assert err.strip().splitlines()[-1] == "rexarm execute: interrupted by SIGTERM, torque released", err
        assert "Traceback" not in err
        assert not (tmp_path / "r.json").exists()
        assert _torque(path) == [0] * 7
    finally:
        bus.terminate()
        bus.wait(10)
