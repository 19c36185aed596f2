"""The E-stop key: a key pressed while a motion command runs stops the motion and releases
torque. Simulated by writing the key into the descriptor the watcher reads (a pipe, or the
pseudo-terminal a CLI run has as its stdin)."""

import os
import pty
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.arm.dynamixel import VIRTUAL, DynamixelArm
from rexarm_sim.arm.sim import SimArm
from rexarm_sim.cli.common import EStopKey, EStopped, restore_terminals
from rexarm_sim.control import execute_waypoints
from rexarm_sim.errors import HardwareError
from rexarm_sim.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "course_waypoints.toml"


def _press_and_wait(w: int, key: EStopKey, k: bytes = b"e") -> None:
    """Write the key, then idle until the watcher has acted (EStopped arrives meanwhile)."""
    os.write(w, k)
    for _ in range(500):
        time.sleep(0.01)
    raise AssertionError("the E-stop key was not acted on within 5 s")


def test_key_stops_execute_and_torque_is_released(tmp_path):
    wf = load_waypoints(EXAMPLE)
    arm = SimArm()
    r, w = os.pipe()
    reached = []

    def on_waypoint(i: int, name: str) -> None:
        reached.append(i)
        if i == 2:
            _press_and_wait(w, key)

    with pytest.raises(EStopped):
        with arm, EStopKey(arm, fd=r) as key:
            execute_waypoints(arm, wf, on_waypoint=on_waypoint)
    assert key.pressed == "e" and reached == [0, 1, 2]  # waypoints 3..5 never started
    q_stop = arm.feedback().positions_rad
    arm.wait(1.0)  # torque off: no servo pushes any more, the arm only falls or rests
    assert np.all(arm.feedback().loads == 0.0)
    assert not np.allclose(q_stop[:6], wf.waypoints[-1].q_rad, atol=0.1)


def test_key_on_hw_releases_torque_through_the_bridge():
    r, w = os.pipe()
    arm = DynamixelArm(VIRTUAL)
    try:
        with pytest.raises(EStopped):
            with EStopKey(arm, fd=r) as key:
                _press_and_wait(w, key, b" ")
        with pytest.raises(HardwareError, match="E-stop: torque released"):
            arm.feedback()  # the bridge released torque and refuses further commands
        assert len(arm.estop_log) == 1
    finally:
        arm.close()


def test_other_keys_and_leaving_do_nothing():
    r, w = os.pipe()
    arm = SimArm()
    with EStopKey(arm, fd=r) as key:
        os.write(w, b"xq\n")
        arm.wait(0.2)
        time.sleep(0.2)
    assert key.pressed is None
    os.write(w, b"e")  # after the context: nobody is watching
    time.sleep(0.1)
    arm.wait(0.1)


def test_cli_execute_stops_on_the_key_from_a_terminal():
    """`rexarm execute` on a terminal: 'e' ends it with exit 130, torque released, the
    terminal's line mode restored."""
    master, slave = pty.openpty()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    p = subprocess.Popen(
        [sys.executable, "-m", "rexarm_sim", "execute", str(EXAMPLE), "--speed-deg-s", "2"],
        stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=ROOT, text=True,
    )
    try:
        line = p.stderr.readline()
        assert line.startswith("E-stop: press 'e' or space"), line
        os.write(master, b"e")
        out, err = p.communicate(timeout=120)
        canonical = termios.tcgetattr(slave)[3] & termios.ICANON
    finally:
        p.kill()
        os.close(master)
        os.close(slave)
    assert p.returncode == 130, err
    assert "E-stop ('e' pressed): stopping the arm, torque released" in err
    assert "rexarm execute: interrupted, torque released" in err and "Traceback" not in err
    assert "samples" not in out  # no tracking report: the run did not finish
    assert canonical  # the terminal's line mode is back



def test_a_key_landing_while_the_context_is_entered_gives_the_terminal_back(monkeypatch):
    """The key's exception arrives asynchronously. Where it lands inside __enter__ (here: while
    the prompt is printed), no __exit__ runs: __enter__ itself stops the watcher and restores
    the terminal's line mode."""
    master, slave = pty.openpty()

    class Pressed:
        def write(self, s: str) -> int:
            raise EStopped("E-stop key 'e'")

        def flush(self) -> None:
            pass

    try:
        monkeypatch.setattr(sys, "stderr", Pressed())
        key = EStopKey(fd=slave)
        with pytest.raises(EStopped):
            with key:
                raise AssertionError("the body must not run")
        monkeypatch.undo()
        assert key._thread is None
        assert termios.tcgetattr(slave)[3] & termios.ICANON
    finally:
        os.close(master)
        os.close(slave)


def test_the_cli_restores_a_terminal_whose_context_never_exited():
    """Where the key's exception lands between __enter__ and the with-block (or as __exit__
    starts), the CLI's restore_terminals() on the way out brings the line mode back."""
    master, slave = pty.openpty()
    try:
        key = EStopKey(fd=slave, announce=False)
        key.__enter__()
        assert not termios.tcgetattr(slave)[3] & termios.ICANON  # cbreak while watching
        key._stop.set()
        key._thread.join()
        restore_terminals()
        assert termios.tcgetattr(slave)[3] & termios.ICANON
    finally:
        os.close(master)
        os.close(slave)
