"""control/slide where its usual way is out of reach: a line through the planner's own checked
points where the finely sampled line leaves its IK branch (knot_line), and a column left inside
its way mid-side pushed out onto it first (step_out), and a column lost beside a tool with no
way home looked for after a rise."""

import math

import numpy as np
import pytest
from kinematic_arm import KinematicArm

from rexarm_sim.control.pace import scaled
from rexarm_sim.control.slide import PUSHERS, Column, SlideParams, Stroke, plan_stroke
from rexarm_sim.control.slide.geometry import lean_away
from rexarm_sim.control.slide.knot_line import knot_line, line_knots
from rexarm_sim.control.slide.step_out import across_side, plan_step_out, step_out_end
from rexarm_sim.control.slide.strokes import solve_each, walk
from rexarm_sim.errors import UnreachableError
from rexarm_sim.kinematics import fk, fk_many, ik
from rexarm_sim.planning.pick_place import HOME_Q
from rexarm_sim.trajectory import plan_line
from rexarm_sim.workcell import BLOCK_SIZE_M

P = SlideParams()
TOP_M = 3 * BLOCK_SIZE_M  # a 3-stack's top [m]


def _heel_descent(xy, d, tilt_deg=75.0, lateral_m=0.008, gap_m=0.016, up_m=0.126):
    """A heel stroke's entry top (solved as the planner solves it) and its foot, for the block at xy."""
    st = Stroke(PUSHERS["heel"], math.radians(tilt_deg), lateral_m, d, lean_away(xy, d), xy + 0.03 * d, np.zeros(6),
                gap_m, up_m)
    foot = xy - gap_m * d
    (q_top,) = solve_each(st.approach(foot, up_m), [np.array([math.atan2(xy[1], xy[0]), 0, 0, 0, 0, 0.0])], P)
    assert q_top is not None
    return st, foot, np.array(q_top)


def test_line_knots_are_the_points_the_stroke_planner_walks():
    """Near the base, folded (the elbow near its limit): the knots of a descent end where walk
    ends, on the same branch, so a line through them is one the planner checked."""
    xy, d = np.array([-0.1678, -0.2039]), np.array([-1.0, 0.0])
    st, foot, q_top = _heel_descent(xy, d)
    q_walk = walk(q_top, st.pose(foot), P, margin=False)
    knots = line_knots(q_top, st.pose(foot), P)
    assert q_walk is not None and knots is not None
    assert np.array_equal(knots[0], q_top) and np.allclose(knots[-1], q_walk, atol=1e-12)
    assert len(knots) == math.ceil(np.linalg.norm(fk(q_top)[:3, 3] - st.pose(foot)[:3, 3]) / P.walk_step_m) + 1


def test_a_line_that_skims_a_joint_limit_between_checked_points_goes_through_them():
    """A descent whose elbow just reaches its limit on the way: the finely sampled line jumps to
    another branch, the line through the checked points holds, close to the line and rest to rest."""
    q0 = np.radians([-140.8, 10.0, 92.8, -98.7, -49.2, -4.5])
    found = []
    for e_deg in np.arange(-0.35, 0.05, 0.01):  # where the elbow's peak meets its limit
        q = q0 + np.radians([0, 0, e_deg, 0, 0, 0])
        T_to = fk(q)
        T_to[2, 3] = 0.0715
        try:
            plan_line(fk(q), T_to, q, scaled(0.2), lambda T, r: ik(T, r)[0])
        except UnreachableError:
            traj = knot_line(q, T_to, scaled(0.2), P)
            if traj is not None:
                found.append((q, T_to, traj))
    assert found, "no descent in the scan skims the elbow's limit between its checked points"
    for q, T_to, traj in found:
        tcp = fk_many(traj.q_rad)[:, :3, 3]
        p0, p1 = fk(q)[:3, 3], T_to[:3, 3]
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        off = tcp - p0 - ((tcp - p0) @ u)[:, None] * u
        assert np.max(np.linalg.norm(off, axis=1)) <= P.knot_line_dev_m + 1e-4
        assert np.allclose(traj.q_rad[0], q) and np.linalg.norm(tcp[-1] - p1) < 1e-6
        assert np.all(traj.qd_rad_s[[0, -1]] == 0.0) and np.all(np.diff(traj.t_s) > 0)


def test_knot_line_refuses_a_line_whose_points_leave_the_branch():
    """Straight down through the board: no points to go through."""
    xy, d = np.array([0.0, -0.2]), np.array([-1.0, 0.0])
    st, foot, q_top = _heel_descent(xy, d)
    assert knot_line(q_top, st.pose(foot, -0.2), scaled(0.2), P) is None


@pytest.mark.parametrize("xy, move", [((0.0289, -0.1952), 0.0270), ((0.0289, -0.2300), None), ((0.0289, -0.220), None)])
def test_a_column_inside_its_way_steps_out_square_to_the_side_only_away_from_the_base(xy, move):
    """On the side (0.2, -0.2) -> (-0.2, -0.2) with its way 22 mm out: 5 mm inside the line it
    steps 27 mm straight out; further out than its way (inwards, towards the base) or within
    min_step_m of it, not at all."""
    a, b = np.array([0.2, -0.2]), np.array([-0.2, -0.2])
    end = step_out_end(np.array(xy), a, b, 0.0222, 0.008)
    if move is None:
        assert end is None
    else:
        assert end is not None and np.allclose(end, np.array(xy) + [0.0, -move], atol=1e-9)


def test_a_column_no_stroke_along_its_side_reaches_is_pushed_out_onto_its_way():
    """Mid-side, 196 mm from the base, the column 5 mm inside the side's line: no stroke pushes it
    along the side, one pushes it square to the side onto its way (where a later one reaches it)."""
    a, b, xy = np.array([0.2, -0.2]), np.array([-0.2, -0.2]), np.array([0.0289, -0.1952])
    col = Column(P)
    assert plan_stroke(xy, np.array([-0.2, xy[1]]), TOP_M, HOME_Q, params=P, strategy=col) is None
    way = col.bow_m(float(a[0] - xy[0]), 0.4, True)
    st = plan_step_out(xy, a, b, way, TOP_M, HOME_Q, col, P)
    assert st is not None and across_side(st, a, b) and np.allclose(st.d, [0.0, -1.0])
    assert float(st.end_xy[1]) < -0.215  # most of the way out
    along = Stroke(st.pusher, st.tilt_rad, st.lateral_m, np.array([-1.0, 0.0]), st.lean, b, np.zeros(6))
    assert not across_side(along, a, b)


def test_a_tool_parked_over_the_column_backs_off_towards_the_base_and_plans_again():
    """The last side, 31 mm short of its end (a randomised plant's state, where the last stroke
    left the tool): no stroke plans from there, rising included; backed off towards the base and
    up as params.back_off_m / back_off_up_m say, one does."""
    from rexarm_sim.control.slide import Slide, Slider
    from rexarm_sim.control.slide.execute import back_off_pose
    from rexarm_sim.perception.detect import Detection

    q = np.array([0.43176988077178535, -0.9279008081948201, -0.6618820411283899, 1.2920258016712616,
                  -1.1493720734488824, 0.09873745516713628])
    xy, top_m = np.array([-0.1689836730957031, -0.20428863525390625]), 0.11323500640930668
    top = Detection("blue", np.array([*xy, top_m]), 0.0, 2, 1.0, (0.0, 0.0), 1.0)
    path = ((-0.2, 0.2), (0.2, 0.2), (0.2, -0.2), (-0.2, -0.2))
    slider = Slider(None, Slide(top, path, params=P), look=lambda: [])
    slider._side = slider._entered = 2
    plans = slider.strategy.entry_plans(2, new_side=False)
    assert slider._plan(q, plans, frozenset()) is None
    assert "no push reaches" in str(slider._no_push())
    T = back_off_pose(fk(q), P)
    assert np.allclose(T[:3, :3], fk(q)[:3, :3]) and np.isclose(T[2, 3] - fk(q)[2, 3], P.back_off_up_m)
    assert np.isclose(np.hypot(*fk(q)[:2, 3]) - np.hypot(*T[:2, 3]), P.back_off_m)
    q_back = walk(q, T, P)
    assert q_back is not None
    st, rise = slider._plan(q_back, plans, frozenset())
    assert st.end_xy[0] <= -0.199 and rise >= 0.0


def test_a_column_lost_beside_a_tool_with_no_way_home_is_looked_for_after_a_rise_and_found_pushed_aside():
    """A step left the column unseen (a randomised plant's state: the tool low beside it at the
    second side's start, where no transit home starts clear of it): the tool rises by the
    first of params.rises_m that has one, goes home and finds the column where it was pushed,
    20 mm across its side, further than the track radius from where the step should have left it."""
    from rexarm_sim.control.slide import Slide, Slider
    from rexarm_sim.control.slide.strokes import raised, transit
    from rexarm_sim.perception.detect import Detection

    q = np.array([-1.8806882860281942, -0.8326724820536349, -0.9890123643287128, 2.040625402129119,
                  1.1810395623415868, 0.07282039681142516])
    xy, top_m = np.array([0.2154154510498047, 0.18274569702148438]), 0.11199693513953168
    to = xy + np.array([0.0, -0.025])  # where the step should have left it
    pushed = xy + np.array([0.020, 0.0])  # where it went instead
    assert transit(q, HOME_Q, xy, top_m, P) is None
    assert np.hypot(*(pushed - to)) > P.track_radius_m
    arm = KinematicArm(q)
    top = Detection("blue", np.array([*pushed, top_m]), 0.0, 2, 1.0, (0.0, 0.0), 1.0)
    path = ((-0.2, 0.2), (0.2, 0.2), (0.2, -0.2), (-0.2, -0.2))
    slider = Slider(arm, Slide(Detection("blue", np.array([*xy, top_m]), 0.0, 2, 1.0, (0.0, 0.0), 1.0), path,
                               params=P), look=lambda: [top])
    slider._side, slider._unseen, slider._bias = 1, to, np.zeros(6)
    q_end = slider._look_clear(q)
    np.testing.assert_allclose(q_end, HOME_Q)
    np.testing.assert_allclose(slider.xy, pushed)
    rose = [float(fk(s)[2, 3] - fk(q)[2, 3]) for s in arm.sent]
    lift = next(r for r in P.rises_m if transit(walk(q, raised(fk(q), r), P), HOME_Q, xy, top_m, P) is not None)
    k = next(i for i, r in enumerate(rose) if r >= lift - 1e-5)  # the goal the rise ends on
    assert rose[k] == pytest.approx(lift, abs=1e-5)
    assert all(np.hypot(*(fk(s)[:2, 3] - fk(q)[:2, 3])) < 5e-4 for s in arm.sent[: k + 1])  # straight up (the line's IK to ~0.1 mm)
