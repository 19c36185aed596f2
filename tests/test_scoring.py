"""Scorers on hand-built final states: the handout's points (REFERENCE.md section 6) as the task
files give them, the documented partial points, the time bonus arithmetic, and the camera
scorer agreeing with the ground-truth scorer when it saw every place."""

from __future__ import annotations

import math
from pathlib import Path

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
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.rehearsal.types import BlockPose, Observation, RunLog
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_SIZE_M, COLOUR_NAMES

ROOT = Path(__file__).resolve().parents[1]
S = BLOCK_SIZE_M

State = dict[str, tuple[float, float, int, float]]  # colour -> x [m], y [m], level, yaw [rad]


def _task(name):
    return load_task(ROOT / "tasks" / f"{name}.toml")


def _state(start) -> State:
    return {b.colour: (b.x_m, b.y_m, b.level, b.yaw_rad) for b in start.layout.blocks}


def _twin(start, final: State) -> Twin:
    """A twin whose block{i} (start order) stands where `final` says."""
    blocks = []
    for i, b in enumerate(start.layout.blocks):
        x, y, level, yaw = final[b.colour]
        blocks.append(Block(f"block{i}", (x, y, level * S), yaw, colour=b.colour))
    return Twin(blocks=blocks)


def _tops(t: float, state: State) -> Observation:
    """What the camera sees of a state: the top block of each column."""
    cols: dict[tuple[float, float], tuple[int, str, float]] = {}
    for c, (x, y, level, yaw) in state.items():
        key = next((k for k in cols if math.hypot(k[0] - x, k[1] - y) < S / 2), (x, y))
        if key not in cols or cols[key][0] < level:
            cols[key] = (level, c, yaw)
    blocks = tuple(
        BlockPose(c, np.array([x, y, (lv + 1) * S]), yaw % (math.pi / 2), lv) for (x, y), (lv, c, yaw) in cols.items()
    )
    return Observation(t, blocks)


def _run(spec, start, moves: list[tuple[str, tuple[float, float, int, float]]], t_end: float, **log_kw):
    """Apply moves one by one from the start; the camera observes after each (as the runner's
    verify step does). Returns (ground-truth result, camera result, final state)."""
    state = _state(start)
    obs = [_tops(0.0, state)]
    for k, (colour, pose) in enumerate(moves):
        state = {**state, colour: pose}
        obs.append(_tops(t_end * (k + 1) / len(moves), state))
    log = RunLog(sim_time_s=t_end, observations=obs, **log_kw)
    gt = score_ground_truth(spec, start, _twin(start, state), log)
    cam = score_camera(spec, start, log)
    return gt, cam


def _agree(gt, cam):
    assert gt.breakdown == pytest.approx(cam.breakdown) and gt.success == cam.success, (gt, cam)
    assert sum(gt.breakdown.values()) == pytest.approx(gt.score)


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
def _stack_moves(colours, x, y, yaw=0.3):
    return [(c, (x, y, i, yaw)) for i, c in enumerate(colours)]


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
    for i, c in enumerate(COLOUR_NAMES):
        state = {**state, c: (0.0, -0.15, i, 0.0)}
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
def _square_path(start, step_m=0.005, upto=3):
    pts = []
    c = np.array(start.path_m)
    for a, b in zip(c[:upto], c[1 : upto + 1]):
        n = int(np.ceil(np.linalg.norm(b - a) / step_m))
        pts += [a + (b - a) * k / n for k in range(n)]
    pts.append(c[upto])
    return pts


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


def test_duplicate_detections_of_one_top_are_one_block():
    """The detector can report a tall stack's top twice a few mm apart: one block, not two."""
    spec = _task("stack_em_high")
    start = spec.start(1)
    state = _state(start)
    obs = [_tops(0.0, state)]
    for i, c in enumerate(COLOUR_NAMES):
        state = {**state, c: (0.0, -0.15, i, 0.0)}
        o = _tops(float(i), state)
        top = next(b for b in o.blocks if b.colour == c)
        dup = BlockPose(c, top.xyz_m + [0.006, 0.004, 0.0], top.yaw_rad, top.level)
        obs.append(Observation(o.t_s, o.blocks + (dup,)))
    cam = score_camera(spec, start, RunLog(sim_time_s=50.0, observations=obs))
    assert cam.breakdown == {"order": 160.0, "time_bonus": 30.0}


# --- the camera scorer on real detections ------------------------------------------------------
def _teleport(twin, i, x, y, level, yaw):
    import mujoco

    adr = twin.model.jnt_qposadr[twin.model.joint(f"block{i}").id]
    twin.data.qpos[adr : adr + 7] = [x, y, level * S + S / 2 + 2e-4, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    twin.data.qvel[:] = 0.0
    mujoco.mj_forward(twin.model, twin.data)
    twin.step(60)


@pytest.mark.parametrize("name", ["wacky_pick_n_place", "stack_em_high"])
def test_camera_scorer_on_detections_agrees_with_ground_truth(name):
    """Blocks put in their final places one by one (by hand, in the simulator); after each, the
    simulated Kinect's frame goes through the detector: the camera score equals ground truth."""
    from rexarm_sim.camera.sim import SimKinect
    from rexarm_sim.perception import BlockDetector, load_calibration
    from rexarm_sim.rehearsal.fixtures import build_twin
    from rexarm_sim.workcell import TWIN_CALIBRATION

    spec = _task(name)
    start = spec.start(0)
    twin = build_twin(start)
    twin.step(60)
    detector = BlockDetector(load_calibration(TWIN_CALIBRATION))
    with SimKinect(twin, seed=0) as cam:
        def observe(t):
            dets = detector.detect([cam.grab(), cam.grab()])
            return Observation(t, tuple(BlockPose(d.colour, d.xyz_m, d.yaw_rad, d.level) for d in dets))

        obs = [observe(0.0)]
        colours = [b.colour for b in start.layout.blocks]
        if name == "wacky_pick_n_place":
            for i, b in enumerate(start.layout.blocks):
                src = min((f for f in start.fixtures if f.role == "source"), key=lambda f: math.hypot(f.x_m - b.x_m, f.y_m - b.y_m))
                tgt = next(f for f in start.fixtures if f.role == "target" and f.pair == src.pair)
                _teleport(twin, i, tgt.x_m, tgt.y_m, 0, tgt.yaw_rad)
                obs.append(observe(i + 1.0))
        else:
            for level, c in enumerate(COLOUR_NAMES):
                _teleport(twin, colours.index(c), 0.0, -0.16, level, 0.1)
                obs.append(observe(level + 1.0))
    log = RunLog(sim_time_s=50.0, observations=obs)
    gt = score_ground_truth(spec, start, twin, log)
    cam = score_camera(spec, start, log)
    assert gt.success and gt.score == spec.max_score - (10.0 if name == "stack_em_high" else 0.0)
    _agree(gt, cam)


def test_camera_follows_a_slid_stack_seen_only_from_the_top():
    """Block mover, stack: the camera sees only the top block travel round the square (far
    between verify frames); the blocks below come with it, so the stack is intact."""
    spec = _task("block_mover_stack")
    start = spec.start(0)
    colours = [b.colour for b in sorted(start.layout.blocks, key=lambda b: b.level)]
    path = _square_path(start, step_m=0.01)
    obs = []
    for k, p in enumerate(path[::10] + [path[-1]]):  # a verify frame every 100 mm
        obs.append(Observation(float(k), (BlockPose(colours[-1], np.array([p[0], p[1], 3 * S]), 0.0, 2),)))
    # The camera never saw the two lower blocks: unknown colours, not wrong ones.
    log = RunLog(sim_time_s=100.0, observations=obs, slid_path_m=path)
    cam = score_camera(spec, start, log)
    scene = scene_from_observations(log)
    assert sorted(b.level for b in scene) == [0, 1, 2]
    assert [b.colour for b in sorted(scene, key=lambda b: b.level)] == [None, None, colours[-1]]
    assert all(np.allclose(b.xy_m, start.path_m[-1]) for b in scene)
    final = {c: (*start.path_m[-1], i, 0.0) for i, c in enumerate(colours)}
    gt = score_ground_truth(spec, start, _twin(start, final), RunLog(sim_time_s=100.0, slid_path_m=path))
    assert cam.breakdown == gt.breakdown == {"corners": 60.0, "path": 20.0, "upright": 20.0}
    # The top block slid off on its own (seen at level 0 at the end): not intact.
    obs[-1] = Observation(99.0, (BlockPose(colours[-1], np.array([*start.path_m[-1], S]), 0.0, 0),))
    cam = score_camera(spec, start, RunLog(sim_time_s=100.0, observations=obs, slid_path_m=path))
    assert cam.breakdown["upright"] == 0.0


def _col_obs(t: float, tops: list[tuple[str, float, float, int]], **kw) -> Observation:
    return Observation(t, tuple(BlockPose(c, np.array([x, y, (lv + 1) * S]), 0.0, lv) for c, x, y, lv in tops), **kw)


def test_a_column_the_arm_hides_is_not_seen_cleared():
    """A column with no top in a look stays when the arm hid its top's centre, or a top there was
    seen only in part; with its spot in view it is cleared."""
    first = [_col_obs(0.0, [("red", 0.15, 0.0, 0), ("blue", -0.15, 0.0, 0)]),
             _col_obs(0.5, [("green", 0.15, 0.0, 1), ("blue", -0.15, 0.0, 0)])]
    per_level = tuple(np.array([[0.151, 0.001]]) if lv == 1 else np.zeros((0, 2)) for lv in range(8))
    hid = _col_obs(1.0, [("blue", -0.15, 0.0, 0)], hidden_m=per_level)
    part = _col_obs(1.0, [("blue", -0.15, 0.0, 0)], partial=(BlockPose("green", np.array([0.16, 0.0, 2 * S]), 0.0, 1),))
    empty = _col_obs(1.0, [("blue", -0.15, 0.0, 0)])
    for looks, kept in (([hid], True), ([part], True), ([empty], False), ([hid, empty], False)):
        scene = scene_from_observations(RunLog(observations=first + looks))
        assert sorted(b.colour for b in scene) == (["blue", "green", "red"] if kept else ["blue"])
    # hidden only below the top, or far from its centre, does not keep it
    low = tuple(np.array([[0.15, 0.0]]) if lv == 0 else np.zeros((0, 2)) for lv in range(8))
    far = tuple(np.array([[0.15 + S / 2, 0.0]]) for _ in range(8))
    for h in (low, far):
        scene = scene_from_observations(RunLog(observations=first + [_col_obs(1.0, [("blue", -0.15, 0.0, 0)], hidden_m=h)]))
        assert sorted(b.colour for b in scene) == ["blue"]
    assert hid.hides(np.array([0.15, 0.0]), 0, 0.005) and not hid.hides(np.array([0.15, 0.0]), 2, 0.005)


def test_the_referee_leaves_out_what_the_arm_hides_and_keeps_the_block_under_it():
    """A look with the arm over a block (its silhouette at the joints' readings covers it): the
    referee neither reports the block nor the arm, notes the spot hidden, and the camera scorer
    keeps the block it saw there from home."""
    import cv2

    from rexarm_sim.arm import make_twin_arm
    from rexarm_sim.camera.sim import SimKinect
    from rexarm_sim.perception import BlockDetector, load_calibration
    from rexarm_sim.perception.arm_mask import ArmSilhouette
    from rexarm_sim.rehearsal.fixtures import build_twin
    from rexarm_sim.rehearsal.watch import RunWatch
    from rexarm_sim.workcell import TWIN_CALIBRATION

    start = _task("pick_n_stack").start(0)
    b = start.layout.blocks[0]
    cal = load_calibration(TWIN_CALIBRATION)
    px, _ = cv2.projectPoints(np.array([[b.x_m, b.y_m, S]]), cv2.Rodrigues(np.asarray(cal.R_cam_world))[0],
                              np.asarray(cal.t_cam_world), cal.K, cal.dist)
    u, v = px.reshape(2).round().astype(int)
    sil = ArmSilhouette(cal)
    over = None
    for shoulder in np.radians(np.arange(10, 80, 5)):  # the first pose whose silhouette covers the block's top
        q = np.zeros(7)
        q[:3] = math.atan2(b.y_m, b.x_m), shoulder, shoulder
        if sil.mask(q).core[v - 12 : v + 13, u - 12 : u + 13].all():
            over = q
            break
    assert over is not None
    twin = build_twin(start)
    arm, cam = make_twin_arm("sim", twin), SimKinect(twin, seed=0)
    watch = RunWatch(twin, start, BlockDetector(cal), arm)
    with arm, cam:
        for q in (np.zeros(6), over[:6]):
            arm.set_positions(q)
            arm.wait(2.0)
            watch.frame(cam.grab())
            watch.end_look()
    home, leaning = watch.log.observations
    assert sorted(p.colour for p in home.blocks) == sorted(x.colour for x in start.layout.blocks)
    assert sorted(p.colour for p in leaning.blocks) == sorted(x.colour for x in start.layout.blocks if x is not b)
    assert leaning.hides(np.array([b.x_m, b.y_m]), 0, S / 4) and not home.hides(np.array([b.x_m, b.y_m]), 0, S / 4)
    assert sorted(x.colour for x in scene_from_observations(watch.log)) == sorted(x.colour for x in start.layout.blocks)
