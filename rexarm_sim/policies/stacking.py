"""The stacking events: pick n' stack (event 1) and stack 'em high (event 4).

A policy keeps what it has built (the stack's height) and checks each move against a fresh
detection. Spots are chosen where nothing was seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..control.state_machine import NeedAnotherLook, PickPlace, Policy
from ..errors import PlanningError
from ..perception.detect import Detection
from ..planning.pick_place import HOME_Q, plan_pick_place
from ..workcell import BLOCK_SIZE_M, COLOUR_NAMES
from ..rehearsal.types import Briefing
from .spots import free_spots

__all__ = ["PickNStack", "StackEmHigh", "StackingParams", "PickNStackParams", "StackEmHighParams", "stack_spot",
           "in_shadow"]


def _ring(radii_m: tuple[float, ...], angles_deg: tuple[float, ...]) -> tuple[tuple[float, float], ...]:
    """(x, y) of each angle on each ring, ring by ring [m]."""
    return tuple((r * math.cos(math.radians(a)), r * math.sin(math.radians(a))) for r in radii_m for a in angles_deg)


@dataclass(frozen=True)
class StackingParams:
    """What both stacking policies share."""

    #: A detection this close (xy) to the stack's spot is on it [m]: well inside a block side.
    near_m: float = 0.025
    #: Re-grasp spots: rings a straight-down grasp reaches [m] ...
    regrasp_radii_m: tuple[float, ...] = (0.16, 0.22)
    #: ... with no detection within this, room for the open hand beside a block [m].
    spot_clear_m: float = 0.065


@dataclass(frozen=True)
class PickNStackParams(StackingParams):
    """PickNStack's tunables."""

    #: Where it may stack (bottom centres on the left half, the default first) [m]: the blocks
    #: start on the right half.
    spots_m: tuple[tuple[float, float], ...] = _ring((0.13, 0.16, 0.11), (180, 160, 200, 140, 220))


@dataclass(frozen=True)
class StackEmHighParams(StackingParams):
    """StackEmHigh's tunables."""

    #: The stack's spot until the first look chooses one [m]: in reach, on the left.
    default_spot_m: tuple[float, float] = _ring((0.13,), (135,))[0]
    #: Where it may build (bottom centres on rings around the base) [m]: close enough to put an
    #: eight-high top within reach, far enough out for the hand to fit ...
    stack_radii_m: tuple[float, ...] = (0.13, 0.12, 0.14)
    #: ... tried every this many degrees round each ring [deg].
    stack_step_deg: float = 10.0
    #: A stack spot keeps this far from every block seen at the start [m]: room to pick them.
    stack_clear_m: float = 0.075
    #: The overhead camera cannot see behind a tall stack: about this far out from it, radially
    #: from the camera's nadir (the base) [m] ...
    shadow_length_m: float = 0.10
    #: ... with this half-width [m].
    shadow_half_width_m: float = 0.035
    #: Blocks set aside go on these rings [m]: outside the stack's ring, within reach.
    aside_radii_m: tuple[float, ...] = (0.15, 0.19)
    #: A block is put aside on the nearest of this many free spots that it reaches without a
    #: re-grasp (a re-grasp costs 6-10 s), else on the nearest.
    aside_tries: int = 6


def _at(d: Detection, xy: np.ndarray, near_m: float) -> bool:
    return float(np.hypot(*(d.xyz_m[:2] - xy[:2]))) < near_m


def _plans_direct(d: Detection, bottom: np.ndarray, yaw: float | None, obstacles: list, direct: bool = True) -> bool:
    """Does moving d to stand on bottom (at yaw, or any) plan from home without a re-grasp,
    with full approaches at both ends (``direct``; else: does it plan at all)?"""
    try:
        plan_pick_place(d.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2], d.yaw_rad, bottom, HOME_Q, place_yaw_rad=yaw,
                        obstacles=obstacles, full_only=direct)
    except PlanningError:
        return False
    return True


def _top_at(seen: list[Detection], xy: np.ndarray, near_m: float) -> Detection | None:
    here = [d for d in seen if _at(d, xy, near_m)]
    return max(here, key=lambda d: d.xyz_m[2]) if here else None


class _StackBuilder(Policy):
    """Shared by the stacking events: a stack at one spot, grown one verified level at a time."""

    def __init__(self, stack_xy: tuple[float, float], params: StackingParams) -> None:
        self.params = params
        self.height = 0
        self._top: Detection | None = None  # the stack's top, as last seen
        self._set_stack(stack_xy)

    def _set_stack(self, xy: tuple[float, float]) -> None:
        self.stack = np.array([xy[0], xy[1], 0.0])
        self.stack_yaw = math.atan2(xy[1], xy[0]) % (math.pi / 2)  # radial: re-grasp friendly

    def _at(self, d: Detection, xy: np.ndarray) -> bool:
        return _at(d, xy, self.params.near_m)

    def _onto_stack(self, d: Detection) -> PickPlace:
        """Centred on the stack's top as last seen, so placing errors do not add up into a
        leaning stack (on the spot itself while it is empty). The yaw stays radial: a top's own
        yaw would rule out most of the tilted grasps that reach a tall stack."""
        top = self._top
        xy = top.xyz_m[:2] if top is not None else self.stack[:2]
        return PickPlace(d, np.array([xy[0], xy[1], self.height * BLOCK_SIZE_M]), self.stack_yaw,
                         f"{d.colour} onto the stack (level {self.height})")

    def regrasp_spots(self, seen: list[Detection]) -> list[np.ndarray]:
        return free_spots(seen, [self.stack], radii_m=self.params.regrasp_radii_m, clear_m=self.params.spot_clear_m)

    def _stack_ok(self, action: PickPlace, seen: list[Detection]) -> bool:
        top = _top_at(seen, self.stack, self.params.near_m)
        return top is not None and top.colour == action.block.colour and top.level == self.height

    def _resync(self, seen: list[Detection], order: tuple[str, ...] | None) -> Detection | None:
        """Re-read the stack's height from what is seen (a block may have fallen off). Returns
        the stack's top when it is the wrong colour (it must come off), else None."""
        top = _top_at(seen, self.stack, self.params.near_m)
        self._top = top
        if top is None:
            self.height = 0
            return None
        self.height = top.level + 1
        if order is not None and (top.level >= len(order) or top.colour != order[top.level]):
            return top
        return None


class PickNStack(_StackBuilder):
    """Event 1: red, green and blue start on the right half; stack them on the left."""

    COLOURS = ("red", "green", "blue")

    def __init__(self, briefing: Briefing | None = None, stack_xy: tuple[float, float] | None = None,
                 params: PickNStackParams = PickNStackParams()) -> None:
        super().__init__(stack_xy or params.spots_m[0], params)
        self.params: PickNStackParams = params
        self._spot_chosen = stack_xy is not None

    def _choose_spot(self, todo: list[Detection]) -> None:
        """Stack where every block, in the order they will be moved, has a direct plan with a
        full approach at both ends: a re-grasp costs ~6 s (three took one run from 25 s to 45 s,
        two time-bonus steps). The first such spot of params.spots_m, else the one with the most
        such moves."""
        spots = self.params.spots_m
        order = sorted(todo, key=lambda d: float(np.hypot(*d.xyz_m[:2])))
        best, best_n = spots[0], -1
        for xy in spots:
            if any(np.hypot(*(d.xyz_m[:2] - xy)) <= self.params.spot_clear_m for d in todo):
                continue
            yaw = math.atan2(xy[1], xy[0]) % (math.pi / 2)
            n = 0
            for level, d in enumerate(order):
                if n + len(order) - level <= best_n:
                    break  # it cannot beat the best spot so far: the rest of its plans would change nothing
                n += _plans_direct(d, np.array([*xy, level * BLOCK_SIZE_M]), yaw, self.obstacles(order[level + 1:], d))
            if n > best_n:
                best, best_n = xy, n
            if n == len(order):
                break
        self._set_stack(best)
        self._spot_chosen = True

    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        self._resync(seen, None)
        todo = [d for d in seen if d.colour in self.COLOURS and not self._at(d, self.stack)]
        if not self._spot_chosen and todo and self.height == 0:
            self._choose_spot(todo)
            todo = [d for d in todo if not self._at(d, self.stack)]
        if not todo:
            if self.height < len(self.COLOURS):
                if not final:
                    raise NeedAnotherLook(f"{len(self.COLOURS) - self.height} block(s) not in view")
                raise PlanningError(f"the stack holds {self.height} of {len(self.COLOURS)} blocks and no other "
                                    f"{'/'.join(self.COLOURS)} block is in view")
            return None
        return self._onto_stack(min(todo, key=lambda d: float(np.hypot(*d.xyz_m[:2]))))

    def verify(self, action: PickPlace, seen: list[Detection]) -> bool:
        return self._stack_ok(action, seen)


def in_shadow(p: np.ndarray, stack: np.ndarray, params: StackEmHighParams = StackEmHighParams()) -> bool:
    """Is the point p (x, y) where a tall stack at ``stack`` hides the board from the camera?"""
    u = np.asarray(stack[:2], float) / max(float(np.hypot(*stack[:2])), 1e-9)
    v = np.asarray(p[:2], float) - stack[:2]
    return bool(0.0 < v @ u < params.shadow_length_m and abs(v @ [-u[1], u[0]]) < params.shadow_half_width_m)


def stack_spot(seen: list[Detection], params: StackEmHighParams = StackEmHighParams()) -> np.ndarray | None:
    """A free spot for a tall stack: clear of every block seen, none of them in the shadow the
    stack will cast for the camera; the one farthest from the nearest block wins."""
    best, best_gap = None, -1.0
    for r in params.stack_radii_m:
        for a in np.radians(np.arange(0.0, 360.0, params.stack_step_deg)):
            p = np.array([r * math.cos(a), r * math.sin(a)])
            gap = min((float(np.hypot(*(d.xyz_m[:2] - p))) for d in seen), default=1.0)
            if gap < params.stack_clear_m:
                continue
            if any(in_shadow(d.xyz_m, p, params) for d in seen):
                continue
            if gap > best_gap + 1e-9:
                best, best_gap = np.array([p[0], p[1], 0.0]), gap
        if best is not None:
            return best
    return None


class StackEmHigh(_StackBuilder):
    """Event 4: one stack in colour order, black at the bottom. Blocks buried under others are
    uncovered first: the top of the stack hiding them goes to a free spot. The stack's spot is
    chosen at the first look (stack_spot); a block the growing stack hides from the camera is
    fetched from where it was last seen."""

    def __init__(self, briefing: Briefing | None = None, stack_xy: tuple[float, float] | None = None,
                 params: StackEmHighParams = StackEmHighParams()) -> None:
        super().__init__(stack_xy or params.default_spot_m, params)
        self.params: StackEmHighParams = params
        self._spot_fixed = stack_xy is not None
        self._moving_aside: PickPlace | None = None
        self._last_seen: dict[str, Detection] = {}
        self._recalled: set[str] = set()

    def _wanted(self) -> str | None:
        return COLOUR_NAMES[self.height] if self.height < len(COLOUR_NAMES) else None

    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        if not self._spot_fixed:
            spot = stack_spot(seen, self.params)
            if spot is not None:
                self._set_stack((float(spot[0]), float(spot[1])))
            self._spot_fixed = True
        wrong_top = self._resync(seen, COLOUR_NAMES)
        if wrong_top is not None:  # the stack's top is out of order: take it off first
            return self._aside(wrong_top, seen)
        want = self._wanted()
        if want is None:
            return None
        elsewhere = [d for d in seen if not self._at(d, self.stack)]
        self._last_seen.update({d.colour: d for d in elsewhere})
        found = [d for d in elsewhere if d.colour == want]
        if found:
            self._moving_aside = None
            return self._onto_stack(found[0])
        buried_under = [d for d in elsewhere if d.level > 0]
        if not buried_under:
            if not final:
                raise NeedAnotherLook(f"no {want} block in view")
            last = self._last_seen.get(want)
            if last is not None and want not in self._recalled:  # hidden behind the stack, most likely
                self._recalled.add(want)
                move = self._onto_stack(last)
                return replace(move, label=f"{move.label}, where it was last seen")
            raise PlanningError(f"the {want} block is nowhere to be seen (stack has {self.height} of {len(COLOUR_NAMES)})")
        return self._aside(max(buried_under, key=lambda d: d.level), seen)

    def _aside(self, top: Detection, seen: list[Detection]) -> PickPlace:
        p = self.params
        spots = [s for s in free_spots(seen, [self.stack], radii_m=p.aside_radii_m, clear_m=p.spot_clear_m)
                 if not in_shadow(s, self.stack, p)]
        if not spots:
            raise PlanningError(f"no free spot to put the {top.colour} block aside")
        spots.sort(key=lambda s: float(np.hypot(*(s[:2] - top.xyz_m[:2]))))
        obstacles = self.obstacles(seen, top)
        spot = next((s for s in spots[:p.aside_tries] if _plans_direct(top, s, None, obstacles)), None)
        if spot is None:  # no direct move near: the nearest spot with any plan (a re-grasp, a partial approach)
            spot = next((s for s in spots if _plans_direct(top, s, None, obstacles, direct=False)), None)
        if spot is None:
            raise PlanningError(f"no free spot to put the {top.colour} block aside has a plan")
        self._moving_aside = PickPlace(top, spot, None, f"{top.colour} off a stack, aside to "
                                       f"({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm")
        return self._moving_aside

    def verify(self, action: PickPlace, seen: list[Detection]) -> bool:
        if action is self._moving_aside:
            here = _top_at(seen, action.place_bottom_m, self.params.near_m)
            return here is not None and here.colour == action.block.colour and here.level == 0
        return self._stack_ok(action, seen)

    def completed(self, action: PickPlace, seen: list[Detection]) -> None:
        self._moving_aside = None
