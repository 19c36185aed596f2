"""A pocket's aim: found from how the cube missed (flat: by the miss; tipped onto a wall: by a
halving search away from that wall), and the only correction of a place into a pocket."""

from types import SimpleNamespace

import numpy as np
import pytest

from rexarm_sim.control.actions import PickPlace
from rexarm_sim.control.executors import PickPlaceExecution
from rexarm_sim.control.horn_offsets import HornOffsets
from rexarm_sim.control.place_correction import PlaceCorrection
from rexarm_sim.perception.detect import Detection
from rexarm_sim.planning.pick_place import HOME_Q
from rexarm_sim.policies.pocket_aim import PocketAim, PocketAimParams
from rexarm_sim.workcell import BLOCK_SIZE_M, POCKET_HEIGHT_M

_P = PocketAimParams()
TIP_DZ_M = 0.004  # a cube with one edge up on a wall shows its top about this much higher


def _landing(aim_xy, ideal_xy, room_m):
    """A cube sent to aim_xy (off the pocket's centre) when the arm lands it right at ideal_xy:
    in the pocket within room_m; beyond, tipped onto the wall it was sent towards, its top
    seen ~3 mm the other way."""
    err = np.asarray(aim_xy) - np.asarray(ideal_xy)
    n = float(np.hypot(*err))
    if n < room_m:
        return None
    return np.r_[-0.003 * err / n, BLOCK_SIZE_M + TIP_DZ_M]


@pytest.mark.parametrize("angle_deg", [0.0, 67.0, 200.0])
def test_a_cube_that_tips_onto_the_walls_is_brought_in_within_the_policys_tries(angle_deg):
    """Over every ideal aim the arm could need (0-5.5 mm off, any direction), a pocket with only
    0.9 mm of room is entered within five tries: the step away from a wall halves each time the
    cube tips onto the other wall."""
    u = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    tries = []
    for r_mm in np.arange(0.0, 5.6, 0.1):
        ideal = r_mm * 1e-3 * u
        aim = PocketAim()
        for k in range(1, 9):
            seen = _landing(aim.offset, ideal, 0.0009)
            if seen is None:
                break
            aim.missed(seen, np.zeros(2))
        tries.append(k)
        assert float(np.hypot(*aim.offset)) <= _P.max_m + 1e-12
    assert max(tries) <= 5, dict(zip(np.round(np.arange(0.0, 5.6, 0.1), 1), tries))
    assert tries[0] == 1  # an arm with no error: the first try goes in


def test_tipping_the_other_way_halves_the_step_and_goes_between():
    aim = PocketAim()
    aim.missed([0.0, -0.003, BLOCK_SIZE_M + TIP_DZ_M], [0.0, 0.0])  # its top leans -y: on the +y wall
    assert aim.offset == pytest.approx([0.0, -_P.first_step_m])
    aim.missed([0.0, 0.003, BLOCK_SIZE_M + TIP_DZ_M], [0.0, 0.0])  # now on the -y wall
    assert aim.step_m == pytest.approx(_P.first_step_m / 2)
    assert aim.offset == pytest.approx([0.0, -_P.first_step_m / 2])


def test_a_flat_miss_is_aimed_against_and_a_cube_flat_on_a_wall_is_moved_off_it():
    aim = PocketAim()
    aim.missed([0.002, 0.0, BLOCK_SIZE_M], [0.0, 0.0])  # flat in the pocket, 2 mm off
    assert aim.offset == pytest.approx([-_P.gain * 0.002, 0.0])
    on_wall = PocketAim()
    on_wall.missed([0.0, 0.0065, BLOCK_SIZE_M + POCKET_HEIGHT_M], [0.0, 0.0])  # flat on the +y wall's top
    assert on_wall.offset[1] == pytest.approx(-_P.max_flat_step_m)  # away from that wall, by at most the cap
    assert not on_wall.tipped(BLOCK_SIZE_M + POCKET_HEIGHT_M) and on_wall.tipped(BLOCK_SIZE_M + TIP_DZ_M)


def test_a_cube_knocked_far_off_teaches_nothing():
    aim = PocketAim()
    aim.missed([0.03, 0.0, BLOCK_SIZE_M], [0.0, 0.0])
    aim.missed([np.nan, 0.0, BLOCK_SIZE_M], [0.0, 0.0])
    assert np.all(aim.offset == 0.0)


@pytest.mark.parametrize("bad", [{"gain": 0.0}, {"first_step_m": -0.001}, {"max_m": 0.0}])
def test_bad_params_are_refused(bad):
    with pytest.raises(ValueError, match="PocketAimParams"):
        PocketAimParams(**bad)


def _executor(landing_correction: bool):
    correction = PlaceCorrection()
    for x in (0.14, 0.15, 0.16):  # a steady 3 mm bias learned from plain places
        correction.record([x, 0.05], [x + 0.003, 0.05])
    machine = SimpleNamespace(correction=correction, horn_offsets=HornOffsets(), arm=None,
                              policy=SimpleNamespace(obstacles=lambda seen, block: [], regrasp_spots=lambda seen: []))
    block = Detection("red", np.array([0.12, -0.08, BLOCK_SIZE_M]), 0.0, 0, 1.0, (0.0, 0.0), 1.0)
    action = PickPlace(block, np.array([0.15, 0.05, 0.0]), 0.0, "red", landing_correction=landing_correction)
    ex = PickPlaceExecution(machine, action, [block], HOME_Q.copy())
    # the servos at the grasp and the release, as the run keeps them: the first close of the pick
    # half, the first open of the rest
    ex._servos["close"] = next(wp.q_rad for wp in ex._first if wp.gripper == "close").copy()
    ex._servos["open"] = next(wp.q_rad for wp in ex._rest if wp.gripper == "open").copy()
    return ex, machine


def test_the_machines_landing_correction_moves_and_learns_only_from_places_that_allow_it():
    ex, m = _executor(True)
    assert ex.place_cmd[0] < 0.15 - 0.001  # sent against the bias
    ex.seen_after([Detection("red", np.array([0.15, 0.05, BLOCK_SIZE_M]), 0.0, 0, 1.0, (0.0, 0.0), 1.0)])
    assert len(m.horn_offsets) == 1  # learned from: the offsets, and what they leave unexplained
    assert len(m.correction) == 1
    ex, m = _executor(False)  # a pocket: the policy aims it, the walls move the cube
    assert ex.place_cmd == pytest.approx([0.15, 0.05, 0.0])
    ex.seen_after([Detection("red", np.array([0.15, 0.05, BLOCK_SIZE_M]), 0.0, 0, 1.0, (0.0, 0.0), 1.0)])
    assert len(m.horn_offsets) == 0 and len(m.correction) == 3
