"""Stroke planning: which pusher, tool tilt, lateral offset and entry push the block furthest
along its side on one IK branch, and the transits between strokes clear of the column.

A stroke goes as far as one tool pose reaches; the next is planned from where the camera sees
the block. The tool comes down over or beside the column, the hand always clear of it
(straight down is free: the boards come down beside the block's faces across the push and the
hand beside the block towards the base, never over it), and the transits between strokes are
checked clear of it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import lru_cache, partial

import numpy as np

from ...errors import UnreachableError
from ...fk_near import fk_many_near
from ...kinematics import fk, fk_many, ik
from ...kinematics import _as_pose
from ...planner_ik import ik_nearest, nearest_each, nearest_row
from ...planning.pick_place import HOME_Q, REACH_MARGIN_M, near_full_stretch
from ...robot import L0_M, L1_M, L2_M, L3_M
from .geometry import (
    PUSHERS,
    TOOL_PTS,
    Stroke,
    cage_max_gap_m,
    cage_room_m,
    hand_clear,
    hand_clear_near,
    lean_away,
    links_high,
    push_height_m,
)
from .params import DEFAULT_PARAMS, SlideParams
from .strategies import Strategy, strategy_for

__all__ = ["plan_stroke", "transit", "transit_clear", "solve", "walk", "raised"]


def solve(T: np.ndarray, q_ref: np.ndarray, params: SlideParams = DEFAULT_PARAMS, same_branch: bool = True,
          margin: bool = True) -> np.ndarray | None:
    """IK nearest q_ref (on its branch, when same_branch), reachable (with the planner's margin
    for sag, when margin: a pose held still, its sag measured, needs none), links clear. (Read
    only: a stroke's planning asks for the same poses again in each pass over its entries.)"""
    T, q_ref = np.asarray(T, dtype=float), np.asarray(q_ref, dtype=float)
    return _solve_cached(T.tobytes(), q_ref.tobytes(), same_branch, margin, params.branch_jump_rad,
                         params.link_clearance_m)


@lru_cache(maxsize=65536)
def _solve_cached(T_b: bytes, q_ref_b: bytes, same_branch: bool, margin: bool, jump_rad: float,
                  link_clearance_m: float) -> np.ndarray | None:
    T, q_ref = np.frombuffer(T_b).reshape(4, 4), np.frombuffer(q_ref_b)
    if margin and near_full_stretch(T):
        return None
    q = ik_nearest(T, q_ref)  # ik(T, q_ref)[0]
    if q is None:
        return None
    # wrap_angle's operations on floats (the same bits), the largest jump first found
    if same_branch and any(abs((a - b + math.pi) % _TWO_PI - math.pi) > jump_rad
                           for a, b in zip(q.tolist(), q_ref.tolist())):
        return None
    if not links_high(q, link_clearance_m):
        return None
    q.flags.writeable = False
    return q


_TWO_PI = 2 * math.pi


def solve_each(T: np.ndarray, q_refs: Sequence[np.ndarray], params: SlideParams = DEFAULT_PARAMS
               ) -> tuple[np.ndarray | None, ...]:
    """solve(T, q_ref, params, same_branch=False) for each of q_refs, the same values, the IK
    solved once (planner_ik.nearest_each), the nearest of each. (Read only, as solve's.)"""
    T = np.asarray(T, dtype=float)
    return _solve_each_cached(T.tobytes(), tuple(np.asarray(q, dtype=float).tobytes() for q in q_refs),
                              params.link_clearance_m)


@lru_cache(maxsize=16384)
def _solve_each_cached(T_b: bytes, q_refs_b: tuple[bytes, ...], link_clearance_m: float) -> tuple[np.ndarray | None, ...]:
    T = np.frombuffer(T_b).reshape(4, 4)
    if near_full_stretch(T):
        return (None,) * len(q_refs_b)
    out, high = [], {}  # links_high of each row once: references often share their nearest
    for found in nearest_each(T, [np.frombuffer(b) for b in q_refs_b]):
        if found is None:
            out.append(None)
            continue
        row, q = found
        if row not in high:
            high[row] = links_high(q, link_clearance_m)
        out.append(q if high[row] else None)
    return tuple(out)


_ZERO_UP = np.zeros(1)  # the lowest of _linspace(0.0, up, 5)
_ZERO_UP.flags.writeable = False


@lru_cache(maxsize=64)
def _linspace(start: float, stop: float, n: int) -> np.ndarray:
    """np.linspace(start, stop, n), read only: planning asks the same few again and again."""
    s = np.linspace(start, stop, n)
    s.flags.writeable = False
    return s


def transit_clear(q_a: np.ndarray, q_b: np.ndarray, column_xy: np.ndarray, top_m: float,
                  clear_m: float = DEFAULT_PARAMS.transit_clear_m, n: int = DEFAULT_PARAMS.transit_samples) -> bool:
    """Does the joint-space move q_a -> q_b keep the hand and the boards clear_m off the column?
    Checked at n samples, and again at more where a tool point moves further than clear_m
    between two: a point cannot then pass the clearance round the column between samples."""
    column_xy = np.asarray(column_xy, dtype=float)
    for _ in range(_RESAMPLES):
        s = _linspace(0.0, 1.0, n)
        samples = q_a + s[:, None] * (q_b - q_a)
        poses = fk_many_near(samples)
        # the poses within rounding first (a fifth of the work): the exact ones only where that is too close to call
        clear = hand_clear_near(poses, column_xy, top_m, TOOL_PTS, clear_m)
        if not (hand_clear(fk_many(samples), column_xy, top_m, TOOL_PTS, clear_m) if clear is None else clear):
            return False
        pts = poses @ TOOL_PTS.T  # (n, 4, points)
        moved = float(np.sqrt(np.max(np.sum(np.diff(pts[:, :3, :], axis=0) ** 2, axis=1)))) if n > 1 else 0.0
        if moved <= clear_m or clear_m <= 0.0:  # (no clearance to keep: the n samples only)
            return True
        n = int(math.ceil((n - 1) * moved / clear_m)) + 1
    return True


#: Passes of transit_clear's resampling: the second's spacing is already within clear_m but
#: where the path bends sharply between the first's samples.
_RESAMPLES = 3


def _upright(q: np.ndarray) -> np.ndarray:
    """q with the shoulder and elbow straight up (base and wrist as they are)."""
    return np.array([q[0], 0.0, 0.0, q[3], q[4], q[5]])


@lru_cache(maxsize=8192)
def _leg_clear(q_a: bytes, q_b: bytes, column_xy: bytes, top_m: float, clear_m: float, n: int) -> bool:
    """transit_clear on arrays passed as bytes: planning a stroke checks the same legs out of
    one configuration (to home, up out of it) for every entry it tries."""
    return transit_clear(np.frombuffer(q_a), np.frombuffer(q_b), np.frombuffer(column_xy), top_m, clear_m, n)


@lru_cache(maxsize=1024)
def _start_clear(q_a: bytes, column_xy: bytes, top_m: float, clear_m: float) -> bool:
    """Is configuration q_a (bytes) itself clear as transit_clear checks its samples? A leg out
    of it is not where it is not: its first sample is q_a (the same values, as 0 * x added)."""
    return hand_clear(fk_many(np.frombuffer(q_a)[None]), np.frombuffer(column_xy), top_m, TOOL_PTS, clear_m)


def transit(q_a: np.ndarray, q_b: np.ndarray, column_xy: np.ndarray, top_m: float,
            params: SlideParams = DEFAULT_PARAMS) -> list[np.ndarray] | None:
    """Configurations of a transit clear of the column: direct, else via home, else up out of
    q_a (shoulder and elbow straight), home, and down into q_b the same way; None if none."""
    col, clear_m, n = np.asarray(column_xy, dtype=float).tobytes(), params.transit_clear_m, params.transit_samples
    if not _start_clear(np.asarray(q_a, dtype=float).tobytes(), col, float(top_m), clear_m):
        return None  # every way's first leg starts at q_a: its first sample is not clear
    for via in ([], [HOME_Q.copy()], [_upright(q_a), HOME_Q.copy(), _upright(q_b)]):
        way = [np.asarray(q, dtype=float) for q in [q_a] + via + [q_b]]
        if all(_leg_clear(u.tobytes(), v.tobytes(), col, float(top_m), clear_m, n) for u, v in zip(way, way[1:])):
            return way[1:]
    return None


def raised(T: np.ndarray, up_m: float) -> np.ndarray:
    """Pose T moved up_m straight up."""
    T = T.copy()
    T[2, 3] += up_m
    return T


def walk(q: np.ndarray, T_to: np.ndarray, params: SlideParams = DEFAULT_PARAMS,
         margin: bool = True) -> np.ndarray | None:
    """The configuration at T_to reached from q along a straight tcp line (same orientation)
    on one IK branch, checked every params.walk_step_m; None when some point of it is not.
    (Read only: a stroke's planning walks the same lines again from the same configurations.)"""
    return _walk_cached(np.asarray(q, dtype=float).tobytes(), np.asarray(T_to, dtype=float).tobytes(), margin,
                        params.walk_step_m, params.branch_jump_rad, params.link_clearance_m)


@lru_cache(maxsize=16384)
def _walk_cached(q_b: bytes, T_to_b: bytes, margin: bool, step_m: float, jump_rad: float,
                 link_clearance_m: float) -> np.ndarray | None:
    q, T_to = np.frombuffer(q_b), np.frombuffer(T_to_b).reshape(4, 4)
    _, (_, _, _, r02, r12, r22) = _as_pose(T_to)  # checked finite, as solve's IK checks each point
    p0 = fk(q)[:3, 3]
    dp = T_to[:3, 3] - p0
    n = max(1, int(math.ceil(float(np.linalg.norm(dp)) / step_m)))
    pts = p0 + (np.arange(1, n + 1) / n)[:, None] * dp  # the points' positions: the loop's k / n, the same bits
    stretched = _stretch_screen(pts, T_to[:3, 2], margin)
    if stretched is None:
        return None  # some point cannot be solved on any branch: the walk fails there or before
    # solve's steps (_solve_cached, same_branch) on floats: each point's pose is T_to's rotation at pts[k]
    R, pi, two_pi = T_to[:3, :3], math.pi, _TWO_PI
    q_l = q.tolist()
    for k, (px, py, pz) in enumerate(pts.tolist()):
        if stretched[k]:
            T_k = np.array(T_to)
            T_k[:3, 3] = pts[k]
            if near_full_stretch(T_k):
                return None
        row = nearest_row(R, px, py, pz, r02, r12, r22, q_l)
        if (row is None or any(abs((a - b + pi) % two_pi - pi) > jump_rad for a, b in zip(row, q_l))
                or not links_high(row, link_clearance_m)):
            return None
        q_l = row
    q = np.array(q_l)
    q.flags.writeable = False
    return q


#: How far the screen's sums may be from near_full_stretch's and _wrist_reach's own (rounding
#: alone, ~1e-16) before a point is left to them [m^2 and cosine].
_SCREEN_TOL = 1e-9
_STRETCH_M = L1_M + L2_M - REACH_MARGIN_M


def _stretch_screen(pts: np.ndarray, z: np.ndarray, margin: bool) -> np.ndarray | None:
    """For a walk's tcp points pts (n, 3) with approach z: None when some point is surely out
    of reach (_wrist_reach) or, where the margin applies (every point but the last without
    margin), surely near full stretch; else, per point, whether solve must still check the
    stretch (False where it surely passes). Only the clear cases are decided here."""
    w = pts - L3_M * z
    w[:, 2] -= L0_M
    d2 = (w * w).sum(axis=1)
    c3 = (d2 - L1_M**2 - L2_M**2) / (2 * L1_M * L2_M)
    if (c3 > 1.0 + 1e-12 + _SCREEN_TOL).any() or (c3 < -1.0 - 1e-12 - _SCREEN_TOL).any():
        return None
    check = np.full(len(pts), margin)
    check[:-1] = True
    far = d2 > _STRETCH_M**2 + _SCREEN_TOL
    if (far & check).any():
        return None
    return check & (d2 >= _STRETCH_M**2 - _SCREEN_TOL)


def _entries(st: Stroke, start_xy: np.ndarray, top_m: float, q_from: np.ndarray, strategy: Strategy,
             gaps: Sequence[float] | None = None, sweep_gap_m: float = 0.0, clear_only: bool = False,
             avoid: frozenset[tuple[str, float]] = frozenset(), lower_lead_m: float = 0.0):
    """(offset, up, gap, lead, q at the top of the entry, q at its foot) of each way the tool can come
    down to push the block at start_xy, best first: from the transit's end (up over the push
    height, side further towards the base; highest first, straight down before sideways, a
    transit from q_from clear of the column) straight down, then in sideways, the hand clear
    of the column all the way; the foot gap off the face, the widest reachable first, none of
    avoid's (pusher name, gap), the cage's leading board clear of blocks under the top that
    stand lower_lead_m ahead of its leading face too."""
    p = strategy.params
    clear_up = max(p.above_m, top_m + p.top_clear_m - push_height_m(st.tilt_rad) - st.high_m)
    facing = math.atan2(start_xy[1], start_xy[0])
    q_refs = [np.array([b, 0.0, 0.0, 0.0, 0.0, 0.0]) for b in strategy.elbow_bases(facing)]
    ups = [clear_up] + [u for u in (*p.entry_ups_m, p.above_m) if u < clear_up]
    offs = [(side, 0.0) for side in p.entry_sides_m] + (
        [(0.0, b) for b in p.heel_backs_m] if st.pusher.name == "heel" else [])
    # clear of lower blocks ahead of the top too, but never below the narrowest gap (its guarded
    # descent stops where it meets them)
    cage_max_gap = cage_max_gap_m(p)
    if strategy.guards_descent and lower_lead_m > 0.0:
        cage_max_gap = max(min(cage_max_gap, cage_room_m() - lower_lead_m - p.column_lead_board_clear_m), p.gap_m)
    for up in ups:
        for off in offs:
            for gap in gaps or strategy.entry_gaps_m:
                if st.pusher.name == "cage" and gap > cage_max_gap + 1e-9:
                    continue  # its leading board would come down on the block's leading edge
                if (off[0] > 0.0 and gap < sweep_gap_m - 1e-9) or (st.pusher.name, gap) in avoid:
                    continue
                foot = start_xy - gap * st.d
                for lead in strategy.entry_leads_m(st, gap, up, top_m, clear_only):
                    entered = replace(st, off_m=off, lead_m=lead)
                    # the hand clear all the way down: its poses differ only in height, and the column's
                    # box has no floor, so the lowest (its points' heights the least, rounding being
                    # monotonic) answers for all; a lead-in's slant moves it only along the push, less
                    # than the box is long, so its two lowest ends answer for it
                    if not hand_clear(entered.approaches(foot, _ZERO_UP), start_xy, top_m, clear_m=p.hand_clear_m) or (
                            lead and not hand_clear(entered.pose(foot), start_xy, top_m, clear_m=p.hand_clear_m)):
                        continue
                    found = None
                    for q_top in solve_each(entered.approach(foot, up), q_refs, p):
                        if q_top is None or transit(q_from, q_top, start_xy, top_m, p) is None:
                            continue
                        q_low = q_top if off == (0.0, 0.0) else walk(q_top, entered.approach(foot, 0.0), p)
                        q_foot = None if q_low is None else walk(q_low, st.pose(foot), p, margin=False)
                        if q_foot is not None:
                            found = off, up, gap, lead, q_top, q_foot
                            break
                    if found is not None:
                        yield found
                        break


def _could_push(st: Stroke, start_xy: np.ndarray, next_xy: np.ndarray, top_m: float, params: SlideParams) -> bool:
    """Are the stroke's first two poses each reachable on some IK branch with the links clear,
    the hand clear of the column? (What plan_stroke needs of any stroke it keeps, checked
    before the costly entries.)"""
    for xy in (start_xy, next_xy):
        T = st.pose(xy)
        if not hand_clear(T, xy, top_m, clear_m=params.hand_clear_m) or near_full_stretch(T):
            return False
        try:
            if not any(links_high(q, params.link_clearance_m) for q in ik(T)):
                return False
        except UnreachableError:
            return False
    return True


def plan_stroke(start_xy: np.ndarray, end_xy: np.ndarray, top_m: float, q_from: np.ndarray,
                sample_m: float | None = None, outwards: Callable[[float], float] | None = None,
                gaps: Sequence[float] | None = None, sweep_gap_m: float = 0.0,
                params: SlideParams = DEFAULT_PARAMS, peek_m: float | None = None,
                clear_only: bool = False, avoid: frozenset[tuple[str, float]] = frozenset(),
                strategy: Strategy | None = None, lower_lead_m: float = 0.0,
                steering_only: bool = False) -> Stroke | None:
    """The stroke that pushes the block from start_xy furthest towards end_xy on one IK branch,
    over both pushers and every tilt and lateral offset the column's strategy allows: the
    entry (_entries), each sample of the stroke, the exit from it (the entry's way, reversed)
    and the look aside reachable with the links clear of the board, the hand clear of the
    column. None when none moves it at all. top_m: the column's height (its strategy:
    strategies.strategy_for); q_from: where the transit to the stroke starts; sample_m: the
    stroke's samples apart (default params.stroke_sample_m) [m]; outwards(s): how far the block
    is steered off the line from start_xy to end_xy, away from the base, when it is s along it
    [m] (default: not at all; the push stays along it); gaps: the entry gaps off the face to
    try (default: the strategy's); sweep_gap_m: the least gap of an entry that moves in sideways;
    peek_m: the look aside after each step (default: the strategy's) [m]; clear_only: only
    entries whose boards pass the block's edge clear of it (Strategy.entry_leads_m); avoid:
    (pusher name, gap) entries not to use (ones that met something on the way down); strategy:
    the column's (default: strategy_for's); lower_lead_m: how far the blocks under a column's
    top stand ahead of it along the push (the cage's leading board comes down clear of them) [m];
    steering_only: only strokes whose board may steer the block in (strategy.steers_in)."""
    p = params
    strategy = strategy_for(top_m, p) if strategy is None else strategy
    span = float(np.linalg.norm(end_xy - start_xy))
    d = (end_xy - start_xy) / span
    lean = lean_away((start_xy + end_xy) / 2, d)
    n = max(1, int(math.ceil(span / (p.stroke_sample_m if sample_m is None else sample_m))))

    steered = np.array([0.0 if outwards is None else outwards(min(1.0, k / n) * span) for k in range(n + 1)])
    # A board that may not steer the block in (strategy.steers_in) does not (execute.Slider), and
    # such a stroke ends where that leaves it column_lag_m out of its way.
    kept = steered[0] + np.r_[0.0, np.cumsum(np.maximum(np.diff(steered), 0.0))]
    too_far = np.flatnonzero(kept - steered > p.column_lag_m)
    kept_last = min(n, int(too_far[0]) - 1) if too_far.size else n

    def along(k: int, out: np.ndarray) -> np.ndarray:  # the block's centre k samples into the stroke
        return start_xy + min(1.0, k / n) * (end_xy - start_xy) + out[k] * lean[:2]

    peek = strategy.peek_m if peek_m is None else peek_m
    best: Stroke | None = None
    for group in strategy.lateral_groups:
        for pusher in PUSHERS.values():
            for tilt in strategy.pusher_tilts_rad(pusher):
                for lat, high in group:
                    st = Stroke(pusher, tilt, lat, d, lean, end_xy, np.zeros(6), high_m=high)
                    steers = strategy.steers_in(st, start_xy)
                    if steering_only and not steers:
                        continue
                    out, last = (steered, n) if steers else (kept, kept_last)
                    if last < 1 or not strategy.contact_ok(st, start_xy) or not _could_push(
                            st, start_xy, along(1, out), top_m, p):
                        continue
                    entries = _entries(st, start_xy, top_m, q_from, strategy, gaps, sweep_gap_m, clear_only, avoid,
                                       lower_lead_m)
                    # a stroke cut short (last < n) that could not beat the best even to its end is
                    # followed only as far as the break below needs (does it move the block at all)
                    upto = last if best is None or last == n or last / n > float(
                        (best.end_xy - start_xy) @ d) / span + 1e-9 else 1
                    for tries, (off, up, gap, lead, q_top, q) in enumerate(entries, 1):
                        k = _reach(st, replace(st, off_m=off, lead_m=lead), q, up, peek, top_m, upto,
                                   partial(along, out=out), p)
                        if k >= 1 and (best is None or k / n > float((best.end_xy - start_xy) @ d) / span + 1e-9):
                            best = Stroke(pusher, tilt, lat, d, lean, along(k, out), q_top, gap, up, off, high, peek_m,
                                          lead)
                        if best is not None and k == n:
                            return best
                        if k >= 1 or tries == strategy.entries_per_pose:
                            break  # the next entries of a tool pose only while it gets nowhere (a wide
                            # gap's may be on a bad branch), as many as the strategy allows
        if best is not None and float((best.end_xy - start_xy) @ d) >= strategy.narrow_first_m:
            return best
    return best


def _reach(st: Stroke, entered: Stroke, q: np.ndarray | None, up: float, peek: float, top_m: float, last: int,
           along: Callable[[int], np.ndarray], params: SlideParams) -> int:
    """How many samples (at most last) the stroke pushes the block from its entry's foot q on
    one IK branch, each with the hand clear of the column, the way out (the entry ``entered``
    reversed, from up over it) and the look aside (peek [m]) reachable; -1 when none."""
    k = -1
    while q is not None and k < last:
        at = along(k + 1)
        T_at = st.pose(at)
        q_next = solve(T_at, q, params) if hand_clear(T_at, at, top_m, clear_m=params.hand_clear_m) else None
        back = at - params.gap_m * st.d
        if q_next is not None:
            q_out = walk(q_next, entered.approach(back, 0.0), params) if entered.off_m != (0.0, 0.0) else q_next
            # the look aside (a short walk) before the way out (a long one): either fails the sample
            if (q_out is None or (peek and walk(q_next, st.pose(back, 0.0, peek), params) is None)
                    or walk(q_out, entered.approach(back, up), params) is None):  # the way out
                q_next = None
        if q_next is not None:
            k += 1
        q = q_next
    return k
