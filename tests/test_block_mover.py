"""Event 5, block mover: the slide rehearsed end to end, and the pieces of control/slide
and policies/block_mover.py that decide where to push and what the camera path holds."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from rexarm_sim.control.slide import (
    PUSHERS, Slide, SlideParams, Slider, Stroke, contact_low_m, hand_clear, max_gap_m, plan_stroke, push_pose,
    spans_face, track,
)
from rexarm_sim.control.slide import execute
from rexarm_sim.control.state_machine import State
from rexarm_sim.errors import PlanningError
from rexarm_sim.perception.detect import Detection
from rexarm_sim.planning.pick_place import HOME_Q
from rexarm_sim.rehearsal import run as run_module
from rexarm_sim.policies.block_mover import BlockMover, remaining_path
from rexarm_sim.rehearsal.rules import columns
from rexarm_sim.rehearsal.run import rehearse
from rexarm_sim.rehearsal.scoring import scene_from_twin
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.rehearsal.types import Briefing
from rexarm_sim.workcell import BLOCK_SIZE_M

ROOT = Path(__file__).resolve().parents[1]
SQUARE = np.array([[-0.2, 0.2], [0.2, 0.2], [0.2, -0.2], [-0.2, -0.2]])
P = SlideParams()


def _det(colour, x, y, level=0):
    return Detection(colour, np.array([x, y, (level + 1) * BLOCK_SIZE_M]), 0.0, level, 0.9, (0.0, 0.0), 1.0)


def test_one_block_is_slid_round_the_square_for_full_points():
    spec = load_task(ROOT / "tasks" / "block_mover.toml")
    r = rehearse(spec, 0)
    assert r.score.success and r.score.score == spec.max_score, r.as_dict()
    assert r.camera_score.score == spec.max_score, r.as_dict()
    path = r.episode.log.slid_path_m
    assert len(path) > 30 and max_gap_m(path) < 0.04  # the camera's samples, never a jump
    assert r.episode.log.picked == []  # never lifted (ground truth)
    states = [t.new for t in r.episode.transitions]
    assert states[-1] is State.DONE and State.PICK in states and State.VERIFY in states


def test_the_stack_is_slid_intact_and_unlifted_round_the_square_for_full_points():
    """The stack of three: pushed at its bottom two blocks, past the middle of each side (where
    the arm meets its elbow limit) and round every corner, it ends on the last corner as one
    upright column in its order, never lifted or turned, its top followed by the camera
    without a gap; both scorers give full points."""
    spec = load_task(ROOT / "tasks" / "block_mover_stack.toml")
    start = spec.start(0)
    r = rehearse(spec, 0)
    assert r.score.success and r.score.score == spec.max_score, r.as_dict()
    assert r.camera_score.score == spec.max_score, r.as_dict()
    cols = columns(scene_from_twin(start, r.episode.twin))
    assert len(cols) == 1 and len(cols[0]) == 3 and all(b.upright for b in cols[0]), r.as_dict()
    assert [b.colour for b in cols[0]] == ["red", "green", "blue"]
    assert np.hypot(*(cols[0][0].xy_m - SQUARE[-1])) < 0.02  # on the last corner (ground truth)
    assert r.episode.log.picked == []
    assert max_gap_m(r.episode.log.slid_path_m) < 0.04


def test_with_the_blocks_friction_10_percent_lower_the_stack_still_turns_the_first_corner(monkeypatch):
    """Less friction, more drift: the top lags its lower blocks by ~6 mm at the first corner,
    where a step that ends the board where the top should be moves it no further. The stall
    step pushes on (without it seed 0 fails there, 18 mm short of the corner, at 87 s)."""
    build = run_module.build_twin

    def slippery(start, **kw):
        twin = build(start, **kw)
        m = twin.model
        for name in (*twin.block_names, "work_board"):
            m.geom_friction[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name), 0] *= 0.9
        return twin

    monkeypatch.setattr(run_module, "build_twin", slippery)
    spec = load_task(ROOT / "tasks" / "block_mover_stack.toml").with_time_limit(110)
    r = rehearse(spec, 0)
    assert "time limit" in r.episode.log.failure, r.as_dict()  # still sliding, no planning error
    twin = r.episode.twin
    bottom, top = (twin.body_pose(n)[:3, 3] for n in (twin.block_names[0], twin.block_names[-1]))
    assert top[1] < 0.1 and top[0] > 0.17  # round the first corner, well down the second side
    assert top[2] == pytest.approx(2.5 * BLOCK_SIZE_M, abs=0.002) and np.hypot(*(top[:2] - bottom[:2])) < 0.015


def test_track_takes_the_moved_columns_top_near_where_it_should_be():
    seen = [_det("blue", 0.10, 0.20), _det("blue", 0.30, 0.20), _det("red", 0.101, 0.2), _det("blue", 0.102, 0.2, 1)]
    got = track(seen, "blue", 0, np.array([0.105, 0.2]))
    assert got is seen[0]
    assert track(seen, "blue", 0, np.array([0.2, 0.2])) is None  # nothing within 30 mm
    assert track(seen, "green", 0, np.array([0.1, 0.2])) is None
    assert track(seen, "blue", 1, np.array([0.1, 0.2])) is seen[3]  # a stack's top keeps its level


def test_max_gap_is_the_largest_step_between_samples():
    assert max_gap_m([]) == 0.0 and max_gap_m([np.zeros(2)]) == 0.0
    assert max_gap_m([np.array([0.0, 0.0]), np.array([0.03, 0.04]), np.array([0.03, 0.05])]) == pytest.approx(0.05)


def test_remaining_path_follows_the_side_the_block_is_on():
    assert remaining_path(SQUARE, np.array([-0.2, 0.2])) == tuple(map(tuple, SQUARE[1:]))
    assert remaining_path(SQUARE, np.array([0.05, 0.21])) == tuple(map(tuple, SQUARE[1:]))
    assert remaining_path(SQUARE, np.array([0.195, 0.196])) == tuple(map(tuple, SQUARE[2:]))  # on corner 1
    assert remaining_path(SQUARE, np.array([0.186, 0.203])) == tuple(map(tuple, SQUARE[2:]))  # where side 1's push ends
    assert remaining_path(SQUARE, np.array([0.21, -0.1])) == tuple(map(tuple, SQUARE[2:]))
    assert remaining_path(SQUARE, np.array([-0.195, -0.2])) == ()
    assert remaining_path(SQUARE, np.array([-0.186, -0.2])) == tuple(map(tuple, SQUARE[3:]))  # not yet on the last


def test_block_mover_slides_the_column_on_the_first_corner_and_checks_the_end():
    policy = BlockMover(Briefing("block_mover", path_m=tuple(map(tuple, SQUARE))))
    seen = [_det("red", -0.2, 0.2, 0), _det("blue", -0.2, 0.2, 2), _det("black", 0.1, 0.0)]
    action = policy.next_action(seen)
    assert isinstance(action, Slide) and action.block is seen[1] and action.path_m[1:] == tuple(map(tuple, SQUARE[1:]))
    assert not policy.verify(action, seen)
    done = [_det("blue", -0.196, -0.203, 2)]
    assert policy.verify(action, done) and policy.next_action(done) is None
    with pytest.raises(PlanningError, match="no column"):
        policy.next_action([_det("black", 0.1, 0.0)], final=True)


@pytest.mark.parametrize("pusher,ahead_mm", [("cage", 11.2), ("heel", -52.8)])
def test_push_pose_puts_a_board_square_on_the_trailing_face(pusher, ahead_mm):
    xy, d = np.array([0.0, 0.2]), np.array([1.0, 0.0])
    T = push_pose(xy, d, PUSHERS[pusher], math.radians(60), 0.0)
    np.testing.assert_allclose(T[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # the boards square to the push
    assert T[0, 3] - xy[0] == pytest.approx(ahead_mm / 1e3)
    assert T[2, 2] < 0 and T[1, 2] > 0  # approaching down, leaning away from the base
    assert hand_clear(T, xy, BLOCK_SIZE_M)


def test_the_far_corner_is_pushed_from_the_cage_and_the_stroke_stays_on_one_branch():
    st = plan_stroke(SQUARE[0], SQUARE[1], BLOCK_SIZE_M, np.zeros(6))
    assert st is not None and st.pusher.name == "cage"
    assert 0.05 < st.end_xy[0] - SQUARE[0][0] < 0.4  # reaches some way, not necessarily the end


def test_a_stack_is_pushed_on_past_the_middle_of_the_side():
    """Mid-side, 200 mm from the base (the column steered 24 mm outwards), where the arm
    facing the block meets its elbow limit: a stroke still pushes the stack along the side,
    the hand clear of it and the board touching its face low enough not to tip it."""
    top = 3 * BLOCK_SIZE_M
    for x in (-0.01, 0.02):
        start = np.array([x, 0.224])
        st = plan_stroke(start, np.array([0.192, 0.224]), top, np.zeros(6))
        assert st is not None and st.end_xy[0] - x >= 0.01, x
        assert contact_low_m(st, start) <= P.column_contact_below_m
        assert hand_clear(st.pose(st.end_xy), st.end_xy, top)


def test_only_a_board_across_the_whole_face_spans_it_and_a_raised_one_touches_it_higher():
    xy, d = np.array([0.1, 0.22]), np.array([1.0, 0.0])

    def stroke(lat, high=0.0):
        return Stroke(PUSHERS["cage"], math.radians(75), lat, d, np.array([0.0, 1.0, 0.0]), xy, np.zeros(6), high_m=high)

    assert spans_face(stroke(0.0), xy) and spans_face(stroke(0.008), xy)
    assert not spans_face(stroke(0.026), xy)  # covers only the face's base side
    assert contact_low_m(stroke(0.0), xy) == pytest.approx(0.007, abs=1e-3)  # the boards' clearance
    assert contact_low_m(stroke(0.0, 0.01), xy) == pytest.approx(0.017, abs=1e-3)


def test_a_slide_needs_a_path():
    with pytest.raises(PlanningError, match="at least two points"):
        Slider(None, Slide(_det("blue", -0.2, 0.2), ((-0.2, 0.2),)), lambda: [])


def test_the_next_side_starts_wherever_the_first_sides_push_leaves_the_block():
    """The first side's push ends between arrive_m short of its end and ~2.5 mm past it, the
    block up to 3.5 mm outwards of the side: from every such spot, and 1 mm further out, the
    cage still reaches the second side's first push (with the corner cut 8 mm instead of 12, a
    run that ended 5.5 mm short of the corner, 3.4 mm out, had none; nor has a block 4.5 mm out there)."""
    end_x = SQUARE[1][0] - P.corner_cut_m
    for x in (end_x - P.arrive_m, end_x, end_x + 0.0025):
        for y in (0.197, 0.2005, 0.2035, 0.2045):
            st = plan_stroke(np.array([x, y]), np.array([x, SQUARE[2][1] + P.corner_cut_m]), BLOCK_SIZE_M, np.zeros(6))
            assert st is not None and st.pusher.name == "cage", (x, y)
            assert y - st.end_xy[1] > 0.05, (x, y)  # it gets well down the side


def test_past_the_last_corner_a_wide_entry_gap_is_reached_only_from_inside_it():
    """The last side's first stroke, the stack at the third corner (pushed -x): from where the
    side before used to end (204 mm out) no entry clears its lower blocks' drift (~9 mm towards
    the pusher) by 12 mm or more; 8 mm inside the corner (column_corner_inset_m) one does, and the
    cage comes down with its leading board clear of the block's leading face."""
    top, end = 3 * BLOCK_SIZE_M, np.array([-0.2, -0.187])
    gaps = P.column_corner_entry_gaps_m
    assert plan_stroke(np.array([0.204, -0.187]), end, top, HOME_Q, gaps=gaps) is None
    st = plan_stroke(np.array([0.204 - P.column_corner_inset_m, -0.187]), end, top, HOME_Q, gaps=gaps)
    assert st is not None and st.gap_m >= 0.012 and st.end_xy[0] < 0.15
    lead_clear_m = 0.030 + 0.026 - BLOCK_SIZE_M - st.gap_m  # the open cage's inner faces, rexarm.xml
    assert st.pusher.name != "cage" or lead_clear_m >= P.cage_lead_clear_m - 1e-9


def test_a_look_that_misses_the_block_sends_the_arm_out_of_view_to_look_again(monkeypatch):
    """No blind push: the fifth look after a push step is made to miss the block; the stroke
    ends, the arm looks from home, and the slide goes on from what it sees there to full points."""
    looks, clear = [0], []
    real_track, real_clear, real_sample = execute.track, Slider._look_clear, Slider._sample
    step = [False]  # the look under way is a step's (not the first, nor one from an entry's top)

    def sample(self, expect=None, whole=False):
        step[0] = expect is not None and not whole
        return real_sample(self, expect, whole)

    def track(*args, **kwargs):
        looks[0] += step[0]
        return None if step[0] and looks[0] == 5 else real_track(*args, **kwargs)

    def look_clear(self, q):
        q = real_clear(self, q)
        clear.append(q.copy())
        return q

    monkeypatch.setattr(execute, "track", track)
    monkeypatch.setattr(Slider, "_look_clear", look_clear)
    monkeypatch.setattr(Slider, "_sample", sample)
    spec = load_task(ROOT / "tasks" / "block_mover.toml")
    r = rehearse(spec, 0)
    assert len(clear) == 1 and np.allclose(clear[0], HOME_Q), clear
    assert r.score.success and r.score.score == spec.max_score, r.as_dict()
    assert max_gap_m(r.episode.log.slid_path_m) < 0.04
