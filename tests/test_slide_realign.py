"""The lead of a tall column's lower blocks over its top (control/slide/realign.py): the rate it
grows at is every stroke seen pooled with a prior, the lead where the camera cannot see it is
grown at that rate, and at a side's end corner a smaller lead is realigned, past its blocks."""

import pytest

from rexarm_sim.control.slide import SlideParams
from rexarm_sim.control.slide.realign import LeadEstimate

P = SlideParams()


def test_before_any_stroke_is_seen_the_lead_grows_at_the_prior_rate():
    est = LeadEstimate(P)
    assert est.creep == pytest.approx(P.column_creep_prior)
    assert est.update(None, 0.1) is None
    assert est.lead_m == pytest.approx(P.column_creep_prior * 0.1)


def test_strokes_seen_are_pooled_with_the_prior_and_one_noisy_stroke_moves_it_little():
    est = LeadEstimate(P)
    est.update(0.004, 0.1)  # 40 mm per metre over 100 mm
    fast = est.creep
    assert P.column_creep_prior < fast < 0.04
    est.update(0.004, 0.04)  # a stroke that read no growth
    assert P.column_creep_prior * 0.5 < est.creep < fast
    short = est.creep
    est.update(0.0, P.column_creep_from_m / 2)  # too short to learn from: the rate stays
    assert est.creep == pytest.approx(short)


def test_the_rate_is_never_negative():
    est = LeadEstimate(SlideParams(column_creep_prior_m=0.01))
    est.update(0.006, P.column_creep_from_m / 2)  # seen, not learned from
    est.update(0.0005, 0.2)  # then seen shrinking
    assert est.creep == 0.0
    est.update(None, 0.1)
    assert est.lead_m == pytest.approx(0.0005)  # hidden: not shrunk either


def test_mid_side_only_a_lead_of_column_realign_m_is_pushed_and_short_of_it():
    est = LeadEstimate(P)
    assert est.update(P.column_realign_m - 0.001, 0.05) is None
    assert est.update(P.column_realign_m + 0.001, 0.05) == pytest.approx(
        P.column_realign_m + 0.001 - P.column_realign_short_m)


def test_at_a_corner_any_lead_is_pushed_at_least_column_corner_realign_m_and_past_its_blocks():
    est = LeadEstimate(P)
    lead = P.column_corner_realign_m + 0.001
    assert lead < P.column_realign_m
    assert est.update(lead, 0.05, at_corner=True) == pytest.approx(lead + P.column_corner_over_m)
    est.realigned()
    assert est.lead_m == 0.0
    assert est.update(0.0, 0.02, at_corner=True) == pytest.approx(P.column_corner_realign_m + P.column_corner_over_m)


def test_a_new_side_starts_at_no_lead():
    est = LeadEstimate(P)
    est.update(None, 0.1)
    assert est.lead_m > 0.0
    est.new_side(1)
    assert est.side == 1 and est.lead_m == 0.0



def test_lower_blocks_seen_behind_the_top_slow_the_rate_and_are_not_realigned():
    est = LeadEstimate(P)
    assert est.update(-0.004, 0.1) is None
    assert est.creep < P.column_creep_prior
    assert est.update(None, 0.05, at_corner=True) is None  # still behind: no push at the corner either
