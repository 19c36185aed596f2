"""A sag correction never makes a goal the board guard refuses: it is scaled down just enough."""

import numpy as np

from rexarm_sim.arm.guard import BOARD_MARGIN_M, board_top_z_m, offset_within_guard, tool_lowest_z_m


def _near_board() -> np.ndarray:
    """A configuration whose tool's lowest corner is about 3 mm above the board (shoulder swept)."""
    q = np.array([0.3, 1.0, 0.9, 0.9, 0.0, 0.0])
    lo, hi = 0.0, 1.6
    for _ in range(40):  # shoulder angle putting the tool 3 mm up
        q[1] = 0.5 * (lo + hi)
        lo, hi = (q[1], hi) if tool_lowest_z_m(q) > board_top_z_m() + 0.003 else (lo, q[1])
    return q


def test_a_correction_that_would_dive_is_scaled_to_the_guards_floor_and_a_safe_one_is_kept():
    q = _near_board()
    assert abs(tool_lowest_z_m(q) - (board_top_z_m() + 0.003)) < 0.001
    down = np.array([0.0, 0.06, 0.0, 0.0, 0.0, 0.0])  # more shoulder: the tool goes lower
    if tool_lowest_z_m(q + down) > tool_lowest_z_m(q):
        down = -down
    assert tool_lowest_z_m(q + down) < board_top_z_m() - BOARD_MARGIN_M  # the guard would refuse it
    scaled = offset_within_guard(q, down)
    assert 0.0 < scaled[1] / down[1] < 1.0
    assert tool_lowest_z_m(q + scaled) >= board_top_z_m() - BOARD_MARGIN_M
    assert tool_lowest_z_m(q + scaled) < board_top_z_m() - BOARD_MARGIN_M + 0.002  # not more than needed
    samples = np.stack([q, q + [0.1, 0, 0, 0, 0, 0]])
    assert np.array_equal(offset_within_guard(samples, -down), -down)  # lifting it is kept as it is
