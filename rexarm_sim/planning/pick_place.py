"""Pick-and-place plans: the seed's Algorithm 1 with its proposed fixes.

Waypoints (seed VI-B): pre-pick C2, pick C1, C2, [home C0 only when the direct transit would
sweep through a stack], pre-place C4, place C3, C4, [straight up, C0^, where the swing home
from C4 would sweep the column just built]. Approach and retreat are vertical (C2 and C4 are
straight above C1 and C3). Every transit and the way home are checked along their joint
travel against the columns seen (the forearm, the hand and its box, the boards). Grasps are
searched straight-down first, then tilted (grasps.py); a pick/place pair is kept when the
carried cube lands face down. When no pair exists, the block is put down at an intermediate
spot and grasped again (the seed's second proposal).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError, UnreachableError
from ..kinematics import fk_frames, fk_frames_many, ik
from ..robot import L0_M, L1_M, L2_M, L3_M
from ..workcell import BLOCK_SIZE_M
from .grasps import (
    BOARD_HALF_M, CLAMP_CENTRE_X_M, HAND_BEHIND_TCP_M, HAND_BOX_HALF_X_M, HAND_HALF_M, Grasp, block_rotation,
    grasp_candidates, grasp_lift_m, landing_yaw, solve,
)

__all__ = ["Waypoint", "PickPlacePlan", "Obstacle", "plan_pick_place", "plan_place", "held_block", "APPROACH_M", "HOME_Q"]

#: Heights of the pre-grasp / pre-place poses above the grasp, tried in order [m]: high on a
#: tall stack the arm cannot rise the full 60 mm.
APPROACH_M = (0.06, 0.04, 0.025, 0.015)
#: C0: all joints zero, the arm straight up, clear of everything on the board.
HOME_Q = np.zeros(6)
_YAW_TOL_RAD = math.radians(8.0)
#: A placed block is released this far above its seat: a held block sits up to ~2.5 mm lower
#: in the grip than nominal, and pressing it down would shift it in the boards.
PLACE_DROP_M = 0.003


@dataclass(frozen=True)
class Obstacle:
    """A block or stack to keep clear of: (x, y) of its centre [m] and the height of its top."""

    x_m: float
    y_m: float
    top_m: float


@dataclass(frozen=True)
class Waypoint:
    name: str  # C0..C4 of the seed, plus "via" ones for a re-grasp
    q_rad: np.ndarray
    slow: bool = False  # approach / retreat segments run slower
    gripper: str | None = None  # "open" / "close" on arrival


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


#: The elbow and the wrist must stay this high above the board (their servos are ~40 mm wide).
LINK_CLEARANCE_M = 0.04


def _links_clear(q: np.ndarray) -> bool:
    """Elbow, wrist centre and the middle of both arm links above the board."""
    f = fk_frames(q, last=4)
    pts = (f[2][:3, 3], f[4][:3, 3], 0.5 * (f[1][:3, 3] + f[2][:3, 3]), 0.5 * (f[2][:3, 3] + f[4][:3, 3]))
    return all(p[2] > LINK_CLEARANCE_M for p in pts)


#: The servos and brackets along the forearm and the hand, as a radius around their axis [m].
_LINK_RADIUS_M = 0.025
#: Hand points checked, as distances behind the tcp [m]: the hand box's centre (24-44 mm,
#: rexarm.xml) and the wrist servos above it (the boards are the grasp checks' business).
_HAND_POINTS_M = (0.034, 0.065, 0.095)
#: The hand's collision box (rexarm.xml: 84 mm along the closing axis, 44 mm across, 24-44 mm
#: behind the tcp), its corners and edge middles in the tcp frame, and the clearance they keep
#: from a column [m]: its ends reach 42 mm sideways, past the axis points' 25 mm.
_HAND_BOX_TCP = np.array([[x, y, -z] for x in (-HAND_BOX_HALF_X_M, 0.0, HAND_BOX_HALF_X_M)
                          for y in (-HAND_HALF_M, 0.0, HAND_HALF_M) for z in (HAND_BEHIND_TCP_M, HAND_BEHIND_TCP_M + 0.02)])
_HAND_BOX_CLEAR_M = 0.003
#: Half the diagonal of a block's footprint [m].
_BLOCK_HALF_DIAG_M = BLOCK_SIZE_M / math.sqrt(2)


def _links_hit(q: np.ndarray, obstacles: list[Obstacle]) -> bool:
    """Would the forearm (elbow to wrist) or the hand (wrist to tcp) at q rest on or in an
    obstacle? (Points along both, each a sphere of _LINK_RADIUS_M, against the obstacle's
    column of blocks.)"""
    if not obstacles:
        return False
    f = fk_frames(q)
    elbow, wrist, tcp = f[2][:3, 3], f[4][:3, 3], f[6][:3, 3]
    axis = (wrist - tcp) / np.linalg.norm(wrist - tcp)
    pts = [elbow + s * (wrist - elbow) for s in np.linspace(0.0, 1.0, 6)] + [tcp + d * axis for d in _HAND_POINTS_M]
    reach = _LINK_RADIUS_M + _BLOCK_HALF_DIAG_M
    if any(math.hypot(p[0] - o.x_m, p[1] - o.y_m) < reach and p[2] - _LINK_RADIUS_M < o.top_m
           for p in pts for o in obstacles):
        return True
    box = _HAND_BOX_TCP @ f[6][:3, :3].T + tcp
    return any(
        bool(np.any((np.hypot(box[:, 0] - o.x_m, box[:, 1] - o.y_m) < _BLOCK_HALF_DIAG_M + _HAND_BOX_CLEAR_M)
                    & (box[:, 2] < o.top_m + _HAND_BOX_CLEAR_M)))
        for o in obstacles
    )


def _links_clear_many(F: np.ndarray) -> np.ndarray:
    """_links_clear for stacks of DH frames (N, 5 or more, 4, 4): one bool per row."""
    p1, p2, p4 = F[:, 1, :3, 3], F[:, 2, :3, 3], F[:, 4, :3, 3]
    z = (p2[:, 2], p4[:, 2], (0.5 * (p1 + p2))[:, 2], (0.5 * (p2 + p4))[:, 2])
    return ((z[0] > LINK_CLEARANCE_M) & (z[1] > LINK_CLEARANCE_M)
            & (z[2] > LINK_CLEARANCE_M) & (z[3] > LINK_CLEARANCE_M))


_LINK_STEPS = np.linspace(0.0, 1.0, 6)[None, :, None]
_HAND_STEPS = np.array(_HAND_POINTS_M)[None, :, None]


def _links_hit_many(F: np.ndarray, obstacles: list[Obstacle]) -> np.ndarray:
    """_links_hit for stacks of DH frames (N, 7, 4, 4): one bool per row."""
    hit = np.zeros(len(F), bool)
    if not obstacles:
        return hit
    elbow, wrist, tcp = F[:, 2, :3, 3], F[:, 4, :3, 3], F[:, 6, :3, 3]
    axis = (wrist - tcp) / np.linalg.norm(wrist - tcp, axis=1)[:, None]
    pts = np.concatenate([elbow[:, None] + _LINK_STEPS * (wrist - elbow)[:, None],
                          tcp[:, None] + _HAND_STEPS * axis[:, None]], axis=1)
    box = _HAND_BOX_TCP @ F[:, 6, :3, :3].transpose(0, 2, 1) + tcp[:, None]
    reach = _LINK_RADIUS_M + _BLOCK_HALF_DIAG_M
    for o in obstacles:
        hit |= ((np.hypot(pts[..., 0] - o.x_m, pts[..., 1] - o.y_m) < reach)
                & (pts[..., 2] - _LINK_RADIUS_M < o.top_m)).any(axis=1)
        hit |= ((np.hypot(box[..., 0] - o.x_m, box[..., 1] - o.y_m) < _BLOCK_HALF_DIAG_M + _HAND_BOX_CLEAR_M)
                & (box[..., 2] < o.top_m + _HAND_BOX_CLEAR_M)).any(axis=1)
    return hit


def _near_full_stretch(T: np.ndarray) -> bool:
    wrist = T[:3, 3] - L3_M * T[:3, 2]
    return float(np.linalg.norm(wrist - [0.0, 0.0, L0_M])) > L1_M + L2_M - REACH_MARGIN_M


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
    if _near_full_stretch(g.T_world_tcp):
        return None
    for up in APPROACH_M:
        try:
            pre = ik(_above(g.T_world_tcp, up), q_ref)[0]
            at = solve(g, pre)
        except UnreachableError:
            continue
        if np.max(np.abs(at.q_rad - pre)) < math.radians(60) and _links_clear(at.q_rad) and _links_clear(pre):
            return at, pre
    return None


def _full_approach(g: Grasp, pre: np.ndarray) -> bool:
    """Is the pre-pose the full approach height above the grasp, off full stretch?"""
    T_pre = fk_frames(pre)[6]
    return bool(T_pre[2, 3] - g.T_world_tcp[2, 3] >= FULL_APPROACH_M - 1e-6 and not _near_full_stretch(T_pre))


def _solved_sorted(grasps: list[Grasp], q_ref: np.ndarray) -> list[tuple[Grasp, np.ndarray]]:
    """Solvable grasps with their pre-poses: those with a full approach (and a pre-pose off full
    stretch) first, then least tilt, then least joint motion. A straight-down grasp that only
    fits a short approach loses to a tilted one that fits the full one: near the edge of the
    workspace the short approach is where the arm leaves its plan and clips the block."""

    def rank(s: tuple[Grasp, np.ndarray]) -> tuple:
        g, pre = s
        return (not _full_approach(g, pre), round(g.tilt_rad, 6), float(np.sum(np.abs(pre - q_ref))))

    return sorted((s for s in (_solve_pair(g, q_ref) for g in grasps) if s is not None), key=rank)


#: Sweep test: how far below the tcp the hand reaches, with a carried block and without (the
#: boards' lower edge), and how far sideways it must stay from an obstacle's centre [m].
_BELOW_CARRYING_M = BLOCK_SIZE_M + 0.008
_BELOW_EMPTY_M = 0.022
_CLEAR_SIDEWAYS_M = BLOCK_SIZE_M * math.sqrt(2)
#: When a transit would sweep, it ends this high above its goal first (tried in order) [m].
_HIGH_APPROACH_M = (0.12, 0.09, 0.06, 0.03)


#: The boards' corners and edge middles in the tcp frame, open (outer faces 34 mm either side)
#: and closed on a block (23 mm), 40 x 40 mm centred on the tcp in its y-z plane [m]; in a
#: transit they keep this clear of an obstacle's column (its footprint's circumcircle) [m].
_BOARDS_OPEN, _BOARDS_CARRYING = (
    np.array([[sx * x, BOARD_HALF_M * u, BOARD_HALF_M * v]
              for sx in (-1.0, 1.0) for u in (-1.0, 0.0, 1.0) for v in (-1.0, 0.0, 1.0)])
    for x in (0.034, 0.023)
)
_BOARD_CLEAR_M = 0.005
#: A transit is checked at least every this much of its largest joint change [rad] (a sample
#: per 3 deg keeps the hand's sample spacing under ~15 mm at full reach).
_SWEEP_STEP_RAD = math.radians(3.0)


def _sweeps(q_a: np.ndarray, q_b: np.ndarray, obstacles: list[Obstacle], carrying: bool, n: int = 24) -> bool:
    """Would a joint-space move from q_a to q_b bring the hand, or a block it carries, down
    onto an obstacle? (Sampled tcp and wrist positions, at least n and one per
    _SWEEP_STEP_RAD; the wrist only needs to clear the top.)"""
    below = _BELOW_CARRYING_M if carrying else _BELOW_EMPTY_M
    boards_tcp = _BOARDS_CARRYING if carrying else _BOARDS_OPEN
    n = max(n, int(math.ceil(float(np.max(np.abs(q_b - q_a))) / _SWEEP_STEP_RAD)) + 1)
    # every sample at once: the move sweeps when any sample fails any test
    F = fk_frames_many(q_a + np.linspace(0.0, 1.0, n)[1:, None] * (q_b - q_a))
    if not _links_clear_many(F).all() or _links_hit_many(F, obstacles).any():
        return True
    tcp, wrist = F[:, 6, :3, 3], F[:, 4, :3, 3]
    boards = boards_tcp @ F[:, 6, :3, :3].transpose(0, 2, 1) + tcp[:, None]
    for o in obstacles:
        near = np.hypot(boards[..., 0] - o.x_m, boards[..., 1] - o.y_m) < _BLOCK_HALF_DIAG_M + _BOARD_CLEAR_M
        if bool(np.any(near & (boards[..., 2] < o.top_m + _BOARD_CLEAR_M))):
            return True
        if bool(np.any((np.hypot(tcp[:, 0] - o.x_m, tcp[:, 1] - o.y_m) < _CLEAR_SIDEWAYS_M)
                       & (tcp[:, 2] - below < o.top_m))):
            return True
        if bool(np.any((np.hypot(wrist[:, 0] - o.x_m, wrist[:, 1] - o.y_m) < _CLEAR_SIDEWAYS_M)
                       & (wrist[:, 2] < o.top_m + 0.02))):
            return True
    return False


def raised(q_ref: np.ndarray, T: np.ndarray, heights: tuple[float, ...]):
    """(height, IK solution nearest q_ref) for T raised straight up by each reachable height."""
    for h in heights:
        T_up = T.copy()
        T_up[2, 3] += h
        try:
            yield h, ik(T_up, q_ref)[0]
        except UnreachableError:
            continue


def _transit(q_from: np.ndarray, q_to: np.ndarray, obstacles: list[Obstacle], carrying: bool, name: str) -> list[Waypoint]:
    """Waypoints of a transit ending at q_to: direct when it sweeps nothing, else via a point
    straight above q_to's tcp (then a vertical line down), from home if need be. Raises
    PlanningError when every one of those sweeps."""
    if not _sweeps(q_from, q_to, obstacles, carrying):
        return [Waypoint(name, q_to)]
    T = fk_frames(q_to)[6]
    home = _way_home(q_from, obstacles, carrying)
    for start in (q_from, HOME_Q) if home is not None else (q_from,):
        for _, q_high in raised(q_to, T, _HIGH_APPROACH_M):
            if not _sweeps(start, q_high, obstacles, carrying):
                via = home if start is HOME_Q else []
                return via + [Waypoint(name + "+", q_high), Waypoint(name, q_to, slow=True)]
    raise PlanningError("every way into the pose sweeps through a block or stack")


#: To go home from low down, the tcp first rises this much straight up (tried in order) [m].
_RISE_HOME_M = (0.10, 0.07, 0.045)


def _way_home(q_from: np.ndarray, obstacles: list[Obstacle], carrying: bool) -> list[Waypoint] | None:
    """Waypoints from q_from to home (C0) that sweep nothing: straight there, or up first and
    then there; None when neither is clear."""
    if not _sweeps(q_from, HOME_Q, obstacles, carrying):
        return [Waypoint("C0", HOME_Q.copy())]
    for _, q_up in raised(q_from, fk_frames(q_from)[6], _RISE_HOME_M):
        if not _sweeps(q_up, HOME_Q, obstacles, carrying):
            return [Waypoint("C0^", q_up, slow=True), Waypoint("C0", HOME_Q.copy())]
    return None


@functools.lru_cache(maxsize=256)
def _candidates(centre: tuple[float, float, float], yaw: float) -> tuple[Grasp, ...]:
    """grasp_candidates, remembered: a plan asks for the same place's candidates per pick."""
    return tuple(grasp_candidates(np.array(centre), yaw))


def _place_options(centre: np.ndarray, pick: Grasp, yaw_goal: float | None, held: np.ndarray) -> list[Grasp]:
    """Place grasps to try (when the yaw is free, the pick's closing directions first), each
    moved so that the block, held as it was picked (``held`` = T_tcp_block), lands centred on
    ``centre``. Where the boards or the hand would come within _PLACE_CLEARANCE_M of what the
    block is set down on, the block is let go higher, by up to _MAX_EXTRA_DROP_M; options that
    need more are dropped."""
    yaw = yaw_goal if yaw_goal is not None else pick.closing_rad
    opts = list(_candidates(tuple(centre), yaw))
    if yaw_goal is None:  # any landing yaw will do: also try the radially aligned ones
        opts += [g for g in _candidates(tuple(centre), math.atan2(centre[1], centre[0])) if g.tilt_rad > 0]
    out = []
    surface = centre[2] - BLOCK_SIZE_M / 2 - PLACE_DROP_M  # what the block is set down on
    for g in opts:
        T = g.T_world_tcp.copy()
        T[:3, 3] = centre - T[:3, :3] @ held[:3, 3]
        pts = _HAND_POINTS @ T[:3, :3].T + T[:3, 3]
        if surface > 1e-3:  # on a stack: only what hangs over the block below can hit it
            pts = pts[np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1]) < _BLOCK_HALF_DIAG_M + 0.003]
        # Too low: let go of it higher up, within reason (a quarter-turned block sits level
        # with the tcp, beside it, and the boards reach ~2 mm below it).
        extra = max(0.0, surface + _PLACE_CLEARANCE_M - pts[:, 2].min()) if len(pts) else 0.0
        if extra <= _MAX_EXTRA_DROP_M:
            T[2, 3] += extra
            out.append(Grasp(T, g.tilt_rad, g.closing_rad))
    return out


#: The boards and the hand stay this far above what a block is set down on [m].
_PLACE_CLEARANCE_M = 0.002
#: ... by releasing the block up to this much higher than PLACE_DROP_M [m].
_MAX_EXTRA_DROP_M = 0.005
_GRID = np.linspace(-1.0, 1.0, 5)
#: Points on the boards (40 x 40 mm in the tcp's y-z plane) and on the hand box's front face
#: (84 x 44 mm, HAND_BEHIND_TCP_M behind the tcp), in the tcp frame [m].
_HAND_POINTS = np.array(
    [[0.0, BOARD_HALF_M * u, BOARD_HALF_M * v] for u in _GRID for v in _GRID]
    + [[HAND_BOX_HALF_X_M * u, HAND_HALF_M * v, -HAND_BEHIND_TCP_M] for u in _GRID for v in _GRID]
)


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
) -> PickPlacePlan:
    """Plan moving the block whose centre is pick_centre_m to stand on place_bottom_m (the
    centre of its bottom face there). Raises PlanningError saying why when nothing works.

    A direct plan with a short approach at either end is used only when no re-grasp plan has
    full approaches at all four ends (``full_only``: refuse short approaches)."""
    obstacles = obstacles or []
    pick_centre_m = np.asarray(pick_centre_m, float)
    place_centre = np.asarray(place_bottom_m, float) + [0.0, 0.0, BLOCK_SIZE_M / 2 + PLACE_DROP_M]
    R_block = block_rotation(pick_yaw_rad)
    target = Obstacle(float(pick_centre_m[0]), float(pick_centre_m[1]), float(pick_centre_m[2] + BLOCK_SIZE_M / 2))
    picks = [
        (g, pre) for g, pre in _solved_sorted(grasp_candidates(pick_centre_m, pick_yaw_rad), q_now)
        if not (_links_hit(g.q_rad, obstacles) or _links_hit(pre, obstacles))
    ]
    if pick_centre_m[2] > BLOCK_SIZE_M:  # taken off a stack: what stays behind is an obstacle
        obstacles = obstacles + [Obstacle(target.x_m, target.y_m, float(pick_centre_m[2] - BLOCK_SIZE_M / 2))]
    # The column placed onto is checked against the boards and the hand (_place_options).
    beside = [o for o in obstacles if math.hypot(o.x_m - place_centre[0], o.y_m - place_centre[1]) > BLOCK_SIZE_M / 2]
    placed = Obstacle(float(place_centre[0]), float(place_centre[1]), float(place_bottom_m[2] + BLOCK_SIZE_M))

    def pairs():
        """Per pick (in rank order), its best place that lands the block right."""
        for pick, pre_pick in picks:
            landing = []  # place options that land the block right (cheap), before any IK
            for opt in _place_options(place_centre, pick, place_yaw_rad, held_block(pick, pick_yaw_rad)):
                yaw = landing_yaw(pick, R_block, opt.T_world_tcp)
                if yaw is None:
                    continue
                if place_yaw_rad is not None:
                    d = (yaw - place_yaw_rad + math.pi / 4) % (math.pi / 2) - math.pi / 4
                    if abs(d) > _YAW_TOL_RAD:
                        continue
                landing.append(opt)
            for place, pre_place in _solved_sorted(landing, pre_pick):
                if not (_links_hit(place.q_rad, beside) or _links_hit(pre_place, beside)):
                    yield pick, pre_pick, place, pre_place, landing_yaw(pick, R_block, place.T_world_tcp)
                    break

    def build(pair) -> PickPlacePlan | None:
        """The pair's waypoints, or None when no transit into or between them is clear."""
        pick, pre_pick, place, pre_place, yaw = pair
        try:
            into_pick = _transit(q_now, pre_pick, obstacles + [target], False, "C2")
            carry = _transit(pre_pick, pre_place, obstacles, True, "C4")
        except PlanningError:
            return None
        home = _way_home(pre_place, beside + [placed], carrying=False)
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
                           near[:_SHORT_REGRASP_SPOTS], full_only=True)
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
    via = _via_regrasp(pick_centre_m, pick_yaw_rad, place_bottom_m, q_now, place_yaw_rad, obstacles, regrasp_spots or [], full_only)
    if via is not None:
        return via
    raise PlanningError(
        f"no place grasp for ({place_bottom_m[0] * 1e3:.0f}, {place_bottom_m[1] * 1e3:.0f}, {place_bottom_m[2] * 1e3:.0f}) mm "
        "that lands the block face down from any reachable pick grasp with a clear way in, and no re-grasp spot works"
    )


#: When the direct plan has a short approach, this many re-grasp spots are tried first.
_SHORT_REGRASP_SPOTS = 8


def _via_regrasp(pick_centre_m, pick_yaw_rad, place_bottom_m, q_now, place_yaw_rad, obstacles, spots, full_only):
    """The seed's fix: put the block down at a spot from which both halves work; None if none."""
    for spot in spots:
        spot = np.asarray(spot, float)
        # Set it down aligned with the spot's radial direction first: that allows tilted re-grasps.
        for yaw_at_spot in (math.atan2(spot[1], spot[0]), None):
            try:
                first = plan_pick_place(pick_centre_m, pick_yaw_rad, spot, q_now, place_yaw_rad=yaw_at_spot,
                                        obstacles=obstacles, full_only=full_only)
                second = plan_pick_place(
                    spot + [0.0, 0.0, BLOCK_SIZE_M / 2], first.place_yaw_rad, place_bottom_m,
                    first.waypoints[-1].q_rad, place_yaw_rad=place_yaw_rad, obstacles=obstacles, full_only=full_only,
                )
            except PlanningError:
                continue
            return PickPlacePlan(first.waypoints + second.waypoints, first.pick, second.place, second.place_yaw_rad, spot)
    return None


def held_block(pick: Grasp, pick_yaw_rad: float) -> np.ndarray:
    """T_tcp_block of a block picked with this grasp (grasps.grasp_pose, inverted)."""
    T = np.eye(4)
    T[:3, :3] = block_rotation(pick_yaw_rad)
    T[:3, 3] = pick.T_world_tcp[:3, 3] + CLAMP_CENTRE_X_M * pick.T_world_tcp[:3, 0] - [0.0, 0.0, grasp_lift_m(pick.tilt_rad)]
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
        if _links_hit(place.q_rad, beside) or _links_hit(pre_place, beside):
            continue
        home = _way_home(pre_place, beside + [placed], carrying=False)
        if home is None:
            continue
        return [*_transit(q_now, pre_place, obstacles, True, "C4"),
                Waypoint("C3", place.q_rad, slow=True, gripper="open"), Waypoint("C4", pre_place, slow=True), *home[:-1]]
    raise PlanningError(
        f"no place grasp reaches ({place_bottom_m[0] * 1e3:.0f}, {place_bottom_m[1] * 1e3:.0f}, {place_bottom_m[2] * 1e3:.0f}) mm "
        "and lands the held block face down (tried straight down and tilted)"
    )
