"""Where the camera sees the hand: the observations that make horn offsets identifiable.

A servo's encoder reads its own horn, so a horn mounted a few ticks off is invisible to it; the
overhead camera sees where the hand really is. At each look the hand points down: the feature
is the centroid of the depth points of the hand (within a radius of the centroid itself, in a
height band above the tool), in world coordinates through the calibration. The same feature,
taken on renders of the base model at the same joint readings, fixes where on the
hand it sits (a point in the hand's frame), so calibration and rendering biases cancel; the
fit then asks which offsets carry that point to where the camera saw it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import kinematics
from ..camera.base import Frame
from ..errors import PerceptionError
from ..perception.calibration import Calibration
from ..perception.registration import WorldMapper
from ..plant import Plant

__all__ = ["LookParams", "hand_feature", "reference_points"]


@dataclass(frozen=True)
class LookParams:
    """Tunables of the hand feature (units in the names)."""

    radius_m: float = 0.035  # around the centroid: the hand and wrist seen from above (~45 x 80 mm)
    band_below_m: float = 0.01  # points from 10 mm below the tool centre ...
    band_above_m: float = 0.16  # ... to 160 mm above it: the hand and wrist (the camera sees their top,
    #: ~135 mm above the tool centre), not the upper arm or the board
    iterations: int = 4  # re-centring passes (the window follows the hand, not the prediction)
    #: Renders averaged per reference point, with the sensor's noise: the noise dithers the
    #: depth quantisation (~1.2 mm steps at the hand's range) in the looks, so a noise-free
    #: reference would sit up to half a step off them (0.15 deg of shoulder at 200 mm).
    reference_frames: int = 6
    min_points: int = 150  # fewer valid depth points than this: the look is unusable


def hand_feature(
    frame: Frame, mapper: WorldMapper, q_rad: np.ndarray, p: LookParams = LookParams()
) -> np.ndarray:
    """The hand's depth centroid [m, world] in a frame taken with the arm reading ``q_rad``."""
    z_ir = mapper.cal.raw_to_m(frame.depth_raw)
    z_rgb = mapper.registered_depth_m(z_ir)
    pts = mapper.world_maps(z_rgb).reshape(3, -1).T
    tcp = kinematics.fk(q_rad[:6])[:3, 3]
    band = (
        (pts[:, 2] > tcp[2] - p.band_below_m) & (pts[:, 2] < tcp[2] + p.band_above_m) & np.isfinite(pts[:, 2])
    )
    pts = pts[band]
    centre = tcp[:2]
    sel = np.zeros(len(pts), dtype=bool)
    for _ in range(p.iterations):
        sel = np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1]) < p.radius_m
        if sel.sum() < p.min_points:
            raise PerceptionError(
                f"the camera sees {int(sel.sum())} depth points of the hand near "
                f"({tcp[0] * 1e3:.0f}, {tcp[1] * 1e3:.0f}) mm (at least {p.min_points})"
            )
        centre = pts[sel, :2].mean(axis=0)
    return pts[sel].mean(axis=0)


def reference_points(
    base: Plant, cal: Calibration, look_q_rad: np.ndarray, p: LookParams = LookParams()
) -> np.ndarray:
    """(M, 3) the hand feature of each look as a point in the hand's frame, from renders of the
    base plant's twin at the looks' joint readings (the sensor model as in the looks)."""
    from ..camera.sim import SimKinect
    from ..twin import Twin

    twin = Twin(plant=base)
    mapper = WorldMapper(cal)
    hand = twin.model.body("hand").id
    out = []
    with SimKinect(twin, seed=1234) as cam:
        for q in look_q_rad:
            twin.set_joint_positions(q)
            c = np.mean([hand_feature(cam.grab(), mapper, q, p) for _ in range(p.reference_frames)], axis=0)
            R = twin.data.xmat[hand].reshape(3, 3)
            out.append(R.T @ (c - twin.data.xpos[hand]))
    return np.array(out)
