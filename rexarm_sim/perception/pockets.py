"""Fixture pockets (wacky pick n' place): low square walls around a cube's footprint, found in
the registered RGB + depth.

The depth finds them: a ring of pixels a wall's height (10 mm) off the board, well above the
board's depth noise and well below a cube. The RGB then outlines them: the walls are thin
(3 mm: under 2 px at the board) and render almost as light as the board but bluer (the
pocket grey has more blue than red, the white board less), which is sharper than the depth
and has no registration offset. The walls' pixels, put on the plane of the wall tops, are
fitted with OpenCV's minimum-area rectangle for the yaw; the centre comes from the wall edges
that project true (the walls' visible sides fall short of their place, towards the camera).
Measured in the twin, seeds 0-11: 35 of 36 empty pockets found, within 1.1 mm and 0.9 deg;
31 of 36 holding a block (its sides touch the walls in the depth), within 1.9 mm and 2.8 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..camera.base import Frame
from ..errors import PerceptionError
from .detect import BlockDetector
from .registration import fuse_frames

__all__ = ["Pocket", "wall_mask", "find_pockets", "pockets_in_frames", "match_pockets"]

#: Pocket walls seen between these heights above the board [m] (10 mm walls; the board's depth
#: noise is ~1 mm, a cube's top is 37.6 mm up).
WALL_BAND_M = (0.004, 0.018)
#: The pockets' colour in the camera's RGB (POCKET_RGBA under the twin's lights): the walls'
#: tops read b - r ~ 11 and g - r ~ -3 grey levels, the white board b - r ~ -4 [measured, twin].
WALL_BLUE_MINUS_RED = (3.5, 25)
WALL_GREEN_MINUS_RED = 10
WALL_MIN_LEVEL = 100  # mean grey level; shadowed block sides are ~25
#: A ring's outer side must be within this of the expected one [m] (smearing widens it).
SIDE_TOL_M = 0.010
_CLOSE_KERNEL = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class Pocket:
    """One pocket seen: centre of its opening (x, y) [m] and yaw [rad] in [0, pi/2), the outer
    side of the fitted rectangle [m] and how many pixels its walls cover."""

    xy_m: np.ndarray
    yaw_rad: float
    side_m: float
    pixels: int


def wall_mask(rgb: np.ndarray) -> np.ndarray:
    """Pixels of an RGB image (H, W, 3) whose colour is the pockets' bluish grey: a little more
    blue than red, green near red, neither dark (shadowed block sides) nor saturated (blocks)."""
    c = rgb.astype(np.int16)
    b_r, g_r = c[..., 2] - c[..., 0], c[..., 1] - c[..., 0]
    return (b_r > WALL_BLUE_MINUS_RED[0]) & (b_r < WALL_BLUE_MINUS_RED[1]) & (np.abs(g_r) < WALL_GREEN_MINUS_RED) & (c.sum(axis=2) > 3 * WALL_MIN_LEVEL)


def find_pockets(rgb: np.ndarray, z_rgb_m: np.ndarray, detector: BlockDetector, *,
                 wall_height_m: float, outer_side_m: float, wall_m: float) -> list[Pocket]:
    """Pockets in one registered RGB-D view (depth [m] on the RGB grid), using the detector's
    calibration, board window and static mask. ``outer_side_m`` is a pocket's outer side,
    ``wall_m`` its walls' thickness and ``wall_height_m`` their height."""
    rows, cols = detector.rows, detector.cols
    h = detector.mapper.height_map(z_rgb_m, rows, cols)
    with np.errstate(invalid="ignore"):
        raised = (h > WALL_BAND_M[0]) & (h < WALL_BAND_M[1]) & detector._static_ok
        low = ~(h > WALL_BAND_M[1])  # NaN (no depth) counts as low
    raised = cv2.morphologyEx(raised.astype(np.uint8), cv2.MORPH_CLOSE, _CLOSE_KERNEL)
    colour = wall_mask(rgb[rows, cols]) & low & detector._static_ok
    n, labels, stats, _ = cv2.connectedComponentsWithStats(raised, connectivity=8)
    side_px = outer_side_m * detector.px_per_m
    grow = int(round(0.2 * side_px))
    out = []
    for k in range(1, n):
        x0, y0, w, hh = (int(stats[k, i]) for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        if not 0.7 * side_px < max(w, hh) < 1.8 * side_px:
            continue
        # The walls' pixels by colour, in the depth ring's box grown a little (registration).
        va, ua = max(0, y0 - grow), max(0, x0 - grow)
        vs, us = np.nonzero(_largest(colour[va : y0 + hh + grow, ua : x0 + w + grow]))  # the ring, no strays
        if len(vs) < 0.5 * 4 * side_px * wall_m * detector.px_per_m:
            continue
        vs, us = vs + va + rows.start, us + ua + cols.start
        top = detector.mapper.xy_on_plane(vs, us, wall_height_m)
        (cx, cy), (a, b), angle = cv2.minAreaRect((top * 1e3).astype(np.float32))
        side = 0.5 * (a + b) / 1e3
        if abs(side - outer_side_m) > SIDE_TOL_M or abs(a - b) / 1e3 > SIDE_TOL_M:
            continue
        yaw = math.radians(angle)
        foot = detector.mapper.xy_on_plane(vs, us, 0.0)
        away = np.mean(foot - top, axis=0)  # where the walls' sides show: away from the camera
        centre = _ring_centre(top, np.array([cx, cy]) / 1e3, yaw, away, outer_side_m / 2, outer_side_m / 2 - wall_m)
        out.append(Pocket(centre, yaw % (math.pi / 2), side, len(vs)))
    return out


def _largest(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of a boolean mask."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n < 2:
        return np.zeros(mask.shape, bool)
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def _ring_centre(top: np.ndarray, c0: np.ndarray, yaw: float, away: np.ndarray, outer_m: float, inner_m: float) -> np.ndarray:
    """The ring's centre from the wall edges that project true. On the plane of the wall tops,
    the visible side faces of the walls fall short of their true place, towards the camera; a
    wall's edge on the side facing away from the camera is its top's edge. Along each pocket
    axis, those are the inner edge of the near wall and the outer edge of the far one."""
    R = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
    p = (top - c0) @ R.T  # pocket frame
    a = R @ away
    shift = np.zeros(2)
    for ax in range(2):
        along, across = p[:, ax], np.abs(p[:, 1 - ax])
        s = 1.0 if a[ax] >= 0 else -1.0  # along +s the edges are true
        near = s * along[(s * along < 0) & (np.abs(along) > across)]  # the wall towards the camera
        far = s * along[(s * along > 0) & (np.abs(along) > across)]
        if len(near) < 3 or len(far) < 3:
            return c0
        shift[ax] = s * 0.5 * ((near.max() + inner_m) + (far.max() - outer_m))
    return c0 + R.T @ shift


def pockets_in_frames(frames: list[Frame], detector: BlockDetector, *, wall_height_m: float,
                      outer_side_m: float, wall_m: float) -> list[Pocket]:
    """Pockets in frames of a still scene (fused first, as the block detector does)."""
    rgb, z_ir = fuse_frames(list(frames), detector.cal)
    return find_pockets(rgb, detector.mapper.registered_depth_m(z_ir), detector,
                        wall_height_m=wall_height_m, outer_side_m=outer_side_m, wall_m=wall_m)


def match_pockets(nominal_xy_m: dict[str, np.ndarray], seen: list[Pocket], max_dist_m: float) -> dict[str, Pocket]:
    """Each nominal pocket's nearest seen one within max_dist_m (name -> Pocket); a pocket seen
    nearest to two nominal ones goes to the nearer. Raises PerceptionError for none seen."""
    if not seen:
        raise PerceptionError("no fixture pocket seen (walls 4-18 mm above the board)")
    out: dict[str, Pocket] = {}
    pairs = sorted(
        (float(np.hypot(*(p.xy_m - xy))), name, i) for name, xy in nominal_xy_m.items() for i, p in enumerate(seen)
    )
    used: set[int] = set()
    for d, name, i in pairs:
        if d <= max_dist_m and name not in out and i not in used:
            out[name] = seen[i]
            used.add(i)
    return out
