"""A tall column carried, not pushed: the cage's boards closed on its lowest block, the tool
moved along the stroke with the block between them, and opened again at its end.

Pushed on its face, a column's lower blocks creep ahead of its top and drift outwards, a board
on the base side of the face turns it, and each step stops short of where the tool is sent (the
board meets the face only after its gap, and the servos yield under the load). Held, the
lowest block goes where the tool goes; the blocks above ride on it, the board's friction under
it is the only load. The block never leaves the board: the tool keeps the push's height.

The block moves as the boards close (they are not centred on the tcp and the trailing one
starts on the face): the camera's look after closing gives that shift, and the tool then aims
the shifted reference at each step's target.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...robot import GRIPPER_CLOSED_RAD, GRIPPER_OPEN_RAD
from ..skills import EMPTY_GRIP_RAD, GRIPPER_RAD_S, HOLD_SPEED_RAD_S, gripper_wait
from .lines import shorter_steps
from .step_out import across_side

if TYPE_CHECKING:
    from .execute import Slider


__all__ = ["carry"]


def _grip(s: Slider, goal_rad: float) -> float:
    """Move the gripper to goal_rad, the arm held, until it is there or has moved and stopped
    (on a block); its angle then."""
    s.arm.set_speeds(np.r_[np.full(6, HOLD_SPEED_RAD_S), GRIPPER_RAD_S])
    s.arm.set_gripper(goal_rad)
    return gripper_wait(s.arm, goal_rad, s.params.column_grip_wait_s, moved_first=True)


def carry(s: Slider, q: np.ndarray) -> np.ndarray:
    """Slider._push for a stroke the strategy grips: onto the face, close, carry the block in
    steps of at most params.column_grip_step_m with a look after each, until it is at the stroke's end or
    the tool (or the way out from there) reaches no further; open and leave the stroke's way.
    Returns the last commanded configuration."""
    p, strategy, st = s.params, s.strategy, s._stroke
    a = np.asarray(s.action.path_m[s._side], dtype=float)
    n = np.array([-st.d[1], st.d[0]])
    start = s._stroke_start = s.xy.copy()
    short_of_side_m = float((s._side_end(s._side) - st.end_xy) @ st.d)
    q = s._line(q, st.pose(s.xy), p.enter_m_s)  # the trailing board onto the face
    at = s.xy.copy()  # the tool's reference: the block's centre as st.pose places it
    closed = _grip(s, GRIPPER_CLOSED_RAD)
    held = closed <= EMPTY_GRIP_RAD  # else the column is not between the boards: out, and a look from clear
    if held:
        _grip(s, closed - p.column_grip_ease_rad)  # both boards on its faces, not squeezing: it cannot be lifted
    if held and s._sample(expect=s.xy):
        shift = s.xy - at  # where closing moved the block, from the tool's reference
        stalls = steps = 0
        while (togo := float((st.end_xy - s.xy) @ st.d)) > strategy.stroke_arrive_m(short_of_side_m, steps) \
                and stalls < p.max_stalls:
            steps += 1
            step = min(p.column_grip_step_m, max(togo, p.min_step_m))
            was = s.xy.copy()
            # held, it is steered onto its way from any side (pushed, a column is left where it
            # stands a little outwards of it: steered in by a board off its centre, it turns)
            off = 0.0 if across_side(st, a, s._side_end(s._side)) else \
                float((s.xy - a) @ n) - s._bow_m(float((s.xy - a) @ st.d))
            for to in [s.xy + k * st.d - w * n for k in shorter_steps(step, p.min_step_m)
                       for w in (float(np.clip(off, -p.steer * k, p.steer * k)), 0.0)]:
                # the whole step steered onto its way, else straight on, else shorter
                ref = to - shift
                back = ref - p.gap_m * st.d
                if s._lines_ok(q, [(st.pose(ref), p.column_grip_m_s), (st.pose(back), p.enter_m_s)] + s._way_out(back)):
                    break
            else:
                break  # the tool reaches no further here, or could not leave from there
            q = s._line(q, st.pose(ref), p.column_grip_m_s)
            at = ref
            s._hold(q, p.step_hold_iterations)
            if not s._sample(expect=to):
                s._unseen = to  # out of the stroke, and a look with the arm out of view
                break
            shift = s.xy - at
            stalls = stalls + 1 if float((s.xy - was) @ st.d) < p.min_progress_m else 0
    else:
        s._unseen = s.xy.copy()
    _grip(s, GRIPPER_OPEN_RAD)
    if s._unseen is None and not s._sample(expect=s.xy):  # let go, it settles upright: the next stroke plans from there
        s._unseen = s.xy.copy()
    s._check_moved(start)
    # back off its trailing face first, as the stroke was planned: let go, the column settles
    # back towards that board, and rising beside it the board would catch the top's edge
    back = at - p.gap_m * st.d
    for T, v in [(st.pose(back), p.enter_m_s)] + s._way_out(back):
        q = s._line(q, T, v)
    return q
