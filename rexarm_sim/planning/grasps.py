"""Grasp poses: the seed's Algorithms 2-3 (orientation from a grip angle, then IK), with the
block's yaw (the four symmetric grasps of a cube) and tilted approaches for reach.

A grasp is described by its tilt (0 = gripper straight down, 90 deg = horizontal) and the
direction of the closing axis (the tcp x axis, along which the boards slide), which lies on one
of the block's face normals. A tilted approach leans perpendicular to the closing axis, to the
side away from the base, pulling the wrist back towards the shoulder: that is what reaches the
far blocks and the tops of tall stacks.

The seed required the same grip angle at pick and place so the block would not roll. The
condition behind it is that the carried cube lands with a face down; a cube turned by 90 deg
about the closing axis does too, so pick straight down and place horizontally is allowed.
`landing_yaw` checks that condition for any pair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics import ik
from ..workcell import BLOCK_SIZE_M

__all__ = [
    "Grasp",
    "TILTS_RAD",
    "grasp_lift_m",
    "tcp_rotation",
    "grasp_pose",
    "grasp_candidates",
    "landing_yaw",
    "solve",
    "block_rotation",
]

#: Candidate tilts, straight down first (the seed's list of grip angles).
TILTS_RAD = tuple(math.radians(a) for a in (0, 15, 30, 45, 60, 75, 90))
#: The boards are 40 x 40 mm squares centred on the tcp (rexarm.xml); they must stay this far
#: above whatever the block stands on.
BOARD_HALF_M = 0.020
#: Clearance kept under the boards and the hand: the arm sags up to ~5 mm at full reach
#: (bench/table2_ik.py), and a hand dragging on the board stalls the servos.
BOARD_CLEARANCE_M = 0.007
#: The hand's collision box (rexarm.xml): +-22 mm across the boards' plane, 24-44 mm behind the tcp.
HAND_HALF_M = 0.022
HAND_BEHIND_TCP_M = 0.024
#: ... and +-42 mm along the closing axis.
HAND_BOX_HALF_X_M = 0.042
#: Where a gripped block's centre sits along the closing axis, from the tcp: the 4 mm card pad
#: on the +x board (rexarm.xml) moves the clamp centre 2 mm towards -x.
CLAMP_CENTRE_X_M = -0.002


@dataclass(frozen=True)
class Grasp:
    T_world_tcp: np.ndarray
    tilt_rad: float
    closing_rad: float  # direction of the closing axis in the world xy plane
    q_rad: np.ndarray | None = None  # IK solution, once solved


def _radial(x: float, y: float) -> float:
    return math.atan2(y, x) if math.hypot(x, y) > 1e-9 else 0.0


def tcp_rotation(x: float, y: float, tilt_rad: float, closing_rad: float, outward: bool = True) -> np.ndarray:
    """R_world_tcp for a grasp at (x, y): the closing axis horizontal at closing_rad, the
    approach axis tilted by tilt_rad from straight down, leaning perpendicular to the closing
    axis towards the side away from the base (which pulls the wrist back: more reach), or
    towards the base when not ``outward`` (which pushes the wrist out: blocks close to the base
    that a folded elbow cannot reach straight down)."""
    xa = np.array([math.cos(closing_rad), math.sin(closing_rad), 0.0])
    lean = np.array([-xa[1], xa[0], 0.0])  # horizontal, perpendicular to the closing axis
    if (lean @ [math.cos(_radial(x, y)), math.sin(_radial(x, y)), 0.0] < 0) == outward:
        lean = -lean
    z = math.sin(tilt_rad) * lean + math.cos(tilt_rad) * np.array([0.0, 0.0, -1.0])
    y = np.array([z[1] * xa[2] - z[2] * xa[1], z[2] * xa[0] - z[0] * xa[2], z[0] * xa[1] - z[1] * xa[0]])  # z x xa
    return np.column_stack([xa, y, z])


def grasp_lift_m(tilt_rad: float) -> float:
    """How far above the block's centre the tcp sits so the lowest point of the tilted boards
    (20 mm along both board axes) and of the hand clears the block's bottom face."""
    c, s = abs(math.cos(tilt_rad)), abs(math.sin(tilt_rad))
    boards = BOARD_HALF_M * (c + s)
    hand = HAND_HALF_M * s - HAND_BEHIND_TCP_M * c
    return max(boards, hand) - BLOCK_SIZE_M / 2 + BOARD_CLEARANCE_M


def grasp_pose(centre_m: np.ndarray, tilt_rad: float, closing_rad: float, outward: bool = True) -> np.ndarray:
    """T_world_tcp gripping a block whose centre is at centre_m."""
    T = np.eye(4)
    T[:3, :3] = tcp_rotation(centre_m[0], centre_m[1], tilt_rad, closing_rad, outward)
    T[:3, 3] = np.asarray(centre_m) + [0.0, 0.0, grasp_lift_m(tilt_rad)] - CLAMP_CENTRE_X_M * T[:3, 0]
    return T


#: Blocks closer to the base than this also get grasps leaning towards the base [m].
INWARD_LEAN_WITHIN_M = 0.13
#: ... up to this tilt (the hand must stay clear of the base and the shoulder servo).
INWARD_TILT_MAX_RAD = math.radians(45.0)


def grasp_candidates(centre_m: np.ndarray, block_yaw_rad: float, tilts: tuple[float, ...] = TILTS_RAD) -> list[Grasp]:
    """Every grasp worth trying on a block (before IK): the closing axis on each of the four
    face normals, at each tilt. Leaning grasps are kept when the lean is within 60 deg of
    radial: outwards (reach) everywhere, inwards too close to the base."""
    out = []
    phi = _radial(centre_m[0], centre_m[1])
    inward = math.hypot(centre_m[0], centre_m[1]) < INWARD_LEAN_WITHIN_M
    for tilt in tilts:
        for k in range(4):
            c = block_yaw_rad + k * math.pi / 2
            # At a tilt, closing on -x leans the same way as on +x with the hand turned half a
            # turn about its approach axis: the same reach, but the carried block sits the
            # other way round in the hand, which decides how it can land. Both are kept.
            if tilt > 1e-9 and abs(math.sin(c - phi)) < math.cos(math.radians(60)):  # the lean would be sideways
                continue
            out.append(Grasp(grasp_pose(centre_m, tilt, c), tilt, c))
            if inward and 1e-9 < tilt <= INWARD_TILT_MAX_RAD + 1e-9:
                out.append(Grasp(grasp_pose(centre_m, tilt, c, outward=False), tilt, c))
    return out


def landing_yaw(pick: Grasp, block_R_pick: np.ndarray, place_T_world_tcp: np.ndarray, tol_rad: float = math.radians(5)) -> float | None:
    """Yaw the carried block would have when the tcp is at place_T_world_tcp, or None when it
    would not land with a face down (the seed's rolling problem)."""
    R_tcp_block = pick.T_world_tcp[:3, :3].T @ block_R_pick
    R = place_T_world_tcp[:3, :3] @ R_tcp_block
    up = np.abs(R[2, :])  # |z component| of each block axis in the world
    k = int(np.argmax(up))
    if up[k] < math.cos(tol_rad):
        return None
    a = R[:, (k + 1) % 3]  # a horizontal block axis
    return math.atan2(a[1], a[0]) % (math.pi / 2)


def solve(grasp: Grasp, q_ref: np.ndarray) -> Grasp:
    """The grasp with its IK solution nearest q_ref; raises UnreachableError."""
    q = ik(grasp.T_world_tcp, q_ref)[0]
    return Grasp(grasp.T_world_tcp, grasp.tilt_rad, grasp.closing_rad, q)


def block_rotation(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

