"""Scorers on hand-built final states: the handout's points (REFERENCE.md section 6) as the task
files give them, the documented partial points, the time bonus arithmetic, and the camera
scorer agreeing with the ground-truth scorer when it saw every place (the camera scorer on
detections and on what the arm hides: test_scoring_camera.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rexarm_sim.rehearsal.scoring import (
    TimeBonus,
    scene_from_observations,
    score_camera,
    score_ground_truth,
    time_bonus_points,
)
from rexarm_sim.rehearsal.rules import COLUMN_RADIUS_M, SceneBlock, columns
from rexarm_sim.rehearsal.types import RunLog
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import COLOUR_NAMES
from scoring_cases import S, _agree, _run, _square_path, _stack_moves, _state, _task, _tops, _twin

# --- time bonus ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "t,expected",
    [(0.0, 10.0), (0.5, 7.5), (10.0, 7.5), (10.01, 5.0), (25.0, 2.5), (30.0, 2.5), (30.01, 0.0), (40.0, 0.0), (400.0, 0.0)],
)
def test_pick_n_stack_time_bonus(t, expected):
    # Handout: 2.5 points for each (whole) 10 s under 40 s, at most 10.
    assert time_bonus_points(TimeBonus(2.5, 10.0, 40.0, 10.0), t) == pytest.approx(expected)


@pytest.mark.parametrize("t,expected", [(0.0, 40.0), (30.0, 40.0), (50.0, 30.0), (100.0, 10.0), (100.5, 0.0), (119.0, 0.0)])
def test_stack_em_high_time_bonus(t, expected):
    # Handout: 10 points for each 20 s under 120 s, at most 40.
    assert time_bonus_points(TimeBonus(10.0, 20.0, 120.0, 40.0), t) == pytest.approx(expected)


# --- pick n' stack --------------------------------------------------------------------------
@pytest.mark.parametrize("t_end,bonus", [(5.0, 7.5), (25.0, 2.5), (60.0, 0.0)])
def test_pick_n_stack_perfect(t_end, bonus):
    spec = _task("pick_n_stack")
    start = spec.start(4)
    gt, cam = _run(spec, start, _stack_moves(["red", "green", "blue"], -0.15, 0.05), t_end)
    assert gt.breakdown == {"pick": 45.0, "stack": 45.0, "time_bonus": bonus}
    assert gt.success and gt.reason == ""
    _agree(gt, cam)


def test_pick_n_stack_max_is_100():
    spec = _task("pick_n_stack")
    start = spec.start(0)
    gt, _ = _run(spec, start, _stack_moves(["blue", "red", "green"], -0.12, -0.12), 0.0)
    assert gt.score == spec.max_score == 100.0


def test_pick_n_stack_partial():
    spec = _task("pick_n_stack")
    start = spec.start(2)
    moves = _stack_moves(["red", "green"], -0.15, 0.05) + [("blue", (-0.15, -0.10, 0, 0.0))]
    gt, cam = _run(spec, start, moves, 10.0)
    assert gt.breakdown == {"pick": 45.0, "stack": 30.0, "time_bonus": 0.0}  # no bonus without success
    assert not gt.success and "not all stacked" in gt.reason
    _agree(gt, cam)
    # A stack left on the right half: nothing was moved to the other half.
    gt, cam = _run(spec, start, _stack_moves(["red", "green", "blue"], 0.15, 0.0), 10.0)
    assert gt.score == 0.0 and "not moved to the other half" in gt.reason
    _agree(gt, cam)


# --- stack 'em high --------------------------------------------------------------------------
def test_stack_em_high_perfect_and_wrong_order():
    spec = _task("stack_em_high")
    start = spec.start(1)
    gt, cam = _run(spec, start, _stack_moves(COLOUR_NAMES, 0.0, -0.15), 45.0)
    assert gt.breakdown == {"order": 160.0, "time_bonus": 30.0} and gt.success
    _agree(gt, cam)
    gt, _ = _run(spec, start, _stack_moves(COLOUR_NAMES, 0.0, -0.15), 0.0)
    assert gt.score == spec.max_score == 200.0
    swapped = list(COLOUR_NAMES)
    swapped[1], swapped[2] = swapped[2], swapped[1]  # red and orange swapped: 6 x 20 + 2 x 5
    gt, cam = _run(spec, start, _stack_moves(swapped, 0.0, -0.15), 45.0)
    assert gt.breakdown == {"order": 130.0, "time_bonus": 0.0} and not gt.success
    _agree(gt, cam)


def test_columns_follow_a_leaning_stack_level_by_level():
    """A stack leaning 3 mm per level stands as one column though its top is 21 mm (over half a
    side) from its bottom; a block beside a level, or one with nothing under it, is not in it."""
    lean = [SceneBlock(c, np.array([0.1 + 0.003 * i, -0.1]), 0.0, i, True) for i, c in enumerate(COLOUR_NAMES)]
    beside = SceneBlock("beside", np.array([0.1, -0.1 + 0.025]), 0.0, 1, True)  # level 1, 25 mm off level 0
    floating = SceneBlock("floating", np.array([0.2, 0.1]), 0.0, 2, True)
    cols = columns(lean + [beside, floating])
    by_len = sorted(cols, key=len, reverse=True)
    assert [b.colour for b in by_len[0]] == list(COLOUR_NAMES)
    assert sorted(len(c) for c in cols) == [1, 1, len(COLOUR_NAMES)]
    # the lowest block's reach alone would have cut the stack at the level 19 mm out
    assert np.hypot(*(lean[-1].xy_m - lean[0].xy_m)) > COLUMN_RADIUS_M


def test_stack_em_high_unseen_level_counts_out_of_place():
    """Camera only: a level whose block it never saw on top scores as out of place (5)."""
    spec = _task("stack_em_high")
    start = spec.start(1)
    state = _state(start)
    obs = [_tops(0.0, state)]
    for i, (c, pose) in enumerate(_stack_moves(COLOUR_NAMES, 0.0, -0.15, yaw=0.0)):
        state = {**state, c: pose}
        if i != 3:  # the verify after yellow's place was missed
            obs.append(_tops(float(i), state))
    cam = score_camera(spec, start, RunLog(sim_time_s=60.0, observations=obs))
    assert cam.breakdown["order"] == 7 * 20 + 5 and not cam.success
    scene = scene_from_observations(RunLog(observations=obs))
    assert [b.colour for b in sorted(scene, key=lambda b: b.level)][3] is None


# --- line 'em up ---------------------------------------------------------------------------
def _line(colours, gap_m=0.005, y=-0.18, offsets=None):
    pitch = S + gap_m
    x0 = -pitch * (len(colours) - 1) / 2
    offsets = offsets or {}
    return [(c, (x0 + i * pitch, y + offsets.get(c, 0.0), 0, 0.0)) for i, c in enumerate(colours)]


def test_line_em_up_perfect_either_direction():
    spec = _task("line_em_up")
    start = spec.start(3)
    for colours in (COLOUR_NAMES, COLOUR_NAMES[::-1]):
        gt, cam = _run(spec, start, _line(colours), 100.0)
        assert gt.breakdown == {"order": 120.0, "neat_gap": 15.0, "neat_line": 15.0} and gt.success
        assert gt.score == spec.max_score
        _agree(gt, cam)


def test_line_em_up_partial():
    spec = _task("line_em_up")
    start = spec.start(3)
    swapped = list(COLOUR_NAMES)
    swapped[0], swapped[5] = swapped[5], swapped[0]
    gt, cam = _run(spec, start, _line(swapped), 100.0)
    assert gt.breakdown == {"order": 6 * 15 + 2 * 5, "neat_gap": 15.0, "neat_line": 15.0} and not gt.success
    _agree(gt, cam)
    gt, cam = _run(spec, start, _line(COLOUR_NAMES, gap_m=0.015), 100.0)  # 15 mm between faces
    assert gt.breakdown == {"order": 120.0, "neat_gap": 0.0, "neat_line": 15.0}
    _agree(gt, cam)
    gt, cam = _run(spec, start, _line(COLOUR_NAMES, offsets={"yellow": 0.014}), 100.0)  # 14 mm off
    assert gt.breakdown == {"order": 120.0, "neat_gap": 15.0, "neat_line": 0.0}
    _agree(gt, cam)
    # Pink left on top of violet: both are a stack, not in the line; six in order, no neatness.
    moves = _line(COLOUR_NAMES[:7])
    violet = moves[-1][1]
    moves.append(("pink", (violet[0], violet[1], 1, 0.0)))
    gt, cam = _run(spec, start, moves, 100.0)
    assert gt.breakdown == {"order": 6 * 15, "neat_gap": 0.0, "neat_line": 0.0}
    _agree(gt, cam)


def test_line_em_up_scattered_blocks_are_not_a_line():
    spec = _task("line_em_up")
    for seed in range(5):
        start = spec.start(seed)
        gt, cam = _run(spec, start, [], 1.0)
        assert gt.breakdown["neat_gap"] == gt.breakdown["neat_line"] == 0.0
        assert gt.breakdown["order"] <= 3 * 15, "a scattered start earns next to nothing"
        _agree(gt, cam)


# --- wacky pick n' place ---------------------------------------------------------------------
def _in_target(start, pair, dxy=(0.0, 0.0), dyaw=0.0):
    t = next(f for f in start.fixtures if f.role == "target" and f.pair == pair)
    return (t.x_m + dxy[0], t.y_m + dxy[1], 0, t.yaw_rad + dyaw)


def test_wacky_all_placed_and_partial():
    spec = _task("wacky_pick_n_place")
    start = spec.start(5)
    colours = [b.colour for b in start.layout.blocks]  # block k is in source k
    moves = [(colours[k], _in_target(start, k)) for k in range(3)]
    gt, cam = _run(spec, start, moves, 90.0)
    assert gt.breakdown == {"pick": 75.0, "place": 75.0} and gt.success and gt.score == spec.max_score
    _agree(gt, cam)
    # Turned 90 deg is the same pocket fit (a cube); 10 deg off is not placed; 3 mm off is.
    moves = [
        (colours[0], _in_target(start, 0, dyaw=math.pi / 2)),
        (colours[1], _in_target(start, 1, dyaw=math.radians(10))),
        (colours[2], _in_target(start, 2, dxy=(0.003, 0.0))),
    ]
    gt, cam = _run(spec, start, moves, 90.0)
    assert gt.breakdown == {"pick": 75.0, "place": 50.0} and not gt.success
    assert f"{colours[1]} not in target1" in gt.reason
    _agree(gt, cam)
    # One block never moved: neither picked nor placed.
    gt, cam = _run(spec, start, moves[:1] + moves[2:], 90.0)
    assert gt.breakdown == {"pick": 50.0, "place": 50.0}
    _agree(gt, cam)


# --- block mover ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["block_mover", "block_mover_stack"])
def test_block_mover_scores(name):
    spec = _task(name)
    start = spec.start(0)
    colours = [b.colour for b in sorted(start.layout.blocks, key=lambda b: b.level)]

    def moved_to(x, y, yaw=0.0, order=colours):
        return [(c, (x, y, i, yaw)) for i, c in enumerate(order)]

    path = _square_path(start)
    end = tuple(start.path_m[-1])
    gt, cam = _run(spec, start, moved_to(*end), 120.0, slid_path_m=path)
    assert gt.breakdown == {"corners": 60.0, "path": 20.0, "upright": 20.0} and gt.success
    assert gt.score == spec.max_score
    _agree(gt, cam)
    # Turned by 20 deg on the way: no "upright" points.
    gt, cam = _run(spec, start, moved_to(*end, yaw=math.radians(20)), 120.0, slid_path_m=path)
    assert gt.breakdown == {"corners": 60.0, "path": 20.0, "upright": 0.0} and "turned" in gt.reason
    _agree(gt, cam)
    # Stopped at the second corner: two corners, no path points.
    mid = tuple(start.path_m[2])
    gt, cam = _run(spec, start, moved_to(*mid), 120.0, slid_path_m=_square_path(start, upto=2))
    assert gt.breakdown == {"corners": 40.0, "path": 0.0, "upright": 20.0}
    _agree(gt, cam)
    # Lifted across a side (a 100 mm jump in the samples): no "upright".
    lifted = [p for p in path if not (0.0 < p[0] < 0.1 and p[1] > 0.19)]
    gt, cam = _run(spec, start, moved_to(*end), 120.0, slid_path_m=lifted)
    assert gt.breakdown["upright"] == 0.0 and "lifted" in gt.reason
    _agree(gt, cam)
    # Ground truth also knows when the controller lifted it while gripped.
    gt = score_ground_truth(spec, start, _twin(start, dict(moved_to(*end))), RunLog(sim_time_s=1.0, slid_path_m=path, picked=[colours[0]]))
    assert gt.breakdown["upright"] == 0.0
    # Standing still earns nothing.
    gt, cam = _run(spec, start, [], 120.0)
    assert gt.score == 0.0
    _agree(gt, cam)
    if len(colours) > 1:  # the stack came apart: top two swapped
        swapped = [colours[0], colours[2], colours[1]]
        gt, cam = _run(spec, start, moved_to(*end, order=swapped), 120.0, slid_path_m=path)
        assert gt.breakdown["upright"] == 0.0 and "stack not intact" in gt.reason


def test_toppled_block_is_not_upright():
    """Ground truth sees a block lying on its side; it counts as neither picked nor stacked."""
    spec = _task("pick_n_stack")
    start = spec.start(0)
    blocks = []
    for i, b in enumerate(start.layout.blocks):
        blocks.append(Block(f"block{i}", (-0.15, 0.02 - 0.06 * i, 0.0), 0.0, colour=b.colour))
    twin = Twin(blocks=blocks)
    q = twin.model.jnt_qposadr[twin.model.joint("block0").id]
    twin.data.qpos[q + 3 : q + 7] = [math.cos(math.pi / 8), math.sin(math.pi / 8), 0.0, 0.0]  # 45 deg about x
    import mujoco

    mujoco.mj_forward(twin.model, twin.data)
    gt = score_ground_truth(spec, start, twin, RunLog(sim_time_s=5.0))
    assert gt.breakdown["pick"] == 30.0
