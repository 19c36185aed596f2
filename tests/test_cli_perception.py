"""`rexarm perceive` and `rexarm calibrate`: outputs, the replay path, the real-robot (picks)
path driven with twin frames, and bad input as one line with exit 2."""

import json
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.camera.replay import FrameWriter
from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.cli import main
from rexarm_sim.perception import load_calibration
from rexarm_sim.perception.twin_calibration import PARK_Q, _registration_pairs
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import TWIN_CALIBRATION

ROOT = Path(__file__).resolve().parents[1]
STACKS = ROOT / "examples" / "stacks_layout.toml"


def test_perceive_prints_detections_and_ground_truth(tmp_path, capsys):
    out = tmp_path / "p.json"
    frames_dir = tmp_path / "frames"
    assert main(["perceive", "--layout", str(STACKS), "--frames", "3", "--json", str(out), "--save-frames", str(frames_dir)]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0].startswith("backend: sim") and text.splitlines()[1].startswith("camera: sim")
    assert "ground truth" in text and "false positives: 0" in text
    doc = json.loads(out.read_text())
    assert {b["color"] for b in doc["blocks"]} == {"orange", "green", "blue", "violet", "pink"}
    for b in doc["blocks"]:
        assert set(b) >= {"color", "x_mm", "y_mm", "z_mm", "yaw_deg", "confidence"}
    assert doc["ground_truth"]["per_colour"]["orange"]["correct"] == 1
    # the saved frames replay through the same pipeline
    out2 = tmp_path / "r.json"
    assert main(["perceive", "--camera", "replay", "--replay", str(frames_dir), "--frames", "3",
                 "--calibration", str(TWIN_CALIBRATION), "--json", str(out2)]) == 0
    again = json.loads(out2.read_text())["blocks"]
    assert [b["color"] for b in again] == [b["color"] for b in doc["blocks"]]
    np.testing.assert_allclose([b["x_mm"] for b in again], [b["x_mm"] for b in doc["blocks"]])


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["perceive", "--layout", "missing.toml"], "cannot read layout file"),
        (["perceive"], "--camera sim needs --layout"),
        (["perceive", "--camera", "replay"], "needs --replay DIR"),
        (["perceive", "--layout", str(STACKS), "--frames", "0"], "--frames must be >= 1"),
        (["perceive", "--layout", str(STACKS), "--calibration", "nope.toml"], "cannot read calibration file"),
        (["perceive", "--camera", "kinect"], "--camera kinect: the arm leaves the camera's view first"),
        (["perceive", "--camera", "kinect", "--backend", "hw", "--port", "virtual"], "--port virtual is the twin's arm"),
        (["perceive", "--layout", str(STACKS), "--backend", "hw", "--port", "/dev/null"], "--camera sim sees the twin"),
        (["perceive", "--camera", "replay", "--replay", "d", "--backend", "hw"], "there is no arm to move"),
        (["calibrate", "--out", "/no/such/dir/c.toml"], "folder /no/such/dir does not exist"),
        (["calibrate", "--picks", "p.toml"], "--picks/--pair need --frame"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, pattern, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "x.json"
    assert main(argv + ["--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and pattern in err[0], err
    assert not out.exists()


def test_calibrate_from_hand_picked_pixels(tmp_path, capsys):
    """The real robot's path, fed with twin frames: picks file + one recorded frame."""
    cal = load_calibration(TWIN_CALIBRATION)
    d_pts, r_pts = _registration_pairs(cal, 2, np.random.default_rng(0))
    picks = tmp_path / "picks.toml"
    picks.write_text("".join(
        f"[[registration]]\ndepth_px = [{d[0]:.2f}, {d[1]:.2f}]\nrgb_px = [{r[0]:.2f}, {r[1]:.2f}]\n" for d, r in zip(d_pts, r_pts)
    ))
    twin = Twin()
    twin.set_joint_positions(PARK_Q)
    cam = SimKinect(twin)
    FrameWriter(tmp_path / "rec").write(cam.grab())
    cam.close()
    out = tmp_path / "robot.toml"
    assert main(["calibrate", "--picks", str(picks), "--frame", str(tmp_path / "rec" / "frame_000000.npz"), "--out", str(out)]) == 0
    got = load_calibration(out)
    np.testing.assert_allclose(got.depth_to_rgb, cal.depth_to_rgb, atol=0.05)
    # no chessboard images: the seed's intrinsics; extrinsics from the tags all the same
    np.testing.assert_allclose(got.K, [[526, 0, 300], [0, 527, 274], [0, 0, 1]])
    np.testing.assert_allclose(got.t_cam_world, cal.t_cam_world, atol=0.01)
    # the same pairs typed on the command line
    pairs = [a for d, r in zip(d_pts, r_pts) for a in ("--pair", *(f"{x:.2f}" for x in (*d, *r)))]
    out_cli = tmp_path / "robot_cli.toml"
    assert main(["calibrate", *pairs, "--frame", str(tmp_path / "rec" / "frame_000000.npz"), "--out", str(out_cli)]) == 0
    np.testing.assert_allclose(load_calibration(out_cli).depth_to_rgb, got.depth_to_rgb, atol=1e-6)
    capsys.readouterr()
    bad = tmp_path / "bad_picks.toml"
    bad.write_text("[[registration]]\ndepth_px = [1, 2]\nrgb_px = [3, 4]\n")
    assert main(["calibrate", "--picks", str(bad), "--frame", str(tmp_path / "rec" / "frame_000000.npz"), "--out", str(tmp_path / "b.toml")]) == 2
    assert "at least 3 [[registration]] pairs" in capsys.readouterr().err
    assert not (tmp_path / "b.toml").exists()
