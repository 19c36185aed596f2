"""Sliding a block (or a stack) along straight board lines by pushing it, watched by the camera.

Why push and not grip: the path's corners are 283 mm from the base, and a cube square to the
board axes can only be gripped with the closing axis on a face normal, so the approach can
lean only perpendicular to that axis, never radially; at a corner that leaves the wrist
centre past the arm's reach at every tilt. A push needs less: one flat board square against
the block's trailing face (geometry.py: the two pushers, the cage and the heel, cover a whole
side of the square). The block is never lifted, and the board square on its face keeps it
from turning; a stack is pushed at its two lower blocks.

A stroke goes as far as one tool pose reaches (strokes.py), then the next is planned from
where the camera sees the block, one chosen among the strategy's entry plans (choose.py); the
slide runs the strokes in steps with a look after each (execute.py), each line planned on one IK branch (lines.py); a tall column's entries come down
guarded (guard.py). A single block and a tall column are two strategies (strategies.py) of one
interface (strategy.py), and every tunable is a field of SlideParams
(params.py). Where the usual way is out of reach: a line through the planner's checked points
(knot_line.py), and a column pushed out onto its way before it goes on along the side
(step_out.py).
"""

from .execute import Slide, Slider, max_gap_m, track
from .geometry import (
    PUSHERS,
    Pusher,
    Stroke,
    contact_low_m,
    hand_clear,
    push_height_m,
    push_pose,
    spans_face,
)
from .params import DEFAULT_PARAMS, SlideParams
from .strategies import Column, ColumnTop, SingleBlock, Strategy, peek_m, strategy_for
from .strokes import plan_stroke, transit

__all__ = [
    "Slide", "Slider", "SlideParams", "DEFAULT_PARAMS", "Pusher", "PUSHERS", "Stroke", "push_pose", "push_height_m",
    "plan_stroke", "hand_clear", "spans_face", "contact_low_m", "transit", "track", "max_gap_m", "peek_m",
    "Strategy", "SingleBlock", "Column", "ColumnTop", "strategy_for",
]
