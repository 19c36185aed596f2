"""Push geometry: the open gripper's two pushers, the tool pose that puts one on a block's
trailing face, and the checks of that pose against the column (the hand clear of it, the
board on its face) and the board (the links high above it).

Two pushers cover a whole side of the square:

- "cage": the block between the open boards, the trailing board's inner face on it; the tcp
  sits 11 mm ahead of the block, which reaches the side's far-off start corner;
- "heel": the gripper behind the block, the leading board's outer face on it; the tcp sits
  53 mm behind, which reaches the side's end corner.

Either way the tool leans away from the base, perpendicular to the push, and keeps its world
orientation for the whole stroke, its boards a few mm above the board: the block is never
lifted and the board square on its face keeps it from turning.

The slide keeps these point models of the tool and the links, not the planner's clearance of
the arm's geoms (planning/clearance.py): its strokes were found under them, and the geoms'
exact clearance changes which strokes it picks; moving it onto the geoms belongs with choosing
its strokes anew.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...fk_near import frame_heights_near
from ...kinematics import frame_heights
from ...planning.grasps import (
    BOARD_CLEARANCE_M,
    BOARD_HALF_M,
    HAND_BEHIND_TCP_M,
    HAND_BOX_HALF_X_M,
    HAND_HALF_M,
)
from ...workcell import BLOCK_SIZE_M
from .params import DEFAULT_PARAMS, SlideParams

__all__ = [
    "Pusher", "PUSHERS", "Stroke", "push_pose", "push_height_m", "lean_away", "hand_clear", "links_high",
    "spans_face", "contact_low_m", "cage_room_m", "cage_max_gap_m", "HAND_PTS", "TOOL_PTS", "HALF_BLOCK_M",
]

#: The boards' faces of the open gripper along the tcp x axis (rexarm.xml: board half-thickness
#: and the card pad on the +x board): inner faces at -30 mm and +26 mm, outer faces at +-34 mm.
_OPEN_INNER_MINUS_M = 0.030
_OPEN_INNER_PLUS_M = 0.026
_OUTER_PLUS_M = 0.034
HALF_BLOCK_M = BLOCK_SIZE_M / 2
#: The hand's collision box in the tcp frame (rexarm.xml): 84 x 44 mm across the boards'
#: plane, 24-44 mm behind the tcp; a grid of its points [m].
HAND_PTS = np.array([[x, y, -z, 1.0] for x in (-HAND_BOX_HALF_X_M, 0.0, HAND_BOX_HALF_X_M)
                     for y in (-HAND_HALF_M, 0.0, HAND_HALF_M)
                     for z in (HAND_BEHIND_TCP_M + 0.02, HAND_BEHIND_TCP_M + 0.01, HAND_BEHIND_TCP_M)])
#: ... and the open boards' (40 x 40 mm, centre planes 32 mm either side of the tcp).
TOOL_PTS = np.vstack([HAND_PTS, [[x, y, z, 1.0] for x in (-0.032, 0.032) for y in (-0.02, 0.0, 0.02)
                                 for z in (-0.02, 0.0, 0.02)]])
#: Points of the pushing board's face, in its plane (tcp y, z) [m].
_FACE_PTS = np.array([(y, z) for y in np.linspace(-BOARD_HALF_M, BOARD_HALF_M, 21)
                      for z in np.linspace(-BOARD_HALF_M, BOARD_HALF_M, 21)])


@dataclass(frozen=True)
class Pusher:
    """A flat face of the open gripper square to the push: where the tcp sits along the push
    direction from the block's centre when that face touches the block's trailing face [m]."""

    name: str
    tcp_ahead_m: float


PUSHERS = {
    "cage": Pusher("cage", _OPEN_INNER_MINUS_M - HALF_BLOCK_M),
    "heel": Pusher("heel", -(_OUTER_PLUS_M + HALF_BLOCK_M)),
}


def cage_room_m() -> float:
    """How much longer along the push the open boards' inside is than a block [m]."""
    return _OPEN_INNER_MINUS_M + _OPEN_INNER_PLUS_M - BLOCK_SIZE_M


def cage_max_gap_m(params: SlideParams = DEFAULT_PARAMS) -> float:
    """The widest gap off the trailing face the cage can come down at, its leading board
    params.cage_lead_clear_m ahead of the block's leading face [m]."""
    return cage_room_m() - params.cage_lead_clear_m


def lean_away(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Horizontal unit vector perpendicular to the push d, pointing away from the base at xy."""
    n = np.array([-d[1], d[0], 0.0])
    return n if n[:2] @ xy >= 0 else -n


def push_height_m(tilt_rad: float) -> float:
    """tcp height with the tilted boards' lowest corner BOARD_CLEARANCE_M above the board."""
    return BOARD_CLEARANCE_M + BOARD_HALF_M * (math.cos(tilt_rad) + math.sin(tilt_rad))


def push_pose(block_xy: np.ndarray, d: np.ndarray, pusher: Pusher, tilt_rad: float, lateral_m: float,
              lean: np.ndarray | None = None) -> np.ndarray:
    """T_world_tcp with the pusher's face on the trailing face of the block centred at
    block_xy, pushing along the horizontal unit vector d: closing axis along d, approach tilted
    by tilt_rad from straight down towards ``lean`` (default: away from the base), the tcp
    lateral_m towards the base from the block's centre line."""
    # Written out in floats, the same operations as on arrays (the "- c * 0.0" and "+ 0.0"
    # terms keep the arrays' signed zeros), so the same values: stroke planning builds
    # ~2 x 10^5 of these a slide.
    dx, dy = float(d[0]), float(d[1])
    nx, ny, nz = np.asarray(lean_away(np.asarray(block_xy), d) if lean is None else lean, dtype=float).tolist()
    s, c = math.sin(tilt_rad), math.cos(tilt_rad)
    zx, zy, zz = s * nx - c * 0.0, s * ny - c * 0.0, s * nz - c * 1.0
    ahead, h = pusher.tcp_ahead_m, push_height_m(tilt_rad)
    bx, by = float(block_xy[0]), float(block_xy[1])
    return np.array([
        # x = d, y = z x d (d is horizontal), z, position
        [dx, -zz * dy, zx, bx + ahead * dx - lateral_m * nx + 0.0],
        [dy, zz * dx, zy, by + ahead * dy - lateral_m * ny + 0.0],
        [0.0, zx * dy - zy * dx, zz, 0.0 + ahead * 0.0 - lateral_m * nz + h],
        [0.0, 0.0, 0.0, 1.0],
    ])


@dataclass(frozen=True)
class Stroke:
    """One push: pusher, tool tilt [rad] and lateral offset [m], direction d, lean (the unit
    vector the approach tilts towards), where the block's centre should end (x, y) [m], the
    IK at the top of the entry (where the transit ends), and how the tool comes down (gap off
    the face, height and offset of the entry's top)."""

    pusher: Pusher
    tilt_rad: float
    lateral_m: float
    d: np.ndarray
    lean: np.ndarray
    end_xy: np.ndarray
    q_entry: np.ndarray
    gap_m: float = DEFAULT_PARAMS.gap_m
    up_m: float = DEFAULT_PARAMS.above_m  # entry and exit: this high above the push height,
    off_m: tuple[float, float] = (0.0, 0.0)  # ... moved this far (towards the base, back along d)
    high_m: float = 0.0  # the push itself this high above push_height_m (a tall column only)
    peek_m: float | None = None  # its looks aside [m] (None: its strategy's)
    lead_m: float = 0.0  # ... and the entry's top (and the exit's end) this much further back along d [m]

    def approach(self, xy: np.ndarray, up_m: float) -> np.ndarray:
        """The entry's (and exit's) pose for the block at xy: up_m up and moved by off_m and lead_m."""
        return self.pose(xy - (self.off_m[1] + self.lead_m) * self.d, up_m, self.off_m[0])

    def approaches(self, xy: np.ndarray, ups_m: np.ndarray) -> np.ndarray:
        """approach(xy, up) for each of ups_m, as (N, 4, 4) (the same values)."""
        T = push_pose(xy - (self.off_m[1] + self.lead_m) * self.d, self.d, self.pusher, self.tilt_rad,
                      self.lateral_m + self.off_m[0], self.lean)
        Ts = np.repeat(T[None], len(ups_m), axis=0)
        Ts[:, 2, 3] += self.high_m + np.asarray(ups_m, dtype=float)
        return Ts

    def pose(self, xy: np.ndarray, up_m: float = 0.0, side_m: float = 0.0) -> np.ndarray:
        """The tool on the block at xy, raised by up_m, moved side_m further towards the base."""
        T = push_pose(xy, self.d, self.pusher, self.tilt_rad, self.lateral_m + side_m, self.lean)
        T[2, 3] += self.high_m + up_m
        return T


def links_high(q: np.ndarray, clearance_m: float = DEFAULT_PARAMS.link_clearance_m) -> bool:
    """Are the elbow, the wrist centre and the middle of both links at q clearance_m above the board?"""
    # stroke planning asks this of every configuration it solves: the heights summed as floats
    # first, the exact ones (fk_frames' products) only for a point within _NEAR_M of the line
    q = q if isinstance(q, list) else np.asarray(q, dtype=float)  # an array, or its floats
    z1, z2, _, z4 = frame_heights_near(q, last=4)
    pts = (z2, z4, 0.5 * (z1 + z2), 0.5 * (z2 + z4))
    if all(abs(z - clearance_m) > _NEAR_M for z in pts):
        return all(z > clearance_m for z in pts)
    z1, z2, _, z4 = frame_heights(np.asarray(q, dtype=float), last=4)
    return z2 > clearance_m and z4 > clearance_m and 0.5 * (z1 + z2) > clearance_m and 0.5 * (z2 + z4) > clearance_m


#: How far from the clearance a height summed as floats decides links_high (its rounding is
#: ~1e-17 m) [m].
_NEAR_M = 1e-12


def hand_clear(T: np.ndarray, column_xy: np.ndarray, top_m: float, pts: np.ndarray = HAND_PTS,
               clear_m: float = DEFAULT_PARAMS.hand_clear_m) -> bool:
    """Are these tool points (default: the hand; the boards come down beside the block's
    faces by design) at tcp pose T (or at each of a stack of poses, (N, 4, 4)) clear_m clear
    of a column square to the board axes at column_xy, top_m high?"""
    p = T @ pts.T  # (..., 4, points)
    reach = HALF_BLOCK_M + clear_m
    across = np.abs(p[..., :2, :] - np.asarray(column_xy, dtype=float)[:2, None]) < reach  # x and y at once
    inside = across.all(axis=-2) & (p[..., 2, :] < top_m + clear_m)
    return not bool(inside.any())


def hand_clear_near(T: np.ndarray, column_xy: np.ndarray, top_m: float, pts: np.ndarray,
                    clear_m: float) -> bool | None:
    """hand_clear's answer for poses T (N, 4, 4) known only to within rounding (~1e-15 m;
    fk_near.fk_many_near): None where a point is within _NEAR_M of the column's box on every
    axis it is not surely outside of, there only the exact poses tell."""
    p = T @ pts.T
    reach = HALF_BLOCK_M + clear_m
    # how far inside the box along each axis (negative: outside), the least of the three
    depth = np.minimum(np.minimum(reach - np.abs(p[..., 0, :] - column_xy[0]),
                                  reach - np.abs(p[..., 1, :] - column_xy[1])), top_m + clear_m - p[..., 2, :])
    if (depth > _NEAR_M).any():
        return False
    return None if (depth > -_NEAR_M).any() else True


def _face_contact(st: Stroke, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lateral offsets from the centre line (towards the lean) and heights of the stroke's
    board points on the plane of the trailing face of the block centred at xy [m]."""
    # the last answer kept: a column's strategy asks both of its checks of each stroke at one xy
    key = (st.pusher, st.tilt_rad, st.lateral_m, st.high_m, np.asarray(st.d, dtype=float).tobytes(),
           np.asarray(st.lean, dtype=float).tobytes(), np.asarray(xy, dtype=float).tobytes())
    if _LAST_CONTACT[0] != key:
        T = st.pose(xy)
        p = T[:3, 3] + _FACE_PTS @ T[:3, 1:3].T
        lateral, z = (p[:, :2] - xy) @ st.lean[:2], p[:, 2]
        lateral.flags.writeable = z.flags.writeable = False
        _LAST_CONTACT[:] = key, (lateral, z)
    return _LAST_CONTACT[1]


_LAST_CONTACT: list = [None, None]  # [key, (lateral, z)] of _face_contact's last stroke and xy


def spans_face(st: Stroke, xy: np.ndarray, below_m: float = 2 * BLOCK_SIZE_M,
               tol_m: float = DEFAULT_PARAMS.span_tol_m) -> bool:
    """Does the stroke's board reach within tol_m of both side edges of the trailing face
    (below below_m)? Only then can it hold the block square when it drags it sideways: the
    sideways friction on the face turns the block, and only a board pressed near the edge it
    turns away from holds it back."""
    lateral, z = _face_contact(st, xy)
    lateral = lateral[z <= below_m]
    return bool(lateral.size) and lateral.min() <= -HALF_BLOCK_M + tol_m and lateral.max() >= HALF_BLOCK_M - tol_m


def contact_low_m(st: Stroke, xy: np.ndarray) -> float:
    """Height of the lowest point where the stroke's board covers the trailing face of the
    block centred at xy (1 mm inside its edges) [m]; inf when it misses the face."""
    lateral, z = _face_contact(st, xy)
    on = np.abs(lateral) <= HALF_BLOCK_M - 0.001
    return float(z[on].min()) if on.any() else math.inf
