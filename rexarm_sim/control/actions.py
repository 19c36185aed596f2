"""The moves a policy asks for (the slide along the board is control/slide.Slide)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..perception.detect import Detection

__all__ = ["PickPlace"]


@dataclass(frozen=True)
class PickPlace:
    """Move the detected block to stand on place_bottom_m (bottom-face centre) [m];
    ``pick_closing_rad``: the pick's closing axis must lie along this direction (either sense;
    None: any), e.g. across a row of neighbours the open boards would come down on [rad];
    ``grip_offset_m``: the pick aimed this far (x, y) off the block's centre, e.g. clear of a
    neighbour it touches (the planner sets the block down as it then sits in the hand) [m];
    ``landing_correction``: the machine allows for the landing error it has learned at the
    place, and learns from where this block lands; False where something else than the arm
    decides where it lands (a pocket's walls) and the policy aims the place itself."""

    block: Detection
    place_bottom_m: np.ndarray
    place_yaw_rad: float | None = None
    label: str = ""
    pick_closing_rad: float | None = None
    grip_offset_m: tuple[float, float] = (0.0, 0.0)
    landing_correction: bool = True
