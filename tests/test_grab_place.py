"""`rexarm grab` / `rexarm place` end to end in the twin: a block grabbed at a clicked pixel and
placed at another ends within 5 mm of the clicked target (ground truth read from the saved
session's twin, here only); every bad click is one line, exit 2, and leaves the session as it was."""

import json
import math

import cv2
import numpy as np
import pytest

from rexarm_sim.cli import main
from rexarm_sim.operator import load_session, restore_twin
from rexarm_sim.perception import load_calibration
from rexarm_sim.workcell import BLOCK_SIZE_M, TWIN_CALIBRATION

LAYOUT = """[[block]]
color = "red"
x_mm = 150
y_mm = 0
yaw_deg = 20
[[block]]
color = "blue"
x_mm = -100
y_mm = 150
"""
RED_TOP = (0.150, 0.0, BLOCK_SIZE_M)  # top-face centre of the red block [m]
TARGET = (0.120, 0.100, 0.0)  # where to put it down, on the board [m]
UNREACHABLE = (0.290, 0.290, 0.0)  # on the board, 410 mm from the base: beyond any grasp
BLUE_TOP = (-0.100, 0.150, BLOCK_SIZE_M)
BESIDE_BLUE = (-0.070, 0.150, 0.0)  # the board 11 mm from the blue block: no room for a block


def pixel(p: tuple[float, float, float]) -> list[str]:
    """The RGB pixel where the calibration projects a world point (a simulated click)."""
    cal = load_calibration(TWIN_CALIBRATION)
    rvec, _ = cv2.Rodrigues(cal.R_cam_world)
    uv = cv2.projectPoints(np.array([p], float), rvec, cal.t_cam_world, cal.K, cal.dist)[0].ravel()
    return [f"{uv[0]:.2f}", f"{uv[1]:.2f}"]


def mm_after(out: str, text: str) -> np.ndarray:
    """The "(x, y, z) mm" printed after text, in metres."""
    rest = out[out.index(text) + len(text):]
    return np.array([float(v) for v in rest[rest.index("(") + 1 : rest.index(")")].split(",")]) / 1e3


def fails(capsys, argv: list[str], message: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert "Traceback" not in err[0]


@pytest.mark.parametrize("backend", [["--backend", "sim"], ["--backend", "hw", "--port", "virtual"]], ids=["sim", "hw-virtual"])
def test_grab_at_a_pixel_and_place_at_another(tmp_path, capsys, backend):
    layout = tmp_path / "layout.toml"
    layout.write_text(LAYOUT)
    sess = ["--session", str(tmp_path / "session.json"), *backend]

    assert main(["grab", "--layout", str(layout), "--pixel", *pixel(RED_TOP), *sess]) == 0
    out = capsys.readouterr().out
    assert np.linalg.norm(mm_after(out, "-> world") - RED_TOP) < 0.003  # the click's world point, printed
    assert "grabbed the red block" in out
    held = load_session(tmp_path / "session.json").held
    assert held is not None and held.colour == "red"

    before = (tmp_path / "session.json").read_text()
    fails(capsys, ["place", "--pixel", *pixel(UNREACHABLE), *sess], "cannot place the red block at the clicked point")
    fails(capsys, ["place", "--pixel", *pixel(BESIDE_BLUE), *sess], "is taken: the blue block")
    fails(capsys, ["grab", "--pixel", *pixel(BLUE_TOP), *sess], "already holding the red block")
    assert (tmp_path / "session.json").read_text() == before  # failed commands save nothing

    assert main(["place", "--pixel", *pixel(TARGET), *sess]) == 0
    out = capsys.readouterr().out
    used = mm_after(out, "placed the red block on the board: bottom-face centre")
    assert np.hypot(*(used[:2] - TARGET[:2])) < 0.002  # the clicked point, as the camera measured it

    s = load_session(tmp_path / "session.json")
    assert s.held is None
    T = restore_twin(s).body_pose("block0")  # ground truth: the red block
    err_mm = 1e3 * math.hypot(T[0, 3] - TARGET[0], T[1, 3] - TARGET[1])
    assert err_mm < 5.0, f"block {err_mm:.1f} mm from the clicked target"
    assert abs(T[2, 3] - BLOCK_SIZE_M / 2) < 0.002  # standing on the board
    assert abs(T[2, 2]) > math.cos(math.radians(3))  # a face down
    fails(capsys, ["place", "--pixel", *pixel(TARGET), *sess], "nothing held")


def test_bad_clicks_are_one_line(tmp_path, capsys):
    layout = tmp_path / "layout.toml"
    layout.write_text(LAYOUT)
    sess = ["--session", str(tmp_path / "s.json")]
    fails(capsys, ["grab", "--layout", str(layout), "--pixel", "700", "10", *sess], "pixel (700, 10) is off the 640 x 480 image")
    fails(capsys, ["place", "--pixel", "100", "100", *sess], "no session at")
    # The RGB image's corner lies outside the depth camera's narrower view: no registered depth.
    fails(capsys, ["grab", "--layout", str(layout), "--pixel", "2", "2", *sess], "pixel (2, 2) has no valid depth")
    fails(capsys, ["grab", "--layout", str(layout), "--pixel", *pixel(TARGET), *sess], "no block within 38 mm of the clicked point")
    fails(capsys, ["grab", "--layout", str(layout), "--pixel", *pixel(RED_TOP), *sess, "--backend", "hw", "--port", "/dev/ttyUSB0"],
          "needs --port virtual")
    assert not (tmp_path / "s.json").exists()
    (tmp_path / "s.json").write_text(json.dumps({"format": "something else"}))
    fails(capsys, ["place", "--pixel", "100", "100", *sess], "not a rexarm_sim session file")
