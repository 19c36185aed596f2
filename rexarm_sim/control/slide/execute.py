"""Running a slide: strokes along the path's sides, each entered, pushed in steps with a look
after each, and left; the block's camera position is the path sample and where the next step
starts from.

The hand stays beside the block, so the camera sees its top: the slide goes in steps of at
most params.step_m with a look after each (for a single block with the tool moved aside: the
hand's plate would merge with the block's top in the depth image). A step whose line, or the
way back onto the block or out from it, would leave the IK branch where the camera sees the
block ends the stroke; the next one goes on from there. A stroke the strategy grips carries
the column instead (carry.py), in longer and faster steps, also with a look after each.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...arm.base import Arm
from ...errors import PlanningError
from ...kinematics import fk
from ...perception.detect import Detection, yaw_apart_rad
from ...planning.pick_place import HOME_Q
from ...trajectory import plan_segment
from ..follow import follow
from ..pace import scaled
from .carry import carry
from .choose import next_stroke
from .geometry import Stroke
from .guard import Met
from .lines import Lines, shorter_steps
from .params import DEFAULT_PARAMS, SlideParams
from .realign import LeadEstimate, realign
from .strategies import strategy_for
from .step_out import across_side
from .strokes import raised, solve, transit, walk

__all__ = ["Slide", "Slider", "track", "max_gap_m"]


@dataclass(frozen=True)
class Slide:
    """Slide the column whose top is ``block`` through ``path_m`` ((x, y) of its centre [m],
    the first point where it stands now) without lifting or turning it, with these tunables."""

    block: Detection
    path_m: tuple[tuple[float, float], ...]
    label: str = ""
    params: SlideParams = DEFAULT_PARAMS


def track(seen: Sequence[Detection], colour: str, level: int, expect_xy: np.ndarray,
          radius_m: float = DEFAULT_PARAMS.track_radius_m) -> Detection | None:
    """The moved column's top among detections: its colour and level, nearest to where it is
    expected and within radius_m of it; None when the camera does not see it there."""
    same = [d for d in seen if d.colour == colour and d.level == level]
    if not same:
        return None
    best = min(same, key=lambda d: float(np.hypot(*(d.xyz_m[:2] - expect_xy))))
    return best if float(np.hypot(*(best.xyz_m[:2] - expect_xy))) <= radius_m else None


def back_off_pose(T: np.ndarray, params: SlideParams = DEFAULT_PARAMS) -> np.ndarray:
    """The tool pose T moved params.back_off_m towards the base and params.back_off_up_m up."""
    T = np.array(T, dtype=float)
    T[:2, 3] -= params.back_off_m * T[:2, 3] / np.linalg.norm(T[:2, 3])
    T[2, 3] += params.back_off_up_m
    return T


def max_gap_m(samples: Sequence[np.ndarray]) -> float:
    """Largest distance between consecutive (x, y) samples [m] (0 for fewer than two)."""
    xy = np.asarray(samples, dtype=float).reshape(-1, 2)
    return float(np.max(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


class Slider(Lines):
    """Runs one Slide: strokes along the path's sides (a cage stroke to each side's point
    nearest the base, then a heel stroke to its end), each entered sideways, pushed in steps
    with a look after each, and left sideways. ``look`` returns the camera's detections with
    the arm where it is; ``on_sample(t, xy)`` receives each camera position of the block."""

    def __init__(self, arm: Arm, action: Slide, look: Callable[[], list[Detection]],
                 abort: Callable[[], bool] | None = None,
                 on_sample: Callable[[float, np.ndarray], None] | None = None,
                 lower_lead: Callable[[Detection, np.ndarray], float | None] | None = None) -> None:
        if len(action.path_m) < 2:
            raise PlanningError(f"{action.label or 'slide'}: a path needs at least two points, "
                                f"got {len(action.path_m)}")
        self.arm, self.action, self.look, self.abort, self.on_sample = arm, action, look, abort, on_sample
        self.lower_lead = lower_lead  # (top, d): how far the block under the column's top leads it along d, as last seen
        self.params = p = action.params
        self.xy = np.asarray(action.block.xyz_m[:2], dtype=float).copy()
        self.top_m = float(action.block.xyz_m[2])
        self.strategy = strategy_for(self.top_m, p)
        #: A line at one of these speeds that would turn a joint too far between two samples
        #: goes at the slower one instead [m/s].
        self._slower_m_s = {p.rise_m_s: p.enter_m_s, p.down_m_s: p.down_slow_m_s}
        self.samples: list[np.ndarray] = []
        self._entered = -1  # the side of the last stroke entered
        self._stuck = False  # the last stroke moved the block no further, on a corner on the way
        self._unseen: np.ndarray | None = None  # where the last step should have left a block it then did not see
        self._seen: Detection | None = None  # the top as last seen
        self._stroke_start = self.xy.copy()  # where the top stood as the last stroke began
        self._lead = LeadEstimate(p)  # how far the blocks under a tall column's top lead it

    @property
    def step_m(self) -> float:
        """Longest push between two looks [m]."""
        return self.params.step_m

    def engage(self, q_cmd: np.ndarray) -> np.ndarray:
        """Bring the first stroke's pusher against the block (no grip, nothing lifted); returns
        the last commanded configuration."""
        self._sample()
        self._side = 0
        return self._enter(q_cmd)

    def slide(self, q_cmd: np.ndarray) -> np.ndarray:
        """Push along every side (the first stroke entered by engage()), a new stroke where the
        last one's reach ends, leaving the last one sideways; returns the last commanded
        configuration (the tool beside the block, clear of it, above the board)."""
        q = q_cmd
        while True:
            q = self._push(q)
            if self._unseen is not None:
                q = self._look_clear(q)
            q = realign(self, q)  # a tall column's top back over the blocks under it
            if self._side_done():
                self._side += 1
            if self._side == len(self.action.path_m) - 1:
                return q
            q = self._enter(q)

    def _look_clear(self, q: np.ndarray) -> np.ndarray:
        """The look after a step left the block unseen beside the tool: home (the transit clear
        of the column; where none starts from the tool, after a rise by the first of
        params.rises_m that has one) and look there, for the block near where the step should
        have left it or, pushed off its line, near where it was last seen; PlanningError when
        it is not seen there either."""
        to, self._unseen = self._unseen, None
        way = transit(q, HOME_Q, self.xy, self.top_m, self.params)
        for lift in self.params.rises_m if way is None else ():
            q_up = walk(q, raised(fk(q), lift), self.params)
            if q_up is not None and transit(q_up, HOME_Q, self.xy, self.top_m, self.params) is not None:
                q = self._line(q, raised(fk(q), lift), self.params.rise_m_s)
                way = transit(q, HOME_Q, self.xy, self.top_m, self.params)
                break
        if way is None:
            raise PlanningError(f"lost sight of the {self.action.block.colour} block while sliding it, and no "
                                f"way out of view from ({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm")
        for q_next in way:
            follow(self.arm, plan_segment(q, q_next, scaled(self.params.transit_rad_s)), abort=self.abort)
            q = q_next
        if not (self._sample(expect=to) or self._sample()):
            raise PlanningError(f"lost sight of the {self.action.block.colour} block while sliding it "
                                f"(last seen at ({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm)")
        return q

    def _last_side(self, k: int) -> bool:
        return k + 2 >= len(self.action.path_m)

    def _side_end(self, k: int) -> np.ndarray:
        """Where side k's push ends: its end corner, short by the strategy's corner cut unless it is the last."""
        a, b = (np.asarray(p, dtype=float) for p in self.action.path_m[k : k + 2])
        cut = self.strategy.corner_cut_m if not self._last_side(k) else 0.0
        return b - cut * (b - a) / np.linalg.norm(b - a)

    def _side_done(self) -> bool:
        if self._stuck:
            self._stuck = False
            return True
        arrive = self.strategy.side_arrive_m(self._last_side(self._side))
        a, b = np.asarray(self.action.path_m[self._side], dtype=float), self._side_end(self._side)
        d = self._stroke.d if not across_side(self._stroke, a, b) else (b - a) / np.linalg.norm(b - a)
        return float((b - self.xy) @ d) <= arrive

    # --- one stroke ---------------------------------------------------------------------------
    def _enter(self, q: np.ndarray, replans: int = 0) -> np.ndarray:
        """Plan the next stroke from where the block is, transit to above its sideways entry,
        come down, then move in until the pusher's face is gap_m off the block's trailing face.
        Where the strategy looks again from the entry's top and sees the block moved since, the
        stroke is planned again from there (up to replans_before_entry times). A guarded descent
        (strategy.guards_descent) that meets something rises back, and the stroke is planned
        again without that entry (strategy.met_entries)."""
        p, strategy = self.params, self.strategy
        plans = strategy.entry_plans(self._side, new_side=self._entered != self._side)
        self._entered = self._side
        avoid: frozenset[tuple[str, float]] = frozenset()
        for _ in range(p.column_guard_tries + 1):
            planned = self._plan(q, plans, avoid)
            if planned is None:  # parked over the column: back and up, look, and plan again
                q = self._back_off(q)
                planned = self._plan(q, plans, avoid)
            if planned is None:
                raise self._no_push()
            st, rise = planned
            self._stroke = st
            if rise:
                q = self._line(q, raised(fk(q), rise), p.rise_m_s)
            for q_next in transit(q, st.q_entry, self.xy, self.top_m, p):  # plan_stroke checked it exists
                follow(self.arm, plan_segment(q, q_next, scaled(p.transit_rad_s)), abort=self.abort)
                q = q_next
            a, b = np.asarray(self.action.path_m[self._side], dtype=float), self._side_end(self._side)
            foot = self.xy - st.gap_m * (b - a) / np.linalg.norm(b - a)  # along the side, as _push goes
            self._bias = np.zeros(6)
            self._hold(q)  # settle, and measure the sag, before coming down beside the block
            if replans < strategy.replans_before_entry:
                was = self.xy.copy()
                if self._sample(whole=True) and float(np.hypot(*(self.xy - was))) > strategy.moved_before_entry_m:
                    return self._enter(q, replans + 1)  # knocked on the way here: a stroke for where it stands
            try:
                return self._descend(q, st, foot)
            except Met as met:
                q = self._line(met.q, st.approach(foot, st.up_m), p.enter_m_s)  # back up the way it came
            avoid |= strategy.met_entries(st.pusher.name, st.gap_m)
            if not self._sample(whole=True):  # over the column the hand may hide part of its top
                self._unseen = self.xy.copy()
                q = self._look_clear(q)
        x_mm, y_mm = self.xy * 1e3
        raise PlanningError(f"every way down to the {self.action.block.colour} stack at "
                            f"({x_mm:.0f}, {y_mm:.0f}) mm met something above the board "
                            f"({p.column_guard_tries + 1} tried)")

    def _descend(self, q: np.ndarray, st: Stroke, foot: np.ndarray) -> np.ndarray:
        """From the entry's top down beside the block (then in sideways) to the stroke's foot;
        Met where a guarded line meets something."""
        p, guard = self.params, self.strategy.guards_descent
        if self.strategy.descends_fast and st.up_m > p.above_m:  # down to above_m over the column's foot
            try:
                q = self._line(q, st.approach(foot, p.above_m), p.rise_m_s, guard=guard)
            except PlanningError:  # not started (a joint at its limit between its points): the next
                pass  # line comes down from the top, as the planner walked it
        if st.off_m != (0.0, 0.0):
            q = self._line(q, st.approach(foot, 0.0), p.down_m_s, guard=guard)
            self._hold(q)
        q = self._line(q, st.pose(foot), p.down_m_s, guard=guard and st.off_m == (0.0, 0.0))
        self._hold(q)
        return q

    def _plan(self, q: np.ndarray, plans: list, avoid: frozenset[tuple[str, float]]) -> tuple[Stroke, float] | None:
        """The next stroke from where the block is, and how far the tool first rises from q [m];
        None when none reaches it (choose.next_stroke)."""
        return next_stroke(self, q, plans, avoid)

    def _no_push(self) -> PlanningError:
        b, tilts = self._side_end(self._side), [math.degrees(t) for t in self.strategy.tilts_rad]
        return PlanningError(
            f"no push reaches the block at ({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm "
            f"towards ({b[0] * 1e3:.0f}, {b[1] * 1e3:.0f}) mm (tried the cage and the heel, "
            f"tilts {min(tilts):.0f}-{max(tilts):.0f} deg, and backed off)")

    def _back_off(self, q: np.ndarray) -> np.ndarray:
        """The tool moved params.back_off_m towards the base and params.back_off_up_m up, then a
        look; PlanningError where that line does not start."""
        q_back = self._line(q, back_off_pose(fk(q), self.params), self.params.rise_m_s, strict=False)
        if q_back is q:
            raise self._no_push()
        self._sample(whole=True)
        return q_back

    def _push(self, q: np.ndarray) -> np.ndarray:
        """Push in steps, looking after each, until the block is at the stroke's end or the
        stroke's tool pose reaches no further where the camera sees the block (a step, the
        move back onto it, or the way out from there would leave the IK branch: the next stroke
        goes on); then leave sideways and rise."""
        p, strategy, st = self.params, self.strategy, self._stroke
        if strategy.grips(st):
            return carry(self, q)
        a = np.asarray(self.action.path_m[self._side], dtype=float)
        n = np.array([-st.d[1], st.d[0]])
        stalls = 0
        start = self._stroke_start = self.xy.copy()
        yaw0 = None if self._seen is None else self._seen.yaw_rad
        at = self.xy - st.gap_m * st.d  # where the tool is: on the block centred here
        peek = strategy.peek_m if st.peek_m is None else st.peek_m
        short_of_side_m = float((self._side_end(self._side) - st.end_xy) @ st.d)
        steps = 0
        while (togo := float((st.end_xy - self.xy) @ st.d)) > strategy.stroke_arrive_m(short_of_side_m, steps) \
                and stalls < p.max_stalls:
            steps += 1
            step = min(p.step_m, max(togo, p.min_step_m)) + stalls * p.stall_step_m
            was = self.xy.copy()
            off = self._off_way_m(float((self.xy - a) @ st.d), float((self.xy - a) @ n))
            if off * float(n @ st.lean[:2]) > 0.0 and not strategy.steers_in(st, self.xy):
                off = 0.0  # not in, by a board that may not drag it in (plan_stroke)
            if across_side(st, a, self._side_end(self._side)):
                off = 0.0  # a step out, square to the side: straight onto its way
            for step in shorter_steps(step, p.min_step_m):  # the whole step, else less where that leaves the branch
                to = self.xy + step * st.d - float(np.clip(off, -p.steer * step, p.steer * step)) * n
                if any(solve(T, q, p) is None for T in (st.pose(to), st.pose(to - p.gap_m * st.d, 0.0, peek))):
                    to = self.xy + step * st.d  # no room to steer here
                back = to - p.gap_m * st.d
                if self._lines_ok(q, [(st.pose(to), p.push_m_s), (st.pose(back), p.enter_m_s)] + self._way_out(back)):
                    break
            else:
                break
            q = self._line(q, st.pose(to), p.push_m_s)
            self.arm.wait(p.push_settle_s)  # the tool lags its line: let it finish the push
            q = self._line(q, st.pose(back), p.enter_m_s)
            at = back
            if peek:  # aside to look, unless that line would leave the IK branch here
                q = self._line(q, st.pose(back, 0.0, peek), p.enter_m_s, strict=False)
            self._hold(q, p.step_hold_iterations)
            seen = self._sample(expect=to)
            onto = self.xy - p.gap_m * st.d
            if not self._lines_ok(q, [(st.pose(onto), p.enter_m_s)] + self._way_out(onto)):
                break
            q = self._line(q, st.pose(onto), p.enter_m_s)
            at = onto
            if not seen:  # no blind push: out of the stroke, and a look with the arm out of view
                self._unseen = to
                break
            stalls = stalls + 1 if float((self.xy - was) @ st.d) < p.min_progress_m else 0
            if yaw0 is not None and self._turns(st) and yaw_apart_rad(self._seen.yaw_rad, yaw0) >= p.column_turn_rad:
                break  # turned by a board that does not steer it: the next stroke squares it
        self._check_moved(start)
        q = self._line(q, st.pose(at), p.enter_m_s)  # back from a look aside
        further = at - (extra := strategy.exit_back_m(st)) * st.d
        if extra and self._lines_ok(q, [(st.pose(further), p.enter_m_s)] + self._way_out(further)):
            q, at = self._line(q, st.pose(further), p.enter_m_s), further
        for T, v in self._way_out(at):
            q = self._line(q, T, v)
        return q

    def _check_moved(self, start: np.ndarray) -> None:
        """After a stroke that began with the block at start: PlanningError where it moved the
        block no further (unless it stands on a corner on the way: the next side goes on)."""
        p = self.params
        if self._unseen is None and float((self.xy - start) @ self._stroke.d) < p.min_progress_m:
            corner = np.asarray(self.action.path_m[self._side + 1], dtype=float)
            if not self._last_side(self._side) and float(np.hypot(*(self.xy - corner))) <= p.corner_near_m:
                self._stuck = True  # it stands on the corner already: the next side goes on from here
            else:
                raise PlanningError(f"the {self.action.block.colour} block does not move when pushed at "
                                    f"({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm")

    def _way_out(self, at: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """The lines out of the stroke from the tool on the block centred at ``at`` (the entry's
        way, reversed), as (pose, speed)."""
        st, p = self._stroke, self.params
        side = [(st.approach(at, 0.0), p.enter_m_s)] if st.off_m != (0.0, 0.0) else []
        return side + [(st.approach(at, st.up_m), p.rise_m_s)]

    def _lines_ok(self, q: np.ndarray, lines: list[tuple[np.ndarray, float]]) -> bool:
        """Could straight lines from q's pose through these (pose, speed) each keep to one IK branch?"""
        for T, v in lines:
            traj = self._plan_line(q, T, v)[0]
            if traj is None:
                return False
            q = traj.q_rad[-1]
        return True

    def _bow_m(self, s: float) -> float:
        """How far outwards of the side's line the block is steered s along the side [m] (the strategy's bow)."""
        a, b = (np.asarray(p, dtype=float) for p in self.action.path_m[self._side : self._side + 2])
        return self.strategy.bow_m(s, float(np.linalg.norm(b - a)), self._last_side(self._side))

    def _turns(self, st: Stroke) -> bool:
        """May the stroke turn the column (one whose turn is watched; its board not one that steers it)?"""
        return self.strategy.watches_turn and not self.strategy.steers_in(st, self.xy)

    def _off_way_m(self, s: float, o: float) -> float:
        """How far outwards of where it is steered (its way) a block o off its side's line, s
        along it, is [m], as the strategy steers it."""
        return self.strategy.steer_error_m(o - self._bow_m(s))

    def _sample(self, expect: np.ndarray | None = None, whole: bool = False) -> bool:
        """Look; when the block is seen near where it should be (whole: and its top not cut by
        the arm), record it and move on from it."""
        top = self.action.block
        seen = [d for d in self.look() if not (whole and d.occluded)]
        seen = track(seen, top.colour, top.level, self.xy if expect is None else expect, self.params.track_radius_m)
        if seen is None:
            return False
        self.xy = np.asarray(seen.xyz_m[:2], dtype=float).copy()
        self._seen = seen
        self.samples.append(self.xy.copy())
        if self.on_sample is not None:
            self.on_sample(self.arm.now(), self.xy.copy())
        return True
