"""control/slide's tunables and its two strategies: a single block and a tall column answer
the questions where their slides differ, from one SlideParams."""

import math
from dataclasses import replace

import numpy as np
import pytest

from rexarm_sim.control.slide import (PUSHERS, Column, SingleBlock, Slide, SlideParams, Slider, peek_m, plan_stroke,
                                      strategy_for)
from rexarm_sim.perception.detect import Detection
from rexarm_sim.policies.block_mover import BlockMover, BlockMoverParams
from rexarm_sim.rehearsal.types import Briefing
from rexarm_sim.workcell import BLOCK_SIZE_M

SQUARE = ((-0.2, 0.2), (0.2, 0.2), (0.2, -0.2), (-0.2, -0.2))


def _det(level):
    return Detection("blue", np.array([-0.2, 0.2, (level + 1) * BLOCK_SIZE_M]), 0.0, level, 0.9, (0.0, 0.0), 1.0)


@pytest.mark.parametrize("change", [{"step_m": -0.01}, {"step_m": 0.0}, {"entry_gaps_m": ()}, {"steer": 1.5},
                                    {"laterals_m": (0.008, -0.01)}, {"transit_samples": 0}, {"arrive_m": math.nan}])
def test_slide_params_refuse_values_that_mean_nothing(change):
    with pytest.raises(ValueError, match="SlideParams"):
        SlideParams(**change)


def test_a_stack_is_slid_as_a_column_and_one_block_as_a_single_block():
    p = SlideParams()
    assert isinstance(strategy_for(BLOCK_SIZE_M, p), SingleBlock)
    assert isinstance(strategy_for(3 * BLOCK_SIZE_M, p), Column)
    assert isinstance(strategy_for(BLOCK_SIZE_M, replace(p, column_top_m=0.03)), Column)  # the threshold is a field
    assert peek_m(BLOCK_SIZE_M) == p.peek_m and peek_m(3 * BLOCK_SIZE_M) == 0.0  # a column's top is seen over the hand


def test_only_a_column_widens_its_entries_past_a_corner_and_from_the_second_corner_on():
    p = SlideParams()
    single, column = SingleBlock(p), Column(p)
    assert single.entry_plans(2, new_side=True) == [(None, 0.0, True), (None, 0.0)]  # clear of its edge first
    assert column.entry_plans(0, new_side=False) == [(None, 0.0)]
    assert column.entry_plans(1, new_side=True) == [(p.column_corner_entry_gaps_m, 0.0), (None, 0.0)]
    swept = column.entry_plans(2, new_side=False)
    assert swept[0] == (p.column_swept_side_gaps_m, p.column_sweep_gap_m) and swept[-1] == (None, 0.0)
    assert min(column.entry_gaps_m) == min(single.entry_gaps_m) == p.gap_m


def test_a_column_gets_more_tool_poses_and_a_single_blocks_cage_stays_steep():
    p = SlideParams()
    single, column = SingleBlock(p), Column(p)
    assert min(single.pusher_tilts_rad(PUSHERS["cage"])) >= p.block_cage_min_tilt_rad - 1e-9
    assert single.pusher_tilts_rad(PUSHERS["heel"]) == p.tilts_rad
    assert column.pusher_tilts_rad(PUSHERS["cage"]) == p.tilts_rad + p.column_tilts_rad
    assert len(column.elbow_bases(0.3)) == 2 and single.elbow_bases(0.3) == (0.3,)
    assert [lat for lat, _ in column.lateral_groups[1]] == [p.column_wide_laterals_m[0]] * len(p.column_raises_m)
    assert {high for _, high in single.lateral_groups[0]} == {0.0}
    # a single block's wide offsets only where no narrower one reaches it at all
    assert single.lateral_groups[1] == [(lat, 0.0) for lat in p.block_wide_laterals_m] and single.narrow_first_m == 0.0
    assert min(p.block_wide_laterals_m) > max(p.laterals_m)


def test_only_a_single_block_is_looked_at_again_from_its_entrys_top():
    p = SlideParams()
    assert SingleBlock(p).replans_before_entry == p.block_entry_replans > 0
    assert SingleBlock(p).moved_before_entry_m == p.block_entry_moved_m
    assert Column(p).replans_before_entry == 0  # its top stands over the hand: no look there


def test_a_column_bows_out_mid_side_and_in_before_a_corner_but_the_last():
    p, length = SlideParams(), 0.4
    column = Column(p)
    assert column.bow_m(0.0, length, last_side=False) == 0.0
    assert column.bow_m(length / 2, length, last_side=False) == pytest.approx(p.column_bow_m)
    assert column.bow_m(length, length, last_side=False) == pytest.approx(-p.column_corner_inset_m)
    assert column.bow_m(length, length, last_side=True) == 0.0
    assert SingleBlock(p).bow_m(length / 2, length, last_side=False) == 0.0
    assert column.steer_error_m(p.column_bow_slack_m / 2) == 0.0 and column.steer_error_m(-0.001) == -0.001


def test_the_block_movers_slide_params_reach_the_slider():
    params = BlockMoverParams(slide=SlideParams(step_m=0.02))
    action = BlockMover(Briefing("block_mover", path_m=SQUARE), params).next_action([_det(2)])
    assert isinstance(action, Slide) and action.params is params.slide
    slider = Slider(None, action, lambda: [])
    assert slider.step_m == 0.02 and isinstance(slider.strategy, Column)


def test_a_block_where_no_stroke_has_the_full_look_aside_is_pushed_with_the_shorter_one():
    """Mid-side past the base, left there by a stroke whose next look aside would leave the IK
    branch: no stroke has the full look aside, one with the shorter look reaches the side's end."""
    xy, end, top = np.array([0.042611, 0.201043]), np.array([0.188, 0.20111]), 0.03733
    q_from = np.array([1.671, 0.321, 1.468, -0.067, 0.833, -1.439])  # where that stroke left the tool
    p = SlideParams()
    assert SingleBlock(p).short_peek_m == p.block_short_peek_m < p.peek_m and Column(p).short_peek_m is None
    assert plan_stroke(xy, end, top, q_from) is None
    st = plan_stroke(xy, end, top, q_from, peek_m=p.block_short_peek_m)
    assert st is not None and st.peek_m == p.block_short_peek_m
    assert np.hypot(*(st.end_xy - end)) < 1e-6  # the whole way


def _stroke(pusher: str):
    from rexarm_sim.control.slide.geometry import PUSHERS, Stroke
    d = np.array([1.0, 0.0])
    return Stroke(PUSHERS[pusher], math.radians(70), 0.008, d, np.array([0.0, 1.0, 0.0]), np.array([0.1, 0.2]), np.zeros(6))


def test_a_single_blocks_entry_slants_in_so_its_boards_pass_the_edge_clear_of_it():
    from rexarm_sim.control.slide.geometry import cage_room_m
    from rexarm_sim.planning.grasps import BOARD_CLEARANCE_M
    p = SlideParams()
    single, column = SingleBlock(p), Column(p)
    up, top = 0.048, BLOCK_SIZE_M
    across = (top - BOARD_CLEARANCE_M) / up  # how far up the descent the boards pass the block's top
    for pusher in ("heel", "cage"):
        st = _stroke(pusher)
        want = p.block_entry_clear_m if pusher == "heel" else min(p.block_entry_clear_m, cage_room_m() / 2)
        lead, straight = single.entry_leads_m(st, 0.004, up, top)
        assert straight == 0.0 and math.isclose(0.004 + lead * across, want)  # the gap where they pass it
        assert single.entry_leads_m(st, 0.004, up, top, clear_only=True) == (lead,)
        assert single.entry_leads_m(st, 0.012, up, top, clear_only=True) == (0.0,)  # wide already
    assert column.entry_leads_m(_stroke("heel"), 0.004, up, 3 * top) == (0.0,)  # a column comes straight down
    assert single.entry_leads_m(_stroke("heel"), 0.004, 0.02, top, clear_only=True) == ()  # boards never above it


def test_an_entrys_lead_moves_its_top_back_along_the_push():
    st = _stroke("heel")
    from dataclasses import replace as _r
    led = _r(st, lead_m=0.006)
    xy = np.array([0.1, 0.2])
    assert np.allclose(led.approach(xy, 0.04)[:3, 3], st.approach(xy, 0.04)[:3, 3] - 0.006 * np.r_[st.d, 0.0])
    assert np.array_equal(led.pose(xy), st.pose(xy))  # the foot is where it was


def test_only_a_column_guards_its_descents_and_a_met_heel_rules_out_every_trailing_board_as_close():
    p = SlideParams()
    single, column = SingleBlock(p), Column(p)
    assert column.guards_descent and not single.guards_descent
    assert single.met_entries("heel", 0.008) == {("heel", 0.008)}
    heel = column.met_entries("heel", 0.010)
    assert heel == {(name, g) for name in ("cage", "heel") for g in p.column_entry_gaps_m if g <= 0.010}
    cage = column.met_entries("cage", 0.012)  # its leading board, or its trailing one
    assert ("cage", 0.012) in cage and ("cage", 0.010) not in cage and ("heel", 0.016) not in cage
    assert {g for name, g in cage if name == "heel"} == {g for g in p.column_entry_gaps_m if g <= 0.012}


def test_a_stroke_planned_again_avoids_the_entries_that_met_something():
    xy, end, top = np.array([-0.2, 0.2]), np.array([0.19, 0.2]), 3 * BLOCK_SIZE_M
    q_from = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    st = plan_stroke(xy, end, top, q_from)
    assert st is not None
    avoid = frozenset({(st.pusher.name, st.gap_m)})
    again = plan_stroke(xy, end, top, q_from, avoid=avoid)
    assert again is not None and (again.pusher.name, again.gap_m) not in avoid


def test_a_columns_top_is_pushed_alone_by_a_board_above_the_block_under_it():
    """ColumnTop: a short push along the side, its board's lowest point on the face above the
    block under the top and below the top's own top; the column's low pushes are not kept."""
    from rexarm_sim.control.slide import ColumnTop, contact_low_m
    p = SlideParams()
    xy, top = np.array([-0.1, 0.2]), 3 * BLOCK_SIZE_M
    st = plan_stroke(xy, xy + np.array([0.006, 0.0]), top, np.zeros(6), strategy=ColumnTop(p, top))
    assert st is not None and st.high_m in [2 * BLOCK_SIZE_M + r for r in p.column_top_raises_m]
    assert 2 * BLOCK_SIZE_M + p.column_top_above_m <= contact_low_m(st, xy) < top
    low = plan_stroke(xy, xy + np.array([0.006, 0.0]), top, np.zeros(6))
    assert low is not None and not ColumnTop(p, top).contact_ok(low, xy)


def test_a_taller_columns_top_is_met_above_the_block_under_it_not_at_a_three_block_height():
    """ColumnTop takes its heights from the column: on a 4-block column the board meets the
    fourth block's face, never the third's."""
    from rexarm_sim.control.slide import ColumnTop, contact_low_m
    p = SlideParams()
    xy, top = np.array([-0.1, 0.2]), 4 * BLOCK_SIZE_M
    four = ColumnTop(p, top)
    assert four.under_m == pytest.approx(3 * BLOCK_SIZE_M)
    st = plan_stroke(xy, xy + np.array([0.006, 0.0]), top, np.zeros(6), strategy=four)
    assert st is not None and 3 * BLOCK_SIZE_M + p.column_top_above_m <= contact_low_m(st, xy) < top
    three = plan_stroke(xy, xy + np.array([0.006, 0.0]), 3 * BLOCK_SIZE_M, np.zeros(6),
                        strategy=ColumnTop(p, 3 * BLOCK_SIZE_M))
    assert three is not None and not four.contact_ok(three, xy)  # a 3-block top's board is too low


@pytest.mark.parametrize("reaches, want", [
    # (first plan's reach, second's, the last's) [m] -> which the slider takes
    ((0.012, 0.080, 0.120), 1),  # the first short of plan_short_m: the furthest, not the last plan's
    ((0.050, 0.080, 0.120), 0),  # the first far enough: taken
    ((None, None, 0.120), 2),  # the last plan only where no other finds one
    ((0.012, None, 0.120), 0),  # short, but found: the last plan not tried
])
def test_a_stroke_short_of_plan_short_m_gives_way_to_a_later_plans_longer_one(monkeypatch, reaches, want):
    from rexarm_sim.control.slide import choose

    p = SlideParams()
    slider = Slider(None, Slide(_det(2), SQUARE, params=p), look=lambda: [])
    slider._side, slider._entered = 0, 0
    plans = [((0.016,), 0.0), (None, p.column_sweep_gap_m), (None, 0.0)]
    asked = []

    def fake(start, end, top, q_from, gaps=None, sweep_gap_m=0.0, **kw):
        k = [(g, s) for g, s in plans].index((gaps, sweep_gap_m))
        asked.append(k)
        reach = reaches[k]
        return None if reach is None else replace(_stroke("cage"), end_xy=start + reach * (end - start) / np.linalg.norm(end - start),
                                                  gap_m=[0.016, 0.008, 0.004][k])

    monkeypatch.setattr(choose, "plan_stroke", fake)
    st, rise = slider._plan(np.zeros(6), plans, frozenset())
    assert st.gap_m == [0.016, 0.008, 0.004][want] and rise == 0.0
    assert (2 in asked) == (reaches[0] is None and reaches[1] is None)


@pytest.mark.parametrize("yaw_deg, steering, want", [
    # (the top's seen yaw, does a steering board reach it) -> the stroke taken
    (10.0, True, "steers"),  # turned: a board that steers it, though another pushes further
    (10.0, False, "any"),  # turned, and none that steers reaches it: any
    (1.0, True, "any"),  # square: the usual order, steering boards not asked for
])
def test_a_turned_column_is_pushed_by_a_board_that_steers_it_first(monkeypatch, yaw_deg, steering, want):
    from rexarm_sim.control.slide import choose

    p = SlideParams()
    slider = Slider(None, Slide(_det(2), SQUARE, params=p), look=lambda: [])
    slider._side, slider._entered = 0, 0
    slider._seen = replace(_det(2), yaw_rad=math.radians(yaw_deg))
    asked = []

    def fake(start, end, top, q_from, steering_only=False, **kw):
        asked.append(steering_only)
        if steering_only and not steering:
            return None
        reach = 0.04 if steering_only else 0.09
        return replace(_stroke("heel" if steering_only else "cage"),
                       end_xy=start + reach * (end - start) / np.linalg.norm(end - start))

    monkeypatch.setattr(choose, "plan_stroke", fake)
    st, _ = slider._plan(np.zeros(6), [(None, 0.0)], frozenset())
    assert st.pusher.name == ("heel" if want == "steers" else "cage")
    assert (True in asked) == (yaw_deg > math.degrees(p.column_turn_rad))


def test_a_column_turned_off_square_to_its_side_is_seen_so_whichever_way_it_turned():
    from rexarm_sim.control.slide.choose import turned as seen_turned

    p = SlideParams()
    slider = Slider(None, Slide(_det(2), SQUARE, params=p), look=lambda: [])
    slider._side = 1  # along x = 200 mm, towards -y: square at 0 and 90 deg
    t = math.degrees(p.column_turn_rad)
    for yaw_deg, turned in ((0.5, False), (89.5, False), (t - 1.0, False), (t + 1.0, True), (89.0 - t, True),
                            (45.0, True)):
        slider._seen = replace(_det(2), yaw_rad=math.radians(yaw_deg))
        assert seen_turned(slider) == turned, yaw_deg
    slider.strategy = Slider(None, Slide(_det(0), SQUARE, params=p), look=lambda: []).strategy
    assert not seen_turned(slider)  # a single block's turn is not watched


def test_plan_stroke_steering_only_gives_a_board_that_steers_the_column_or_none():
    """Mid-side of the third side, where the furthest stroke is a heel on the base side of the
    face (which turns the column): with steering_only, every stroke found steers it."""
    from rexarm_sim.control.slide.strategies import Column
    from rexarm_sim.planning.pick_place import HOME_Q

    p, top = SlideParams(), 3 * BLOCK_SIZE_M
    col = Column(p)
    found = {}
    for x in (0.138, 0.06, 0.015):
        xy = np.array([x, -0.215])
        end = np.array([-0.2, -0.215])
        for only in (False, True):
            st = plan_stroke(xy, end, top, HOME_Q, params=p, steering_only=only)
            found[x, only] = st
            if only and st is not None:
                assert col.steers_in(st, xy)
    assert any(st is not None and not col.steers_in(st, np.array([x, -0.215]))
               for (x, only), st in found.items() if not only)  # the case arises
    assert any(st is not None for (x, only), st in found.items() if only)
