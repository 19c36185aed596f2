"""Event 3, line 'em up (REFERENCE.md 6.3): the eight blocks in colour order on one straight line.

The line is chosen once, from the first look: a chord of the board at 120-130 mm from the base
(every slot within ~195 mm, where straight-down grasps reach, and clear of the patch by the base
that the arm at home hides from the camera), turned to where the fewest blocks stand in its way.
Slots are a block side plus a small gap apart, each block placed square to the line.

Slots fill in whatever order the blocks come free: a block on top of a column goes straight to
its slot. The open gripper boards stand 7-15 mm beyond the block's faces along the closing
axis, so a block whose place grasp would close along the line may not land next to a block
already there: it goes to a free spot first, turned so that its next grasp closes across the
line. Blocks standing in the line's way are moved aside first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.state_machine import NeedAnotherLook, PickPlace, Policy
from ..errors import PlanningError
from ..perception.detect import Detection
from ..planning.pick_place import HOME_Q, PickPlacePlan, plan_pick_place
from ..workcell import BLOCK_SIZE_M
from .policies import free_spots
from .types import Briefing

__all__ = ["Line", "LineEmUp", "choose_line", "ORDER", "GAP_M"]

#: The handout's order along the line.
ORDER = ("black", "red", "orange", "yellow", "green", "blue", "violet", "pink")
#: Gap between neighbours' faces [m]: the handout allows 10 mm. Far out, a landing block swings
#: a few mm towards the base (the stretched arm sags), which is along the line near its ends.
GAP_M = 0.006
#: Distances of the line from the base tried, and the directions of its normal [m, rad].
LINE_DIST_M = (0.115, 0.12, 0.13)
LINE_NORMALS_RAD = tuple(np.radians(np.arange(0.0, 360.0, 5.0)))
#: The corridor kept free around the line: half its width (the open boards reach 34 mm from a
#: held block's centre, plus half a turned block beside them) and how far past the end slots [m].
CORRIDOR_HALF_M = 0.062
CORRIDOR_END_M = 0.045
#: A block this close (xy) to a slot stands on it; within PLACE_TOL_M of its centre it counts as placed [m].
ON_SLOT_M = 0.025
PLACE_TOL_M = 0.005
#: A detection this close (xy) to an aside spot is the block put there [m].
ON_SPOT_M = 0.025
#: Aside spots: rings a straight-down grasp reaches [m].
ASIDE_RADII_M = (0.13, 0.155, 0.18)
#: Yaws tried for a block set down to be re-grasped across the line [rad].
TURN_YAWS_RAD = tuple(np.radians((0.0, 45.0, 22.5, 67.5)))


@dataclass(frozen=True)
class Line:
    """Slots along a straight line: the middle (x, y), the unit direction from slot 0 on, the
    slot count and the pitch between centres [m]."""

    centre_m: np.ndarray
    dir_xy: np.ndarray
    n: int = len(ORDER)
    pitch_m: float = BLOCK_SIZE_M + GAP_M

    @property
    def normal_xy(self) -> np.ndarray:
        return np.array([-self.dir_xy[1], self.dir_xy[0]])

    @property
    def yaw_rad(self) -> float:
        """A block square to the line has this yaw (modulo 90 deg)."""
        return math.atan2(self.dir_xy[1], self.dir_xy[0]) % (math.pi / 2)

    def slot(self, i: int) -> np.ndarray:
        """Bottom-face centre of slot i on the board [m]."""
        xy = self.centre_m + (i - (self.n - 1) / 2) * self.pitch_m * self.dir_xy
        return np.array([xy[0], xy[1], 0.0])

    def slots(self) -> list[np.ndarray]:
        return [self.slot(i) for i in range(self.n)]

    def along_across(self, xy: np.ndarray) -> tuple[float, float]:
        """Position of xy along the line (0 = its middle) and its distance from it [m]."""
        v = np.asarray(xy[:2], float) - self.centre_m
        return float(v @ self.dir_xy), abs(float(v @ self.normal_xy))

    def in_corridor(self, xy: np.ndarray) -> bool:
        s, off = self.along_across(xy)
        end = (self.n - 1) / 2 * self.pitch_m + CORRIDOR_END_M
        return off < CORRIDOR_HALF_M and abs(s) < end


def _column_height(d: Detection) -> int:
    return d.level + 1


def choose_line(seen: list[Detection], n: int = len(ORDER)) -> Line:
    """The line in the way of the fewest blocks (counted by column height: each must be moved
    aside), then nearest the base; slot 0 at the end turned clockwise seen from above."""
    best: tuple[tuple, Line] | None = None
    for d_m in LINE_DIST_M:
        for th in LINE_NORMALS_RAD:
            nrm = np.array([math.cos(th), math.sin(th)])
            line = Line(d_m * nrm, np.array([nrm[1], -nrm[0]]), n)
            in_way = sum(_column_height(d) for d in seen if line.in_corridor(d.xyz_m))
            near = sum(1 for d in seen if line.along_across(d.xyz_m)[1] < 2 * CORRIDOR_HALF_M)
            key = (in_way, near, d_m)
            if best is None or key < best[0]:
                best = (key, line)
    assert best is not None
    return best[1]


def _plan(action: PickPlace, policy: Policy, seen: list[Detection]) -> PickPlacePlan:
    """The plan the state machine will make for ``action`` (it plans from home)."""
    return plan_pick_place(
        action.block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2], action.block.yaw_rad, action.place_bottom_m, HOME_Q,
        place_yaw_rad=action.place_yaw_rad, obstacles=policy.obstacles(seen, action.block),
        regrasp_spots=policy.regrasp_spots(seen),
    )


class LineEmUp(Policy):
    """Event 3: black, red, orange, yellow, green, blue, violet, pink along one line."""

    def __init__(self, briefing: Briefing | None = None, order: tuple[str, ...] = ORDER) -> None:
        self.order = tuple(order)
        self.line: Line | None = None
        self._kind: dict[int, str] = {}  # id(action) -> "slot" / "aside"

    # --- what is where ----------------------------------------------------------------------
    def _occupant(self, seen: list[Detection], i: int) -> Detection | None:
        here = [d for d in seen if np.hypot(*(d.xyz_m[:2] - self.line.slot(i)[:2])) < ON_SLOT_M]
        return max(here, key=lambda d: d.xyz_m[2]) if here else None

    def _placed(self, seen: list[Detection]) -> dict[int, Detection]:
        """Slots holding their block, alone, on the board, within PLACE_TOL_M of the centre."""
        out = {}
        for i, colour in enumerate(self.order):
            d = self._occupant(seen, i)
            if (d is not None and d.colour == colour and d.level == 0
                    and np.hypot(*(d.xyz_m[:2] - self.line.slot(i)[:2])) < PLACE_TOL_M):
                out[i] = d
        return out

    def _slot_clear(self, loose: list[Detection], i: int, moving: Detection) -> bool:
        """No block but the moving one (and those placed in their slots) within a block's
        diagonal of slot i's centre."""
        c = self.line.slot(i)[:2]
        return all(d is moving or np.hypot(*(d.xyz_m[:2] - c)) >= BLOCK_SIZE_M * math.sqrt(2) for d in loose)

    def _neighbours_empty(self, seen: list[Detection], i: int, moving: Detection) -> bool:
        """No block along the line within reach of boards closing along it at slot i."""
        s_i = (i - (self.line.n - 1) / 2) * self.line.pitch_m
        for d in seen:
            if d is moving:
                continue
            s, off = self.line.along_across(d.xyz_m)
            if off < BLOCK_SIZE_M and abs(s - s_i) < BLOCK_SIZE_M + 0.02:
                return False
        return True

    def _inner_free(self, placed: dict[int, Detection], i: int) -> bool:
        """Slot i's neighbour towards the line's middle is empty, or i is a middle slot (a
        block landing near an end swings towards the middle, on to that neighbour)."""
        mid = (self.line.n - 1) / 2
        return abs(i - mid) < 1 or (i + 1 if i < mid else i - 1) not in placed

    def _closes_across(self, plan: PickPlacePlan) -> bool:
        c = plan.place.closing_rad
        return abs(math.cos(c) * self.line.dir_xy[0] + math.sin(c) * self.line.dir_xy[1]) < math.cos(math.radians(45))

    # --- the policy ---------------------------------------------------------------------------
    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        if self.line is None:
            self.line = choose_line(seen, len(self.order))
        placed = self._placed(seen)
        if len(placed) == len(self.order):
            return None
        done = {id(d) for d in placed.values()}
        loose = [d for d in seen if id(d) not in done]
        fits: list[tuple[bool, PickPlace]] = []  # (safe, move) straight to a slot
        turn: list[tuple[bool, PickPlace]] = []  # ... that must be set down turned first
        for d in loose:
            i = self.order.index(d.colour) if d.colour in self.order else -1
            if i < 0 or i in placed or not self._slot_clear(loose, i, d):
                continue
            act = PickPlace(d, self.line.slot(i), self.line.yaw_rad, f"{d.colour} to slot {i}")
            try:
                plan = _plan(act, self, seen)
            except PlanningError:
                continue
            safe = self._inner_free(placed, i)
            ok = self._closes_across(plan) or self._neighbours_empty(seen, i, d)
            (fits if ok else turn).append((safe, act))
        outer_first = lambda sa: (not sa[0], -abs(self.order.index(sa[1].block.colour) - (len(self.order) - 1) / 2))  # noqa: E731
        fits.sort(key=outer_first)
        turn.sort(key=outer_first)
        in_way = sorted((d for d in loose if self.line.in_corridor(d.xyz_m)), key=lambda d: -d.level)
        stacked = sorted((d for d in loose if d.level > 0), key=lambda d: -d.level)
        for safe in (True, False):
            # A block free on top goes straight to its slot; first where its inner neighbour
            # is not there yet (it would land on it), outer slots first.
            for s, act in fits:
                if s == safe:
                    return self._remember(act, "slot")
            # Blocks standing in the line's way go aside.
            if safe:
                for d in in_way:
                    act = self._aside(d, seen, None)
                    if act is not None:
                        return act
            # A block that would land closing along the line, next to a neighbour: set it down
            # turned, so that it is grasped across the line next time.
            for s, act in turn:
                if s == safe:
                    turned = self._turn(act, seen)
                    if turned is not None:
                        return turned
        # Uncover: the top of the highest column goes aside.
        for d in stacked:
            act = self._aside(d, seen, None)
            if act is not None:
                return act
        missing = [c for i, c in enumerate(self.order) if i not in placed and all(d.colour != c for d in loose)]
        if missing and not final:
            raise NeedAnotherLook(f"{', '.join(missing)} not in view")
        raise PlanningError(
            f"{len(placed)} of {len(self.order)} blocks in the line and no move left"
            + (f" ({', '.join(missing)} nowhere to be seen)" if missing else "")
        )

    def _spots(self, seen: list[Detection], near: np.ndarray) -> list[np.ndarray]:
        spots = [p for p in free_spots(seen, self.line.slots(), radii=ASIDE_RADII_M) if not self.line.in_corridor(p)]
        return sorted(spots, key=lambda p: float(np.hypot(*(p[:2] - near[:2]))))

    def _aside(self, d: Detection, seen: list[Detection], yaw: float | None) -> PickPlace | None:
        for spot in self._spots(seen, d.xyz_m)[:6]:
            act = PickPlace(d, spot, yaw, f"{d.colour} aside to ({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm")
            try:
                _plan(act, self, seen)
            except PlanningError:
                continue
            return self._remember(act, "aside")
        return None

    def _turn(self, act: PickPlace, seen: list[Detection]) -> PickPlace | None:
        """A move to a free spot, at a yaw from which the block's move to its slot closes across
        the line; None when no tried spot and yaw does."""
        d = act.block
        for spot in self._spots(seen, d.xyz_m)[:4]:
            for dyaw in TURN_YAWS_RAD:
                yaw = (self.line.yaw_rad + dyaw) % (math.pi / 2)
                first = PickPlace(d, spot, yaw, f"{d.colour} set down turned at ({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm "
                                  "to be grasped across the line")
                try:
                    p1 = _plan(first, self, seen)
                except PlanningError:
                    continue
                there = Detection(d.colour, spot + [0.0, 0.0, BLOCK_SIZE_M], p1.place_yaw_rad, 0, d.confidence, d.pixel, d.area_ratio)
                after = [there if o is d else o for o in seen]
                try:
                    p2 = _plan(PickPlace(there, act.place_bottom_m, act.place_yaw_rad), self, after)
                except PlanningError:
                    continue
                if self._closes_across(p2):
                    return self._remember(first, "aside")
        return None

    def _remember(self, act: PickPlace, kind: str) -> PickPlace:
        self._kind = {id(act): kind}
        return act

    def verify(self, action: PickPlace, seen: list[Detection]) -> bool:
        target = action.place_bottom_m[:2]
        here = [d for d in seen if np.hypot(*(d.xyz_m[:2] - target)) < ON_SPOT_M]
        top = max(here, key=lambda d: d.xyz_m[2]) if here else None
        if top is None or top.colour != action.block.colour or top.level != 0:
            return False
        if self._kind.get(id(action)) == "slot":
            return float(np.hypot(*(top.xyz_m[:2] - target))) < PLACE_TOL_M
        return True

    def regrasp_spots(self, seen: list[Detection]) -> list[np.ndarray]:
        return self._spots(seen, np.zeros(3)) if self.line is not None else []
