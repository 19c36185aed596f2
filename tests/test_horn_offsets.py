"""The horn offsets learned from landings: a few pick-and-places of an arm with offsets teach
where its next places land, a mishap teaches nothing, and the offset arm commands and reads the
links' true angles while its servos keep their own limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rexarm_sim.arm.offset import OffsetArm
from rexarm_sim.arm.sim import SimArm
from rexarm_sim.control.horn_offsets import HornOffsetParams, HornOffsets, Landing, predicted_xy
from rexarm_sim.kinematics import ik
from rexarm_sim.planning.grasps import grasp_pose
from rexarm_sim.planning.pick_place import HOME_Q
from rexarm_sim.robot import LOWER_RAD
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import BLOCK_SIZE_M


def _spot(rng: np.random.Generator) -> np.ndarray:
    r, a = rng.uniform(0.14, 0.19), rng.uniform(-math.pi, math.pi)  # straight down reaches ~0.2 m
    return np.array([r * math.cos(a), r * math.sin(a), BLOCK_SIZE_M / 2])


def _move(rng: np.random.Generator, true_rad: np.ndarray, offsets_rad: np.ndarray, noise_m: float = 0.0005) -> tuple[Landing, np.ndarray]:
    """A pick and a place planned for the nominal arm, commanded less ``offsets_rad``, by an arm
    whose links sit ``true_rad`` off its readings, seen landing with ``noise_m`` of scatter;
    returns it and its target (x, y)."""
    block, target = _spot(rng), _spot(rng)
    q_grasp = ik(grasp_pose(block, 0.0, rng.uniform(-1, 1)), HOME_Q)[0] - offsets_rad
    q_release = ik(grasp_pose(target, 0.0, rng.uniform(-1, 1)), HOME_Q)[0] - offsets_rad
    planned = Landing(q_grasp, block, q_release, target[:2], np.zeros(2))
    seen = predicted_xy(planned, true_rad) + rng.normal(0.0, noise_m, 2)
    return Landing(q_grasp, block, q_release, target[:2], seen), target[:2]


@pytest.mark.parametrize("seed", range(8))
def test_a_few_landings_teach_where_the_next_places_land(seed):
    rng = np.random.default_rng(seed)
    true_rad = np.radians(rng.uniform(-1.0, 1.0, 6))
    model = HornOffsets()
    for _ in range(6):
        model.record(_move(rng, true_rad, model.offsets_rad)[0])
    assert len(model) == 6
    before, after = [], []
    for _ in range(10):  # places the model has not seen, without scatter: the offsets' part
        state = rng.bit_generator.state
        landing, target = _move(rng, true_rad, np.zeros(6), noise_m=0.0)
        before.append(np.hypot(*(landing.seen_xy_m - target)))
        rng.bit_generator.state = state
        landing, target = _move(rng, true_rad, model.offsets_rad, noise_m=0.0)
        after.append(np.hypot(*(landing.seen_xy_m - target)))
    assert np.mean(before) > 0.001  # the offsets matter: a millimetre or more off uncorrected
    assert np.mean(after) < 0.35 * np.mean(before)
    assert np.max(after) < 0.0015
    assert np.all(np.abs(model.offsets_rad) <= math.radians(HornOffsetParams().max_offset_deg) + 1e-12)


def test_no_landing_means_no_offset_and_one_landing_is_believed_only_in_part():
    model = HornOffsets()
    assert np.array_equal(model.offsets_rad, np.zeros(6)) and model.residuals() == []
    rng = np.random.default_rng(11)
    true_rad = np.radians([1.0, -1.0, 1.0, -1.0, 0.5, 0.0])
    landing, target = _move(rng, true_rad, np.zeros(6))
    assert model.record(landing)
    miss = np.hypot(*(landing.seen_xy_m - target))
    left = np.hypot(*model.residuals()[0])
    assert 0.0 < left < miss  # explained in part, not fitted away: one landing, six unknowns


def test_a_knocked_block_is_not_taken_for_an_offset():
    rng = np.random.default_rng(5)
    landing, target = _move(rng, np.zeros(6), np.zeros(6))
    knocked = Landing(landing.q_grasp_rad, landing.block_centre_m, landing.q_release_rad, target, target + [0.03, 0.0])
    model = HornOffsets()
    assert not model.record(knocked)
    nan = Landing(landing.q_grasp_rad, landing.block_centre_m, landing.q_release_rad, target, np.array([np.nan, 0.0]))
    assert not model.record(nan)
    assert len(model) == 0 and not model.offsets_rad.any()


@pytest.mark.parametrize("bad", [{"prior_deg": 0.0}, {"landing_sigma_m": -1.0}, {"iterations": 0}])
def test_bad_params_are_refused(bad):
    with pytest.raises(ValueError, match="HornOffsetParams"):
        HornOffsetParams(**bad)


def test_the_offset_arm_commands_true_angles_and_keeps_the_servos_limits():
    arm = SimArm(Twin())
    offsets = np.radians([0.5, -0.8, 0.3, 0.0, 0.2, -0.4])
    oa = OffsetArm(arm, lambda: offsets)
    q = np.array([0.2, 0.3, -0.4, 0.5, 0.1, -0.2])
    sent = oa.set_positions(q)
    assert np.allclose(arm.goals()[:6], q - offsets, atol=0.006)  # to a tick (0.29 deg on the AX-12)  # the servos get their own angles
    assert np.allclose(sent[:6], q, atol=0.006)  # to a tick (0.29 deg on the AX-12) and np.allclose(oa.goals()[:6], q, atol=1e-3)
    oa.wait(1.5)
    assert np.allclose(oa.feedback().positions_rad[:6], arm.feedback().positions_rad[:6] + offsets)
    assert np.array_equal(oa.servo_feedback().positions_rad, arm.feedback().positions_rad)
    grip = oa.close_gripper()
    assert grip == pytest.approx(arm.goals()[6])  # the gripper is not offset
    # At a limit, the servo's own limit holds: the offset cannot carry a joint past it.
    low = q.copy()
    low[0] = LOWER_RAD[0]
    sent = oa.set_positions(low)
    assert arm.goals()[0] == pytest.approx(LOWER_RAD[0], abs=0.006)  # not 0.5 deg below it
    assert sent[0] == pytest.approx(LOWER_RAD[0] + offsets[0], abs=0.006)  # what the link was really sent
    arm.close()


def test_zero_offsets_pass_commands_and_readings_through_unchanged():
    arm = SimArm(Twin())
    oa = OffsetArm(arm, lambda: np.zeros(6))
    q = np.array([0.2, 0.3, -0.4, 0.5, 0.1, -0.2])
    assert np.array_equal(oa.set_positions(q), arm.goals()[:6])
    oa.wait(0.2)
    assert oa.feedback() is not None and np.array_equal(oa.feedback().positions_rad, arm.feedback().positions_rad)
    arm.close()
