"""Event 3, line 'em up (REFERENCE.md 6.3): the eight blocks in colour order on one straight line.

The line is chosen once, from the first look: a chord of the board 115-125 mm from the base
(every slot within 200 mm, where straight-down grasps reach), every slot clear of the patch the
arm at home hides from the camera (measured in that look: the arm and its projector shadow, a
strip from the base along +x in the twin), turned to where the fewest blocks stand in its way.
Slots are a block side plus a small gap apart, each block placed square to the line at its slot,
moved a little where the nearest placed block on either side stands off its own, so that every
gap stays in a band well inside the handout's 10 mm (the camera reads a block ~1 mm off; the
policy moves a block whose face the arm half hides back towards the hidden part). After each
place the gaps are measured again from the camera; of two placed blocks too far apart or too
near (touching, or leaving too little or too much room for the empty slots between them), the
one further off its slot goes again, from where it stands; a slot's block is aimed along the
line against where its blocks landed there before, off their aim.

Slots fill in whatever order the blocks come free: a block on top of a column goes straight to
its slot, outer slots before their inner neighbours (a block landing far out swings towards the
base, which near the ends is towards the middle). The open gripper boards stand 7-15 mm beyond
the block's faces along the closing axis, so no grasp in the line may close along it next to a
neighbour: a block whose place grasp would goes to a free spot first, turned so that its next
grasp closes across the line, and a pick in the line is aimed a few degrees off the block's yaw
to tip the planner's choice across (else the planner is asked for a pick across the line), and
aimed off its centre, away from a neighbour nearer than the boards' overhang (the planner sets it
down as it is then held). A block whose hand would come down steeply tilted beside a
placed neighbour is set down flat at a free spot first too. Blocks standing in the line's way
(but not at their own slot) are moved aside first; when no move is left, a loose block goes aside (a few times at most).
The planner's choices are read from its own plan for each candidate move, made from home as
the state machine makes it, in priority order up to the first that will do.
How a block is picked so that the open boards clear its neighbours: line_picks.py.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.state_machine import NeedAnotherLook, PickPlace, Policy
from ..errors import PlanningError
from ..perception.detect import BlockDetector, Detection
from ..perception.hidden import hidden_points, uncut
from ..rehearsal.types import Briefing
from ..workcell import BLOCK_SIZE_M
from .line import ORDER, Line, LineEmUpParams, choose_line, misfits
from .line_picks import LinePicks, plan_from_home
from .spots import free_spots

__all__ = ["LineEmUp"]


class LineEmUp(LinePicks, Policy):
    """Event 3: black, red, orange, yellow, green, blue, violet, pink along one line."""

    def __init__(self, briefing: Briefing | None = None, order: tuple[str, ...] = ORDER,
                 params: LineEmUpParams = LineEmUpParams()) -> None:
        self.params = params
        self.order = tuple(order)
        self.line: Line | None = None
        self._hidden: np.ndarray | None = None  # what the first look from home could not see
        self._kind: dict[int, str] = {}  # id(action) -> "slot" / "aside"
        self._rescues: dict[str, int] = {}  # colour -> moves aside when nothing else worked
        self._landed: dict[int, list[float]] = {}  # slot -> its blocks' landings off their aim, along the line [m]

    # --- what is where ----------------------------------------------------------------------
    def _occupant(self, seen: list[Detection], i: int) -> Detection | None:
        here = [d for d in seen if np.hypot(*(d.xyz_m[:2] - self.line.slot(i)[:2])) < self.params.on_slot_m]
        return max(here, key=lambda d: d.xyz_m[2]) if here else None

    def _placed(self, seen: list[Detection]) -> dict[int, Detection]:
        """Slots holding their block, alone on the board, within params.place_tol_m of the line and
        params.along_tol_m of the slot's centre, and fitting the placed blocks beside it (line.misfits):
        of a pair that does not (the worst first), the block further off its slot does not count;
        it is placed again."""
        out, off = {}, {}
        for i, colour in enumerate(self.order):
            d = self._occupant(seen, i)
            if d is not None and d.colour == colour and d.level == 0:
                along, across = self.line.along_across(d.xyz_m)
                off[i] = abs(along - self._slot_along(i))
                if across < self.params.place_tol_m and off[i] < self.params.along_tol_m:
                    out[i] = d
        while True:
            bad = misfits(self.line, out, self.params)
            if not bad:
                return out
            _, i, j = max(bad)
            del out[i if off[i] > off[j] else j]

    def _slot_along(self, i: int) -> float:
        return self.line.along_across(self.line.slot(i))[0]

    def _gap(self, a: Detection, b: Detection) -> float:
        """Between the faces of a and b standing square on the line, b further along [m]."""
        return self.line.along_across(b.xyz_m)[0] - self.line.along_across(a.xyz_m)[0] - BLOCK_SIZE_M

    def _inner(self, i: int) -> int:
        """The neighbour of slot i towards the line's middle (of the middle two, each other)."""
        mid = (self.line.n - 1) / 2
        return i + 1 if i < mid else i - 1

    def _target(self, i: int, placed: dict[int, Detection]) -> np.ndarray:
        """Where slot i's block goes: on the line at the slot's centre, moved along it to the
        nearest position from which the nearest placed block on either side stands the slots
        between apart with every gap within params.gap_band_m, where one position does for both,
        else in proportion between the two."""
        lo, hi, nbs = -math.inf, math.inf, []
        below = [j for j in placed if j < i]
        above = [j for j in placed if j > i]
        for j in ([max(below)] if below else []) + ([min(above)] if above else []):
            s_j = self.line.along_across(placed[j].xyz_m)[0]
            nbs.append((j, s_j))
            ends = [s_j + (i - j) * (BLOCK_SIZE_M + g) for g in self.params.gap_band_m]
            lo, hi = max(lo, min(ends)), min(hi, max(ends))
        if lo <= hi:
            s = min(max(self._slot_along(i), lo), hi)
        else:  # both placed, too near or too far for the band: the room shared evenly
            (j0, s0), (j1, s1) = nbs
            s = s0 + (s1 - s0) * (i - j0) / (j1 - j0)
        if self._landed.get(i):
            s -= float(np.clip(np.mean(self._landed[i]), -self.params.reaim_max_m, self.params.reaim_max_m))
        xy = self.line.centre_m + s * self.line.dir_xy
        return np.array([xy[0], xy[1], 0.0])

    def _at_own_slot(self, d: Detection) -> bool:
        i = self.order.index(d.colour) if d.colour in self.order else -1
        return i >= 0 and d.level == 0 and float(np.hypot(*(d.xyz_m[:2] - self.line.slot(i)[:2]))) < self.params.on_slot_m

    def _slot_clear(self, loose: list[Detection], i: int, moving: Detection) -> bool:
        """No block but the moving one (and those placed in their slots) within a block's
        diagonal of slot i's centre."""
        c = self.line.slot(i)[:2]
        return all(self._same(d, moving) or np.hypot(*(d.xyz_m[:2] - c)) >= BLOCK_SIZE_M * math.sqrt(2) for d in loose)

    def _inner_free(self, placed: dict[int, Detection], i: int) -> bool:
        """Slot i's neighbour towards the line's middle is empty, or i is a middle slot (a
        block landing near an end swings towards the middle, on to that neighbour)."""
        return abs(i - (self.line.n - 1) / 2) < 1 or self._inner(i) not in placed

    def _across(self, closing_rad: float) -> bool:
        """Is a closing axis at this angle across the line (nearer its normal than its direction)?"""
        c = closing_rad
        return abs(math.cos(c) * self.line.dir_xy[0] + math.sin(c) * self.line.dir_xy[1]) < math.cos(math.radians(45))

    # --- the policy ---------------------------------------------------------------------------
    def observe(self, frames: list, detector: BlockDetector) -> None:
        if self._hidden is None:  # the first look, from home
            self._hidden = hidden_points(frames, detector)

    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        seen = uncut(seen, self._hidden, self.params.cut_face_near_m)
        if self.line is None:
            self.line = choose_line(seen, len(self.order), self._hidden, self.params)
        placed = self._placed(seen)
        if len(placed) == len(self.order):
            return None
        done = {id(d) for d in placed.values()}
        loose = [d for d in seen if id(d) not in done]
        in_way = sorted((d for d in loose if self.line.in_corridor(d.xyz_m)), key=lambda d: -d.level)
        stacked = sorted((d for d in loose if d.level > 0), key=lambda d: -d.level)
        moves: dict[int, tuple[bool, PickPlace] | None] = {}  # id(block) -> its slot move, planned once
        for safe in (True, False):
            # A block free on top goes straight to its slot; first where its inner neighbour
            # is not there yet (it would land on it), outer slots first. Planned in that order,
            # up to the first that can land now.
            turn = []
            for d in self._slot_candidates(placed, loose, safe):
                if id(d) not in moves:
                    moves[id(d)] = self._slot_move(d, seen, placed)
                if moves[id(d)] is not None:
                    lands, act = moves[id(d)]
                    if lands:
                        return self._remember(act, "slot")
                    turn.append(act)
            # Blocks standing in the line's way go aside; not one standing at its own slot (one
            # that does not fit its neighbours): its slot move puts it right, from where it stands.
            if safe:
                for d in in_way:
                    if self._at_own_slot(d):
                        continue
                    act = self._aside(d, seen)
                    if act is not None:
                        return act
            # A block that would land closing along the line, next to a neighbour: set it down
            # turned, so that it is grasped across the line next time.
            for act in turn:
                turned = self._turn(act, seen)
                if turned is not None:
                    return turned
        # Uncover: the top of the highest column goes aside.
        for d in stacked:
            act = self._aside(d, seen)
            if act is not None:
                return act
        # A block in the line that open boards cannot reach between its neighbours: a
        # neighbour goes aside (it is placed again later), each at most params.rescues times.
        for d in in_way:
            for nb in placed.values():
                if not self._boards_clear([nb], d.xyz_m, d):
                    act = self._rescue(nb, seen)
                    if act is not None:
                        return act
        # Nothing else works: a loose block goes aside, the one nearest a column first (it may
        # stand in the way of the column's top; from the aside ring, nearer the base, its own slot
        # move may plan), each at most params.rescues times so that none goes back and forth for ever.
        def to_column(d: Detection) -> float:
            return min((float(np.hypot(*(d.xyz_m[:2] - o.xyz_m[:2]))) for o in stacked), default=0.0)

        for d in sorted((d for d in loose if d.level == 0), key=to_column):
            act = self._rescue(d, seen)
            if act is not None:
                return act
        missing = [c for i, c in enumerate(self.order) if i not in placed and all(d.colour != c for d in loose)]
        if missing and not final:
            raise NeedAnotherLook(f"{', '.join(missing)} not in view")
        raise PlanningError(
            f"{len(placed)} of {len(self.order)} blocks in the line and no move left"
            + (f" ({', '.join(missing)} nowhere to be seen)" if missing else "")
        )

    def _slot_candidates(self, placed: dict[int, Detection], loose: list[Detection], safe: bool) -> list[Detection]:
        """Loose blocks whose slot is free and clear, outer slots first; ``safe``: those whose
        slot's inner neighbour is not there yet, else the others."""
        mid = (len(self.order) - 1) / 2
        out = []
        for d in loose:
            i = self.order.index(d.colour) if d.colour in self.order else -1
            if i >= 0 and i not in placed and self._slot_clear(loose, i, d) and self._inner_free(placed, i) == safe:
                out.append((-abs(i - mid), d))
        return [d for _, d in sorted(out, key=lambda m: m[0])]

    def _slot_move(self, d: Detection, seen: list[Detection], placed: dict[int, Detection]) -> tuple[bool, PickPlace] | None:
        """The move of d to its slot and whether it can land now (else it must be set down first,
        turned: its open boards would come down on a neighbour, or its hand would come down
        steeply beside one); None when it cannot be planned."""
        i = self.order.index(d.colour)
        try:
            act, plan = self._planned(PickPlace(d, self._target(i, placed), self.line.yaw_rad, f"{d.colour} to slot {i}"), seen)
        except PlanningError:
            return None
        beside = any(j in placed for j in (i - 1, i + 1))
        steep = beside and plan.place.tilt_rad > self.params.max_beside_tilt_rad
        return self._boards_clear(seen, act.place_bottom_m, d, plan.place.closing_rad) and not steep, act

    def _spots(self, seen: list[Detection], near: np.ndarray) -> list[np.ndarray]:
        free = free_spots(seen, self.line.slots(), radii_m=self.params.aside_radii_m, clear_m=self.params.aside_clear_m)
        spots = [p for p in free if not self.line.in_corridor(p)]
        return sorted(spots, key=lambda p: float(np.hypot(*(p[:2] - near[:2]))))

    def _aside(self, d: Detection, seen: list[Detection]) -> PickPlace | None:
        """A move of d to the nearest free spot off the line that can be planned, or None."""
        for spot in self._spots(seen, d.xyz_m)[:self.params.aside_tries]:
            try:
                act, _ = self._planned(PickPlace(d, spot, None, f"{d.colour} aside to ({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm"), seen)
            except PlanningError:
                continue
            return self._remember(act, "aside")
        return None

    def _rescue(self, d: Detection, seen: list[Detection]) -> PickPlace | None:
        """d aside when nothing better is left, unless it went aside so params.rescues times already."""
        if self._rescues.get(d.colour, 0) >= self.params.rescues:
            return None
        act = self._aside(d, seen)
        if act is not None:
            self._rescues[d.colour] = self._rescues.get(d.colour, 0) + 1
        return act

    def _turn(self, act: PickPlace, seen: list[Detection]) -> PickPlace | None:
        """A move to a free spot, at a yaw from which the block's move to its slot closes across
        the line; None when no tried spot and yaw does."""
        d = act.block
        for spot in self._spots(seen, d.xyz_m)[:self.params.turn_tries]:
            for dyaw in self.params.turn_yaws_rad:
                yaw = (self.line.yaw_rad + dyaw) % (math.pi / 2)
                first = PickPlace(d, spot, yaw, f"{d.colour} set down turned at ({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm "
                                  "to be grasped across the line")
                try:
                    first, p1 = self._planned(first, seen)
                except PlanningError:
                    continue
                there = Detection(d.colour, spot + [0.0, 0.0, BLOCK_SIZE_M], p1.place_yaw_rad, 0, d.confidence, d.pixel, d.area_ratio)
                after = [there if self._same(o, d) else o for o in seen]
                try:
                    p2 = plan_from_home(PickPlace(there, act.place_bottom_m, act.place_yaw_rad), self, after)
                except PlanningError:
                    continue
                if self._across(p2.place.closing_rad) and p2.place.tilt_rad <= self.params.max_beside_tilt_rad:
                    return self._remember(first, "aside")
        return None

    def _remember(self, act: PickPlace, kind: str) -> PickPlace:
        self._kind = {id(act): kind}
        return act


    def verify(self, action: PickPlace, seen: list[Detection]) -> bool:
        seen = uncut(seen, self._hidden, self.params.cut_face_near_m)
        target = action.place_bottom_m[:2]
        here = [d for d in seen if np.hypot(*(d.xyz_m[:2] - target)) < self.params.on_spot_m]
        top = max(here, key=lambda d: d.xyz_m[2]) if here else None
        if top is None or top.colour != action.block.colour or top.level != 0:
            return False
        if self._kind.get(id(action)) == "slot":
            i = self.order.index(top.colour)
            aimed = self.line.along_across(action.place_bottom_m)[0]
            self._landed.setdefault(i, []).append(self.line.along_across(top.xyz_m)[0] - aimed)
            return i in self._placed(seen)
        return True

    def regrasp_spots(self, seen: list[Detection]) -> list[np.ndarray]:
        return self._spots(seen, np.zeros(3)) if self.line is not None else []
