"""The blocks under a column's top, seen from above: where a lower block stands ahead of the
top along a push, a strip of its top face shows in the depth map beside the top's face.

The overhead camera sees a stack's top face; the block under it shows only where it stands
off the top's footprint. Both edges are taken from the same height map (a face's RGB outline
lands a few pixels off its depth along image rows, the IR-RGB parallax), so the lead is the
lower face's far edge less the top face's along the push, less the two heights' difference in
parallax.
"""

from __future__ import annotations

import numpy as np

from ..camera.base import Frame
from ..workcell import BLOCK_SIZE_M
from .detect import BlockDetector, Detection
from .registration import fuse_frames

__all__ = ["height_window", "lower_lead_m"]

#: A pixel is on a face within this of its height [m] (the detector's top tolerance is 10 mm;
#: tighter here keeps the tool's tilted faces out).
_FACE_TOL_M = 0.008
#: Only pixels this far inside the top's side edges count [m]: the side edges' mixed pixels
#: and a lower block drifted sideways stay out of the along-push edge.
_SIDE_MARGIN_M = 0.005
#: A lower face's strip is looked for up to this far past the top's far edge [m]: further on,
#: the cage's leading board may stand at those heights.
_REACH_M = 0.014
#: Fewer strip pixels than this are no strip (a lead under about a pixel).
_MIN_STRIP_PX = 8
#: A strip hidden by the top's far side less than this still shows where it is there [m].
_MIN_HIDDEN_M = 0.0015
#: The far edge of a face along the push: this percentile of its pixels' positions (a few
#: noisy pixels do not move it).
_EDGE_PERCENTILE = 95.0


def height_window(detector: BlockDetector, frames: list[Frame] | Frame) -> np.ndarray:
    """Height above the board [m] of the detector's board window (NaN: no data), from one
    frame or several fused, as the detector computes it."""
    frames = [frames] if isinstance(frames, Frame) else list(frames)
    rows, cols = detector.rows, detector.cols
    if len(frames) == 1:
        z = detector.cal.raw_to_m(detector.mapper.registered_raw_window(frames[0].depth_raw, rows, cols))
    else:
        _, z_ir = fuse_frames(frames, detector.cal)
        z = detector.mapper.registered_depth_m(z_ir)[rows, cols]
    return detector.mapper.height_map_window(z, rows, cols)


def lower_lead_m(detector: BlockDetector, height_m: np.ndarray, top: Detection, d: np.ndarray) -> float | None:
    """How far the block under ``top`` reaches past the top's far face along the horizontal
    unit vector d [m] (0 where no strip of it shows there), from height_window's map; None
    where the top's face is not in the map, or its own far side may hide the strip."""
    d = np.asarray(d, dtype=float)[:2]
    n = np.array([-d[1], d[0]])
    half = 0.5 * BLOCK_SIZE_M
    h_top = float(top.xyz_m[2])
    reach_px = int(np.ceil((BLOCK_SIZE_M + _REACH_M) * detector.px_per_m))
    u0, v0 = int(round(top.pixel[0])) - detector.cols.start, int(round(top.pixel[1])) - detector.rows.start
    va, ua = max(0, v0 - reach_px), max(0, u0 - reach_px)
    win = height_m[va : v0 + reach_px + 1, ua : u0 + reach_px + 1]
    if win.size == 0:
        return None

    def face(level_m: float) -> tuple[np.ndarray, np.ndarray]:  # along, across of a face's pixels [m]
        vv, uu = np.nonzero(np.abs(win - level_m) < _FACE_TOL_M)  # NaN compares False
        xy = detector.mapper.xy_on_plane(vv + va + detector.rows.start, uu + ua + detector.cols.start,
                                         np.float32(level_m)).astype(float)
        rel = xy - top.xyz_m[:2]
        return rel @ d, rel @ n

    along, across = face(h_top)
    inside = (np.abs(along) < half + _REACH_M) & (np.abs(across) < half - _SIDE_MARGIN_M)
    if np.count_nonzero(inside) < _MIN_STRIP_PX:
        return None
    far_top = float(np.median(along[inside])) + half  # the face's centre in the map, and half a block
    along, across = face(h_top - BLOCK_SIZE_M)
    strip = (along > far_top) & (along < far_top + _REACH_M) & (np.abs(across) < half - _SIDE_MARGIN_M)
    if np.count_nonzero(strip) < _MIN_STRIP_PX:
        # none: a lead under a pixel, or a strip the top's own far side hides from the camera
        return 0.0 if _hidden_m(detector, top, d) < _MIN_HIDDEN_M else None
    # the lower face's depth lands nearer its RGB face than the top's does (less parallax)
    u, v = int(round(top.pixel[0])), int(round(top.pixel[1]))
    a, b = detector.mapper.xy_on_plane(np.array([v, v]), np.array([u, u + 1]),
                                       np.float32(h_top - BLOCK_SIZE_M)).astype(float)
    parallax_m = (detector.parallax_px(h_top) - detector.parallax_px(h_top - BLOCK_SIZE_M)) * float((b - a) @ d)
    return max(0.0, float(np.percentile(along[strip], _EDGE_PERCENTILE)) - far_top - parallax_m)


def _hidden_m(detector: BlockDetector, top: Detection, d: np.ndarray) -> float:
    """How far past the top's far face along d its own side hides the face a block below [m]
    (0 where that face looks towards the camera)."""
    u, v = int(round(top.pixel[0])), int(round(top.pixel[1]))
    hi, lo = detector.mapper.xy_on_plane(np.array([v, v]), np.array([u, u]),
                                         np.array([top.xyz_m[2], 0.0], np.float32)).astype(float)
    towards = float((hi - lo) @ d) / float(top.xyz_m[2])  # the ray's run towards the camera per metre up
    return max(0.0, -towards) * BLOCK_SIZE_M
