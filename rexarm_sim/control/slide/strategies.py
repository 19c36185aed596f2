"""The two kinds of column a slide pushes, as strategies: a single block, and a tall column
(a stack). Each answers the questions where their slides differ; the planning (strokes.py)
and the running (execute.py) of a stroke ask them and are otherwise the same.

A tall column needs more than a single block. Mid-side, 200 mm from the base, the arm facing
the block runs into its elbow limit (107 deg) before its hand is clear of the column, so a
tall column's strokes may also reach over the arm's back (elbow limit -116 deg), lean up to a
level approach, or raise the board as long as it still touches the face low enough (pushed
only higher, the stack tips or its upper blocks slide off the bottom one); and the column is
steered outwards mid-side (its bow), each stroke planned along that steering. Dragged in
towards the base by a board that covers only the base side of its face, the column turns (the
off-centre push turns it the same way): only a board that spans the face steers it in; the
others leave it where it drifts. Its lower blocks (the ones pushed) creep ahead of its top on
each push (the column tips forward a little and the top slips back on the middle block) and
are dragged outwards by the bow, which is towards the next side's pusher. So every side but
the last ends a little inside its corner, from where the next side's first stroke (the cage at
the far corner) reaches a wide entry gap, clear of the lower blocks, where a narrow one would
sweep them off the column as it moves in sideways. Where they have drifted further than an
entry allows for, the tool comes down on them: its descents are guarded (guard.py), and one that
meets something rises back and the stroke is planned without that entry (met_entries).

The lead of the lower blocks along the push is removed where it has grown: after a stroke the
top alone is pushed forward by it (ColumnTop: the board raised above the block under the top,
whose face stands ahead of the top's and so is not met). The camera sees the lead as a strip of
the block under the top beside it (perception.column) where that face looks towards it; where
the top's own far side hides it, the lead is taken to grow at the rate last seen. Pushed by a
rigid board the column keeps together (diagnostics.push_shear), so the drift comes from the
servo-driven board: the boards' friction dragging the face, the column's tipping and
stick-slip on each push; it grows as the blocks' friction falls.

Where params.column_grip, the cage's strokes carry the column instead (carry.py): its boards,
either side of the lowest block along the push, close on it, so that block goes where the tool
goes and neither creeps ahead nor drifts out; the heel, whose outer face is all that meets the
column, still pushes.

Known limit: the lower blocks' drift outwards (the bow) is only allowed for: their outer faces
look away from the camera, which sees no strip of them there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from itertools import product

import numpy as np

from ...planning.grasps import BOARD_CLEARANCE_M
from ...workcell import BLOCK_SIZE_M
from .geometry import Pusher, Stroke, cage_room_m, contact_low_m, spans_face
from .params import DEFAULT_PARAMS, SlideParams
from .strategy import EntryPlan, Strategy

__all__ = ["Strategy", "SingleBlock", "Column", "ColumnTop", "strategy_for", "peek_m"]

class SingleBlock(Strategy):
    """One block: pushed from the pushers' own tilts and lateral offsets, straight along the
    side, looked at from aside after each step (the hand's plate next to it would merge with
    its top in the depth image). A tool a few mm off its planned pose (the servos' horn
    offsets) must not come down on it: its entries slant in where they can, so the boards pass
    its top edge clear of it, and it is looked at again from each entry's top, in case the
    last exit or the transit knocked it."""

    @property
    def corner_cut_m(self) -> float:
        return self.params.corner_cut_m

    def side_arrive_m(self, last_side: bool) -> float:
        return self.params.arrive_m

    def stroke_arrive_m(self, short_of_side_m: float, steps: int) -> float:
        return self.params.arrive_m

    @property
    def entry_gaps_m(self) -> tuple[float, ...]:
        return self.params.entry_gaps_m

    def entry_plans(self, side: int, new_side: bool) -> list[EntryPlan]:
        """Entries whose boards pass the block's edge clear of it (entry_leads_m) first, then any."""
        return [(None, 0.0, True), (None, 0.0)]

    def elbow_bases(self, facing_rad: float) -> tuple[float, ...]:
        """The arm facing the block (reaching over its back the wrist servos sag several degrees)."""
        return (facing_rad,)

    @property
    def tilts_rad(self) -> tuple[float, ...]:
        return self.params.tilts_rad

    def pusher_tilts_rad(self, pusher: Pusher) -> tuple[float, ...]:
        """The cage stays at least block_cage_min_tilt_rad steep."""
        low = self.params.block_cage_min_tilt_rad - 1e-9
        return tuple(t for t in self.params.tilts_rad if pusher.name != "cage" or not t < low)

    @property
    def lateral_groups(self) -> list[list[tuple[float, float]]]:
        """The wide lateral offsets only where no other reaches the block at all."""
        p = self.params
        return [list(product(p.laterals_m, (0.0,))), list(product(p.block_wide_laterals_m, (0.0,)))]

    @property
    def narrow_first_m(self) -> float:
        return 0.0  # any stroke of a narrower group

    @property
    def entries_per_pose(self) -> int:
        return 1

    def contact_ok(self, st: Stroke, xy: np.ndarray) -> bool:
        return True

    def steers_in(self, st: Stroke, xy: np.ndarray) -> bool:
        return True

    def planned_outwards(self, outwards: Callable[[float], float]) -> Callable[[float], float] | None:
        """Straight along the side: its small corrections are left to the push."""
        return None

    def bow_m(self, s: float, length_m: float, last_side: bool) -> float:
        return 0.0

    def steer_error_m(self, e: float) -> float:
        return e

    @property
    def descends_fast(self) -> bool:
        return False

    @property
    def peek_m(self) -> float:
        return self.params.peek_m

    @property
    def short_peek_m(self) -> float | None:
        return self.params.block_short_peek_m

    @property
    def replans_before_entry(self) -> int:
        return self.params.block_entry_replans

    @property
    def moved_before_entry_m(self) -> float:
        return self.params.block_entry_moved_m

    def entry_leads_m(self, st: Stroke, gap_m: float, up_m: float, top_m: float,
                      clear_only: bool = False) -> tuple[float, ...]:
        """Enough that the boards pass the block's top edge block_entry_clear_m off its faces
        (the cage's leading board too, where they have the room), wherever the foot's gap: the
        tool stands a few mm off its planned pose, and a board that comes down on the block's
        edge tips it (a sideways entry's board meets the face near its end: the same lead);
        then (unless clear_only) straight down, where the slant is out of reach."""
        p = self.params
        want = p.block_entry_clear_m
        if st.pusher.name == "cage":  # between the boards: the leading one as far off the other face
            want = min(want, 0.5 * cage_room_m())
        across = (top_m - BOARD_CLEARANCE_M - st.high_m) / up_m if up_m > 0.0 else 0.0  # where the boards pass the top
        lead = max(0.0, want - gap_m) / across if 0.0 < across <= 1.0 and gap_m < want else 0.0
        if not lead:
            return () if clear_only and gap_m < want else (0.0,)
        return (lead,) if clear_only else (lead, 0.0)


class Column(Strategy):
    """A tall column (a stack): pushed low on its face, from more tool poses, steered along a
    bow and into its corners, with wider entries where its lower blocks may have drifted; its
    top stands clear above the hand, so no look aside."""

    @property
    def corner_cut_m(self) -> float:
        return self.params.column_corner_cut_m

    def side_arrive_m(self, last_side: bool) -> float:
        return self.params.arrive_m if last_side else self.params.column_arrive_m

    def stroke_arrive_m(self, short_of_side_m: float, steps: int) -> float:
        p = self.params
        return p.column_short_arrive_m if short_of_side_m > p.arrive_m and steps else p.arrive_m

    @property
    def entry_gaps_m(self) -> tuple[float, ...]:
        return self.params.column_entry_gaps_m

    def entry_plans(self, side: int, new_side: bool) -> list[EntryPlan]:
        """A wide gap past a corner; from the second corner on wide gaps first, and sideways
        entries at least column_sweep_gap_m off the face, if any; then, where none of those
        finds one, any entry."""
        p = self.params
        return (([(p.column_corner_entry_gaps_m, 0.0)] if new_side else [])
                + ([(p.column_swept_side_gaps_m, p.column_sweep_gap_m), (None, p.column_sweep_gap_m)]
                   if side >= 2 else [])
                + [(None, 0.0)])

    def elbow_bases(self, facing_rad: float) -> tuple[float, ...]:
        """Also reaching over the arm's back (elbow limit -116 deg, not 107 deg): mid-side,
        where the folded arm facing the block runs into its elbow limit."""
        return (facing_rad, facing_rad + math.pi)

    @property
    def tilts_rad(self) -> tuple[float, ...]:
        return self.params.tilts_rad + self.params.column_tilts_rad

    def pusher_tilts_rad(self, pusher: Pusher) -> tuple[float, ...]:
        return self.tilts_rad

    @property
    def lateral_groups(self) -> list[list[tuple[float, float]]]:
        """The boards raised too; the widest lateral offsets (a board on the base side of the
        face, which turns the column when steered) only where no other gets it narrow_first_m along."""
        p = self.params
        return [list(product(p.laterals_m, p.column_raises_m)),
                list(product(p.column_wide_laterals_m, p.column_raises_m))]

    @property
    def narrow_first_m(self) -> float:
        return self.params.column_narrow_first_m

    @property
    def entries_per_pose(self) -> int:
        return self.params.column_entries_per_pose

    def contact_ok(self, st: Stroke, xy: np.ndarray) -> bool:
        """Low enough on its face not to tip it or shear its upper blocks off."""
        return contact_low_m(st, xy) <= self.params.column_contact_below_m

    def steers_in(self, st: Stroke, xy: np.ndarray) -> bool:
        """Held (grips), or pushed by a board that spans its face (dragged in by one on its
        base side, it turns)."""
        return self.grips(st) or spans_face(st, xy, tol_m=self.params.span_tol_m)

    def planned_outwards(self, outwards: Callable[[float], float]) -> Callable[[float], float] | None:
        return outwards

    def bow_m(self, s: float, length_m: float, last_side: bool) -> float:
        """Up to column_bow_m outwards mid-side, where the arm cannot push it beside its hand,
        and (a side but the last) column_corner_inset_m inwards near its end corner."""
        p = self.params
        ramp = float(np.clip((min(s, length_m - s) - p.column_bow_end_m) / p.column_bow_ramp_m, 0.0, 1.0))
        inset = p.column_corner_inset_m if not last_side and s > length_m / 2 else 0.0
        return p.column_bow_m * ramp - inset * (1.0 - ramp)

    def steer_error_m(self, e: float) -> float:
        """Up to column_bow_slack_m further out than its bow is left there (steered in, it turns)."""
        return 0.0 if 0.0 < e <= self.params.column_bow_slack_m else e

    @property
    def descends_fast(self) -> bool:
        """Its entries start high over it (top_clear_m above its top)."""
        return True

    @property
    def peek_m(self) -> float:
        return 0.0

    @property
    def watches_turn(self) -> bool:
        """A board on the base side of its face pushes it off-centre, which turns it."""
        return True

    @property
    def guards_descent(self) -> bool:
        """Its lower blocks, which the camera does not see, may stand off the top's footprint."""
        return True

    def exit_back_m(self, st: Stroke) -> float:
        """The heel, column_heel_exit_back_m: its board pushes the lower blocks, and the top,
        slipped back on them, may overhang it; rising there it would lift the top. (The cage's
        leading board stands a few mm ahead of the block: it backs off no further.)"""
        return self.params.column_heel_exit_back_m if st.pusher.name == "heel" else 0.0

    def grips(self, st: Stroke) -> bool:
        """The cage (the column between its boards), where params.column_grip."""
        return self.params.column_grip and st.pusher.name == "cage"

    def met_entries(self, pusher: str, gap_m: float) -> frozenset[tuple[str, float]]:
        """A trailing board met at gap_m stood on a lower block behind the top, which every
        trailing board at most gap_m off the face meets too: the heel's (its only board near
        the block), and the cage's unless it was its leading board (then only its gap_m)."""
        behind = frozenset(("heel", g) for g in self.entry_gaps_m if g <= gap_m + 1e-9)
        if pusher != "heel":
            return behind | {(pusher, gap_m)}
        return behind | {("cage", g) for g in self.entry_gaps_m if g <= gap_m + 1e-9}


class ColumnTop(Column):
    """A tall column's top alone (the column top_m high), pushed a short way to bring it back
    over the blocks under it (they creep ahead of it): the board raised to meet only the top's
    face, along the push without steering."""

    def __init__(self, params: SlideParams, top_m: float) -> None:
        super().__init__(params)
        #: The top face of the block under the top [m]: the column's blocks stand one on another.
        self.under_m = (max(2, round(top_m / BLOCK_SIZE_M)) - 1) * BLOCK_SIZE_M

    def entry_plans(self, side: int, new_side: bool) -> list[EntryPlan]:
        return [(None, 0.0)]

    @property
    def lateral_groups(self) -> list[list[tuple[float, float]]]:
        p = self.params
        return [list(product(p.laterals_m, (self.under_m + r for r in p.column_top_raises_m)))]

    @property
    def narrow_first_m(self) -> float:
        return 0.0

    def contact_ok(self, st: Stroke, xy: np.ndarray) -> bool:
        """Above the block under the top, on the top's face."""
        low, above = contact_low_m(st, xy), self.params.column_top_above_m
        return self.under_m + above <= low < self.under_m + BLOCK_SIZE_M - above

    def planned_outwards(self, outwards: Callable[[float], float]) -> Callable[[float], float] | None:
        return None

    def steer_error_m(self, e: float) -> float:
        return 0.0

    @property
    def watches_turn(self) -> bool:
        return False  # a short push square to the side, to bring it back over the others

    def grips(self, st: Stroke) -> bool:
        return False  # the boards at the top alone: pushed

    def stroke_arrive_m(self, short_of_side_m: float, steps: int) -> float:
        return self.params.arrive_m


def strategy_for(top_m: float, params: SlideParams = DEFAULT_PARAMS) -> Strategy:
    """The strategy for a column whose top is top_m high: a Column from params.column_top_m up."""
    return Column(params) if top_m >= params.column_top_m else SingleBlock(params)


def peek_m(top_m: float, params: SlideParams = DEFAULT_PARAMS) -> float:
    """How far the tool moves aside for a look at a column top_m high [m]."""
    return strategy_for(top_m, params).peek_m
