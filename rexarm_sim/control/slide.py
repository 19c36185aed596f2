"""Sliding a block (or a stack) along straight board lines by pushing it, watched by the camera.

Why push and not grip: the path's corners are 283 mm from the base, and a cube square to the
board axes can only be gripped with the closing axis on a face normal, so the approach can
lean only perpendicular to that axis, never radially; at a corner that leaves the wrist
centre ~7 mm past the arm's reach at every tilt. A push needs less: one flat board square
against the block's trailing face. Two pushers cover a whole side of the square:

- "cage": the block between the open boards, the trailing board's inner face on it; the tcp
  sits 11 mm ahead of the block, which reaches the side's far-off start corner;
- "heel": the gripper behind the block, the leading board's outer face on it; the tcp sits
  53 mm behind, which reaches the side's end corner.

Either way the tool leans away from the base, perpendicular to the push, and keeps its world
orientation for the whole stroke (tcp lines, trajectory.plan_line), its boards a few mm above
the board: the block is never lifted and the board square on its face keeps it from turning;
a stack is pushed at its two lower blocks. A stroke goes as far as one tool pose reaches
(plan_stroke), then the next is planned from where the camera sees the block; the tool comes
down over or beside the column, the hand always clear of it, and transits between strokes
are checked clear of it. The hand stays beside the block, so the camera sees its top: the
slide goes in steps of at most STEP_M with a look after each (for a single block with the
tool moved aside, its hand's plate would merge with the block's top in the depth image), and
the block's camera position is the path sample and where the next step starts from. A step
whose line, or the way back onto the block or out from it, would leave the IK branch where
the camera sees the block ends the stroke; the next one goes on from there.

A tall column (a stack) needs more. Mid-side, 200 mm from the base, the arm facing the block
runs into its elbow limit (107 deg) before its hand is clear of the column, so a tall
column's strokes may also reach over the arm's back (elbow limit -116 deg), lean up to a
level approach (80-90 deg), or raise the board by up to 20 mm as long as it still touches
the face below TALL_CONTACT_BELOW_M (pushed only higher, the stack tips or its upper blocks
slide off the bottom one); and the column is steered up to BOW_M outwards mid-side, each
stroke planned along that steering. Dragged in towards the base by a board that covers only
the base side of its face, the column turns (the off-centre push turns it the same way):
only a board that spans the face (spans_face) steers it in; the others leave it where it
drifts. Its lower blocks (the ones pushed) creep ahead of its top by ~0.2 mm a step (on each
push the column tips forward ~0.3 deg and the top slips back on the middle block) and are
dragged outwards by the bow: by the end of a side they stand up to ~9 mm outwards of the top,
which is towards the next side's pusher. So every side but the last ends CORNER_INSET_M
inside its corner, from where the next side's first stroke (the cage at the far corner)
reaches an entry gap of CORNER_ENTRY_GAPS_M, clear of the lower blocks, where a 4 mm one
would sweep them off the column as it moves in sideways.

Known limit: the drift itself is not removed, only allowed for. Pushed by a rigid board the
same way the column keeps together (diagnostics.push_shear: 0.3 mm over 200 mm), so it comes
from the servo-driven board: the boards' friction (1.0) dragging the face accounts for ~40 %
of it along the push and most of it outwards (at 0.3, 3.1 and 0.6 mm instead of 5.1 and 3.2
over the first side), the column's tipping and stick-slip on each push for the rest. A board
turned 2 deg, its foot ahead, a push line descending 1.5-3 mm, and a board kept on the face
through the look each left it as it was or worse. Rehearsed over 20 seeds, every stack gets
round the square, in 183-211 s of the event's 240 s; the margin against the lower blocks is
a few mm. The drift grows as the blocks' friction falls: with it 10 % lower (0.54) 7 of 10
seeds get round, 25 % lower 3 of 5 (without STALL_STEP_M 2 of 5 and 0 of 5).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from itertools import product

import numpy as np

from ..arm.guard import offset_within_guard
from ..arm.base import Arm
from ..errors import PlanningError, UnreachableError
from ..kinematics import fk, fk_frames, fk_many, ik, wrap_angle
from ..perception.detect import Detection
from ..planning.grasps import BOARD_CLEARANCE_M, BOARD_HALF_M, HAND_BEHIND_TCP_M, HAND_BOX_HALF_X_M, HAND_HALF_M
from ..planning.pick_place import HOME_Q, near_full_stretch
from ..trajectory import Trajectory, plan_line, plan_segment
from ..workcell import BLOCK_SIZE_M
from .follow import follow
from .pace import scaled
from .skills import HOLD_ITERATIONS, HOLD_MAX_CORRECTION_RAD, HOLD_SPEED_RAD_S, HOLD_TOL_RAD, HOLD_WAIT_S

__all__ = [
    "Slide", "Pusher", "PUSHERS", "Stroke", "Slider", "push_pose", "push_height_m", "plan_stroke", "hand_clear",
    "transit", "track", "max_gap_m", "peek_m", "STEP_M", "PUSH_M_S",
]

#: Longest push between two looks [m]: the scorer reads samples more than 40 mm apart as a
#: lift, so a step plus the camera's error must stay well under that.
STEP_M = 0.025
#: Peak tcp speed of a push step [m/s]: a 25 mm step takes 0.6 s, peak acceleration
#: 0.4 m/s^2, far below what the blocks' friction (0.6 g) holds a stack against.
PUSH_M_S = 0.06
#: A side's push stops this short of its end corner [m]: the corner counts within 20 mm, and
#: the next side's first push (the block beyond the corner's 283 mm) is then within reach. The
#: cage reaches that push only for a block a few mm outwards of the side at most (at 5.5 mm
#: short of the corner, up to 3 mm out; at 12 mm short, 5 mm): the push may stop up to ARRIVE_M
#: short or run on ~2.5 mm, and the block ends 1-3.5 mm outwards. At 8 mm, one of 20 rehearsals
#: stopped 5.5 mm short, 3.4 mm out, and the next side had no push.
CORNER_CUT_M = 0.012
#: ... a tall column's, this short, and it counts as there within TALL_ARRIVE_M [m]: nearer the
#: base, the next side's first entry can come down further off the face (a lower block may
#: stand a few mm behind the top), and the heel's last steps at the corner move it little.
TALL_CORNER_CUT_M = 0.010
TALL_ARRIVE_M = 0.006
#: A stroke ends when the block is this close to its end along the push [m] ...
ARRIVE_M = 0.004
#: ... or, a tall column's stroke that ends short of its side's end, this close [m]: there the
#: tool reaches no further and its last small steps (lagging the line) move it little.
SHORT_ARRIVE_M = 0.007
#: ... or after MAX_STALLS steps in a row moved it less than MIN_PROGRESS_M; a step pushes at
#: least MIN_STEP_M (less is lost in the tool's lag) [m]. A stroke that moves the block less
#: than that fails the slide, unless the block already stands within CORNER_NEAR_M of a corner
#: on the way (the corner counts within 20 mm): the next side goes on from there.
CORNER_NEAR_M = 0.017
MAX_STALLS = 2
MIN_PROGRESS_M = 0.0015
MIN_STEP_M = 0.008
#: After a step that moved the block less than MIN_PROGRESS_M, the next one goes this much
#: further [m]. Where a tall column's top lags its lower blocks (they drift ahead of it, and
#: the board pushes them), a step that ends the board where the top should be moves the top
#: no further: without this, the blocks' friction 10 % lower (0.54) stalled 3 of 5 seeds
#: 18 mm short of the first corner.
STALL_STEP_M = 0.005
#: Wait after each push line, the tool finishing its last mm [s].
PUSH_SETTLE_S = 0.15
#: The pusher backs off this far from the block's face before each look [m].
GAP_M = 0.004
#: It comes down this far off the face, the first that is reachable (then closes the gap in the
#: first step) [m]: coming down, the tool lags its line by a few mm.
ENTRY_GAPS_M = (0.012, 0.008, GAP_M)
#: ... and off a tall column's, whose lower blocks may stand a few mm off its top's line (the
#: camera sees only the top) [m].
TALL_ENTRY_GAPS_M = (0.016, 0.012, 0.010, 0.008, GAP_M)
#: ... and, where the first stroke of a side can, off a tall column that has just turned a
#: corner [m]: its lower blocks drift up to ~9 mm outwards of its top over a side (_bow), and
#: outwards of the side before is towards the next side's pusher.
CORNER_ENTRY_GAPS_M = (0.016, 0.012)
#: ... and, from the second corner on, where a stroke can, a tall column's entry that moves in
#: sideways comes down at least this far off the face [m]: its board sweeps along the face's
#: plane, and the lower blocks, by then standing up to ~9 mm behind the top (dragged outwards
#: over the side before), would be swept sideways off the column.
SWEEP_GAP_M = 0.008
#: ... and every stroke of a tall column's side from the second corner on tries these first,
#: straight down included [m]: the lower blocks still stand a few mm behind the top after the
#: first stroke (4 mm in one rehearsal, where a board coming down 4 mm off the top's face landed
#: on the bottom block's edge and the column fell; 7 mm in another, where an 8 mm entry did).
SWEPT_SIDE_GAPS_M = (0.016, 0.012, 0.010)
#: The tool comes down to a stroke, and rises after it, from at least this high above its
#: push height [m], and from high enough that the tcp is COLUMN_CLEAR_M above the column's top
#: (the tilted boards reach 28 mm below the tcp): the transit between strokes then passes over
#: the column. Straight down is free: the boards come down beside the block's faces across
#: the push and the hand beside the block towards the base (lateral offset >= 0), never over it.
ABOVE_M = 0.04
COLUMN_CLEAR_M = 0.045
#: Where straight down from over the column is out of reach, the tool comes down this much
#: further towards the base, beside the column, and moves in sideways [m].
SIDES_M = (0.0, 0.03, 0.045, 0.06)
#: Where no stroke's transit starts clear of the column from where the last one left the tool
#: (its exit, beside the column), the tool first rises by the first of these that has one [m].
RISES_M = (0.04, 0.07)
#: Near the base, where rising or moving towards it folds the elbow past its limit, the heel
#: comes down this far behind the block (its hand then clears the column) and moves in [m].
BACKS_M = (0.04,)
#: Before each look the tool backs off GAP_M and moves this much further towards the base [m]:
#: next to the block, the hand's plate (taller than a block) merges with its top in the depth
#: image and the detector misses it.
PEEK_M = 0.016
#: A column whose top is higher than this stands clear above the hand: no need to look aside.
PEEK_BELOW_M = 0.08
#: A tall column is steered up to BOW_M outwards of a side's line (the scorer allows 30 mm),
#: ramping over BOW_RAMP_M from BOW_END_M off each corner [m]: mid-side it keeps the folded
#: arm's elbow off its limit; at the corners (283 mm out) the arm reaches only a column a few
#: mm further out than the corner, and the column lags the steering by ~10 mm. One up to
#: BOW_SLACK_M further out than its bow is left there [m].
BOW_M = 0.024
BOW_RAMP_M = 0.12
BOW_END_M = 0.06
BOW_SLACK_M = 0.003
#: ... and every side but the last is steered this far inwards of its end corner (the corner
#: counts within 20 mm) [m]: the next side's first stroke, the cage at the far corner, then
#: reaches a wide entry gap.
CORNER_INSET_M = 0.008
#: A board on the base side of a tall column's face does not steer it in (it would turn it);
#: a stroke with one ends where the column would be LAG_M further out than its way [m].
LAG_M = 0.008
#: Sideways correction per step, as a fraction of the step: the board's friction (1.0)
#: carries the block with it, which brings a block drifting off the side's line back.
STEER = 0.4
#: A block seen further than this from where a step should have left it is not the one moved.
TRACK_RADIUS_M = 0.030
#: Peak joint speed of the transits between strokes [rad/s]: half the pick-and-place one, so
#: the arm tracks the path checked clear of the column.
TRANSIT_RAD_S = 2.5
#: Speed of the moves into and out of a stroke, and down to it [m/s].
ENTER_M_S = 0.10
DOWN_M_S = 0.08
#: ... and of the rises and descents well above the board [m/s].
RISE_M_S = 0.20
#: A line at one of these speeds that would turn a joint too far between two samples goes at
#: the slower one instead [m/s].
_SLOWER_M_S = {RISE_M_S: ENTER_M_S, DOWN_M_S: 0.05}
#: How many looks in a row may miss the block before the slide gives up.
MAX_MISSES = 2
#: Board half-thickness and the card pad on the +x board (rexarm.xml): the boards' inner
#: faces of the open gripper are at -30 mm and +26 mm along the tcp x axis, the outer faces
#: at -34 and +34 mm.
_OPEN_INNER_MINUS_M = 0.030
_OPEN_INNER_PLUS_M = 0.026
#: The cage's leading board comes down at least this far ahead of the block's leading face [m]:
#: a stack's upper blocks may stand a few mm ahead of its bottom one.
CAGE_LEAD_CLEAR_M = 0.006
_OUTER_PLUS_M = 0.034
_H = BLOCK_SIZE_M / 2
_CAGE_MAX_GAP_M = _OPEN_INNER_MINUS_M + _OPEN_INNER_PLUS_M - BLOCK_SIZE_M - CAGE_LEAD_CLEAR_M


@dataclass(frozen=True)
class Slide:
    """Slide the column whose top is ``block`` through ``path_m`` ((x, y) of its centre [m],
    the first point where it stands now) without lifting or turning it."""

    block: Detection
    path_m: tuple[tuple[float, float], ...]
    label: str = ""


@dataclass(frozen=True)
class Pusher:
    """A flat face of the open gripper square to the push: where the tcp sits along the push
    direction from the block's centre, when that face touches the block's trailing face [m],
    and the tool tilts from straight down it may use [rad], in order of preference (steep
    tilts keep the hand low beside the block rather than over it)."""

    name: str
    tcp_ahead_m: float
    tilts_rad: tuple[float, ...]


_STEEP_FIRST = tuple(math.radians(a) for a in (75, 70, 65, 60, 55, 50, 45, 40, 35, 30))
PUSHERS = {
    "cage": Pusher("cage", _OPEN_INNER_MINUS_M - _H, _STEEP_FIRST),
    "heel": Pusher("heel", -(_OUTER_PLUS_M + _H), _STEEP_FIRST),
}

#: Lateral offsets of the tcp towards the base [m] tried for a stroke, in order of preference.
#: A tall column also gets a wider one: near the base its hand must stay clear of the column.
_LATERALS_M = (0.008, 0.014, 0.0)
_TALL_LATERALS_M = _LATERALS_M + (0.026,)
#: ... used only where no narrower one pushes it this far [m] (plan_stroke).
NARROW_FIRST_M = 0.04
#: A tall column is also pushed from tilts steeper than a single block's, up to a level
#: approach (the hand beside the block's foot), and with the boards raised by these [m]:
#: mid-side, 200 mm from the base, a raised tool's wrist is further from the shoulder and the
#: elbow stays inside its limit (as long as the board still reaches TALL_CONTACT_BELOW_M).
_TALL_TILTS_RAD = tuple(math.radians(a) for a in (80, 85, 90))
_TALL_HIGHS_M = (0.0, 0.01, 0.02)
#: For a tall column plan_stroke tries up to this many entries of a tool pose that gets nowhere.
_TALL_ENTRIES = 3
#: The board on a tall column's trailing face must reach this low on it [m]: the stack tips
#: forward when it is pushed only above 31 mm (the blocks' friction 0.6 times that height
#: over the 18.8 mm half width), and a push mostly on the middle block shears it off the bottom one.
TALL_CONTACT_BELOW_M = 0.020
#: A board dragging a tall column sideways towards the base reaches this close to both side
#: edges of its face [m] (spans_face).
SPAN_TOL_M = 0.004
#: Points of the pushing board's face, in its plane (tcp y, z) [m].
_FACE_PTS = np.array([(y, z) for y in np.linspace(-BOARD_HALF_M, BOARD_HALF_M, 21) for z in np.linspace(-BOARD_HALF_M, BOARD_HALF_M, 21)])
#: Beside a single block the cage stays steep: below 50 deg its hand comes over the block's
#: top and hides it from the camera, and the off-centre board turns it.
_LOW_CAGE_MIN_TILT_RAD = math.radians(50)


def peek_m(top_m: float) -> float:
    """How far the tool moves aside for a look at a column top_m high [m]."""
    return PEEK_M if top_m < PEEK_BELOW_M else 0.0


def _lean(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Horizontal unit vector perpendicular to the push d, pointing away from the base at xy."""
    n = np.array([-d[1], d[0], 0.0])
    return n if n[:2] @ xy >= 0 else -n


def push_height_m(tilt_rad: float) -> float:
    """tcp height with the tilted boards' lowest corner BOARD_CLEARANCE_M above the board."""
    return BOARD_CLEARANCE_M + BOARD_HALF_M * (math.cos(tilt_rad) + math.sin(tilt_rad))


def push_pose(block_xy: np.ndarray, d: np.ndarray, pusher: Pusher, tilt_rad: float, lateral_m: float,
              lean: np.ndarray | None = None) -> np.ndarray:
    """T_world_tcp with the pusher's face on the trailing face of the block centred at
    block_xy, pushing along the horizontal unit vector d: closing axis along d, approach tilted
    by tilt_rad from straight down towards ``lean`` (default: away from the base), the tcp
    lateral_m towards the base from the block's centre line."""
    # Written out in floats, the same operations as on arrays (the "- c * 0.0" and "+ 0.0"
    # terms keep the arrays' signed zeros), so the same values: stroke planning builds
    # ~2 x 10^5 of these a slide.
    dx, dy = float(d[0]), float(d[1])
    nx, ny, nz = np.asarray(_lean(np.asarray(block_xy), d) if lean is None else lean, dtype=float).tolist()
    s, c = math.sin(tilt_rad), math.cos(tilt_rad)
    zx, zy, zz = s * nx - c * 0.0, s * ny - c * 0.0, s * nz - c * 1.0
    ahead, h = pusher.tcp_ahead_m, push_height_m(tilt_rad)
    bx, by = float(block_xy[0]), float(block_xy[1])
    return np.array([
        # x = d, y = z x d (d is horizontal), z, position
        [dx, -zz * dy, zx, bx + ahead * dx - lateral_m * nx + 0.0],
        [dy, zz * dx, zy, by + ahead * dy - lateral_m * ny + 0.0],
        [0.0, zx * dy - zy * dx, zz, 0.0 + ahead * 0.0 - lateral_m * nz + h],
        [0.0, 0.0, 0.0, 1.0],
    ])


#: Largest joint change between neighbouring poses of one stroke [rad]: more is another IK
#: branch, which the arm would swing to through the block.
_BRANCH_JUMP_RAD = math.radians(25.0)


def _solve(T: np.ndarray, q_ref: np.ndarray, same_branch: bool = True, margin: bool = True) -> np.ndarray | None:
    """IK nearest q_ref (on its branch, when same_branch), reachable (with the planner's margin
    for sag, when margin: a pose held still, its sag measured, needs none), links clear. (Read
    only: a stroke's planning asks for the same poses again in each pass over its entries.)"""
    T, q_ref = np.asarray(T, dtype=float), np.asarray(q_ref, dtype=float)
    return _solve_cached(T.tobytes(), q_ref.tobytes(), same_branch, margin)


@lru_cache(maxsize=65536)
def _solve_cached(T_b: bytes, q_ref_b: bytes, same_branch: bool, margin: bool) -> np.ndarray | None:
    T, q_ref = np.frombuffer(T_b).reshape(4, 4), np.frombuffer(q_ref_b)
    if margin and near_full_stretch(T):
        return None
    try:
        q = ik(T, q_ref)[0]
    except UnreachableError:
        return None
    if same_branch and np.max(np.abs(wrap_angle(q - q_ref))) > _BRANCH_JUMP_RAD:
        return None
    if not links_high(q):
        return None
    q.flags.writeable = False
    return q


@dataclass(frozen=True)
class Stroke:
    """One push: pusher, tool tilt [rad] and lateral offset [m], direction d, lean (the unit
    vector the approach tilts towards), where the block's centre should end (x, y) [m], the
    IK at the top of the entry (where the transit ends), and how the tool comes down (gap off
    the face, height and offset of the entry's top)."""

    pusher: Pusher
    tilt_rad: float
    lateral_m: float
    d: np.ndarray
    lean: np.ndarray
    end_xy: np.ndarray
    q_entry: np.ndarray
    gap_m: float = GAP_M
    up_m: float = ABOVE_M  # entry and exit: this high above the push height,
    off_m: tuple[float, float] = (0.0, 0.0)  # ... moved this far (towards the base, back along d)
    high_m: float = 0.0  # the push itself this high above push_height_m (a tall column only)

    def approach(self, xy: np.ndarray, up_m: float) -> np.ndarray:
        """The entry's (and exit's) pose for the block at xy: up_m up and moved by off_m."""
        return self.pose(xy - self.off_m[1] * self.d, up_m, self.off_m[0])

    def approaches(self, xy: np.ndarray, ups_m: np.ndarray) -> np.ndarray:
        """approach(xy, up) for each of ups_m, as (N, 4, 4) (the same values)."""
        T = push_pose(xy - self.off_m[1] * self.d, self.d, self.pusher, self.tilt_rad, self.lateral_m + self.off_m[0],
                      self.lean)
        Ts = np.repeat(T[None], len(ups_m), axis=0)
        Ts[:, 2, 3] += self.high_m + np.asarray(ups_m, dtype=float)
        return Ts

    def pose(self, xy: np.ndarray, up_m: float = 0.0, side_m: float = 0.0) -> np.ndarray:
        """The tool on the block at xy, raised by up_m, moved side_m further towards the base."""
        T = push_pose(xy, self.d, self.pusher, self.tilt_rad, self.lateral_m + side_m, self.lean)
        T[2, 3] += self.high_m + up_m
        return T


#: The hand's collision box in the tcp frame (rexarm.xml): 84 x 44 mm across the boards'
#: plane, 24-44 mm behind the tcp; a grid of its points [m].
_HAND_PTS = np.array([[x, y, -z, 1.0] for x in (-HAND_BOX_HALF_X_M, 0.0, HAND_BOX_HALF_X_M) for y in (-HAND_HALF_M, 0.0, HAND_HALF_M)
                      for z in (HAND_BEHIND_TCP_M + 0.02, HAND_BEHIND_TCP_M + 0.01, HAND_BEHIND_TCP_M)])
#: ... and the open boards' (40 x 40 mm, centre planes 32 mm either side of the tcp).
_TOOL_PTS = np.vstack([_HAND_PTS, [[x, y, z, 1.0] for x in (-0.032, 0.032) for y in (-0.02, 0.0, 0.02) for z in (-0.02, 0.0, 0.02)]])
#: The hand keeps this clear of the column's sides and top, and the whole tool in a transit [m].
HAND_CLEAR_M = 0.005
TRANSIT_CLEAR_M = 0.012
#: In a push the elbow, the wrist centre and the middle of both arm links stay this high
#: above the board [m] (their servos are ~40 mm wide).
LINK_CLEARANCE_M = 0.04
# The slide keeps these point models of the tool and the links, not the planner's clearance of
# the arm's geoms (planning/clearance.py): its strokes were found under them, and the geoms'
# exact clearance changes which strokes it picks (some then fail on a 3-stack); moving it onto
# the geoms belongs with choosing its strokes anew.


def links_high(q: np.ndarray) -> bool:
    """Are the elbow, the wrist centre and the middle of both links at q LINK_CLEARANCE_M above the board?"""
    f = fk_frames(q, last=4)
    pts = (f[2][:3, 3], f[4][:3, 3], 0.5 * (f[1][:3, 3] + f[2][:3, 3]), 0.5 * (f[2][:3, 3] + f[4][:3, 3]))
    return all(p[2] > LINK_CLEARANCE_M for p in pts)


def hand_clear(T: np.ndarray, column_xy: np.ndarray, top_m: float, pts: np.ndarray = _HAND_PTS,
               clear_m: float = HAND_CLEAR_M) -> bool:
    """Are these tool points (default: the hand; the boards come down beside the block's
    faces by design) at tcp pose T (or at each of a stack of poses, (N, 4, 4)) clear of a
    column square to the board axes at column_xy, top_m high?"""
    p = T @ pts.T  # (..., 4, points)
    reach = _H + clear_m
    inside = ((np.abs(p[..., 0, :] - column_xy[0]) < reach) & (np.abs(p[..., 1, :] - column_xy[1]) < reach)
              & (p[..., 2, :] < top_m + clear_m))
    return not bool(inside.any())


def transit_clear(q_a: np.ndarray, q_b: np.ndarray, column_xy: np.ndarray, top_m: float, n: int = 24) -> bool:
    """Does the joint-space move q_a -> q_b keep the hand and the boards off the column?"""
    s = np.linspace(0.0, 1.0, n)
    return hand_clear(fk_many(q_a + s[:, None] * (q_b - q_a)), column_xy, top_m, _TOOL_PTS, TRANSIT_CLEAR_M)


def _upright(q: np.ndarray) -> np.ndarray:
    """q with the shoulder and elbow straight up (base and wrist as they are)."""
    return np.array([q[0], 0.0, 0.0, q[3], q[4], q[5]])


@lru_cache(maxsize=8192)
def _leg_clear(q_a: bytes, q_b: bytes, column_xy: bytes, top_m: float) -> bool:
    """transit_clear on arrays passed as bytes: planning a stroke checks the same legs out of
    one configuration (to home, up out of it) for every entry it tries."""
    return transit_clear(np.frombuffer(q_a), np.frombuffer(q_b), np.frombuffer(column_xy), top_m)


def transit(q_a: np.ndarray, q_b: np.ndarray, column_xy: np.ndarray, top_m: float) -> list[np.ndarray] | None:
    """Configurations of a transit clear of the column: direct, else via home, else up out of
    q_a (shoulder and elbow straight), home, and down into q_b the same way; None if none."""
    col = np.asarray(column_xy, dtype=float).tobytes()
    for via in ([], [HOME_Q.copy()], [_upright(q_a), HOME_Q.copy(), _upright(q_b)]):
        way = [np.asarray(q, dtype=float) for q in [q_a] + via + [q_b]]
        if all(_leg_clear(u.tobytes(), v.tobytes(), col, float(top_m)) for u, v in zip(way, way[1:])):
            return way[1:]
    return None


def _raised(T: np.ndarray, up_m: float) -> np.ndarray:
    """Pose T moved up_m straight up."""
    T = T.copy()
    T[2, 3] += up_m
    return T


def _walk(q: np.ndarray, T_to: np.ndarray, step_m: float = 0.01, margin: bool = True) -> np.ndarray | None:
    """The configuration at T_to reached from q along a straight tcp line (same orientation)
    on one IK branch, checked every step_m; None when some point of it is not."""
    T = fk(q)
    p0, p1 = T[:3, 3], T_to[:3, 3]
    n = max(1, int(math.ceil(float(np.linalg.norm(p1 - p0)) / step_m)))
    for k in range(1, n + 1):
        T_k = T_to.copy()
        T_k[:3, 3] = p0 + (k / n) * (p1 - p0)
        q = _solve(T_k, q, margin=margin or k < n)
        if q is None:
            return None
    return q


def _entries(st: Stroke, start_xy: np.ndarray, top_m: float, q_from: np.ndarray, gaps: Sequence[float] | None = None,
             sweep_gap_m: float = 0.0):
    """(offset, up, gap, q at the top of the entry, q at its foot) of each way the tool can come
    down to push the block at start_xy, best first: from the transit's end (up over the push
    height, side further towards the base; highest first, straight down before sideways, a
    transit from q_from clear of the column) straight down, then in sideways, the hand clear
    of the column all the way; the foot gap off the face, the widest reachable first."""
    clear_up = max(ABOVE_M, top_m + COLUMN_CLEAR_M - push_height_m(st.tilt_rad) - st.high_m)
    facing = math.atan2(start_xy[1], start_xy[0])
    # A tall column is also pushed reaching over the arm's back (elbow limit -116 deg, not
    # 107 deg): mid-side, where the folded arm facing the block runs into its elbow limit.
    q_refs = [np.array([b, 0.0, 0.0, 0.0, 0.0, 0.0]) for b in ((facing, facing + math.pi) if top_m >= PEEK_BELOW_M else (facing,))]
    ups = [clear_up] + [u for u in (0.10, 0.08, 0.06, ABOVE_M) if u < clear_up]
    offs = [(side, 0.0) for side in SIDES_M] + ([(0.0, b) for b in BACKS_M] if st.pusher.name == "heel" else [])
    for up in ups:
        for off in offs:
            sto = replace(st, off_m=off)
            for gap in gaps or (TALL_ENTRY_GAPS_M if top_m >= PEEK_BELOW_M else ENTRY_GAPS_M):
                if st.pusher.name == "cage" and gap > _CAGE_MAX_GAP_M + 1e-9:
                    continue  # its leading board would come down on the block's leading edge
                if off[0] > 0.0 and gap < sweep_gap_m - 1e-9:
                    continue
                foot = start_xy - gap * st.d
                if not hand_clear(sto.approaches(foot, np.linspace(0.0, up, 5)), start_xy, top_m):
                    continue
                for q_ref in q_refs:
                    q_top = _solve(sto.approach(foot, up), q_ref, same_branch=False)
                    if q_top is None or transit(q_from, q_top, start_xy, top_m) is None:
                        continue
                    q_low = q_top if off == (0.0, 0.0) else _walk(q_top, sto.approach(foot, 0.0))
                    q_foot = None if q_low is None else _walk(q_low, st.pose(foot), margin=False)
                    if q_foot is not None:
                        yield off, up, gap, q_top, q_foot
                        break


def _could_push(st: Stroke, start_xy: np.ndarray, next_xy: np.ndarray, top_m: float) -> bool:
    """Are the stroke's first two poses each reachable on some IK branch with the links clear,
    the hand clear of the column? (What plan_stroke needs of any stroke it keeps, checked
    before the costly entries.)"""
    for xy in (start_xy, next_xy):
        T = st.pose(xy)
        if not hand_clear(T, xy, top_m) or near_full_stretch(T):
            return False
        try:
            if not any(links_high(q) for q in ik(T)):
                return False
        except UnreachableError:
            return False
    return True


def _face_contact(st: Stroke, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lateral offsets from the centre line (towards the lean) and heights of the stroke's
    board points on the plane of the trailing face of the block centred at xy [m]."""
    T = st.pose(xy)
    p = T[:3, 3] + _FACE_PTS @ T[:3, 1:3].T
    return (p[:, :2] - xy) @ st.lean[:2], p[:, 2]


def spans_face(st: Stroke, xy: np.ndarray, below_m: float = 2 * BLOCK_SIZE_M) -> bool:
    """Does the stroke's board reach within SPAN_TOL_M of both side edges of the trailing face
    (below below_m)? Only then can it hold the block square when it drags it sideways: the
    sideways friction on the face turns the block, and only a board pressed near the edge it
    turns away from holds it back."""
    lateral, z = _face_contact(st, xy)
    lateral = lateral[z <= below_m]
    return bool(lateral.size) and lateral.min() <= -_H + SPAN_TOL_M and lateral.max() >= _H - SPAN_TOL_M


def contact_low_m(st: Stroke, xy: np.ndarray) -> float:
    """Height of the lowest point where the stroke's board covers the trailing face of the
    block centred at xy (1 mm inside its edges) [m]; inf when it misses the face."""
    lateral, z = _face_contact(st, xy)
    on = np.abs(lateral) <= _H - 0.001
    return float(z[on].min()) if on.any() else math.inf


def plan_stroke(start_xy: np.ndarray, end_xy: np.ndarray, top_m: float, q_from: np.ndarray,
                sample_m: float = 0.01, outwards: Callable[[float], float] | None = None,
                gaps: Sequence[float] | None = None, sweep_gap_m: float = 0.0) -> Stroke | None:
    """The stroke that pushes the block from start_xy furthest towards end_xy on one IK branch
    (the arm facing the block: reaching over its back the wrist servos sag several degrees;
    a tall column may also be pushed so, see _entries):
    over both pushers and every tilt and lateral offset, the entry (_entries), each sample of
    the stroke, the exit from it (the entry's way, reversed) and the look aside reachable with
    the links clear of the board, the hand clear of the column. None when none moves it at
    all. top_m: the column's height; q_from: where the transit to the stroke starts;
    outwards(s): how far the block is steered off the line from start_xy to end_xy, away
    from the base, when it is s along it [m] (default: not at all; the push stays along it);
    gaps: the entry gaps off the face to try (default: _entries'); sweep_gap_m: the least gap
    of an entry that moves in sideways."""
    span = float(np.linalg.norm(end_xy - start_xy))
    d = (end_xy - start_xy) / span
    lean = _lean((start_xy + end_xy) / 2, d)
    n = max(1, int(math.ceil(span / sample_m)))

    tall = top_m >= PEEK_BELOW_M
    steered = np.array([0.0 if outwards is None else outwards(min(1.0, k / n) * span) for k in range(n + 1)])
    # A board that covers only the base side of a tall column's face turns it when it drags it
    # in towards the base (its off-centre push turns it the same way): such a stroke does not
    # steer it in (_push), and ends where that leaves it LAG_M out of its way.
    kept = steered[0] + np.r_[0.0, np.cumsum(np.maximum(np.diff(steered), 0.0))]
    too_far = np.flatnonzero(kept - steered > LAG_M)
    kept_last = min(n, int(too_far[0]) - 1) if too_far.size else n

    def along(k: int, out: np.ndarray) -> np.ndarray:  # the block's centre k samples into the stroke
        return start_xy + min(1.0, k / n) * (end_xy - start_xy) + out[k] * lean[:2]

    # A tall column's widest lateral offset (its board on the base side of the face, which
    # turns it when steered) only where no other gets it NARROW_FIRST_M along.
    groups = ([list(product(_LATERALS_M, _TALL_HIGHS_M)), list(product(_TALL_LATERALS_M[len(_LATERALS_M):], _TALL_HIGHS_M))]
              if tall else [list(product(_LATERALS_M, (0.0,)))])
    best: Stroke | None = None
    for group in groups:
        for pusher in PUSHERS.values():
            for tilt in pusher.tilts_rad + (_TALL_TILTS_RAD if tall else ()):
                if not tall and pusher.name == "cage" and tilt < _LOW_CAGE_MIN_TILT_RAD - 1e-9:
                    continue
                for lat, high in group:
                    st = Stroke(pusher, tilt, lat, d, lean, end_xy, np.zeros(6), high_m=high)
                    out, last = (steered, n) if not tall or spans_face(st, start_xy) else (kept, kept_last)
                    if last < 1 or (tall and contact_low_m(st, start_xy) > TALL_CONTACT_BELOW_M) or not _could_push(
                            st, start_xy, along(1, out), top_m):
                        continue
                    for tries, (off, up, gap, q_top, q) in enumerate(_entries(st, start_xy, top_m, q_from, gaps, sweep_gap_m), 1):
                        sto = replace(st, off_m=off)
                        k = -1
                        while q is not None and k < last:
                            at = along(k + 1, out)
                            T_at = st.pose(at)
                            q_next = _solve(T_at, q) if hand_clear(T_at, at, top_m) else None
                            back = at - GAP_M * d
                            if q_next is not None:
                                q_out = _walk(q_next, sto.approach(back, 0.0)) if off != (0.0, 0.0) else q_next
                                if (q_out is None or _walk(q_out, sto.approach(back, up)) is None  # the way out
                                        or (peek_m(top_m) and _walk(q_next, st.pose(back, 0.0, peek_m(top_m))) is None)):
                                    q_next = None
                            if q_next is not None:
                                k += 1
                            q = q_next
                        if k >= 1 and (best is None or k / n > float((best.end_xy - start_xy) @ d) / span + 1e-9):
                            best = Stroke(pusher, tilt, lat, d, lean, along(k, out), q_top, gap, up, off, high)
                        if best is not None and k == n:
                            return best
                        if not tall or k >= 1 or tries == _TALL_ENTRIES:
                            break  # only the best entry of each tool pose is tried along the stroke (for a
                            # tall column the next ones while it gets nowhere: a wide gap's may be a bad branch)
        if best is not None and float((best.end_xy - start_xy) @ d) >= NARROW_FIRST_M:
            return best
    return best


def track(seen: Sequence[Detection], colour: str, level: int, expect_xy: np.ndarray,
          radius_m: float = TRACK_RADIUS_M) -> Detection | None:
    """The moved column's top among detections: its colour and level, nearest to where it is
    expected and within radius_m of it; None when the camera does not see it there."""
    same = [d for d in seen if d.colour == colour and d.level == level]
    if not same:
        return None
    best = min(same, key=lambda d: float(np.hypot(*(d.xyz_m[:2] - expect_xy))))
    return best if float(np.hypot(*(best.xyz_m[:2] - expect_xy))) <= radius_m else None


def max_gap_m(samples: Sequence[np.ndarray]) -> float:
    """Largest distance between consecutive (x, y) samples [m] (0 for fewer than two)."""
    xy = np.asarray(samples, dtype=float).reshape(-1, 2)
    return float(np.max(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def _ik_near(T: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return ik(T, q_ref)[0]


class Slider:
    """Runs one Slide: strokes along the path's sides (a cage stroke to each side's point
    nearest the base, then a heel stroke to its end), each entered sideways, pushed in steps
    with a look after each, and left sideways. ``look`` returns the camera's detections with
    the arm where it is; ``on_sample(t, xy)`` receives each camera position of the block."""

    step_m = STEP_M

    def __init__(self, arm: Arm, action: Slide, look: Callable[[], list[Detection]],
                 abort: Callable[[], bool] | None = None,
                 on_sample: Callable[[float, np.ndarray], None] | None = None) -> None:
        if len(action.path_m) < 2:
            raise PlanningError(f"{action.label or 'slide'}: a path needs at least two points, got {len(action.path_m)}")
        self.arm, self.action, self.look, self.abort, self.on_sample = arm, action, look, abort, on_sample
        self.xy = np.asarray(action.block.xyz_m[:2], dtype=float).copy()
        self._tall = float(action.block.xyz_m[2]) >= PEEK_BELOW_M
        self.samples: list[np.ndarray] = []
        self._entered = -1  # the side of the last stroke entered
        self._stuck = False  # the last stroke moved the block no further, on a corner on the way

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
            if self._side_done():
                self._side += 1
            if self._side == len(self.action.path_m) - 1:
                return q
            q = self._enter(q)

    def _side_end(self, k: int) -> np.ndarray:
        """Where side k's push ends: its end corner, short by CORNER_CUT_M unless it is the last."""
        a, b = (np.asarray(p, dtype=float) for p in self.action.path_m[k : k + 2])
        cut = (TALL_CORNER_CUT_M if self._tall else CORNER_CUT_M) if k + 2 < len(self.action.path_m) else 0.0
        return b - cut * (b - a) / np.linalg.norm(b - a)

    def _side_done(self) -> bool:
        if self._stuck:
            self._stuck = False
            return True
        arrive = TALL_ARRIVE_M if self._tall and self._side + 2 < len(self.action.path_m) else ARRIVE_M
        return float((self._side_end(self._side) - self.xy) @ self._stroke.d) <= arrive

    # --- one stroke ---------------------------------------------------------------------------
    def _enter(self, q: np.ndarray) -> np.ndarray:
        """Plan the next stroke from where the block is, transit to above its sideways entry,
        come down, then move in until the pusher's face is GAP_M off the block's trailing face."""
        a = np.asarray(self.action.path_m[self._side], dtype=float)
        b = self._side_end(self._side)
        d = (b - a) / np.linalg.norm(b - a)
        top = float(self.action.block.xyz_m[2])
        n = np.array([-d[1], d[0]])
        s0, o0 = float((self.xy - a) @ d), float((self.xy - a) @ n)
        sign = float(np.sign(_lean(self.xy, d)[:2] @ n))  # plan_stroke's outwards is away from the base

        def outwards(u: float) -> float:  # where _push steers the block, at most STEER per step
            return -sign * float(np.clip(self._off(s0 + u, o0), -STEER * u, STEER * u))

        corner, self._entered = self._tall and self._entered != self._side, self._side
        st, rise = None, None
        for lift in (0.0,) + RISES_M:  # from where the last stroke left the tool, else from above it
            q_from = q if not lift else _walk(q, _raised(fk(q), lift))
            # a wide gap past a corner, and from the second corner on a tall column's wide gaps
            # first, its sideways entries at least SWEEP_GAP_M off its face, if any
            swept = self._tall and self._side >= 2
            for gaps, sweep in ([(CORNER_ENTRY_GAPS_M, 0.0)] if corner else []) + (
                    [(SWEPT_SIDE_GAPS_M, SWEEP_GAP_M), (None, SWEEP_GAP_M)] if swept else []) + [(None, 0.0)]:
                if q_from is not None and st is None:
                    st = plan_stroke(self.xy, self.xy + float((b - self.xy) @ d) * d, top, q_from,
                                     outwards=outwards if self._tall else None, gaps=gaps, sweep_gap_m=sweep)
                    rise = lift
            if st is not None:
                break
        if st is None:
            tilts = [math.degrees(t) for t in PUSHERS["cage"].tilts_rad + (_TALL_TILTS_RAD if self._tall else ())]
            raise PlanningError(
                f"no push reaches the block at ({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm "
                f"towards ({b[0] * 1e3:.0f}, {b[1] * 1e3:.0f}) mm (tried the cage and the heel, "
                f"tilts {min(tilts):.0f}-{max(tilts):.0f} deg)")
        self._stroke = st
        if rise:
            q = self._line(q, _raised(fk(q), rise), RISE_M_S)
        foot = self.xy - st.gap_m * d
        for q_next in transit(q, st.q_entry, self.xy, top):  # plan_stroke checked it exists
            follow(self.arm, plan_segment(q, q_next, scaled(TRANSIT_RAD_S)), abort=self.abort)
            q = q_next
        self._bias = np.zeros(6)
        self._hold(q)  # settle, and measure the sag, before coming down beside the block
        if self._tall and st.up_m > ABOVE_M:  # down to ABOVE_M over the column's foot
            q = self._line(q, st.approach(foot, ABOVE_M), RISE_M_S)
        if st.off_m != (0.0, 0.0):
            q = self._line(q, st.approach(foot, 0.0), DOWN_M_S)
            self._hold(q)
        q = self._line(q, st.pose(foot), DOWN_M_S)
        self._hold(q)
        return q

    def _push(self, q: np.ndarray) -> np.ndarray:
        """Push in steps, looking after each, until the block is at the stroke's end or the
        stroke's tool pose reaches no further where the camera sees the block (a step, the
        move back onto it, or the way out from there would leave the IK branch: the next stroke
        goes on); then leave sideways and rise."""
        st = self._stroke
        a = np.asarray(self.action.path_m[self._side], dtype=float)
        n = np.array([-st.d[1], st.d[0]])
        misses = stalls = 0
        start = self.xy.copy()
        at = self.xy - st.gap_m * st.d  # where the tool is: on the block centred here
        peek = peek_m(float(self.action.block.xyz_m[2]))
        short = self._tall and float((self._side_end(self._side) - st.end_xy) @ st.d) > ARRIVE_M
        steps = 0
        while (togo := float((st.end_xy - self.xy) @ st.d)) > (SHORT_ARRIVE_M if short and steps else ARRIVE_M) \
                and stalls < MAX_STALLS:
            steps += 1
            step = min(STEP_M, max(togo, MIN_STEP_M)) + stalls * STALL_STEP_M
            was = self.xy.copy()
            off = self._off(float((self.xy - a) @ st.d), float((self.xy - a) @ n))
            if self._tall and off * float(n @ st.lean[:2]) > 0.0 and not spans_face(st, self.xy):
                off = 0.0  # not in, by a board on the face's base side (plan_stroke)
            to = self.xy + step * st.d - float(np.clip(off, -STEER * step, STEER * step)) * n
            if any(_solve(T, q) is None for T in (st.pose(to), st.pose(to - GAP_M * st.d, 0.0, peek))):
                to = self.xy + step * st.d  # no room to steer here
            back = to - GAP_M * st.d
            if not self._lines_ok(q, [(st.pose(to), PUSH_M_S), (st.pose(back), ENTER_M_S)] + self._way_out(back)):
                break
            q = self._line(q, st.pose(to), PUSH_M_S)
            self.arm.wait(PUSH_SETTLE_S)  # the tool lags its line: let it finish the push
            q = self._line(q, st.pose(back), ENTER_M_S)
            at = back
            if peek:  # aside to look, unless that line would leave the IK branch here
                q = self._line(q, st.pose(back, 0.0, peek), ENTER_M_S, strict=False)
            self._hold(q)
            seen = self._sample(expect=to)
            onto = self.xy - GAP_M * st.d
            if not self._lines_ok(q, [(st.pose(onto), ENTER_M_S)] + self._way_out(onto)):
                break
            q = self._line(q, st.pose(onto), ENTER_M_S)
            at = onto
            if seen:
                misses = 0
                stalls = stalls + 1 if float((self.xy - was) @ st.d) < MIN_PROGRESS_M else 0
            else:
                misses += 1
                if misses > MAX_MISSES:
                    raise PlanningError(f"lost sight of the {self.action.block.colour} block while sliding it "
                                        f"(last seen at ({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm)")
        if float((self.xy - start) @ st.d) < MIN_PROGRESS_M:
            corner = np.asarray(self.action.path_m[self._side + 1], dtype=float)
            if self._side + 2 < len(self.action.path_m) and float(np.hypot(*(self.xy - corner))) <= CORNER_NEAR_M:
                self._stuck = True  # it stands on the corner already: the next side goes on from here
            else:
                raise PlanningError(f"the {self.action.block.colour} block does not move when pushed at "
                                    f"({self.xy[0] * 1e3:.0f}, {self.xy[1] * 1e3:.0f}) mm")
        q = self._line(q, st.pose(at), ENTER_M_S)  # back from a look aside
        for T, v in self._way_out(at):
            q = self._line(q, T, v)
        return q

    def _way_out(self, at: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """The lines out of the stroke from the tool on the block centred at ``at`` (the entry's
        way, reversed), as (pose, speed)."""
        st = self._stroke
        side = [(st.approach(at, 0.0), ENTER_M_S)] if st.off_m != (0.0, 0.0) else []
        return side + [(st.approach(at, st.up_m), RISE_M_S)]

    def _lines_ok(self, q: np.ndarray, lines: list[tuple[np.ndarray, float]]) -> bool:
        """Could straight lines from q's pose through these (pose, speed) each keep to one IK branch?"""
        for T, v in lines:
            traj = self._plan_line(q, T, v)[0]
            if traj is None:
                return False
            q = traj.q_rad[-1]
        return True

    def _bow(self, s: float) -> float:
        """How far outwards of the side's line a tall column is steered s along the side [m]:
        near the base the arm cannot push it beside its hand (and near the end of a side but
        the last, CORNER_INSET_M inwards)."""
        if not self._tall:
            return 0.0
        a, b = (np.asarray(p, dtype=float) for p in self.action.path_m[self._side : self._side + 2])
        length = float(np.linalg.norm(b - a))
        ramp = float(np.clip((min(s, length - s) - BOW_END_M) / BOW_RAMP_M, 0.0, 1.0))
        inset = CORNER_INSET_M if self._side + 2 < len(self.action.path_m) and s > length / 2 else 0.0
        return BOW_M * ramp - inset * (1.0 - ramp)

    def _off(self, s: float, o: float) -> float:
        """How far outwards of where it is steered a block o off its side's line, s along it, is
        [m]; a tall column up to BOW_SLACK_M further out than its bow is left there (steered in,
        it turns, see plan_stroke)."""
        e = o - self._bow(s)
        return 0.0 if self._tall and 0.0 < e <= BOW_SLACK_M else e

    def _hold(self, q: np.ndarray) -> None:
        """Settle on q as skills.hold_at does, keeping the correction: the servos' sag there
        biases every sample of the next lines (it changes little over a stroke)."""
        self.arm.set_speeds(np.full(6, HOLD_SPEED_RAD_S))
        for _ in range(HOLD_ITERATIONS):
            self.arm.wait(HOLD_WAIT_S)
            err = q - self.arm.feedback().positions_rad[:6]
            if np.max(np.abs(err)) < HOLD_TOL_RAD:
                break
            bias = np.clip(self._bias + err, -HOLD_MAX_CORRECTION_RAD, HOLD_MAX_CORRECTION_RAD)
            self._bias = offset_within_guard(q, bias)  # never a goal the board guard refuses
            self.arm.set_positions(q + self._bias)

    @staticmethod
    def _plan_line(q: np.ndarray, T_to: np.ndarray, v_m_s: float) -> tuple[Trajectory | None, str]:
        """The straight tcp line from q's pose to T_to on q's IK branch, or None and why not
        (it leaves the workspace or the branch)."""
        try:
            traj = plan_line(fk(q), T_to, q, scaled(v_m_s), _ik_near)
        except UnreachableError as e:
            if v_m_s in _SLOWER_M_S:  # fewer samples than a joint can turn between: slower
                return Slider._plan_line(q, T_to, _SLOWER_M_S[v_m_s])
            return None, f"a slide line leaves the workspace: {e}"
        if len(traj) > 1 and np.max(np.abs(np.diff(traj.q_rad, axis=0))) > _BRANCH_JUMP_RAD:
            return None, (f"a slide line to ({T_to[0, 3] * 1e3:.0f}, {T_to[1, 3] * 1e3:.0f}) mm would flip the "
                          "arm to another IK branch next to the block")
        return traj, ""

    def _line(self, q: np.ndarray, T_to: np.ndarray, v_m_s: float, strict: bool = True) -> np.ndarray:
        """A straight tcp line from q's pose (the sag last measured added to every sample);
        returns the nominal configuration reached. A line that leaves the workspace or q's IK
        branch is not started: PlanningError, or (not strict) the arm stays at q."""
        traj, why = self._plan_line(q, T_to, v_m_s)
        if traj is None:
            if strict:
                raise PlanningError(why)
            return q
        bias = offset_within_guard(traj.q_rad, self._bias)
        follow(self.arm, Trajectory(traj.t_s, traj.q_rad + bias, traj.qd_rad_s), abort=self.abort)
        return traj.q_rad[-1]

    def _sample(self, expect: np.ndarray | None = None) -> bool:
        """Look; when the block is seen near where it should be, record it and move on from it."""
        top = self.action.block
        seen = track(self.look(), top.colour, top.level, self.xy if expect is None else expect)
        if seen is None:
            return False
        self.xy = np.asarray(seen.xyz_m[:2], dtype=float).copy()
        self.samples.append(self.xy.copy())
        if self.on_sample is not None:
            self.on_sample(self.arm.now(), self.xy.copy())
        return True
