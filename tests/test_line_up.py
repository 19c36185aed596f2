"""Line 'em up (event 3): the line and slot choice on hand-made detections, the controller's
next move in a few set scenes, and full rehearsals on two fixed seeds."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.control.state_machine import NeedAnotherLook, PickPlace
from rexarm_sim.errors import PlanningError
from rexarm_sim.perception.detect import Detection
from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.hidden import FULL_FACE_RATIO, hidden_points, uncut
from rexarm_sim.policies.line import ORDER, LineEmUpParams, choose_line, side_aim
from rexarm_sim.policies.line_up import LineEmUp
from rexarm_sim.rehearsal.run import rehearse
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import BLOCK_SIZE_M, BOARD_SIZE_M, TWIN_CALIBRATION

ROOT = Path(__file__).resolve().parents[1]
_P = LineEmUpParams()
ALONG_TOL_M, CORRIDOR_HALF_M, GAP_BAND_M, GAP_M = _P.along_tol_m, _P.corridor_half_m, _P.gap_band_m, _P.gap_m
HIDDEN_CLEAR_M, MAX_GAP_M, PLACE_TOL_M = _P.hidden_clear_m, _P.max_gap_m, _P.place_tol_m


def _unbiased(seen, hidden):
    return uncut(seen, hidden, _P.cut_face_near_m)


def _det(colour: str, x: float, y: float, level: int = 0, yaw_deg: float = 20.0) -> Detection:
    return Detection(colour, np.array([x, y, (level + 1) * BLOCK_SIZE_M]), math.radians(yaw_deg), level, 1.0, (0.0, 0.0), 1.0)


def _columns(*cols: tuple[float, float, int]) -> list[Detection]:
    """The tops of columns (x [m], y [m], height), as the camera sees them."""
    return [_det(ORDER[k], x, y, h - 1) for k, (x, y, h) in enumerate(cols)]


def test_line_keeps_clear_of_the_columns_and_every_slot_in_reach():
    seen = _columns((0.13, 0.02, 3), (-0.05, 0.15, 2), (-0.12, -0.09, 2), (0.06, -0.19, 1))
    line = choose_line(seen)
    slots = np.array([p[:2] for p in line.slots()])
    assert not any(line.in_corridor(d.xyz_m) for d in seen)
    r = np.hypot(slots[:, 0], slots[:, 1])
    assert r.min() > 0.11 and r.max() < 0.20  # outside the patch the arm hides; top-down reach
    steps = np.diff(slots, axis=0)
    assert np.allclose(np.hypot(steps[:, 0], steps[:, 1]), BLOCK_SIZE_M + GAP_M)
    assert np.allclose(steps, steps[0])  # one straight line, slot 0 to 7 in one direction
    quarters = (math.atan2(line.dir_xy[1], line.dir_xy[0]) - line.yaw_rad) / (math.pi / 2)
    assert abs(quarters - round(quarters)) < 1e-9  # blocks square to the line


def test_line_goes_where_fewest_blocks_are_in_its_way():
    # A ring of columns at 125 mm leaves no clear chord: the chosen line has the fewest (and
    # lowest) columns in its corridor of all the candidates.
    ring = [(0.125 * math.cos(a), 0.125 * math.sin(a), 1 + (k % 2)) for k, a in enumerate(np.radians(np.arange(0, 360, 60)))]
    seen = _columns(*ring)
    line = choose_line(seen)
    in_way = [d for d in seen if line.in_corridor(d.xyz_m)]
    assert sum(d.level + 1 for d in in_way) <= 2
    assert all(d.level == 0 for d in in_way)


def test_line_keeps_every_slot_clear_of_what_the_arm_at_home_hides():
    # An empty board seen from home: the arm and its projector shadow hide a strip from the
    # base along +x (the projector sits on the camera's -x side).
    twin = Twin()
    twin.step(50)
    cam = SimKinect(twin, seed=0)
    frames = [cam.grab() for _ in range(3)]
    cam.close()
    hidden = hidden_points(frames, BlockDetector(load_calibration(TWIN_CALIBRATION)))
    assert len(hidden) > 100
    assert np.abs(hidden).max() < BOARD_SIZE_M / 2
    assert np.any((hidden[:, 0] > 0.09) & (np.abs(hidden[:, 1]) < 0.03))

    def closest(line):
        return min(float(np.hypot(*(hidden - p[:2]).T).min()) for p in line.slots())

    assert closest(choose_line([])) < HIDDEN_CLEAR_M  # the nearest chord would run through it
    assert closest(choose_line([], hidden=hidden)) >= HIDDEN_CLEAR_M


def _at_slot(ln, i: int, along_m: float = 0.0) -> Detection:
    """Slot i's block as the camera would see it, moved along_m along the line."""
    return _det(ORDER[i], *(ln.slot(i)[:2] + along_m * ln.dir_xy), yaw_deg=math.degrees(ln.yaw_rad))


def _policy_with_line() -> LineEmUp:
    pol = LineEmUp()
    pol.line = choose_line([])
    return pol


def test_a_full_line_is_done_and_a_missing_block_asks_for_another_look():
    pol = _policy_with_line()
    placed = [_det(c, *pol.line.slot(i)[:2], yaw_deg=math.degrees(pol.line.yaw_rad)) for i, c in enumerate(ORDER)]
    assert pol.next_action(placed) is None
    with pytest.raises(NeedAnotherLook, match="pink not in view"):
        pol.next_action(placed[:-1])
    with pytest.raises(PlanningError, match="7 of 8 blocks in the line.*pink nowhere to be seen"):
        pol.next_action(placed[:-1], final=True)


def test_blocks_in_each_others_slots_are_moved_aside_off_the_line():
    pol = _policy_with_line()
    ln = pol.line
    seen = [_det("yellow", *ln.slot(4)[:2]), _det("green", *ln.slot(3)[:2]), _det("black", 0.0, -0.2)]
    act = pol.next_action(seen)  # a block that can go straight to its slot goes first
    assert act.block.colour == "black" and np.allclose(act.place_bottom_m, ln.slot(0))
    seen[2] = _det("black", *ln.slot(0)[:2], yaw_deg=math.degrees(ln.yaw_rad))
    assert pol.verify(act, seen)
    act = pol.next_action(seen)
    assert act.block.colour in ("yellow", "green") and "aside" in act.label
    _, off = ln.along_across(act.place_bottom_m)
    assert off > CORRIDOR_HALF_M


def test_a_slot_counts_as_placed_only_within_its_tolerances():
    pol = _policy_with_line()
    ln = pol.line
    slot = ln.slot(2)
    act = PickPlace(_det("orange", 0.0, -0.15), slot, ln.yaw_rad, "orange to slot 2")
    pol._remember(act, "slot")
    yaw = math.degrees(ln.yaw_rad)

    def at(colour, along_m=0.0, across_m=0.0, level=0, slot_xy=slot[:2]):
        return _det(colour, *(slot_xy + along_m * ln.dir_xy + across_m * ln.normal_xy), level=level, yaw_deg=yaw)

    assert pol.verify(act, [at("orange", along_m=0.6 * ALONG_TOL_M, across_m=0.6 * PLACE_TOL_M)])
    assert not pol.verify(act, [at("orange", across_m=1.4 * PLACE_TOL_M)])
    assert not pol.verify(act, [at("orange", along_m=1.2 * ALONG_TOL_M)])
    assert not pol.verify(act, [at("red")])
    assert not pol.verify(act, [at("orange", level=1)])
    # Next to a placed neighbour the gap decides: of a pair too far apart, the outer block is out.
    near = MAX_GAP_M - GAP_M - 0.0005
    assert sorted(pol._placed([at("red", slot_xy=ln.slot(1)[:2]), at("orange", along_m=near)])) == [1, 2]
    too_far = MAX_GAP_M - GAP_M + 0.001
    assert sorted(pol._placed([at("red", along_m=-too_far, slot_xy=ln.slot(1)[:2]), at("orange")])) == [2]
    violet = PickPlace(_det("violet", 0.0, -0.15), ln.slot(6), ln.yaw_rad, "violet to slot 6")
    pol._remember(violet, "slot")
    pair = [at("blue", slot_xy=ln.slot(5)[:2]), at("violet", along_m=too_far, slot_xy=ln.slot(6)[:2])]
    assert sorted(pol._placed(pair)) == [5]
    assert not pol.verify(violet, pair)
    # Of the middle pair, the one further off its slot goes again, a pitch from the other.
    middle = [at("yellow", slot_xy=ln.slot(3)[:2]), at("green", along_m=too_far, slot_xy=ln.slot(4)[:2])]
    placed = pol._placed(middle)
    assert sorted(placed) == [3]
    assert np.allclose(pol._target(4, placed), ln.slot(4))


def test_a_placed_block_too_far_from_its_neighbour_goes_again():
    pol = _policy_with_line()
    ln = pol.line
    yaw = math.degrees(ln.yaw_rad)
    red = _det("red", *ln.slot(1)[:2], yaw_deg=yaw)

    def black_at_gap(gap_m):  # the camera's reading, gap_m from red's faces
        return _det("black", *(ln.slot(1)[:2] - (BLOCK_SIZE_M + gap_m) * ln.dir_xy), yaw_deg=yaw)

    act = PickPlace(_det("black", 0.0, -0.15), ln.slot(0), ln.yaw_rad, "black to slot 0")
    pol._remember(act, "slot")
    assert not pol.verify(act, [black_at_gap(MAX_GAP_M + 0.001), red])
    assert pol.verify(act, [black_at_gap(GAP_M - 0.001), red])


def test_a_block_half_in_what_the_arm_hides_is_moved_towards_it():
    # A strip x < 110 mm, |y| < 40 mm hidden; a block at (117, 0) mm seen by the outer 68 % of
    # its face: its reading (centre of what was seen) moves back in, a block elsewhere does not.
    xs, ys = np.meshgrid(np.arange(0.0, 0.110, 0.001), np.arange(-0.04, 0.04, 0.001))
    hidden = np.c_[xs.ravel(), ys.ravel()]
    true_x = 0.117
    seen_frac = (true_x + BLOCK_SIZE_M / 2 - 0.110) / BLOCK_SIZE_M
    seen_x = 0.110 + seen_frac * BLOCK_SIZE_M / 2
    cut = replace(_det("red", seen_x, 0.0), area_ratio=seen_frac * FULL_FACE_RATIO)
    whole = replace(_det("blue", -0.12, 0.0), area_ratio=1.1)
    fixed = _unbiased([cut, whole], hidden)
    assert abs(fixed[0].xyz_m[0] - true_x) < 0.2 * abs(seen_x - true_x)
    assert abs(fixed[0].xyz_m[1]) < 1e-9
    assert np.allclose(fixed[1].xyz_m, whole.xyz_m)
    nearly_whole = replace(cut, area_ratio=0.95)  # a face a little short (turned, dark) stays put
    assert np.allclose(_unbiased([nearly_whole], hidden)[0].xyz_m, cut.xyz_m)


def test_a_block_goes_to_its_slot_moved_to_keep_the_gaps_in_band():
    pol = _policy_with_line()
    ln = pol.line

    assert np.allclose(pol._target(2, {}), ln.slot(2))
    assert np.allclose(pol._target(2, {1: _at_slot(ln, 1)}), ln.slot(2))  # the slot's own gap is in band
    # A neighbour 4 mm further out: the block follows it, to the band's widest gap.
    t = pol._target(2, {1: _at_slot(ln, 1, -0.004)})
    assert ln.along_across(t)[0] - ln.along_across(_at_slot(ln, 1, -0.004).xyz_m)[0] - BLOCK_SIZE_M == pytest.approx(GAP_BAND_M[1])
    assert ln.along_across(t)[1] == pytest.approx(0.0, abs=1e-9)
    # Neighbours 3 mm out on both sides: no one spot is in band for both; half-way between.
    wide = {1: _at_slot(ln, 1, -0.003), 3: _at_slot(ln, 3, 0.004)}
    assert np.allclose(pol._target(2, wide), (wide[1].xyz_m * [1, 1, 0] + wide[3].xyz_m * [1, 1, 0]) / 2)
    assert GAP_BAND_M[0] < GAP_M < GAP_BAND_M[1] < MAX_GAP_M < 0.010


@pytest.mark.parametrize("seed", [2])
def test_line_em_up_rehearsal_gets_full_points(seed):
    spec = load_task(ROOT / "tasks" / "line_em_up.toml")
    r = rehearse(spec, seed)
    assert r.score.success, r.as_dict()
    assert r.score.score == pytest.approx(150.0)
    assert r.camera_score.score == pytest.approx(150.0)
    assert r.episode.sim_time_s < spec.time_limit_s


def test_placed_blocks_leave_room_for_the_slots_between_and_touching_neighbours_do_not_count():
    pol = _policy_with_line()
    ln = pol.line

    # Slot 1 empty between black and orange: room for it within the band, or not.
    assert sorted(pol._placed([_at_slot(ln, 0), _at_slot(ln, 2)])) == [0, 2]
    spare = 2 * _P.max_gap_m - _P.fill_margin_m - 2 * GAP_M  # how much wider the room may get
    assert sorted(pol._placed([_at_slot(ln, 0, -0.4 * spare), _at_slot(ln, 2, 0.4 * spare)])) == [0, 2]
    assert len(pol._placed([_at_slot(ln, 0, -0.6 * spare), _at_slot(ln, 2, 0.6 * spare)])) == 1
    # Neighbours touching (a pick of one would drag the other): one goes again.
    touching = GAP_M - _P.min_gap_m + 0.001
    assert len(pol._placed([_at_slot(ln, 3), _at_slot(ln, 4, -touching)])) == 1
    # The target of an end slot keeps the room to the nearest placed block fillable.
    t = pol._target(7, {5: _at_slot(ln, 5, 0.004)})
    room = ln.along_across(t)[0] - ln.along_across(_at_slot(ln, 5, 0.004).xyz_m)[0] - 2 * BLOCK_SIZE_M
    assert 2 * GAP_BAND_M[0] - 1e-9 <= room <= 2 * GAP_BAND_M[1] + 1e-9


def test_a_block_touching_a_neighbour_is_picked_aimed_away_from_it():
    pol = _policy_with_line()
    ln = pol.line
    yaw = math.degrees(ln.yaw_rad)
    yellow = _det("yellow", *ln.slot(3)[:2], yaw_deg=yaw)
    green = _det("green", *(ln.slot(3)[:2] + BLOCK_SIZE_M * ln.dir_xy), yaw_deg=yaw)  # faces touching
    side = side_aim(ln, green, [yellow, green])
    assert side == pytest.approx(_P.max_side_aim_m)  # away from yellow, capped
    act, plan = pol._planned(PickPlace(green, ln.slot(4), ln.yaw_rad, "green to slot 4"), [yellow, green])
    aim = np.asarray(act.grip_offset_m)
    assert float(aim @ ln.dir_xy) > 0.0
    assert pol._boards_clear([yellow], green.xyz_m + np.r_[aim, 0.0], green, plan.pick.closing_rad)


def test_a_slot_whose_block_landed_off_is_aimed_against_it_next_time():
    pol = _policy_with_line()
    ln = pol.line
    yaw = math.degrees(ln.yaw_rad)
    act = PickPlace(_det("orange", 0.0, -0.15), ln.slot(2), ln.yaw_rad, "orange to slot 2")
    pol._remember(act, "slot")
    landed = _det("orange", *(ln.slot(2)[:2] + 0.002 * ln.dir_xy + 0.001 * ln.normal_xy), yaw_deg=yaw)
    assert pol.verify(act, [landed])
    aim = pol._target(2, {})
    assert ln.along_across(aim)[0] - ln.along_across(ln.slot(2))[0] == pytest.approx(-0.002)
    assert ln.along_across(aim)[1] == pytest.approx(0.0, abs=1e-9)  # along the line only
    assert np.allclose(pol._target(3, {}), ln.slot(3))  # other slots keep their own
    pol._landed[2] = [0.02]
    assert ln.along_across(pol._target(2, {}))[0] - ln.along_across(ln.slot(2))[0] == pytest.approx(-_P.reaim_max_m)


def test_a_block_at_its_own_slot_that_does_not_fit_is_not_moved_aside():
    pol = _policy_with_line()
    ln = pol.line
    yaw = math.degrees(ln.yaw_rad)
    # red placed; black at its slot but too far from red: it is not put aside as in the way
    black = _det("black", *(ln.slot(0)[:2] - (MAX_GAP_M - GAP_M + 0.002) * ln.dir_xy), yaw_deg=yaw)
    seen = [black, _det("red", *ln.slot(1)[:2], yaw_deg=yaw)]
    assert sorted(pol._placed(seen)) == [1]
    assert pol._at_own_slot(black) and not pol._at_own_slot(replace(black, colour="red"))
    act = pol.next_action(seen)
    assert act.block.colour == "black" and "aside" not in act.label
