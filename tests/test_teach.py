"""`rexarm teach` from commands on stdin, played back by `rexarm execute`: the arm reaches every
taught waypoint. Bad input is one line, exit 2, and writes nothing."""

import io

import numpy as np
import pytest

from rexarm_sim.arm.sim import SimArm
from rexarm_sim.arm.dynamixel import VIRTUAL, DynamixelArm
from rexarm_sim.cli import main
from rexarm_sim.cli.teach import Teacher, limp_arm
from rexarm_sim.control import execute_waypoints
from rexarm_sim.waypoints import load_waypoints

TYPED = [[30, 20, 40, 0, 50, 0], [-45, 35, 30, 10, 60, -20], [0, -25, 60, 0, 70, 15]]
SCRIPT = """base=30 shoulder=20 elbow=40 wrist2=50
r above
-45 35 30 10 60 -20
g
r closed here

0 -25 60 0 70 15
g
r
q
"""
#: Recorded = measured after the arm was driven to the typed angles and its sag fed back
#: (skills.hold_at: within 0.15 deg, a few tenths at most after its three corrections).
TEACH_TOL_DEG = 0.5
#: Playback (`rexarm execute`, control/follow.py) commands the recorded angles as goals with no
#: sag feedback: each servo's P loop settles short of its goal under the arm's weight. Measured on
#: these poses: 1.01 deg (shoulder, arm reaching out), 7.1 mm at the tcp; at the unloaded home
#: pose `rexarm execute`'s own test holds 0.5 deg. Bound: the measured sag plus half a degree.
PLAYBACK_TOL_DEG = 1.5


def teach(monkeypatch, capsys, argv: list[str], script: str) -> tuple[int, str, str]:
    monkeypatch.setattr("sys.stdin", io.StringIO(script))
    rc = main(["teach", *argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_teach_from_stdin_then_execute_reaches_every_waypoint(tmp_path, monkeypatch, capsys):
    out = tmp_path / "taught.toml"
    rc, text, _ = teach(monkeypatch, capsys, [str(out)], SCRIPT)
    assert rc == 0 and f"wrote 4 waypoints to {out}" in text
    wf = load_waypoints(out)
    assert [w.name for w in wf.waypoints] == ["above", "closed here", "taught 3", "taught 4"]
    q = np.degrees([w.q_rad for w in wf.waypoints])
    np.testing.assert_allclose(q, [TYPED[0], TYPED[1], TYPED[1], TYPED[2]], atol=TEACH_TOL_DEG)
    assert [w.gripper_rad > 0 for w in wf.waypoints] == [False, True, True, False]  # g toggled twice

    arm = SimArm()
    reached = []
    with arm:
        def at(i: int, name: str) -> None:  # called before leaving for waypoint i: at waypoint i-1
            if i > 0:
                reached.append(arm.feedback().positions_rad.copy())

        report = execute_waypoints(arm, wf, on_waypoint=at)
        reached.append(arm.feedback().positions_rad.copy())
    err = np.degrees(np.array(reached)[:, :6]) - q
    assert np.abs(err).max() < PLAYBACK_TOL_DEG, np.abs(err).max(axis=1)
    assert np.degrees(np.array(reached)[1, 6]) > 120  # the gripper closed where taught
    assert np.degrees(np.array(reached)[3, 6]) < 5  # and opened again
    assert np.abs(np.degrees(report.final_error_rad)).max() < PLAYBACK_TOL_DEG
    assert main(["execute", str(out)]) == 0  # the CLI plays the file too


@pytest.mark.parametrize(
    "script, message",
    [
        ("base=30\nelbw=10\nq\n", "stdin line 2: 'elbw=10': unknown joint 'elbw'"),
        ("1 2 3\nq\n", "'1 2 3': 3 angles, expected 6"),
        ("elbow=130\nq\n", "elbow = 130 deg is outside its limits [-116, 107]"),
        ("base=ten\n", "base = 'ten' is not a number"),
        ("jump\n", "'jump': not a command"),
        ("r\n", "stdin ended without 'q' after 1 waypoints: nothing written"),
        ("q\n", "no waypoint recorded"),
    ],
)
def test_bad_teach_input_is_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys, script, message):
    out = tmp_path / "t.toml"
    out.write_text("old")
    rc, _, err = teach(monkeypatch, capsys, [str(out)], script)
    assert rc == 2
    assert err.strip().count("\n") == 0 and message in err, err
    assert out.read_text() == "old"  # untouched


def test_teach_estop_command_and_the_hw_backend(tmp_path, monkeypatch, capsys):
    out = tmp_path / "t.toml"
    rc, _, err = teach(monkeypatch, capsys, [str(out)], "base=20\nr\ne\nq\n")
    assert rc == 130 and "E-stop ('e')" in err and not out.exists()
    hw = [str(out), "--backend", "hw", "--port", "virtual"]
    rc, text, err = teach(monkeypatch, capsys, hw, "base=20\n")
    assert rc == 2 and "on the real arm move the joints by hand" in err
    assert "arm joints limp (torque limit 0)" in text
    rc, text, _ = teach(monkeypatch, capsys, hw, "r open\ng\nr shut\nq\n")  # limp arm, live gripper
    assert rc == 0 and "backend: hw" in text
    wf = load_waypoints(out)
    assert [(w.name, w.gripper_rad > 0) for w in wf.waypoints] == [("open", False), ("shut", True)]


def test_on_hw_the_arm_follows_the_hand_and_the_gripper_still_closes():
    arm = DynamixelArm(VIRTUAL)
    with arm:
        limp_arm(arm)
        teacher = Teacher(arm, 1.0, typed=False)
        q0 = arm.feedback().positions_rad.copy()
        twin = arm.bus.twin
        twin.data.qfrc_applied[twin.dof_adr[1]] = 0.3  # a hand pushing the shoulder [N m]
        arm.wait(0.5)
        twin.data.qfrc_applied[:] = 0.0
        moved = np.degrees(arm.feedback().positions_rad[1] - q0[1])
        assert moved > 10.0  # a servo holding at 0.5 of its 2.5 N m stall torque would not yield
        teacher.command("g")
        assert np.degrees(arm.feedback().positions_rad[6]) > 140.0  # the empty gripper closed
        teacher.command("r")
    name, q_deg, gripper = teacher.recorded[0]
    assert gripper == "closed" and q_deg[1] - np.degrees(q0[1]) > 10.0  # recorded where the hand left it
