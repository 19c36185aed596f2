"""The landing-error correction: a steady bias is learned and cancelled, a mishap is not
learned, and a bias seen on one side of the board says little about the other."""

import numpy as np
import pytest

from rexarm_sim.control.place_correction import PlaceCorrection, PlaceCorrectionParams


def _land(corr: PlaceCorrection, target, bias):
    cmd = corr.command_for(target)
    corr.record(cmd, cmd + bias)
    return cmd + bias  # where the block landed


def test_a_steady_bias_is_cancelled_within_a_few_places():
    rng = np.random.default_rng(0)
    bias = np.array([0.004, -0.003])
    corr = PlaceCorrection()
    misses = []
    for _ in range(6):
        target = rng.uniform(-0.05, 0.05, 2) + [0.15, 0.0]
        misses.append(float(np.hypot(*(_land(corr, target, bias) - target))))
    assert misses[0] == pytest.approx(np.hypot(*bias))  # nothing known yet
    assert misses[-1] < 0.25 * misses[0]


def test_a_knocked_block_is_not_taken_for_a_bias():
    corr = PlaceCorrection()
    assert not corr.record([0.1, 0.1], [0.1 + 0.03, 0.1])
    assert len(corr) == 0 and np.allclose(corr.command_for([0.1, 0.1]), [0.1, 0.1])
    assert not corr.record([0.1, 0.1], [np.nan, 0.1])


def test_a_bias_seen_far_away_weighs_little_and_no_step_exceeds_the_cap():
    p = PlaceCorrectionParams()
    corr = PlaceCorrection(p)
    for _ in range(3):
        corr.record([0.2, 0.0], [0.2 + 0.011, 0.0])
    near = corr.expected_error([0.2, 0.0])
    far = corr.expected_error([-0.2, 0.0])
    assert near[0] == pytest.approx(min(0.011 * 3 / (3 + p.prior_weight), p.max_step_m))
    assert abs(far[0]) < 0.02 * abs(near[0])
    with pytest.raises(ValueError, match="bandwidth_m"):
        PlaceCorrectionParams(bandwidth_m=0.0)
