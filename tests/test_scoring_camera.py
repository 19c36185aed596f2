"""The camera scorer beyond hand-built tops: duplicate detections of one top, the simulated
Kinect's detections agreeing with ground truth, a slid stack seen only from the top, and what
the arm hides (a column it hides is not seen cleared; the referee leaves the arm out)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rexarm_sim.rehearsal.scoring import scene_from_observations, score_camera, score_ground_truth
from rexarm_sim.rehearsal.types import BlockPose, Observation, RunLog
from rexarm_sim.workcell import COLOUR_NAMES
from scoring_cases import S, _agree, _square_path, _stack_moves, _state, _task, _tops, _twin


def test_duplicate_detections_of_one_top_are_one_block():
    """The detector can report a tall stack's top twice a few mm apart: one block, not two."""
    spec = _task("stack_em_high")
    start = spec.start(1)
    state = _state(start)
    obs = [_tops(0.0, state)]
    for i, (c, pose) in enumerate(_stack_moves(COLOUR_NAMES, 0.0, -0.15, yaw=0.0)):
        state = {**state, c: pose}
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


def test_a_slid_stack_the_pusher_hides_in_part_is_not_seen_cleared():
    """A three-stack seen whole, then slid on and seen only in part (the pusher beside it), to
    the end: the column moved there, as it was; a part of another colour or level does not
    keep it, nor one at another column's spot."""
    first = [_col_obs(0.0, [("blue", 0.20, 0.20, 2), ("red", -0.15, 0.0, 0)])]

    def slid(colour: str, level: int, x: float) -> Observation:
        return _col_obs(1.0, [("red", -0.15, 0.0, 0)], partial=(BlockPose(colour, np.array([x, 0.20, (level + 1) * S]), 0.0, level),))

    scene = scene_from_observations(RunLog(observations=first + [slid("blue", 2, 0.10), slid("blue", 2, 0.05)]))
    column = [b for b in scene if np.hypot(*(b.xy_m - [0.05, 0.20])) < 1e-9]
    assert [(b.colour, b.level) for b in column] == [(None, 0), (None, 1), ("blue", 2)]
    for other in (slid("green", 2, 0.10), slid("blue", 1, 0.10)):
        scene = scene_from_observations(RunLog(observations=first + [other]))
        assert sorted(b.colour for b in scene) == ["red"]
    at_red = _col_obs(1.0, [("red", -0.15, 0.0, 0)], partial=(BlockPose("blue", np.array([-0.15, 0.0, 3 * S]), 0.0, 2),))
    assert sorted(b.colour for b in scene_from_observations(RunLog(observations=first + [at_red]))) == ["red"]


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
