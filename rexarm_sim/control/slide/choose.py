"""Which stroke a slide takes next: each of the strategy's entry plans asked of plan_stroke,
from where the last stroke left the tool and from above it, and one chosen among what they
find. A turned column is pushed by a board that steers it where one reaches it; the cage's
leading board comes down clear of lower blocks that may lead the top where it can; the first
plan's stroke is taken unless it is short, then the one that pushes furthest; the last plan
only where no other finds one. Where none reaches along the side: a shorter look aside, then a
step out onto the block's way (step_out.py)."""

from __future__ import annotations

import math
from itertools import product
from typing import TYPE_CHECKING

import numpy as np

from ...kinematics import fk
from ...perception.detect import yaw_apart_rad
from .geometry import Stroke, lean_away
from .step_out import plan_step_out
from .strokes import plan_stroke, raised, walk

if TYPE_CHECKING:
    from .execute import Slider

__all__ = ["next_stroke", "turned"]


def next_stroke(slider: Slider, q: np.ndarray, plans: list,
                avoid: frozenset[tuple[str, float]]) -> tuple[Stroke, float] | None:
    """The slider's next stroke from where the block is, and how far the tool first rises from
    q [m]; None when none reaches it. plans: the strategy's entry plans (Strategy.entry_plans);
    avoid: (pusher, gap) entries not to use."""
    p, strategy = slider.params, slider.strategy
    a = np.asarray(slider.action.path_m[slider._side], dtype=float)
    b = slider._side_end(slider._side)
    d = (b - a) / np.linalg.norm(b - a)
    top = slider.top_m
    n = np.array([-d[1], d[0]])
    s0, o0 = float((slider.xy - a) @ d), float((slider.xy - a) @ n)
    sign = float(np.sign(lean_away(slider.xy, d)[:2] @ n))  # plan_stroke's outwards is away from the base

    def outwards(u: float) -> float:  # where _push steers the block, at most steer per step
        return -sign * float(np.clip(slider._off_way_m(s0 + u, o0), -p.steer * u, p.steer * u))

    end = slider.xy + float((b - slider.xy) @ d) * d

    def tries(ahead, use, only):  # (rise, stroke or None) in order, from where the last stroke left
        # the tool, else from above it
        for lift in (0.0,) + p.rises_m:
            q_from = q if not lift else walk(q, raised(fk(q), lift), p)
            for gaps, sweep, *clear in use if q_from is not None else ():
                yield lift, plan_stroke(slider.xy, end, top, q_from, outwards=strategy.planned_outwards(outwards),
                                        gaps=gaps, sweep_gap_m=sweep, params=p, avoid=avoid,
                                        clear_only=bool(clear and clear[0]), lower_lead_m=ahead,
                                        steering_only=only)

    # a turned column's board one that steers it, where one reaches it; the cage's leading
    # board clear of lower blocks that may lead the top, only then as close as off the top's
    # face alone; at each, the first try's stroke unless it is short of plan_short_m (and of
    # the side's end), then the one that pushes furthest (a wider gap first is a
    # preference), the last plan only where no other finds one
    st, rise, reach, enough = None, 0.0, -math.inf, min(p.plan_short_m, float((end - slider.xy) @ d)) - 1e-9
    for only, ahead, use in product((True, False) if turned(slider) else (False,),
                                    dict.fromkeys((slider._lead.ahead_m(slider._side), 0.0)), (plans[:-1], plans[-1:])):
        for lift, found in tries(ahead, use, only):
            if found is not None and (got := float((found.end_xy - slider.xy) @ d)) > reach + 1e-9:
                st, rise, reach = found, lift, got
                if reach >= enough:
                    break
        if st is not None:
            break
    if st is None and strategy.short_peek_m:  # none with the full look aside: a shorter one
        st, rise = plan_stroke(slider.xy, end, top, q, params=p, peek_m=strategy.short_peek_m, avoid=avoid), 0.0
    if st is None:  # none along the side: out onto its way first, where a stroke reaches that
        st, rise = plan_step_out(slider.xy, a, b, slider._bow_m(s0), top, q, strategy, p, avoid), 0.0
    return None if st is None else (st, rise)


def turned(slider: Slider) -> bool:
    """Does the top of a column whose turn is watched (Strategy.watches_turn), as last seen,
    stand params.column_turn_rad or more off square to its side?"""
    if slider._seen is None or not slider.strategy.watches_turn:
        return False
    a, b = (np.asarray(v, dtype=float) for v in slider.action.path_m[slider._side : slider._side + 2])
    return yaw_apart_rad(slider._seen.yaw_rad, math.atan2(b[1] - a[1], b[0] - a[0])) >= slider.params.column_turn_rad
