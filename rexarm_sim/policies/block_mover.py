"""Event 5, block mover (REFERENCE.md 6.5): slide the block, or the stack, standing on the
path's first corner through the others, without lifting or turning it (control/slide says
how). The camera tells where the column is; the Briefing gives only the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.slide import DEFAULT_PARAMS, Slide, SlideParams
from ..control.state_machine import NeedAnotherLook, Policy
from ..errors import FileFormatError, PlanningError
from ..perception.detect import Detection
from ..rehearsal.types import Briefing

__all__ = ["BlockMover", "BlockMoverParams", "remaining_path"]


@dataclass(frozen=True)
class BlockMoverParams:
    """BlockMover's tunables."""

    #: A column whose top is seen this close (xy) to the path's first corner is the one to
    #: move [m]: a block side, so a neighbour is not taken for it.
    start_radius_m: float = 0.04
    #: The last corner counts as reached when the column's centre is seen this close to it [m]
    #: (the task files allow 20 mm; the slide aims at that corner itself) ...
    reached_m: float = 0.010
    #: ... and one on the way, this close [m]: a side's push stops up to the slide's
    #: corner_cut_m + arrive_m short of its end corner, and the next side goes on from there.
    passed_m: float = 0.018
    #: How the column is slid (control/slide/params.py).
    slide: SlideParams = DEFAULT_PARAMS


def remaining_path(path_m: np.ndarray, xy: np.ndarray,
                   params: BlockMoverParams = BlockMoverParams()) -> tuple[tuple[float, float], ...]:
    """The corners still ahead of a column at xy: the ones after the side it is nearest to
    (the later side where two are equally near, i.e. at a corner), nothing when it stands on
    the last corner."""
    if np.hypot(*(xy - path_m[-1])) <= params.reached_m:
        return ()
    dist = []
    for a, b in zip(path_m[:-1], path_m[1:]):
        t = float(np.clip((xy - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
        dist.append(float(np.hypot(*(xy - a - t * (b - a)))))
    best = min(range(len(dist)), key=lambda i: (round(dist[i], 3), -i))
    if best + 2 < len(path_m) and np.hypot(*(xy - path_m[best + 1])) <= params.passed_m:
        best += 1  # standing on the side's end corner: the next side is ahead
    return tuple((float(x), float(y)) for x, y in path_m[best + 1 :])


class BlockMover(Policy):
    """Slide the column found on the path's first corner along the whole path, once; a slide
    that does not end on the last corner is retried from where the camera sees the column."""

    def __init__(self, briefing: Briefing, params: BlockMoverParams = BlockMoverParams()) -> None:
        self.params = params
        if len(briefing.path_m) < 2:
            raise FileFormatError(f"block mover needs a path of at least two corners, got {len(briefing.path_m)}")
        self.path_m = np.array(briefing.path_m, dtype=float)
        self.top: Detection | None = None  # the column's top as first seen

    def _column_top(self, seen: list[Detection]) -> Detection | None:
        if self.top is None:
            here = [d for d in seen if np.hypot(*(d.xyz_m[:2] - self.path_m[0])) <= self.params.start_radius_m]
            return max(here, key=lambda d: d.level) if here else None
        same = [d for d in seen if d.colour == self.top.colour and d.level == self.top.level]
        return min(same, key=lambda d: min(float(np.hypot(*(d.xyz_m[:2] - p))) for p in self.path_m)) if same else None

    def next_action(self, seen: list[Detection], final: bool = False) -> Slide | None:
        top = self._column_top(seen)
        if top is None:
            where = "on the path's first corner" if self.top is None else f"({self.top.colour}, level {self.top.level})"
            if not final:
                raise NeedAnotherLook(f"no column {where} in view")
            raise PlanningError(f"no column {where} in view from either pose")
        self.top = self.top or top
        xy = np.asarray(top.xyz_m[:2], dtype=float)
        ahead = remaining_path(self.path_m, xy, self.params)
        if not ahead:
            return None
        return Slide(top, ((float(xy[0]), float(xy[1])),) + ahead,
                     f"slide the {top.colour} {'stack' if top.level else 'block'} through {len(ahead)} corner(s)",
                     self.params.slide)

    def verify(self, action: Slide, seen: list[Detection]) -> bool:
        top = self._column_top(seen)
        return top is not None and float(np.hypot(*(top.xyz_m[:2] - action.path_m[-1]))) <= self.params.reached_m
