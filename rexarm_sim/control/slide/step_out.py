"""A column left inside its way (its strategy's bow) where no stroke along its side reaches it,
pushed out onto that way first: a stroke square to the side, away from the base.

Mid-side, 200 mm from the base, the arm pushing along the side folds its elbow to its limit
before the hand is clear of the column (strategies.py): that is why a tall column is steered
outwards there. A column the steering has not taken out (the push drags it in, the camera sees
its top a few mm off) can stand where no tool pose pushes it along the side, while one pushing
it square to the side, outwards, still reaches it: its tcp stands further from the elbow's
limit. Pushed out to its way, the strokes along the side reach it again.
"""

from __future__ import annotations

import numpy as np

from .geometry import Stroke, lean_away
from .params import SlideParams
from .strategies import Strategy
from .strokes import plan_stroke

__all__ = ["across_side", "plan_step_out", "step_out_end"]


def step_out_end(xy: np.ndarray, a: np.ndarray, b: np.ndarray, way_m: float, min_m: float) -> np.ndarray | None:
    """Where a block at xy on side a -> b ends pushed square to the side onto its way, way_m off
    the side's line along (-d_y, d_x) (as Slider steers it) [m]; None where that is not away
    from the base or less than min_m from xy."""
    a, b, xy = (np.asarray(v, dtype=float) for v in (a, b, xy))
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    move = way_m - float((xy - a) @ n)
    if abs(move) < min_m or float(move * n @ lean_away(xy, d)[:2]) <= 0.0:
        return None
    return xy + move * n


def plan_step_out(xy: np.ndarray, a: np.ndarray, b: np.ndarray, way_m: float, top_m: float, q_from: np.ndarray,
                  strategy: Strategy, params: SlideParams,
                  avoid: frozenset[tuple[str, float]] = frozenset()) -> Stroke | None:
    """The stroke (strokes.plan_stroke, not steered) that pushes the column at xy towards
    step_out_end's point; None where there is none, or no stroke reaches it."""
    end = step_out_end(xy, a, b, way_m, params.min_step_m)
    if end is None:
        return None
    return plan_stroke(np.asarray(xy, dtype=float), end, top_m, q_from, params=params, avoid=avoid, strategy=strategy)


def across_side(st: Stroke, a: np.ndarray, b: np.ndarray) -> bool:
    """Does the stroke push across side a -> b (a step out) rather than along it?"""
    d = (np.asarray(b, dtype=float) - np.asarray(a, dtype=float))
    return abs(float(np.asarray(st.d, dtype=float) @ d)) < 0.5 * float(np.linalg.norm(d))
