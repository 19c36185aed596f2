"""Free board spots, from detections: where a block may be set down with nothing seen near."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..perception.detect import Detection

__all__ = ["free_spots"]


def free_spots(seen: list[Detection], avoid: list[np.ndarray], *, radii_m: Sequence[float], clear_m: float,
               step_deg: float = 20.0) -> list[np.ndarray]:
    """Board spots (bottom centres, level 0) on rings of radii_m about the base, every
    step_deg, with no detection and no point of ``avoid`` within clear_m (xy); nearest ring
    first [m]."""
    out = []
    for r in radii_m:
        for a in np.radians(np.arange(-180.0, 180.0, step_deg)):
            p = np.array([r * math.cos(a), r * math.sin(a), 0.0])
            if all(np.hypot(*(d.xyz_m[:2] - p[:2])) > clear_m for d in seen) and all(
                np.hypot(*(q[:2] - p[:2])) > clear_m for q in avoid
            ):
                out.append(p)
    return out
