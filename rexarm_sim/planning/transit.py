"""Moving the arm between poses clear of what stands on the board: the obstacles, the
planner's clearances (PlanParams), the checks of a pose and of a swept joint-space move (by the
arm's collision geoms, planning/clearance.py), and the transits built from them: direct, via a
point straight above the goal, or via home."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from ..kinematics import fk_frames
from ..planner_ik import ik_nearest
from .clearance import Column, clearance
from .grasps import CLAMP_CENTRE_X_M

__all__ = ["HOME_Q", "PARAMS", "Obstacle", "PlanParams", "Waypoint", "links_clear", "links_hit", "look_sweeps",
           "raised", "sweeps", "transit", "way_home"]

#: C0: all joints zero, the arm straight up, clear of everything on the board.
HOME_Q = np.zeros(6)


@dataclass(frozen=True)
class PlanParams:
    """The planner's clearances, kept by the arm's collision geoms (planning/clearance.py)."""

    #: Links (the servos and brackets of the upper arm and forearm) above the board [m]: the
    #: arm sags up to ~5 mm at full reach, and a servo on the board stalls the arm.
    link_board_margin_m: float = 0.015
    #: The links and the hand at a grasp or pre-pose, from a column beside it [m]: the arm sags
    #: a few mm at reach (bench/table2_ik.py).
    rest_margin_m: float = 0.004
    #: Everything of the arm (and a carried block) in a transit, from every column [m]: the
    #: servos track a transit's joint-space line within a few mm at the hand; more margin
    #: turns direct transits onto high stacks into re-grasps.
    transit_margin_m: float = 0.005
    #: A transit is checked at least every this much of its largest joint change [rad] (the
    #: hand then moves under ~15 mm between samples at full reach), and at least this often.
    sweep_step_rad: float = math.radians(3.0)
    sweep_min_samples: int = 24
    #: The boards and the hand stay this far from what a block is set down on [m] ...
    place_clearance_m: float = 0.002
    #: ... by releasing the block up to this much higher than PLACE_DROP_M [m].
    max_extra_drop_m: float = 0.005
    #: Everything of the arm in a move to a look pose (a lean away from home), from every column
    #: [m]: a look needs to come near nothing, and the true arm may stand a few mm lower than its
    #: model (the horn offsets leave height unidentified), so more than a transit's margin.
    look_margin_m: float = 0.02


PARAMS = PlanParams()


@dataclass(frozen=True)
class Obstacle:
    """A block or stack to keep clear of: (x, y) of its centre [m] and the height of its top
    (its yaw unknown: kept clear of as the cylinder round its footprint)."""

    x_m: float
    y_m: float
    top_m: float

    def column(self) -> Column:
        return Column(self.x_m, self.y_m, self.top_m)


def _columns(obstacles: list[Obstacle]) -> list[Column]:
    return [o.column() for o in obstacles]


@dataclass(frozen=True)
class Waypoint:
    name: str  # C0..C4 of the seed, plus "via" ones for a re-grasp
    q_rad: np.ndarray
    slow: bool = False  # approach / retreat segments run slower
    gripper: str | None = None  # "open" / "close" on arrival


def links_clear(q: np.ndarray, margin_m: float = PARAMS.link_board_margin_m) -> bool:
    """Are the upper arm and the forearm at q margin_m above the board?"""
    return clearance().clear(q, (), margin_m, parts=("links",), board=True)


def links_hit(q: np.ndarray, obstacles: list[Obstacle]) -> bool:
    """Would the links or the hand at q rest on or in an obstacle (within PARAMS.rest_margin_m)?"""
    return bool(obstacles) and not clearance().clear(q, _columns(obstacles), PARAMS.rest_margin_m,
                                                     parts=("links", "hand"))


#: When a transit would sweep, it ends this high above its goal first (tried in order) [m].
_HIGH_APPROACH_M = (0.12, 0.09, 0.06, 0.03)
#: A carried block, as the sweep test models it when the grasp is not given: centred on the
#: clamp, as a straight-down grasp holds it.
_HELD_NOMINAL = np.eye(4)
_HELD_NOMINAL[0, 3] = CLAMP_CENTRE_X_M


def sweeps(q_a: np.ndarray, q_b: np.ndarray, obstacles: list[Obstacle], carrying: bool,
           held: np.ndarray | None = None) -> bool:
    """Would a joint-space move from q_a to q_b bring the arm (its links, hand and boards, and
    the block it carries, at T_tcp_block ``held``) within PARAMS.transit_margin_m of an
    obstacle, or its links within PARAMS.link_board_margin_m of the board?"""
    ok, _ = clearance().swept(
        q_a, q_b, _columns(obstacles), PARAMS.transit_margin_m, step_rad=PARAMS.sweep_step_rad,
        min_samples=PARAMS.sweep_min_samples, board_margin_m=PARAMS.link_board_margin_m,
        held=(_HELD_NOMINAL if held is None else held) if carrying else None)
    return not ok


def look_sweeps(q_look: np.ndarray, obstacles: list[Obstacle]) -> bool:
    """Would the move from home to the look pose q_look (or back, the same line) bring the arm
    within PARAMS.look_margin_m of an obstacle (nearer than home is, for one that close to the
    arm's base), or its links within PARAMS.link_board_margin_m of the board?"""
    c, margin = clearance(), PARAMS.look_margin_m
    groups: dict[float, list[Column]] = {}
    for col in _columns(obstacles):  # most keep the look margin; a block beside the base, its own
        groups.setdefault(min(margin, c.distance(HOME_Q, [col], distmax=margin) - 1e-4), []).append(col)
    groups.setdefault(margin, [])
    for i, (keep_m, cols) in enumerate(sorted(groups.items(), reverse=True)):
        board_m = None if i else PARAMS.link_board_margin_m  # (once)
        ok, _ = c.swept(HOME_Q, q_look, cols, keep_m, step_rad=PARAMS.sweep_step_rad,
                        min_samples=PARAMS.sweep_min_samples, board_margin_m=board_m)
        if not ok:
            return True
    return False


def raised(q_ref: np.ndarray, T: np.ndarray, heights: tuple[float, ...]):
    """(height, IK solution nearest q_ref) for T raised straight up by each reachable height."""
    for h in heights:
        T_up = T.copy()
        T_up[2, 3] += h
        q = ik_nearest(T_up, q_ref)  # ik(T_up, q_ref)[0], None where it raises UnreachableError
        if q is not None:
            yield h, q


def transit(q_from: np.ndarray, q_to: np.ndarray, obstacles: list[Obstacle], carrying: bool, name: str,
             held: np.ndarray | None = None) -> list[Waypoint]:
    """Waypoints of a transit ending at q_to: direct when it sweeps nothing, else via a point
    straight above q_to's tcp (then a vertical line down), from home if need be. Raises
    PlanningError when every one of those sweeps."""
    if not sweeps(q_from, q_to, obstacles, carrying, held):
        return [Waypoint(name, q_to)]
    T = fk_frames(q_to)[6]
    home = way_home(q_from, obstacles, carrying, held)
    for start in (q_from, HOME_Q) if home is not None else (q_from,):
        for _, q_high in raised(q_to, T, _HIGH_APPROACH_M):
            if not sweeps(start, q_high, obstacles, carrying, held):
                via = home if start is HOME_Q else []
                return via + [Waypoint(name + "+", q_high), Waypoint(name, q_to, slow=True)]
    raise PlanningError("every way into the pose sweeps through a block or stack")


#: To go home from low down, the tcp first rises this much straight up (tried in order) [m].
_RISE_HOME_M = (0.10, 0.07, 0.045)


def way_home(q_from: np.ndarray, obstacles: list[Obstacle], carrying: bool,
              held: np.ndarray | None = None) -> list[Waypoint] | None:
    """Waypoints from q_from to home (C0) that sweep nothing: straight there, or up first and
    then there; None when neither is clear."""
    if not sweeps(q_from, HOME_Q, obstacles, carrying, held):
        return [Waypoint("C0", HOME_Q.copy())]
    for _, q_up in raised(q_from, fk_frames(q_from)[6], _RISE_HOME_M):
        if not sweeps(q_up, HOME_Q, obstacles, carrying, held):
            return [Waypoint("C0^", q_up, slow=True), Waypoint("C0", HOME_Q.copy())]
    return None
