"""Wacky pick n' place: pocket detection against the twin's fixtures, the policy's moves, and
full rehearsals on fixed seeds (with the briefing's pockets, and with measured ones)."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import rexarm_sim.rehearsal.run as run_mod
from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.errors import PerceptionError, PlanningError
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.detect import Detection
from rexarm_sim.perception.pockets import match_pockets, pockets_in_frames
from rexarm_sim.planning.pick_place import HOME_Q, plan_pick_place
from rexarm_sim.rehearsal.fixtures import build_twin
from rexarm_sim.workcell import POCKET_HEIGHT_M, POCKET_OUTER_HALF_M, POCKET_WALL_M
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.rehearsal.types import Briefing
from rexarm_sim.policies.wacky import WackyParams, WackyPickNPlace

_P = WackyParams()
GRIP_RAISE_M, STAGE_M, WALL_MARGIN_M = _P.grip_raise_m, _P.stage_m, _P.wall_margin_m
from rexarm_sim.workcell import BLOCK_SIZE_M, TWIN_CALIBRATION

ROOT = Path(__file__).resolve().parents[1]
WACKY = ROOT / "tasks" / "wacky_pick_n_place.toml"


@pytest.fixture(scope="module")
def detector():
    return BlockDetector(load_calibration(TWIN_CALIBRATION))


def _frames(start, seed, n=3):
    twin = build_twin(start)
    twin.step(int(0.3 / twin.timestep_s))
    cam = SimKinect(twin, seed=seed)
    return [cam.grab() for _ in range(n)]


def _found(start, seed, detector):
    seen = pockets_in_frames(_frames(start, seed), detector, wall_height_m=POCKET_HEIGHT_M,
                             outer_side_m=2 * POCKET_OUTER_HALF_M, wall_m=POCKET_WALL_M)
    return match_pockets({f.name: np.array([f.x_m, f.y_m]) for f in start.fixtures}, seen, 0.02)


def test_empty_pockets_are_measured_to_about_a_millimetre_and_a_degree(detector):
    """Every (empty) target pocket of seeds 0-4 is found. In development, on seeds 0-11: 35 of
    36 targets found (seed 9's target1 is not; the policy keeps its briefed pose), within
    1.07 mm (mean 0.53) and 0.94 deg."""
    spec = load_task(WACKY)
    errs, yaw_errs = [], []
    for seed in range(5):
        start = spec.start(seed)
        found = _found(start, seed, detector)
        for f in start.fixtures:
            if f.role != "target":
                continue
            assert f.name in found, (seed, f.name)
            p = found[f.name]
            errs.append(float(np.hypot(*(p.xy_m - [f.x_m, f.y_m]))))
            yaw_errs.append(abs((p.yaw_rad - f.yaw_rad + math.pi / 4) % (math.pi / 2) - math.pi / 4))
            assert p.side_m == pytest.approx(2 * POCKET_OUTER_HALF_M, abs=0.003)
    assert max(errs) < 0.0015 and np.mean(errs) < 0.0009, np.round(np.array(errs) * 1e3, 2)
    assert math.degrees(max(yaw_errs)) < 1.5


def test_pockets_holding_a_block_when_found_are_within_a_few_millimetres(detector):
    """A source pocket's walls touch its block in the depth; when one is found it is still
    accurate. Over 40 camera seeds on seed 0's layout the error is 0.75 mm on average, over
    2 mm about one time in twelve and at most 4.3 mm (the same with fresh noise draws per
    frame and with the noise banks); seeds 0-11, one camera seed each: 31 of 36 found."""
    spec = load_task(WACKY)
    start = spec.start(0)
    errs = []
    for camera_seed in range(5):
        found = _found(start, camera_seed, detector)
        sources = [f for f in start.fixtures if f.role == "source" and f.name in found]
        assert sources
        errs += [float(np.hypot(*(found[f.name].xy_m - [f.x_m, f.y_m]))) for f in sources]
    assert max(errs) < 0.005 and np.mean(errs) < 0.0012, np.round(np.array(errs) * 1e3, 2)


def test_no_pockets_in_an_empty_scene(detector):
    from rexarm_sim.rehearsal.types import StartState

    start = load_task(WACKY).start(0)
    bare = StartState(start.layout)  # the blocks, no fixtures
    seen = pockets_in_frames(_frames(bare, 0), detector, wall_height_m=POCKET_HEIGHT_M,
                             outer_side_m=2 * POCKET_OUTER_HALF_M, wall_m=POCKET_WALL_M)
    assert seen == []
    with pytest.raises(PerceptionError, match="no fixture pocket seen"):
        match_pockets({"target0": np.zeros(2)}, seen, 0.02)


def test_policy_sets_each_block_down_beside_its_target_then_puts_it_in(detector):
    spec = load_task(WACKY)
    start = spec.start(2)
    frames = _frames(start, 2)
    briefing = Briefing.of(spec.event, start)
    policy = WackyPickNPlace(briefing)
    policy.observe(frames, detector)
    assert {n for n in policy.measured if n.startswith("target")} == {"target0", "target1", "target2"}
    seen = detector.detect(frames)
    stage = policy.next_action(seen)
    d = next(o for o in seen if o.colour == stage.block.colour)
    pair = next(p for p, c in briefing.pair_colours.items() if c == d.colour)
    xy, yaw = policy.pockets[f"target{pair}"]
    assert "beside" in stage.label
    assert np.hypot(*(stage.place_bottom_m[:2] - xy)) == pytest.approx(STAGE_M, abs=0.012)  # plus the hanging offset
    assert stage.place_yaw_rad == pytest.approx(yaw)
    assert stage.landing_correction  # a plain place: the machine's correction applies
    assert stage.block.xyz_m[2] == pytest.approx(d.xyz_m[2] + GRIP_RAISE_M)  # gripped above the walls
    walls = [o for o in policy.obstacles(seen, stage.block) if o.top_m == pytest.approx(POCKET_HEIGHT_M + WALL_MARGIN_M)]
    assert len(walls) == 6
    assert not policy.verify(stage, seen)  # it has not moved

    landed = replace(d, xyz_m=np.array([*stage.place_bottom_m[:2], BLOCK_SIZE_M]), yaw_rad=yaw % (math.pi / 2))
    seen = [landed if o is d else o for o in seen]
    assert policy.verify(stage, seen)
    policy.completed(stage, seen)
    into = policy.next_action(seen)
    assert into.block.colour == d.colour and f"into target{pair}" in into.label and "(measured)" in into.label
    assert np.hypot(*(into.place_bottom_m[:2] - xy)) < 0.012
    assert not into.landing_correction  # the pocket's aim is the policy's own
    assert not policy.verify(into, seen)

    in_pocket = replace(landed, xyz_m=np.array([*xy, BLOCK_SIZE_M]))
    assert policy.verify(into, [in_pocket if o is landed else o for o in seen])
    tipped = replace(in_pocket, xyz_m=np.array([*xy, BLOCK_SIZE_M + 0.004]))  # resting on a wall
    assert not policy.verify(into, [tipped if o is landed else o for o in seen])
    with pytest.raises(PlanningError, match="nowhere to be seen"):
        policy.next_action([o for o in seen if o.colour != "red"], final=True)


@pytest.mark.parametrize("seed", [7])
def test_wacky_rehearsal_succeeds_with_pockets_measured_by_the_camera(seed):
    """The state machine hands every look's frames to the policy: target poses come from the
    camera, and both scorers agree. Seed 7 has two targets ~200 mm out (it missed them, on a
    wall, before places were kept level)."""
    r = run_mod.rehearse(load_task(WACKY), seed)
    labels = [t.reason for t in r.episode.transitions if t.new.value == "pick"]
    assert labels and all("(measured)" in s for s in labels if " into " in s)
    assert r.score.success, r.as_dict()
    assert r.score.breakdown == {"pick": 75, "place": 75}
    assert r.camera_score.score == pytest.approx(r.score.score)


def _at(colour, x_m, y_m, yaw_rad):
    return Detection(colour, np.array([x_m, y_m, BLOCK_SIZE_M]), yaw_rad % (math.pi / 2), 0, 1.0, (0.0, 0.0), 1.0)


@pytest.mark.parametrize("seed, colour, xy_mm", [
    (7, "green", (151.1, -88.8)), (7, "green", (163.9, -104.0)), (7, "green", (176.8, -112.2)),
    (9, "blue", (-152.1, 2.4)), (9, "blue", (-150.3, 19.4)),
])
def test_move_into_a_pocket_at_the_edge_of_reach_is_planned_level_by_the_state_machine(seed, colour, xy_mm):
    """A block set down beside a pocket ~200-220 mm out (where seeds 7 and 9 missed): the state
    machine plans the policy's move again from its target, and that plan must hold the cube as
    the policy allowed for, hanging GRIP_RAISE_M straight below (not turned sideways by a place
    with the hand a quarter turn about the closing axis), so that the cube lands on the pocket."""
    spec = load_task(WACKY)
    start = spec.start(seed)
    policy = WackyPickNPlace(Briefing.of(spec.event, start))
    pair = next(p for p, c in policy.colours.items() if c == colour)
    xy, yaw = policy.pockets[f"target{pair}"]
    seen = [_at(colour, xy_mm[0] / 1e3, xy_mm[1] / 1e3, yaw) if b.colour == colour else _at(b.colour, b.x_m, b.y_m, b.yaw_rad)
            for b in start.layout.blocks]
    into = policy.next_action(seen)
    assert f"{colour} into target{pair}" in into.label
    plan = plan_pick_place(into.block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2], into.block.yaw_rad, into.place_bottom_m, HOME_Q,
                           place_yaw_rad=into.place_yaw_rad, obstacles=policy.obstacles(seen, into.block))
    R_pick, R_place = plan.pick.T_world_tcp[:3, :3], plan.place.T_world_tcp[:3, :3]
    hang = R_place @ R_pick.T @ np.array([0.0, 0.0, -GRIP_RAISE_M])  # the held cube's centre, from the planned one
    assert np.hypot(*hang[:2]) < 0.0015, (np.degrees([plan.pick.tilt_rad, plan.place.tilt_rad]), hang)
    assert np.hypot(*(into.place_bottom_m[:2] + hang[:2] - xy)) < 0.0005


def test_a_block_that_keeps_missing_its_pocket_waits_for_the_others_then_is_given_up():
    """Every try into the pocket is verified, and setting a block down beside it restarts the
    state machine's retry count: the policy counts the misses itself."""
    spec = load_task(WACKY)
    start = spec.start(7)
    policy = WackyPickNPlace(Briefing.of(spec.event, start))
    xy, yaw = policy.pockets["target1"]
    beside = _at("green", xy[0] - 0.040, xy[1], yaw)  # near enough to go straight in
    seen = [beside if b.colour == "green" else _at(b.colour, b.x_m, b.y_m, b.yaw_rad) for b in start.layout.blocks]
    missed = _at("green", xy[0] + 0.004, xy[1], yaw)  # flat, on the board, 4 mm off
    for k in range(_P.max_misses):
        move = policy.next_action(seen)
        if k >= _P.defer_after_misses:  # the others go first
            assert move.block.colour != "green", move.label
            move = policy._into_pocket(1, beside, seen)
        elif k > 0:  # after a miss: out beside the pocket again, then in
            assert move.label.startswith("green beside target1")
            assert policy.verify(move, [_at("green", *move.place_bottom_m[:2], yaw) if d is beside else d for d in seen])
            policy.completed(move, seen)
            move = policy.next_action(seen)
        assert move.label.startswith("green into target1"), move.label
        assert not policy.verify(move, [missed if d is beside else d for d in seen])
    done = [beside] + [_at(policy.colours[p], *policy.pockets[f"target{p}"][0], policy.pockets[f"target{p}"][1]) for p in (0, 2)]
    with pytest.raises(PlanningError, match=f"gave up on the green block \\({_P.max_misses} misses of its pocket"):
        policy.next_action(done)
