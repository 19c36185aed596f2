"""What a look cannot see: the board the arm at home hides from the camera (from the fused
height map), and block faces that patch cuts, moved back towards the part the camera missed.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from ..layout import BASE_CLEARANCE_M
from ..workcell import BLOCK_SIZE_M
from .detect import MAX_LEVELS, BlockDetector, Detection
from .registration import fuse_frames

__all__ = ["hidden_points", "uncut", "FULL_FACE_RATIO"]

#: A block's top face as the camera sees it, whole, relative to a block side squared (1.06-1.16
#: on the board in the twin: the RGB outline takes in a pixel or so around it).
FULL_FACE_RATIO = 1.1
#: A face this much or more short of FULL_FACE_RATIO may be cut by what is hidden (less is the
#: outline's own spread).
CUT_SHORT_MIN = 0.25


def hidden_points(frames: list, detector: BlockDetector) -> np.ndarray:
    """(N, 2) points [m] on the plane of a standing block's top face that this look cannot see
    because of the arm: the patch of pixels with no depth or a height above any stack (the arm,
    its projector shadow) that reaches the base. Empty when there is none."""
    _, z_ir = fuse_frames(frames, detector.cal)
    rows, cols = detector.rows, detector.cols
    h = detector.mapper.height_map(detector.mapper.registered_depth_m(z_ir), rows, cols)
    unseen = (~(h < (MAX_LEVELS + 0.5) * BLOCK_SIZE_M)).astype(np.uint8)  # NaN: no depth
    _, labels = cv2.connectedComponents(unseen, connectivity=8)
    vs, us = np.nonzero(labels)
    xy = detector.mapper.xy_on_plane(vs + rows.start, us + cols.start, BLOCK_SIZE_M)
    at_base = np.unique(labels[vs, us][np.hypot(xy[:, 0], xy[:, 1]) < BASE_CLEARANCE_M])
    return xy[np.isin(labels[vs, us], at_base)]


def uncut(seen: list[Detection], hidden: np.ndarray | None, near_m: float) -> list[Detection]:
    """The detections, those whose top face is cut by the ``hidden`` points (a face
    CUT_SHORT_MIN or more short of FULL_FACE_RATIO, hidden points within near_m of its centre
    [m]) moved towards those points by half the part of a side they are short: the camera saw
    only the rest."""
    hidden = np.zeros((0, 2)) if hidden is None else hidden
    out = []
    for d in seen:
        short = 1.0 - d.area_ratio / FULL_FACE_RATIO
        cut = len(hidden) and short > CUT_SHORT_MIN
        near = hidden[np.hypot(*(hidden - d.xyz_m[:2]).T) < near_m] if cut else hidden[:0]
        if len(near):
            u = near.mean(axis=0) - d.xyz_m[:2]
            u /= max(float(np.hypot(*u)), 1e-9)
            d = replace(d, xyz_m=d.xyz_m + [*(u * short * BLOCK_SIZE_M / 2), 0.0])
        out.append(d)
    return out
