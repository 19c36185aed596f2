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
from rexarm_sim.control.skills import run_waypoints
from rexarm_sim.plant import Plant
from rexarm_sim.planning.pick_place import HOME_Q, plan_pick_place
from rexarm_sim.robot import ARM_JOINTS, LOWER_RAD
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_SIZE_M


def _spot(rng: np.random.Generator) -> np.ndarray:
    r, a = rng.uniform(0.14, 0.19), rng.uniform(-math.pi, math.pi)  # straight down reaches ~0.2 m
    return np.array([r * math.cos(a), r * math.sin(a), BLOCK_SIZE_M / 2])


def _move(rng: np.random.Generator, true_rad: np.ndarray, offsets_rad: np.ndarray,
          noise_m: float = 0.0005) -> tuple[Landing, np.ndarray]:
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


def test_once_the_fit_has_settled_a_block_knocked_less_than_the_mishap_line_is_not_kept():
    rng = np.random.default_rng(9)
    true_rad = np.radians([0.7, -0.5, 0.6, -0.4, 0.3, 0.0])
    model = HornOffsets()
    for _ in range(HornOffsetParams().settled):
        assert model.record(_move(rng, true_rad, model.offsets_rad)[0])
    fitted = model.offsets_rad.copy()
    landing, _ = _move(rng, true_rad, model.offsets_rad)
    knocked = Landing(landing.q_grasp_rad, landing.block_centre_m, landing.q_release_rad, landing.commanded_xy_m,
                      landing.seen_xy_m + [0.010, 0.0])
    nominal_off = np.hypot(*(knocked.seen_xy_m - predicted_xy(knocked, np.zeros(6))))
    assert nominal_off < HornOffsetParams().max_error_m  # only the settled fit can tell it apart
    assert not model.record(knocked) and np.array_equal(model.offsets_rad, fitted)
    assert model.record(landing)  # the same place, not knocked, is kept


@pytest.mark.parametrize("bad", [{"prior_deg": 0.0}, {"landing_sigma_m": -1.0}, {"iterations": 0}, {"settled": 0},
                                 {"outlier_m": 0.0}])
def test_bad_params_are_refused(bad):
    with pytest.raises(ValueError, match="HornOffsetParams"):
        HornOffsetParams(**bad)


def test_the_offset_arm_commands_true_angles_and_keeps_the_servos_limits():
    arm = SimArm(Twin())
    offsets = np.radians([0.5, -0.8, 0.3, 0.0, 0.2, -0.4])
    oa = OffsetArm(arm, lambda: offsets)
    q = np.array([0.2, 0.3, -0.4, 0.5, 0.1, -0.2])
    tick = 0.006  # an AX-12 tick is 0.29 deg
    sent = oa.set_positions(q)
    assert np.allclose(arm.goals()[:6], q - offsets, atol=tick)  # the servos get their own angles
    assert np.allclose(sent[:6], q, atol=tick) and np.allclose(oa.goals()[:6], q, atol=tick)
    assert np.allclose(oa.to_servo(np.stack([q, q])), q - offsets) and np.array_equal(arm.to_servo(q), q)
    oa.wait(1.5)
    assert np.allclose(oa.feedback().positions_rad[:6], q, atol=0.02)  # it got there, read in link angles
    assert np.array_equal(oa.servo_feedback().positions_rad, arm.feedback().positions_rad)
    grip = oa.close_gripper()
    assert grip == pytest.approx(arm.goals()[6])  # the gripper is not offset
    # At a limit, the servo's own limit holds: the offset cannot carry a joint past it.
    low = q.copy()
    low[0] = LOWER_RAD[0]
    sent = oa.set_positions(low)
    assert arm.goals()[0] == pytest.approx(LOWER_RAD[0], abs=tick)  # not 0.5 deg below it
    assert sent[0] == pytest.approx(LOWER_RAD[0] + offsets[0], abs=tick)  # what the link was really sent
    arm.close()


def test_zero_offsets_pass_commands_and_readings_through_unchanged():
    arm = SimArm(Twin())
    oa = OffsetArm(arm, lambda: np.zeros(6))
    q = np.array([0.2, 0.3, -0.4, 0.5, 0.1, -0.2])
    assert np.array_equal(oa.set_positions(q), arm.goals()[:6])
    oa.wait(0.2)
    assert np.array_equal(oa.feedback().positions_rad, arm.feedback().positions_rad)
    arm.close()


def test_a_block_carried_by_an_arm_with_horn_offsets_lands_where_the_model_puts_it():
    """The model against the twin: a pick and place planned for the nominal arm, run on a plant
    with offsets; the landing it predicts from the servos' angles is where the block lands."""
    offsets_deg = {"base": 0.8, "shoulder": -0.7, "elbow": 0.9, "wrist1": -0.6, "wrist2": 0.5, "wrist3": -0.4}
    plant = Plant.nominal().with_values({"joints": {j: {"offset_deg": d} for j, d in offsets_deg.items()}})
    twin = Twin(blocks=[Block("b", (0.15, 0.05, 0.0), 0.3)], plant=plant)
    twin.step(200)
    arm = SimArm(twin)
    centre = twin.body_pose("b")[:3, 3]
    plan = plan_pick_place(centre, 0.3, np.array([0.12, -0.10, 0.0]), HOME_Q)
    servos = {}

    def keep(wp):
        if wp.gripper in ("close", "open") and wp.gripper not in servos and (wp.gripper == "close" or "close" in servos):
            servos[wp.gripper] = arm.feedback().positions_rad[:6].copy()

    run_waypoints(arm, plan.waypoints, on_waypoint=keep)
    arm.wait(1.0)
    landed = twin.body_pose("b")[:2, 3]
    landing = Landing(servos["close"], centre, servos["open"], np.array([0.12, -0.10]), landed)
    true_rad = np.array([math.radians(offsets_deg[j]) for j in ARM_JOINTS])
    nominal_miss = np.hypot(*(predicted_xy(landing, np.zeros(6)) - landed))
    model_miss = np.hypot(*(predicted_xy(landing, true_rad) - landed))
    assert nominal_miss > 0.002  # the offsets matter (~3 mm here)
    assert model_miss < 0.3 * nominal_miss and model_miss < 0.001  # (~0.4 mm)
    arm.close()
