"""The pick-and-place planner's choices: full approaches first, the held block landing where it
was meant to, links kept off stacks, straight lines that stay on one IK branch, stack spots."""

import math
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.errors import UnreachableError
from rexarm_sim.kinematics import fk, fk_frames, ik
from rexarm_sim.perception.detect import Detection
from rexarm_sim.planning import pick_place as pp
from rexarm_sim.planning.clearance import Column, clearance
from rexarm_sim.planning.grasps import grasp_candidates
from rexarm_sim.policies.stacking import in_shadow, stack_spot
from rexarm_sim.trajectory import plan_line
from rexarm_sim.workcell import BLOCK_SIZE_M

HALF = BLOCK_SIZE_M / 2


def _pre_height(plan: pp.PickPlacePlan, name: str) -> float:
    """How far the pre-pose before the first `name` waypoint is above it [m]."""
    names = [w.name for w in plan.waypoints]
    i = names.index(name)
    return float(fk(plan.waypoints[i - 1].q_rad)[2, 3] - fk(plan.waypoints[i].q_rad)[2, 3])


def test_a_far_pick_takes_a_tilted_grasp_with_the_full_approach():
    # 206 mm out, straight down only fits a 25 mm approach near full stretch: the open boards
    # would arrive lower than the block's top. A 15 deg lean fits the full 60 mm.
    centre = np.array([0.2042, 0.0249, HALF])
    straight = [g for g in grasp_candidates(centre, math.radians(26.7)) if g.tilt_rad == 0.0]
    solved = [pp._solve_pair(g, np.zeros(6)) for g in straight]
    assert any(s is not None for s in solved)
    assert all(s is None or not pp._full_approach(*s) for s in solved)
    plan = pp.plan_pick_place(centre, math.radians(26.7), np.array([-0.13, 0.0, 2 * BLOCK_SIZE_M]), np.zeros(6),
                              place_yaw_rad=0.0)
    assert plan.pick.tilt_rad > 0.0
    assert _pre_height(plan, "C1") >= pp.FULL_APPROACH_M - 1e-6


def test_a_quarter_turned_place_puts_the_block_centre_on_target():
    # Picked straight down, set down with the hand horizontal on top of a seven-high stack: the
    # block sits beside the tcp then, not under it. Its centre must still land on the target.
    pick_c = np.array([0.0, -0.15, HALF])
    place_bottom = np.array([0.125, -0.032, 7 * BLOCK_SIZE_M])
    plan = pp.plan_pick_place(pick_c, 0.0, place_bottom, np.zeros(6), place_yaw_rad=math.atan2(-0.032, 0.125) % (math.pi / 2))
    assert math.degrees(plan.pick.tilt_rad) == pytest.approx(0.0)
    assert math.degrees(plan.place.tilt_rad) == pytest.approx(90.0)
    T_block = plan.place.T_world_tcp @ pp.held_block(plan.pick, 0.0)
    np.testing.assert_allclose(T_block[:2, 3], place_bottom[:2], atol=1e-6)
    drop = T_block[2, 3] - HALF - place_bottom[2]
    assert pp.PLACE_DROP_M - 1e-9 <= drop <= pp.PLACE_DROP_M + pp.PARAMS.max_extra_drop_m + 1e-9
    # ... and the closed boards and the hand keep their clearance from the stack's top.
    stack = Column(float(place_bottom[0]), float(place_bottom[1]), float(place_bottom[2]))
    gap = clearance().distance_at_tcp(plan.place.T_world_tcp, [stack], parts=("hand", "boards"), closed=True)
    assert gap >= pp.PARAMS.place_clearance_m - 1e-9


def test_the_forearm_is_kept_off_a_stack_between_the_base_and_the_block():
    q = pp.plan_pick_place(np.array([0.19, 0.0, HALF]), 0.0, np.array([-0.13, 0.0, 0.0]), np.zeros(6)).pick.q_rad
    f = fk_frames(q)
    mid = 0.5 * (f[2][:3, 3] + f[4][:3, 3])  # the forearm's middle
    under = pp.Obstacle(float(mid[0]), float(mid[1]), float(mid[2]))  # a stack as tall as the forearm there
    assert pp.links_hit(q, [under])
    assert not pp.links_hit(q, [pp.Obstacle(-0.15, 0.1, 0.3)])  # far away: no matter how tall


def test_a_pick_off_a_stack_leaves_the_column_below_as_an_obstacle():
    # The camera sees only the top; the carry must not sweep through the two blocks under it.
    pick_c = np.array([0.132, 0.188, 2 * BLOCK_SIZE_M + HALF])
    plan = pp.plan_pick_place(pick_c, math.radians(62.0), np.array([0.146, 0.122, 0.0]), np.zeros(6))
    below = [pp.Obstacle(0.132, 0.188, 2 * BLOCK_SIZE_M)]
    names = [w.name for w in plan.waypoints]
    carry = plan.waypoints[names.index("C1") + 1:]
    for a, b in zip(carry, carry[1:]):
        if not b.slow:  # transits (slow ones are vertical lines, checked on their own)
            assert not pp.sweeps(a.q_rad, b.q_rad, below, carrying=True)


def test_a_straight_line_that_would_jump_ik_branch_is_refused():
    T_a = fk(np.radians([0.0, 30.0, 60.0, 0.0, 60.0, 0.0]))
    T_b = T_a.copy()
    T_b[2, 3] -= 0.05
    calls = []

    def flipping_ik(T, q_ref):  # a branch ending half-way: the next branch is far away
        calls.append(1)
        q = ik(T, q_ref)[0]
        return q if len(calls) < 10 else q + np.radians([0.0, 0.0, 0.0, 0.0, 0.0, 90.0])

    with pytest.raises(UnreachableError, match="leaves its IK branch"):
        plan_line(T_a, T_b, ik(T_a, np.zeros(6))[0], 0.15, flipping_ik)
    traj = plan_line(T_a, T_b, ik(T_a, np.zeros(6))[0], 0.15, lambda T, q: ik(T, q)[0])
    assert np.max(np.abs(np.diff(traj.q_rad, axis=0))) < math.radians(10.0)


def _det(x: float, y: float, level: int = 0) -> Detection:
    return Detection("red", np.array([x, y, (level + 1) * BLOCK_SIZE_M]), 0.0, level, 0.9, (0.0, 0.0), 1.0)


def test_the_stack_spot_is_clear_of_blocks_and_of_the_shadow_it_will_cast():
    seen = [_det(-0.092, 0.092), _det(0.13, 0.0), _det(0.0, -0.13), _det(-0.13, -0.02), _det(0.02, 0.13)]
    spot = stack_spot(seen)
    assert spot is not None
    assert min(np.hypot(*(d.xyz_m[:2] - spot[:2])) for d in seen) >= 0.075
    assert not any(in_shadow(d.xyz_m, spot) for d in seen)
    # A block just behind a spot, seen from the camera over the base, is in its shadow.
    assert in_shadow(np.array([0.0, 0.18]), np.array([0.0, 0.13]))
    assert not in_shadow(np.array([0.0, 0.08]), np.array([0.0, 0.13]))


def _low_grasp_q() -> np.ndarray:
    """The arm holding a block on the board at (150, -50) mm, straight down."""
    g, _ = pp._solved_sorted(grasp_candidates(np.array([0.15, -0.05, HALF]), 0.0), pp.HOME_Q)[0]
    return g.q_rad


def test_the_way_home_from_low_down_rises_first_when_the_direct_swing_would_sweep():
    q_low = _low_grasp_q()
    column = [pp.Obstacle(0.22, -0.06, 2 * BLOCK_SIZE_M)]
    assert pp.sweeps(q_low, pp.HOME_Q, column, carrying=True)
    way = pp.way_home(q_low, column, carrying=True)
    assert [w.name for w in way] == ["C0^", "C0"]
    assert way[0].slow and fk(way[0].q_rad)[2, 3] > fk(q_low)[2, 3] + 0.05
    assert not pp.sweeps(way[0].q_rad, pp.HOME_Q, column, carrying=True)
    # Nothing near: straight home.
    assert [w.name for w in pp.way_home(q_low, [pp.Obstacle(-0.2, 0.1, BLOCK_SIZE_M)], carrying=True)] == ["C0"]


def test_a_long_swing_past_a_column_is_a_sweep_and_ik_ranks_by_joint_travel():
    # The arm leaning back over its top, the base from -179 to +161 deg: the wrapped difference
    # is 20 deg, the servo turns 340 deg the long way round, sweeping the low hand past a
    # column half-way. (Seed 1 of stack 'em high took such a swing because ik ranked by
    # wrapped difference; the sweep test itself always interpolated the real travel.)
    q_a = np.radians([-179.0, -20.0, -80.0, 0.0, -70.0, 0.0])
    q_b = q_a.copy()
    q_b[0] = math.radians(161.0)
    tcp_mid = fk(0.5 * (q_a + q_b))[:3, 3]  # base at -9 deg: the hand is out at +171 deg
    column = [pp.Obstacle(float(tcp_mid[0]), float(tcp_mid[1]), 2 * BLOCK_SIZE_M)]
    assert fk(q_a)[2, 3] < 0.2 and pp.sweeps(q_a, q_b, column, carrying=False)
    # ik ranks its solutions by joint travel from the reference, not by wrapped difference.
    sols = ik(fk(q_a), q_b)
    assert [float(np.sum(np.abs(s - q_b))) for s in sols] == sorted(float(np.sum(np.abs(s - q_b))) for s in sols)


def test_the_hand_box_ends_are_kept_off_a_column_beside_the_grasp():
    # Straight down at (150, 0) mm, closing along world x: the hand box reaches 42 mm out along
    # the closing axis, 24-44 mm above the tcp. A 2-stack 65 mm away on that axis is in its way;
    # the same stack 65 mm away across the closing axis (the box is 22 mm wide there) is not.
    grasps = [g for g in grasp_candidates(np.array([0.15, 0.0, HALF]), 0.0) if g.tilt_rad == 0.0]
    g = next(g for g in grasps if abs(g.T_world_tcp[0, 0]) > 0.99)
    q = ik(g.T_world_tcp, pp.HOME_Q)[0]
    assert not pp.links_hit(q, [pp.Obstacle(0.15, 0.065, 2 * BLOCK_SIZE_M)])
    assert pp.links_hit(q, [pp.Obstacle(0.215, 0.0, 2 * BLOCK_SIZE_M)])
    assert not pp.links_hit(q, [pp.Obstacle(0.215, 0.0, BLOCK_SIZE_M)])  # a single block stays below the hand


@pytest.mark.parametrize("level, yaw", [(3, 0.0), (6, 0.3), (6, 0.7)])
def test_a_plan_ends_where_the_swing_home_clears_the_column_it_built(level, yaw):
    # Onto a column at (-23, -130) mm: high up, the pre-place is short, and from it the swing
    # home would drag the boards through the block just let go (level 6, yaw 0.7 rad: the plan
    # then rises first, "C0^"). The last waypoint must see home clear of the column as built.
    spot = np.array([-0.023, -0.130, level * BLOCK_SIZE_M])
    plan = pp.plan_pick_place(np.array([0.115, -0.096, HALF]), yaw, spot, pp.HOME_Q,
                              obstacles=[pp.Obstacle(-0.023, -0.130, level * BLOCK_SIZE_M)],
                              place_yaw_rad=math.atan2(spot[1], spot[0]) % (math.pi / 2),
                              regrasp_spots=[np.array([0.146, 0.122, 0.0]), np.array([0.15, 0.0, 0.0])])
    built = pp.Obstacle(-0.023, -0.130, (level + 1) * BLOCK_SIZE_M)
    assert not pp.sweeps(plan.waypoints[-1].q_rad, pp.HOME_Q, [built], carrying=False)
    names = [w.name for w in plan.waypoints]
    assert names[-1] == "C4" or names[-2:] == ["C4", "C0^"]  # up first only where the swing would sweep


def test_pick_n_stack_stacks_where_every_move_plans_without_a_re_grasp():
    # pick_n_stack seed 4's start: from the default spot (-130, 0) mm two of the three moves
    # need a re-grasp (or fail); the chosen spot has direct full-approach plans for all three.
    from rexarm_sim.policies.stacking import PickNStack
    from rexarm_sim.rehearsal.spec import load_task

    blocks = load_task(Path(__file__).resolve().parents[1] / "tasks" / "pick_n_stack.toml").start(4).layout.blocks
    seen = [Detection(b.colour, np.array([b.x_m, b.y_m, BLOCK_SIZE_M]), b.yaw_rad, 0, 0.9, (0.0, 0.0), 1.0) for b in blocks]
    policy = PickNStack()
    first = policy.next_action(seen)
    assert policy.stack[0] < 0 and not np.allclose(policy.stack[:2], (-0.13, 0.0))
    order = sorted(seen, key=lambda d: float(np.hypot(*d.xyz_m[:2])))
    assert first.block is order[0]
    for level, d in enumerate(order):
        plan = pp.plan_pick_place(d.xyz_m - [0.0, 0.0, HALF], d.yaw_rad, np.r_[policy.stack[:2], level * BLOCK_SIZE_M],
                                  pp.HOME_Q, place_yaw_rad=policy.stack_yaw,
                                  obstacles=policy.obstacles(order[level + 1:], d), full_only=True)
        assert plan.regrasp_at is None




def test_a_pick_aimed_off_the_centre_grips_there_and_still_sets_the_block_down_on_target():
    # Aimed 3 mm off a block's centre (clear of a neighbour it touches): the boards come down
    # on the aim, and the block, held that far from the tcp, lands centred on the target.
    pick_c = np.array([0.02, -0.15, HALF])
    place_bottom = np.array([0.12, 0.05, 0.0])
    offset = (0.003 * math.cos(0.4), 0.003 * math.sin(0.4))
    plan = pp.plan_pick_place(pick_c, 0.4, place_bottom, pp.HOME_Q, place_yaw_rad=0.4, grip_offset_m=offset,
                              pick_closing_rad=0.4 + math.pi / 2)
    centred = pp.plan_pick_place(pick_c, 0.4, place_bottom, pp.HOME_Q, place_yaw_rad=0.4)
    aim_shift = plan.pick.T_world_tcp[:2, 3] - centred.pick.T_world_tcp[:2, 3]
    if abs(((plan.pick.closing_rad - centred.pick.closing_rad) + math.pi / 2) % math.pi - math.pi / 2) < 0.1:
        np.testing.assert_allclose(aim_shift, offset, atol=1e-6)
    T_block = plan.place.T_world_tcp @ pp.held_block(plan.pick, 0.4, np.r_[offset, 0.0])
    np.testing.assert_allclose(T_block[:2, 3], place_bottom[:2], atol=1e-6)
    # ... and a pick can be asked to close along a given direction (here across 0.4 rad).
    d = (plan.pick.closing_rad - (0.4 + math.pi / 2) + math.pi / 2) % math.pi - math.pi / 2
    assert abs(d) < math.radians(45.0)
