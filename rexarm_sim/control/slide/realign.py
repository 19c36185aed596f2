"""A tall column's top brought back over the blocks under it: they creep ahead of it on each
push (strategies.py), and left so they turn the column at the next corner, where the lead
becomes an outward offset that the next side's board pushes off-centre.

The lead is what the camera sees of the block under the top (perception.column: a strip of its
top face beside the top's), or, where the top's own far side hides that strip, the last one seen
grown at the rate seen so far (every stroke it was seen after, pooled with a prior rate). Where
it reaches params.column_realign_m the top alone is pushed forward by it (strategies.ColumnTop:
the board raised above the block under the top, whose trailing face stands ahead of the top's
and is not met), less params.column_realign_short_m; at a side's end corner by at least
params.column_corner_realign_m (unless the lower blocks are seen behind the top), and
params.column_corner_over_m past them. That push is not looked at (the raised hand merges with
the top in depth), and a push of a few mm is often lost in the tool's lag: until a look sees the
strip again, the lower blocks may still lead the top as far as before (LeadEstimate.ahead_m),
which the next stroke's cage leaves room for under its leading board (strokes.plan_stroke).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...trajectory import plan_segment
from ..follow import follow
from ..pace import scaled
from .guard import Met
from .params import SlideParams
from .strategies import Column, ColumnTop
from .strokes import plan_stroke, transit

if TYPE_CHECKING:
    from .execute import Slider

__all__ = ["LeadEstimate", "realign", "push_top"]


class LeadEstimate:
    """How far the blocks under a tall column's top lead it along the push [m], from what the
    camera sees after each stroke, and how fast that grows per metre pushed."""

    def __init__(self, params: SlideParams) -> None:
        self.params = params
        self.lead_m = 0.0
        self._unseen_m = 0.0  # the lead before a realign push the camera has not seen since, grown [m]
        self._grown_m = 0.0  # the lead's growth over the strokes it was seen after ...
        self._over_m = 0.0  # ... and how far they pushed [m]
        self.side = 0  # the side it is along

    @property
    def creep(self) -> float:
        """The lead's growth per metre pushed: every stroke seen so far pooled with the prior."""
        p = self.params
        over = p.column_creep_prior_m + self._over_m
        grown = p.column_creep_prior * p.column_creep_prior_m + self._grown_m
        return max(0.0, grown / over) if over > 0.0 else p.column_creep_prior

    def update(self, seen_m: float | None, pushed_m: float, at_corner: bool = False) -> float | None:
        """After a stroke that pushed the top pushed_m along (at_corner: to its side's end
        corner, not the last one): the lead seen then (None: hidden; negative: the lower blocks
        behind the top); returns how far to push the top alone [m], None where it has not grown
        enough for that."""
        p = self.params
        if seen_m is None:  # its own far side hides the strip: the lead grown at the rate seen
            self.lead_m += self.creep * max(0.0, pushed_m)
            self._unseen_m += self.creep * max(0.0, pushed_m) if self._unseen_m else 0.0
        else:
            self._unseen_m = 0.0
            if pushed_m >= p.column_creep_from_m:
                self._grown_m += seen_m - self.lead_m
                self._over_m += pushed_m
            self.lead_m = seen_m
        if at_corner and self.lead_m >= 0.0:  # unless the lower blocks were seen behind the top
            return max(self.lead_m, p.column_corner_realign_m) + p.column_corner_over_m
        return self.lead_m - p.column_realign_short_m if self.lead_m >= p.column_realign_m else None

    def realigned(self) -> None:
        """The top was pushed back over the blocks under it (unseen: they may still lead it by
        as much as before, until a look sees the strip)."""
        self._unseen_m, self.lead_m = max(self.lead_m, self._unseen_m), 0.0

    def ahead_m(self, side: int) -> float:
        """How far the blocks under the top may stand ahead of it along side ``side`` [m]: the
        lead, or the lead before a realign push not yet seen to have moved the top, grown since
        (a short push of the top alone is often lost in the tool's lag); none along a side the
        column has not been pushed along yet."""
        return max(self.lead_m, self._unseen_m) if side == self.side else 0.0

    def new_side(self, side: int) -> None:
        """The column turned a corner onto side ``side``: the lead along the side before is an
        offset across this one, and none along it is known yet."""
        self.side, self.lead_m, self._unseen_m = side, 0.0, 0.0


def realign(slider: Slider, q: np.ndarray) -> np.ndarray:
    """After a tall column's stroke: the lead of the blocks under its top, and the top pushed
    alone back over them where it has grown; returns the last commanded configuration."""
    st = slider._stroke
    if slider.lower_lead is None or not isinstance(slider.strategy, Column) or slider._seen is None:
        return q
    if slider._lead.side != slider._side:
        slider._lead.new_side(slider._side)
    corner = _at_corner(slider)
    lead = slider._lead.update(_lead_seen(slider), float((slider.xy - slider._stroke_start) @ st.d), at_corner=corner)
    if lead is None:
        return q
    column, slider.strategy = slider.strategy, ColumnTop(slider.params, slider.top_m)
    try:
        q, pushed = push_top(slider, q, lead, st.d)
    finally:
        slider.strategy = column
    if pushed:
        slider._lead.realigned()
    return q


def _lead_seen(slider: Slider) -> float | None:
    """The lead the camera sees [m] (None: hidden): where no strip shows ahead of the top, the
    strip behind it (the lower blocks behind the top: a negative lead), where that shows."""
    d = slider._stroke.d
    lead = slider.lower_lead(slider._seen, d)
    if lead:
        return lead
    behind = slider.lower_lead(slider._seen, -d)
    return -behind if behind else lead


def _at_corner(slider: Slider) -> bool:
    """Does the side the slider's last stroke pushed along end here, at a corner (not the path's end)?"""
    k = slider._side
    if slider._last_side(k):
        return False
    arrive = slider.strategy.side_arrive_m(False)
    return slider._stuck or float((slider._side_end(k) - slider.xy) @ slider._stroke.d) <= arrive


def push_top(slider: Slider, q: np.ndarray, lead_m: float, d: np.ndarray) -> tuple[np.ndarray, bool]:
    """Push the top of the slider's column (its strategy a ColumnTop) lead_m along d, where a
    stroke reaches it: transit, a guarded descent, one push, and out. No look beside it (the
    raised hand merges with the top in depth): the next stroke's looks see where it went.
    Returns the last commanded configuration, and whether it pushed."""
    p, xy = slider.params, slider.xy
    top = plan_stroke(xy, xy + lead_m * d, slider.top_m, q, params=p, strategy=slider.strategy)
    if top is None:
        return q, False
    to, foot = xy + lead_m * top.d, xy - top.gap_m * top.d
    back = to - p.gap_m * top.d
    slider._stroke = top
    for q_next in transit(q, top.q_entry, xy, slider.top_m, p):
        follow(slider.arm, plan_segment(q, q_next, scaled(p.transit_rad_s)), abort=slider.abort)
        q = q_next
    slider._bias = np.zeros(6)
    slider._hold(q)
    try:
        q = slider._descend(q, top, foot)
    except Met as met:  # something in the way: back up, and leave the top as it is
        return slider._line(met.q, top.approach(foot, top.up_m), p.enter_m_s), False
    at, pushed = foot, False
    if slider._lines_ok(q, [(top.pose(to), p.push_m_s), (top.pose(back), p.enter_m_s)] + slider._way_out(back)):
        q = slider._line(q, top.pose(to), p.push_m_s)
        slider.arm.wait(p.push_settle_s)
        q = slider._line(q, top.pose(back), p.enter_m_s)
        at, pushed = back, True
        slider.xy = to
    for T, v in slider._way_out(at):
        q = slider._line(q, T, v)
    return q, pushed
