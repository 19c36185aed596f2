"""What each event wants done next, decided from the camera's detections only.

A policy keeps what it has built (a stack's height, a line's length) and checks each move
against a fresh detection. Spots are chosen where nothing was seen.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable

import numpy as np

from ..control.state_machine import NeedAnotherLook, PickPlace, Policy
from ..errors import FileFormatError, PlanningError
from ..perception.detect import Detection
from ..workcell import BLOCK_SIZE_M, COLOUR_NAMES
from .types import Briefing

__all__ = ["PickNStack", "StackEmHigh", "POLICIES", "policy_for", "free_spots"]

_NEAR_M = 0.025  # a detection this close (xy) to a spot is on it
_CLEAR_M = 0.065  # a free spot has no detection within this


def free_spots(seen: list[Detection], avoid: list[np.ndarray], radii=(0.16, 0.22), step_deg: float = 20.0) -> list[np.ndarray]:
    """Board spots (bottom centres, level 0) with nothing seen near them, nearest ring first."""
    out = []
    for r in radii:
        for a in np.radians(np.arange(-180.0, 180.0, step_deg)):
            p = np.array([r * math.cos(a), r * math.sin(a), 0.0])
            if all(np.hypot(*(d.xyz_m[:2] - p[:2])) > _CLEAR_M for d in seen) and all(
                np.hypot(*(q[:2] - p[:2])) > _CLEAR_M for q in avoid
            ):
                out.append(p)
    return out


def _at(d: Detection, xy: np.ndarray) -> bool:
    return float(np.hypot(*(d.xyz_m[:2] - xy[:2]))) < _NEAR_M


def _top_at(seen: list[Detection], xy: np.ndarray) -> Detection | None:
    here = [d for d in seen if _at(d, xy)]
    return max(here, key=lambda d: d.xyz_m[2]) if here else None


class _StackBuilder(Policy):
    """Shared by the stacking events: a stack at one spot, grown one verified level at a time."""

    def __init__(self, stack_xy: tuple[float, float]) -> None:
        self.stack = np.array([stack_xy[0], stack_xy[1], 0.0])
        self.height = 0
        self.stack_yaw = math.atan2(stack_xy[1], stack_xy[0]) % (math.pi / 2)  # radial: re-grasp friendly

    def _onto_stack(self, d: Detection) -> PickPlace:
        return PickPlace(d, self.stack + [0.0, 0.0, self.height * BLOCK_SIZE_M], self.stack_yaw,
                         f"{d.colour} onto the stack (level {self.height})")

    def regrasp_spots(self, seen: list[Detection]) -> list[np.ndarray]:
        return free_spots(seen, [self.stack])

    def _stack_ok(self, action: PickPlace, seen: list[Detection]) -> bool:
        top = _top_at(seen, self.stack)
        return top is not None and top.colour == action.block.colour and top.level == self.height

    def _resync(self, seen: list[Detection], order: tuple[str, ...] | None) -> Detection | None:
        """Re-read the stack's height from what is seen (a block may have fallen off). Returns
        the stack's top when it is the wrong colour (it must come off), else None."""
        top = _top_at(seen, self.stack)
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

    def __init__(self, briefing: Briefing | None = None, stack_xy: tuple[float, float] = (-0.13, 0.0)) -> None:
        super().__init__(stack_xy)

    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        self._resync(seen, None)
        todo = [d for d in seen if d.colour in self.COLOURS and not _at(d, self.stack)]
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

class StackEmHigh(_StackBuilder):
    """Event 4: one stack in colour order, black at the bottom. Blocks buried under others are
    uncovered first: the top of the stack hiding them goes to a free spot."""

    def __init__(self, briefing: Briefing | None = None,
                 stack_xy: tuple[float, float] = (0.13 * math.cos(math.radians(135)), 0.13 * math.sin(math.radians(135)))) -> None:
        super().__init__(stack_xy)
        self._moving_aside: PickPlace | None = None

    def _wanted(self) -> str | None:
        return COLOUR_NAMES[self.height] if self.height < len(COLOUR_NAMES) else None

    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        wrong_top = self._resync(seen, COLOUR_NAMES)
        if wrong_top is not None:  # the stack's top is out of order: take it off first
            return self._aside(wrong_top, seen)
        want = self._wanted()
        if want is None:
            return None
        elsewhere = [d for d in seen if not _at(d, self.stack)]
        found = [d for d in elsewhere if d.colour == want]
        if found:
            self._moving_aside = None
            return self._onto_stack(found[0])
        buried_under = [d for d in elsewhere if d.level > 0]
        if not buried_under:
            if not final:
                raise NeedAnotherLook(f"no {want} block in view")
            raise PlanningError(f"the {want} block is nowhere to be seen (stack has {self.height} of {len(COLOUR_NAMES)})")
        return self._aside(max(buried_under, key=lambda d: d.level), seen)

    def _aside(self, top: Detection, seen: list[Detection]) -> PickPlace | None:
        spots = free_spots(seen, [self.stack], radii=(0.15, 0.19))
        if not spots:
            return None
        spot = min(spots, key=lambda p: float(np.hypot(*(p[:2] - top.xyz_m[:2]))))
        self._moving_aside = PickPlace(top, spot, None, f"{top.colour} off a stack, aside to "
                                       f"({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm")
        return self._moving_aside

    def verify(self, action: PickPlace, seen: list[Detection]) -> bool:
        if action is self._moving_aside:
            here = _top_at(seen, action.place_bottom_m)
            return here is not None and here.colour == action.block.colour and here.level == 0
        return self._stack_ok(action, seen)

    def completed(self, action: PickPlace, seen: list[Detection]) -> None:
        self._moving_aside = None


#: Event -> "module:factory" of its controller; a factory takes the run's Briefing.
POLICIES: dict[str, str] = {
    "pick_n_stack": f"{__name__}:PickNStack",
    "stack_em_high": f"{__name__}:StackEmHigh",
    "wacky_pick_n_place": f"{__package__}.wacky:WackyPickNPlace",
    "line_em_up": f"{__package__}.line_up:LineEmUp",
    "block_mover": f"{__package__}.block_mover:BlockMover",
}


def _factory(event: str) -> Callable[[Briefing], Policy] | None:
    module, _, name = POLICIES.get(event, ":").partition(":")
    if not module:
        return None
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module:  # a real import error inside the module
            raise
        return None
    return getattr(mod, name, None)


def available() -> list[str]:
    """Events that have a controller."""
    return sorted(e for e in POLICIES if _factory(e) is not None)


def policy_for(event: str, briefing: Briefing) -> Policy:
    """The event's controller policy for one run."""
    make = _factory(event)
    if make is None:
        raise FileFormatError(f"no controller for event {event!r} yet; available: {', '.join(available())}")
    return make(briefing)
