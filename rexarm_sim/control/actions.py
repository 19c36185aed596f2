"""The moves a policy asks for (the slide along the board is control/slide.Slide)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..perception.detect import Detection

__all__ = ["PickPlace"]


@dataclass(frozen=True)
class PickPlace:
    """Move the detected block to stand on place_bottom_m (bottom-face centre) [m]."""

    block: Detection
    place_bottom_m: np.ndarray
    place_yaw_rad: float | None = None
    label: str = ""
