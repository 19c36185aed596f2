"""The slider gripper grips 37.6-40 mm cubes firmly enough for a full-speed move."""

import numpy as np
import pytest

from rexarm_sim.diagnostics import grip_slip, push_shear, stack_creep


@pytest.mark.parametrize("size_m", [0.0376, 0.040])
def test_grip_survives_a_full_speed_move(size_m):
    g = grip_slip(size_m)
    # The boards stop on the cube: 56 mm open gap, 12 mm per 180 deg of servo per board.
    expected_deg = (0.056 - size_m) / 2 / (0.012 / 180)
    assert g["gripper_closed_deg"] == pytest.approx(expected_deg, abs=1.5)
    assert g["lifted_z_m"] > 0.05  # carried off the board
    assert g["peak_joint_speed_rad_s"] > 5.0  # joints really ran near their no-load speeds
    assert g["max_slip_mm"] < 2.0
    assert g["warnings"] == {}


def test_a_tall_stack_stands_still_without_the_noslip_pass():
    c = stack_creep(levels=8, settle_s=10.0)
    assert c["noslip_iterations"] == 0  # models/rexarm/scene.xml
    assert c["drift_mm"] < 0.05


def test_a_stack_pushed_by_a_rigid_board_keeps_together():
    """The contact model holds a 3-stack together under the slide's strokes (200 mm in 25 mm
    steps with back-offs): what shears it in a rehearsal is the servo-driven board, not this."""
    p = push_shear()
    assert p["pushed_mm"] > 190.0
    assert all(np.hypot(dx, dy) < 1.0 for dx, dy in p["offsets_mm"]), p
