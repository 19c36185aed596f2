"""Pick-and-place plans: the seed's Algorithm 1 with its proposed fixes.

Waypoints (seed VI-B): pre-pick C2, pick C1, C2, [home C0 only when the direct transit would
sweep through a stack], pre-place C4, place C3, C4, [straight up, C0^, where the swing home
from C4 would sweep the column just built]. Approach and retreat are vertical (C2 and C4 are
straight above C1 and C3). Every transit and the way home are checked along their joint
travel against the columns seen (the arm's collision geoms, planning/clearance.py). Grasps are
searched straight-down first, then tilted (grasps.py); a pick/place pair is kept when the
carried cube lands face down. When no pair exists, the block is put down at an intermediate
spot and grasped again (the seed's second proposal).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from ..kinematics import fk_frames
from ..planner_ik import ik_nearest
from ..robot import L0_M, L1_M, L2_M, L3_M
from ..workcell import BLOCK_SIZE_M
from .clearance import Column, clearance
from .plan_memory import PLANS as _PLANS, remembered  # noqa: F401 (_PLANS: cleared by tests and benches)
from .grasps import CLAMP_CENTRE_X_M, Grasp, block_rotation, grasp_candidates, grasp_lift_m, landing_yaw
from .transit import HOME_Q, PARAMS, Obstacle, PlanParams, Waypoint, links_clear, links_hit, sweeps, transit, way_home

__all__ = [
    "Waypoint", "PickPlacePlan", "Obstacle", "PlanParams", "PARAMS", "plan_pick_place", "plan_place", "held_block",
    "links_clear", "near_full_stretch", "sweeps", "APPROACH_M", "HOME_Q",
]

#: Heights of the pre-grasp / pre-place poses above the grasp, tried in order [m]: high on a
#: tall stack the arm cannot rise the full 60 mm.
APPROACH_M = (0.06, 0.04, 0.025, 0.015)
_YAW_TOL_RAD = math.radians(8.0)
#: A placed block is released this far above its seat: a held block sits up to ~2.5 mm lower
#: in the grip than nominal, and pressing it down would shift it in the boards.
PLACE_DROP_M = 0.003


@dataclass(frozen=True)
class PickPlacePlan:
    waypoints: tuple[Waypoint, ...]
    pick: Grasp
    place: Grasp
    place_yaw_rad: float
    regrasp_at: np.ndarray | None = None  # intermediate spot (bottom centre) when used


def _above(T: np.ndarray, dz: float) -> np.ndarray:
    T2 = T.copy()
    T2[2, 3] += dz
    return T2


#: Grasps whose wrist centre is within this of the arm's full stretch are skipped: a straight
#: arm cannot take up its sag, so the boards arrive low and off target [m].
REACH_MARGIN_M = 0.006


def near_full_stretch(T: np.ndarray) -> bool:
    """Is the wrist centre of tcp pose T within REACH_MARGIN_M of the arm's full stretch?"""
    wrist = T[:3, 3] - L3_M * T[:3, 2]
    wrist[2] -= L0_M
    # np.linalg.norm's own sum (sqrt of the dot product), without its overhead: slides ask ~10^4 times
    return math.sqrt(wrist.dot(wrist)) > L1_M + L2_M - REACH_MARGIN_M


#: Approaches shorter than this leave the open boards (20 mm below the tcp) lower than the top
#: of the block they arrive beside: the arm may knock it on the way in [m].
FULL_APPROACH_M = 0.04


#: _solve_pair's answers by (grasp pose, q_ref): re-grasp searches ask the same ones per spot.
_SOLVED: dict[bytes, tuple[Grasp, np.ndarray] | None] = {}
_SOLVED_MAX = 4096


def _solve_pair(g: Grasp, q_ref: np.ndarray) -> tuple[Grasp, np.ndarray] | None:
    """A grasp and its pre-pose solved on one IK branch (nearest to q_ref), or None."""
    key = np.ascontiguousarray(g.T_world_tcp).tobytes() + np.asarray(q_ref, float).tobytes() + np.float64(g.tilt_rad).tobytes() + np.float64(g.closing_rad).tobytes()
    if key not in _SOLVED:
        if len(_SOLVED) >= _SOLVED_MAX:
            _SOLVED.clear()
        _SOLVED[key] = _solve_pair_uncached(g, q_ref)
    return _SOLVED[key]


def _solve_pair_uncached(g: Grasp, q_ref: np.ndarray) -> tuple[Grasp, np.ndarray] | None:
    if near_full_stretch(g.T_world_tcp):
        return None
    for up in APPROACH_M:
        # ik(...)[0] and grasps.solve's answer, None where they raise UnreachableError
        pre = ik_nearest(_above(g.T_world_tcp, up), q_ref)
        q_at = None if pre is None else ik_nearest(g.T_world_tcp, pre)
        if q_at is None:
            continue
        at = Grasp(g.T_world_tcp, g.tilt_rad, g.closing_rad, q_at)
        if np.max(np.abs(at.q_rad - pre)) < math.radians(60) and links_clear(at.q_rad) and links_clear(pre):
            return at, pre
    return None


def _full_approach(g: Grasp, pre: np.ndarray) -> bool:
    """Is the pre-pose the full approach height above the grasp, off full stretch?"""
    T_pre = fk_frames(pre)[6]
    return bool(T_pre[2, 3] - g.T_world_tcp[2, 3] >= FULL_APPROACH_M - 1e-6 and not near_full_stretch(T_pre))


def _solved_sorted(grasps: list[Grasp], q_ref: np.ndarray) -> list[tuple[Grasp, np.ndarray]]:
    """Solvable grasps with their pre-poses: those with a full approach (and a pre-pose off full
    stretch) first, then least tilt, then least joint motion. A straight-down grasp that only
    fits a short approach loses to a tilted one that fits the full one: near the edge of the
    workspace the short approach is where the arm leaves its plan and clips the block."""

    def rank(s: tuple[Grasp, np.ndarray]) -> tuple:
        g, pre = s
        return (not _full_approach(g, pre), round(g.tilt_rad, 6), float(np.sum(np.abs(pre - q_ref))))

    return sorted((s for s in (_solve_pair(g, q_ref) for g in grasps) if s is not None), key=rank)


@functools.lru_cache(maxsize=256)
def _candidates(centre: tuple[float, float, float], yaw: float) -> tuple[Grasp, ...]:
    """grasp_candidates, remembered: a plan asks for the same place's candidates per pick."""
    return tuple(grasp_candidates(np.array(centre), yaw))


def _place_options(centre: np.ndarray, pick: Grasp, yaw_goal: float | None, held: np.ndarray) -> list[Grasp]:
    """Place grasps to try (when the yaw is free, the pick's closing directions first), each
    moved so that the block, held as it was picked (``held`` = T_tcp_block), lands centred on
    ``centre``, and let go higher where the boards or the hand would come too near what it is
    set down on (_extra_drops); options that need too much are dropped."""
    yaw = yaw_goal if yaw_goal is not None else pick.closing_rad
    opts = list(_candidates(tuple(centre), yaw))
    if yaw_goal is None:  # any landing yaw will do: also try the radially aligned ones
        opts += [g for g in _candidates(tuple(centre), math.atan2(centre[1], centre[0])) if g.tilt_rad > 0]
    surface = centre[2] - BLOCK_SIZE_M / 2 - PLACE_DROP_M  # what the block is set down on
    # on a stack, the block below (its yaw unknown); else the board
    below = [Column(float(centre[0]), float(centre[1]), float(surface))] if surface > 1e-3 else []
    if not opts:
        return []
    Ts = np.array([g.T_world_tcp for g in opts])
    Ts[:, :3, 3] = centre - Ts[:, :3, :3] @ held[:3, 3]
    Ts[:, 2, 3] += _extra_drops(Ts, below)
    return [Grasp(T, g.tilt_rad, g.closing_rad) for g, T in zip(opts, Ts) if np.isfinite(T[2, 3])]


def _extra_drops(Ts: np.ndarray, below: list[Column]) -> np.ndarray:
    """How much higher than each tcp pose (N, 4, 4) the block must be let go for the closed
    boards and the hand to keep PARAMS.place_clearance_m from what it is set down on
    (``below``, else the board) [m]; nan where that is more than PARAMS.max_extra_drop_m.
    Lifts are tried from the least that could do in steps of 0.5 mm: straight up, the
    clearance grows by at most the lift."""
    c = PARAMS.place_clearance_m

    def gaps(T: np.ndarray) -> np.ndarray:
        return np.asarray(clearance().distance_at_tcp(T, below, parts=("hand", "boards"), board=not below,
                                                      closed=True, distmax=c))

    short = c - gaps(Ts)
    extra = np.where(short <= 0.0, 0.0, np.nan)
    rows, lifts = [], []
    for i in np.flatnonzero(short > 0.0):
        tries = np.arange(short[i], PARAMS.max_extra_drop_m + 1e-9, 0.0005)
        rows += [i] * len(tries)
        lifts += tries.tolist()
    if rows:
        T_up = Ts[rows].copy()
        T_up[:, 2, 3] += lifts
        ok = gaps(T_up) >= c - 1e-9
        for i, lift, good in zip(rows[::-1], lifts[::-1], ok[::-1]):  # the least lift that does, per pose
            if good:
                extra[i] = lift
    return extra


def plan_pick_place(
    pick_centre_m: np.ndarray,
    pick_yaw_rad: float,
    place_bottom_m: np.ndarray,
    q_now: np.ndarray,
    *,
    place_yaw_rad: float | None = None,
    obstacles: list[Obstacle] | None = None,
    regrasp_spots: list[np.ndarray] | None = None,
    full_only: bool = False,
    pick_closing_rad: float | None = None,
    grip_offset_m: tuple[float, float] = (0.0, 0.0),
) -> PickPlacePlan:
    """Plan moving the block whose centre is pick_centre_m to stand on place_bottom_m (the
    centre of its bottom face there). Raises PlanningError saying why when nothing works.
    ``pick_closing_rad``: only picks whose closing axis lies along this direction (either
    sense, within _CLOSING_TOL_RAD). ``grip_offset_m``: the pick is aimed this far (x, y) off
    the block's centre (clear of a neighbour), the block held and set down as it then sits.

    A direct plan with a short approach at either end is used only when no re-grasp plan has
    full approaches at all four ends (``full_only``: refuse short approaches)."""
    obstacles = obstacles or []
    pick_centre_m = np.asarray(pick_centre_m, float)
    place_centre = np.asarray(place_bottom_m, float) + [0.0, 0.0, BLOCK_SIZE_M / 2 + PLACE_DROP_M]
    R_block = block_rotation(pick_yaw_rad)
    offset = np.array([grip_offset_m[0], grip_offset_m[1], 0.0])
    target = Obstacle(float(pick_centre_m[0]), float(pick_centre_m[1]), float(pick_centre_m[2] + BLOCK_SIZE_M / 2))
    picks = [
        (g, pre) for g, pre in _solved_sorted(grasp_candidates(pick_centre_m + offset, pick_yaw_rad), q_now)
        if not (links_hit(g.q_rad, obstacles) or links_hit(pre, obstacles))
        and (pick_closing_rad is None or _along(g.closing_rad, pick_closing_rad))
    ]
    if pick_centre_m[2] > BLOCK_SIZE_M:  # taken off a stack: what stays behind is an obstacle
        obstacles = obstacles + [Obstacle(target.x_m, target.y_m, float(pick_centre_m[2] - BLOCK_SIZE_M / 2))]
    # The column placed onto is checked against the boards and the hand (_place_options).
    beside = [o for o in obstacles if math.hypot(o.x_m - place_centre[0], o.y_m - place_centre[1]) > BLOCK_SIZE_M / 2]
    placed = Obstacle(float(place_centre[0]), float(place_centre[1]), float(place_bottom_m[2] + BLOCK_SIZE_M))

    def pairs():
        """Per pick (in rank order), its best place that lands the block right."""
        for pick, pre_pick in picks:
            if full_only and not _full_approach(pick, pre_pick):
                continue  # its pair would be refused below whatever its place: not worth searching
            landing = []  # place options that land the block right (cheap), before any IK
            for opt in _place_options(place_centre, pick, place_yaw_rad, held_block(pick, pick_yaw_rad, offset)):
                yaw = landing_yaw(pick, R_block, opt.T_world_tcp)
                if yaw is None:
                    continue
                if place_yaw_rad is not None:
                    d = (yaw - place_yaw_rad + math.pi / 4) % (math.pi / 2) - math.pi / 4
                    if abs(d) > _YAW_TOL_RAD:
                        continue
                landing.append(opt)
            for place, pre_place in _solved_sorted(landing, pre_pick):
                if not (links_hit(place.q_rad, beside) or links_hit(pre_place, beside)):
                    yield pick, pre_pick, place, pre_place, landing_yaw(pick, R_block, place.T_world_tcp)
                    break

    def build(pair) -> PickPlacePlan | None:
        """The pair's waypoints, or None when no transit into or between them is clear."""
        pick, pre_pick, place, pre_place, yaw = pair
        try:
            into_pick = transit(q_now, pre_pick, obstacles + [target], False, "C2")
            carry = transit(pre_pick, pre_place, obstacles, True, "C4", held_block(pick, pick_yaw_rad, offset))
        except PlanningError:
            return None
        home = way_home(pre_place, beside + [placed], carrying=False)
        if home is None:
            return None
        wps = [
            *into_pick[:-1],
            Waypoint("C2", into_pick[-1].q_rad, slow=into_pick[-1].slow, gripper="open"),
            Waypoint("C1", pick.q_rad, slow=True, gripper="close"),
            Waypoint("C2", pre_pick, slow=True),
            *carry,
            Waypoint("C3", place.q_rad, slow=True, gripper="open"),
            Waypoint("C4", pre_place, slow=True),
            *home[:-1],  # up first, where the swing home from C4 would sweep the column just built
        ]
        return PickPlacePlan(tuple(wps), pick, place, yaw)

    # The first pair with a full approach at both ends wins; pairs with a short one are kept
    # in order and used only if no re-grasp plan has full approaches everywhere.
    short = []
    for pair in pairs():
        if _full_approach(pair[0], pair[1]) and _full_approach(pair[2], pair[3]):
            plan = build(pair)
            if plan is not None:
                return plan
        elif not full_only:
            short.append(pair)
    if short and regrasp_spots:
        near = sorted(regrasp_spots, key=lambda p: math.hypot(p[0] - pick_centre_m[0], p[1] - pick_centre_m[1]))
        via = _via_regrasp(pick_centre_m, pick_yaw_rad, place_bottom_m, q_now, place_yaw_rad, obstacles,
                           near[:_SHORT_REGRASP_SPOTS], True, pick_closing_rad)
        if via is not None:
            return via
    for pair in short:
        plan = build(pair)
        if plan is not None:
            return plan
    if not picks:
        raise PlanningError(
            f"no grasp reaches the block at ({pick_centre_m[0] * 1e3:.0f}, {pick_centre_m[1] * 1e3:.0f}, "
            f"{pick_centre_m[2] * 1e3:.0f}) mm (tried straight down and tilted up to horizontal)"
        )
    via = _via_regrasp(pick_centre_m, pick_yaw_rad, place_bottom_m, q_now, place_yaw_rad, obstacles, regrasp_spots or [], full_only,
                       pick_closing_rad)
    if via is not None:
        return via
    raise PlanningError(
        f"no place grasp for ({place_bottom_m[0] * 1e3:.0f}, {place_bottom_m[1] * 1e3:.0f}, {place_bottom_m[2] * 1e3:.0f}) mm "
        "that lands the block face down from any reachable pick grasp with a clear way in, and no re-grasp spot works"
    )


plan_pick_place = remembered(plan_pick_place)


#: When the direct plan has a short approach, this many re-grasp spots are tried first.
_SHORT_REGRASP_SPOTS = 8
#: A pick's closing axis is along a required direction within this (grasps close on a face
#: normal; a block seen a few degrees off square is turned square by the closing boards) [rad].
_CLOSING_TOL_RAD = math.radians(45.0)


def _along(closing_rad: float, direction_rad: float) -> bool:
    """Is a closing axis along a direction, in either sense?"""
    d = (closing_rad - direction_rad + math.pi / 2) % math.pi - math.pi / 2
    return abs(d) <= _CLOSING_TOL_RAD


def _via_regrasp(pick_centre_m, pick_yaw_rad, place_bottom_m, q_now, place_yaw_rad, obstacles, spots, full_only,
                 pick_closing_rad=None):
    """The seed's fix: put the block down at a spot from which both halves work; None if none."""
    for spot in spots:
        spot = np.asarray(spot, float)
        # Set it down aligned with the spot's radial direction first: that allows tilted re-grasps.
        for yaw_at_spot in (math.atan2(spot[1], spot[0]), None):
            try:
                first = plan_pick_place(pick_centre_m, pick_yaw_rad, spot, q_now, place_yaw_rad=yaw_at_spot,
                                        obstacles=obstacles, full_only=full_only, pick_closing_rad=pick_closing_rad)
                second = plan_pick_place(
                    spot + [0.0, 0.0, BLOCK_SIZE_M / 2], first.place_yaw_rad, place_bottom_m,
                    first.waypoints[-1].q_rad, place_yaw_rad=place_yaw_rad, obstacles=obstacles, full_only=full_only,
                )
            except PlanningError:
                continue
            return PickPlacePlan(first.waypoints + second.waypoints, first.pick, second.place, second.place_yaw_rad, spot)
    return None


def held_block(pick: Grasp, pick_yaw_rad: float, grip_offset_m: np.ndarray | None = None) -> np.ndarray:
    """T_tcp_block of a block picked with this grasp (grasps.grasp_pose, inverted), the grasp
    aimed ``grip_offset_m`` (world, [m]) off the block's centre."""
    T = np.eye(4)
    T[:3, :3] = block_rotation(pick_yaw_rad)
    T[:3, 3] = pick.T_world_tcp[:3, 3] + CLAMP_CENTRE_X_M * pick.T_world_tcp[:3, 0] - [0.0, 0.0, grasp_lift_m(pick.tilt_rad)]
    if grip_offset_m is not None:
        T[:3, 3] -= grip_offset_m
    return np.linalg.inv(pick.T_world_tcp) @ T


def plan_place(
    pick: Grasp,
    pick_yaw_rad: float,
    place_bottom_m: np.ndarray,
    q_now: np.ndarray,
    *,
    obstacles: list[Obstacle] | None = None,
) -> list[Waypoint]:
    """The place half of plan_pick_place for a block already in the gripper (picked with
    ``pick``, solved): transit, set down on place_bottom_m, back to the pre-place. IK branches
    are taken nearest the pick's configuration. Raises PlanningError."""
    obstacles = obstacles or []
    centre = np.asarray(place_bottom_m, float) + [0.0, 0.0, BLOCK_SIZE_M / 2 + PLACE_DROP_M]
    R_block = block_rotation(pick_yaw_rad)
    beside = [o for o in obstacles if math.hypot(o.x_m - centre[0], o.y_m - centre[1]) > BLOCK_SIZE_M / 2]
    opts = [o for o in _place_options(centre, pick, None, held_block(pick, pick_yaw_rad)) if landing_yaw(pick, R_block, o.T_world_tcp) is not None]
    placed = Obstacle(float(centre[0]), float(centre[1]), float(place_bottom_m[2] + BLOCK_SIZE_M))
    for place, pre_place in _solved_sorted(opts, pick.q_rad):
        if links_hit(place.q_rad, beside) or links_hit(pre_place, beside):
            continue
        home = way_home(pre_place, beside + [placed], carrying=False)
        if home is None:
            continue
        return [*transit(q_now, pre_place, obstacles, True, "C4", held_block(pick, pick_yaw_rad)),
                Waypoint("C3", place.q_rad, slow=True, gripper="open"), Waypoint("C4", pre_place, slow=True), *home[:-1]]
    raise PlanningError(
        f"no place grasp reaches ({place_bottom_m[0] * 1e3:.0f}, {place_bottom_m[1] * 1e3:.0f}, {place_bottom_m[2] * 1e3:.0f}) mm "
        "and lands the held block face down (tried straight down and tilted)"
    )
