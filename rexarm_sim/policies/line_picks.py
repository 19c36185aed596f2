"""Line 'em up's picks: a block in the line or beside a neighbour picked so that the open
gripper boards do not come down on another block, and the plan the state machine will make for
a move (it plans from home), read before the move is chosen.

A pick the planner would enter by its unchecked transit is aimed a few mm nearer the base; a
pick whose open boards would come down on a neighbour is aimed a few degrees off the block's yaw
(which tips the planner's choice of closing axis), else asked to close across the line (or across
the direction to the nearest neighbour), aimed off the block's centre away from a neighbour the
boards' overhang would reach (the planner sets the block down as it is then held).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..control.state_machine import PickPlace, Policy
from ..errors import PlanningError
from ..perception.detect import Detection
from ..planning.pick_place import HOME_Q, Obstacle, PickPlacePlan, plan_pick_place
from ..workcell import BLOCK_SIZE_M
from .line import Line, LineEmUpParams, side_aim

__all__ = ["LinePicks", "plan_from_home", "same_block"]


def _blind(plan: PickPlacePlan) -> bool:
    """Does the plan enter its pick by the planner's unchecked transit (home, then the pre-grasp)?"""
    return [w.name for w in plan.waypoints[:2]] == ["C0", "C2"]


def same_block(a: Detection, b: Detection, near_m: float) -> bool:
    """Is b the block a (b may be a aimed at a few mm or degrees off; near_m [m])?"""
    return a.colour == b.colour and float(np.hypot(*(a.xyz_m[:2] - b.xyz_m[:2]))) < near_m


def _nearer_base(d: Detection, by_m: float) -> Detection:
    if by_m == 0.0:
        return d
    xy = d.xyz_m[:2]
    return replace(d, xyz_m=np.array([*(xy * (1.0 - by_m / float(np.hypot(*xy)))), d.xyz_m[2]]))


def plan_from_home(action: PickPlace, policy: Policy, seen: list[Detection]) -> PickPlacePlan:
    """The plan the state machine will make for ``action`` (it plans from home)."""
    return plan_pick_place(
        action.block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2], action.block.yaw_rad, action.place_bottom_m, HOME_Q,
        place_yaw_rad=action.place_yaw_rad, obstacles=policy.obstacles(seen, action.block),
        regrasp_spots=policy.regrasp_spots(seen), pick_closing_rad=action.pick_closing_rad,
        grip_offset_m=action.grip_offset_m,
    )


class LinePicks:
    """The picks of a line 'em up policy (``params``, ``line``, ``regrasp_spots`` are the policy's)."""

    params: LineEmUpParams
    line: Line | None

    def _same(self, a: Detection, b: Detection) -> bool:
        return same_block(a, b, self.params.same_place_m)

    def _boards_clear(self, seen: list[Detection], xy: np.ndarray, moving: Detection, closing_rad: float | None = None) -> bool:
        """No block but the moving one where open boards closing at xy along ``closing_rad``
        (default: along the line) would come down."""
        c = self.line.dir_xy if closing_rad is None else np.array([math.cos(closing_rad), math.sin(closing_rad)])
        for d in seen:
            v = d.xyz_m[:2] - xy[:2]
            if (not self._same(d, moving) and abs(float(v @ [-c[1], c[0]])) < BLOCK_SIZE_M
                    and abs(float(v @ c)) < BLOCK_SIZE_M + self.params.boards_reach_m):
                return False
        return True

    def _planned(self, act: PickPlace, seen: list[Detection]) -> tuple[PickPlace, PickPlacePlan]:
        """The move and its plan, its pick aimed nearer the base where that avoids a blind
        approach (params.pick_shifts_m) and off the block's yaw where the open boards would otherwise
        come down on a neighbour (params.pick_yaw_nudges_rad); raises PlanningError when no aim works.
        Off the line, a pick whose boards come down by a neighbour is the last choice; in the
        line it is none."""
        d = act.block
        in_line = self.line.in_corridor(d.xyz_m)
        side = side_aim(self.line, d, seen, self.params) * self.line.dir_xy if in_line else np.zeros(2)
        best: tuple[tuple[bool, bool], PickPlace, PickPlacePlan] | None = None
        aims = ([(shift, 0.0) for shift in self.params.pick_shifts_m]
                + [(0.0, dyaw) for dyaw in self.params.pick_yaw_nudges_rad])
        for shift, dyaw in aims:
            aimed = replace(act, block=replace(_nearer_base(d, shift), yaw_rad=(d.yaw_rad + dyaw) % (math.pi / 2)))
            try:
                aimed, plan = self._side_aimed(aimed, seen, side)
            except PlanningError:
                continue
            # Where the boards come down: on the block, or on the aim off its centre beside a neighbour.
            crowded = not self._boards_clear(seen, d.xyz_m + np.r_[aimed.grip_offset_m, 0.0], d, plan.pick.closing_rad)
            if crowded and in_line:
                continue  # the open boards would come down on a neighbour in the line
            rank = (crowded, _blind(plan))
            if rank == (False, False):
                return aimed, plan
            if best is None or rank < best[0]:
                best = (rank, aimed, plan)
        if best is None or best[0][0]:  # no aim tipped the planner's choice off the neighbours
            clear = self._clear_of_neighbours(act, seen, side if in_line else None)
            best = clear if clear is not None else best
        if best is None:
            raise PlanningError(f"no plan picks the {d.colour} block")
        return best[1], best[2]

    def _clear_of_neighbours(self, act: PickPlace, seen: list[Detection], side: np.ndarray | None
                             ) -> tuple[tuple[bool, bool], PickPlace, PickPlacePlan] | None:
        """A pick that closes across the line (``side``: aimed that far off the block's centre),
        or off the line across the direction to the nearest neighbour, aimed away from it where
        the boards' overhang would reach it; its boards clear of every neighbour; None if none."""
        d, p = act.block, self.params
        if side is not None:
            u = self.line.dir_xy
        else:
            others = [o for o in seen if not self._same(o, d)]
            if not others:
                return None
            o = min(others, key=lambda o: float(np.hypot(*(o.xyz_m[:2] - d.xyz_m[:2]))))
            dist = float(np.hypot(*(o.xyz_m[:2] - d.xyz_m[:2])))
            if dist > BLOCK_SIZE_M + p.boards_reach_m + BLOCK_SIZE_M / 2:
                return None
            u = (o.xyz_m[:2] - d.xyz_m[:2]) / dist
            side = -u * float(np.clip(p.pick_side_clear_m - (dist - BLOCK_SIZE_M), 0.0, p.max_side_aim_m))
        aimed = replace(act, pick_closing_rad=math.atan2(u[0], -u[1]))  # across u
        try:
            aimed, plan = self._side_aimed(aimed, seen, side)
        except PlanningError:
            return None
        if not self._boards_clear(seen, d.xyz_m + np.r_[aimed.grip_offset_m, 0.0], d, plan.pick.closing_rad):
            return None
        return (False, _blind(plan)), aimed, plan

    def _side_aimed(self, act: PickPlace, seen: list[Detection], side_xy: np.ndarray) -> tuple[PickPlace, PickPlacePlan]:
        """``act`` with its pick aimed side_xy off the block's centre (the planner sets the block
        down as it then sits in the hand), and its plan; raises PlanningError when there is none
        (a re-grasp would hold it elsewhere)."""
        if not np.any(side_xy):
            return act, plan_from_home(act, self, seen)
        out = replace(act, grip_offset_m=(float(side_xy[0]), float(side_xy[1])))
        plan = plan_from_home(out, self, seen)
        if plan.regrasp_at is not None:
            raise PlanningError(f"no direct plan picks the {act.block.colour} block aimed off its centre")
        return out, plan

    def obstacles(self, seen: list[Detection], moving: Detection) -> list[Obstacle]:
        """Every block seen but the moving one (which may be aimed at a few mm off its detection)."""
        return [Obstacle(float(d.xyz_m[0]), float(d.xyz_m[1]), float(d.xyz_m[2])) for d in seen
                if not self._same(d, moving)]
