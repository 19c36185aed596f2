"""Re-registering the camera on the board's tags: a re-clamped Kinect (a few mm, half a
degree) is found again from one look, and a look without the tags keeps the file's pose."""

from dataclasses import replace

import numpy as np
import pytest

from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.calibration import register_to_board
from rexarm_sim.perception.evaluate import compare
from rexarm_sim.plant import CameraParams, Plant
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import TWIN_CALIBRATION

ROOT = TWIN_CALIBRATION.parents[2]


@pytest.mark.parametrize("offset_mm, tilt_deg", [((3.0, -3.0, 3.0), (0.5, 0.5, 0.5)), ((-3.0, 2.0, -3.0), (-0.5, 0.3, -0.4))])
def test_a_moved_camera_is_found_again_from_the_board_tags(offset_mm, tilt_deg):
    layout = load_layout(ROOT / "examples" / "table_v_layout.toml")
    twin = Twin(blocks=layout.twin_blocks(), plant=Plant(camera=CameraParams(offset_mm=offset_mm, tilt_deg=tilt_deg)))
    twin.step(200)
    frames = [SimKinect(twin, seed=1).grab() for _ in range(2)]
    cal = load_calibration(TWIN_CALIBRATION)
    new, what = register_to_board(cal, frames)
    assert "extrinsics from" in what and new is not cal
    before = compare(BlockDetector(cal).detect(frames), layout).summary()["xy_error_mm"]["mean"]
    after = compare(BlockDetector(new).detect(frames), layout).summary()["xy_error_mm"]["mean"]
    assert before > 4.0, before  # the file's pose is wrong by several mm on the board
    assert after < 1.0, after
    np.testing.assert_array_equal(new.K, cal.K)  # only the extrinsics change


def test_without_the_tags_in_view_the_files_pose_is_kept():
    twin = Twin()
    frame = SimKinect(twin, seed=0).grab()
    blank = replace(frame, rgb=np.full_like(frame.rgb, 200))
    cal = load_calibration(TWIN_CALIBRATION)
    new, what = register_to_board(cal, [blank])
    assert new is cal and "not re-registered" in what
    corners = cal.with_method("corners")  # the seed's own board fit: left as it is
    assert register_to_board(corners, [frame])[0] is corners
