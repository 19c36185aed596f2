"""A tall column whose lower blocks lead its top along the push (they creep ahead on each push,
and a short push of the top alone is often lost in the tool's lag): the cage comes down with
its leading board clear of them (LeadEstimate.ahead_m), where a board planned off the top's
leading face alone lands on the middle block's edge and tips the column."""

import math

import numpy as np
import pytest

from rexarm_sim.arm.sim import SimArm
from rexarm_sim.control.slide import PUSHERS, Slide, Slider, SlideParams
from rexarm_sim.control.slide.geometry import HALF_BLOCK_M, cage_room_m
from rexarm_sim.control.slide.realign import LeadEstimate
from rexarm_sim.perception.detect import Detection
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_SIZE_M

P = SlideParams()
TOP_XY = np.array([0.055, 0.225])  # mid-side 0 of the 3-stack's square, pushed along +x
LEAD_M = 0.007  # the two lower blocks' lead over the top along the push [m]


def test_an_unseen_realign_leaves_the_lead_as_how_far_the_lower_blocks_may_stand_ahead():
    est = LeadEstimate(P)
    assert est.update(0.006, 0.05) is not None  # seen: realigned
    est.realigned()
    assert est.lead_m == 0.0 and est.ahead_m(0) == pytest.approx(0.006)  # not seen to move since
    est.update(None, 0.05)  # hidden: both grow at the rate
    assert est.ahead_m(0) == pytest.approx(0.006 + est.creep * 0.05)
    est.update(0.001, 0.02)  # seen again: what the camera sees
    assert est.ahead_m(0) == pytest.approx(0.001)
    assert est.ahead_m(1) == 0.0  # along a side not pushed along yet: none known


def _column_entered(ahead_m: float):
    """The twin's 3-stack with its lower blocks LEAD_M ahead of the top, the slider told they
    stand ahead_m ahead; the first stroke entered. Returns the stroke, the blocks' poses, and the
    arm's geoms that touched a lower block on the way (seen after every wait of the arm)."""
    x, y = TOP_XY
    blocks = [Block("b0", (x + LEAD_M, y, 0.0), colour="red"),
              Block("b1", (x + LEAD_M, y, BLOCK_SIZE_M), colour="green"),
              Block("b2", (x, y, 2 * BLOCK_SIZE_M), colour="blue")]
    twin = Twin(blocks=blocks)
    twin.step(int(0.3 / twin.timestep_s))
    arm = SimArm(twin)
    lower = {twin.model.body(n).id for n in ("b0", "b1")}
    blocks_or_board = {twin.model.body(n).id for n in ("b0", "b1", "b2")} | {0}
    met: set[str] = set()  # the arm's geoms that touched a lower block
    wait = arm._wait

    def watched_wait(duration_s):  # the twin's contacts after every wait, as the harness's watchers see it
        wait(duration_s)
        m, d = twin.model, twin.data
        for c in d.contact[: d.ncon]:
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if m.geom_bodyid[a] in lower and m.geom_bodyid[b] not in blocks_or_board:
                    met.add(m.geom(b).name or m.body(m.geom_bodyid[b]).name)

    arm._wait = watched_wait

    def look():
        T = twin.body_pose("b2")
        return [Detection("blue", T[:3, 3] + [0, 0, HALF_BLOCK_M], 0.0, 2, 1.0, (0.0, 0.0), 1.0)]

    top = look()[0]
    slider = Slider(arm, Slide(top, (tuple(TOP_XY), (0.2, 0.225)), params=P), look)
    slider._lead.update(ahead_m, 0.01)  # seen that far ahead after a short stroke (not learned from)
    slider.engage(arm.feedback().positions_rad[:6])
    poses = {n: twin.body_pose(n) for n in ("b0", "b1", "b2")}
    arm.close()
    return slider._stroke, poses, met


def _tipped_deg(T: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, float(T[2, 2]))))


def test_a_column_whose_lower_blocks_lead_its_top_is_entered_without_landing_on_them():
    # planned off the top's leading face alone, the cage's widest gap brings its leading board
    # (its pad) down on the middle block's leading edge
    st, _, met = _column_entered(0.0)
    assert st.pusher is PUSHERS["cage"] and (cage_room_m() - st.gap_m) < LEAD_M and "pad" in met

    st, poses, met = _column_entered(LEAD_M)
    assert not met  # nothing of the tool touched the blocks under the top on its way down
    if st.pusher is PUSHERS["cage"]:  # its leading board's inner face ahead of the lower blocks' leading face
        assert (cage_room_m() - st.gap_m) - LEAD_M >= P.column_lead_board_clear_m - 1e-9
    assert all(_tipped_deg(T) < 1.0 for T in poses.values())
    assert np.hypot(*(poses["b1"][:2, 3] - (TOP_XY + [LEAD_M, 0.0]))) < 0.001  # the middle block where it stood
