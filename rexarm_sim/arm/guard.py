"""The board guard: no arm command may put the tool below the board surface.

The tool is the hand's collision geoms (gripper base and both slider boards with the pad,
read from the MJCF with the gripper open: closing only moves the boards inwards, inside the
same hull), as the corners of their boxes in the TCP frame. A goal is refused when, by forward
kinematics of the commanded joints, the lowest corner would sit more than BOARD_MARGIN_M below
the work board's top face (also read from the scene).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from ..fk_near import tcp_height_row_near
from ..kinematics import fk, fk_many
from ..workcell import ROBOT_XML, SCENE_XML

__all__ = ["BOARD_MARGIN_M", "board_top_z_m", "tool_corners_tcp_m", "tool_lowest_z_m", "tool_below", "offset_within_guard"]

#: How far below the board top the tool's lowest point may be commanded [m] (estimated).
#: Holding a block at its centre puts the finger tips 1 mm below its bottom face, so placing
#: one on the board commands the tips at the board; a controller may command a few mm lower
#: to press a block down or to take out the arm's sag. A dive into the board is centimetres.
BOARD_MARGIN_M = 0.010

_TOOL_BODIES = ("hand", "board_left", "board_right")


@functools.cache
def tool_corners_tcp_m() -> np.ndarray:
    """(N, 3) corners of the tool's collision boxes in the TCP frame [m] (gripper open)."""
    m = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # all joints at 0: the gripper open
    tcp = m.site("tcp").id
    R_w_tcp, p_w_tcp = d.site_xmat[tcp].reshape(3, 3), d.site_xpos[tcp]
    bodies = {m.body(b).id for b in _TOOL_BODIES}
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    corners = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] not in bodies or m.geom_contype[g] == 0 or m.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        R, p = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
        world = p + (signs * m.geom_size[g]) @ R.T
        corners.append((world - p_w_tcp) @ R_w_tcp)
    out = np.concatenate(corners)
    out.setflags(write=False)
    return out


@functools.cache
def board_top_z_m() -> float:
    """World z of the work board's top face [m] (scene.xml's work_board box)."""
    m = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    g = m.geom("work_board")
    return float(g.pos[2] + g.size[2])


def tool_lowest_z_m(q_rad: np.ndarray) -> float:
    """World z of the tool's lowest corner for six arm joint angles [rad]."""
    T = fk(q_rad)
    return float(np.min(tool_corners_tcp_m() @ T[2, :3]) + T[2, 3])


#: How far from the floor the height on floats decides tool_below [m].
_NEAR_M = 1e-12


def tool_below(q_rad: np.ndarray, floor_z_m: float) -> bool:
    """tool_lowest_z_m(q_rad) < floor_z_m: from the tcp's height row summed on floats (within
    rounding, ~1e-16 m), the exact forward kinematics only within _NEAR_M of the floor."""
    q = np.asarray(q_rad, dtype=float)
    r0, r1, r2, r3 = tcp_height_row_near(q)
    z = float(np.min(tool_corners_tcp_m() @ np.array([r0, r1, r2]))) + r3
    if abs(z - floor_z_m) > _NEAR_M:
        return z < floor_z_m
    return tool_lowest_z_m(q) < floor_z_m



def offset_within_guard(q_rad: np.ndarray, offset_rad: np.ndarray, slack_m: float = 0.001) -> np.ndarray:
    """``offset_rad`` (a correction added to commanded joints, e.g. a sag compensation) scaled
    down just enough that every configuration of q_rad (one, or (N, 6) samples) plus it keeps
    the tool ``slack_m`` above the guard's floor, so that the guard never refuses the command;
    the offset as it is when it already does."""
    q = np.atleast_2d(np.asarray(q_rad, float))[:, :6]
    off = np.asarray(offset_rad, float)[:6]
    floor = board_top_z_m() - BOARD_MARGIN_M + slack_m

    corners = tool_corners_tcp_m()

    def ok(scale: float) -> bool:
        T = fk_many(q + scale * off)  # (N, 4, 4)
        return bool(np.all(np.min(T[:, 2, :3] @ corners.T, axis=1) + T[:, 2, 3] >= floor))

    if not off.any() or ok(1.0):
        return off
    lo, hi = 0.0, 1.0
    for _ in range(12):  # bisection to 1/4096 of the offset
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo * off
