"""The horn offsets learned from landings: a few pick-and-places of an arm with offsets teach
where its next places land, a mishap teaches nothing, and a place is sent less the shift the
learned offsets predict for it."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from rexarm_sim.control.actions import PickPlace
from rexarm_sim.control.executors import PickPlaceExecution
from rexarm_sim.control.horn_offsets import HornOffsetParams, HornOffsets, Landing, predicted_xy
from rexarm_sim.control.place_correction import PlaceCorrection
from rexarm_sim.kinematics import ik
from rexarm_sim.perception.detect import Detection
from rexarm_sim.planning.grasps import grasp_pose
from rexarm_sim.planning.pick_place import HOME_Q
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


def _execution(offsets_rad: np.ndarray) -> PickPlaceExecution:
    machine = SimpleNamespace(correction=PlaceCorrection(), horn_offsets=HornOffsets(), arm=None,
                              policy=SimpleNamespace(obstacles=lambda seen, block: [], regrasp_spots=lambda seen: []))
    machine.horn_offsets.offsets_rad = offsets_rad
    block = Detection("red", np.array([0.12, -0.08, BLOCK_SIZE_M]), 0.0, 0, 1.0, (0.0, 0.0), 1.0)
    action = PickPlace(block, np.array([0.15, 0.05, 0.0]), 0.0, "red")
    return PickPlaceExecution(machine, action, [block], HOME_Q.copy())


def test_a_place_is_sent_less_the_shift_the_offsets_predict_and_then_lands_on_its_target():
    offsets = np.radians([0.8, -0.6, 0.7, 0.4, -0.8, 0.3])
    plain, shifted = _execution(np.zeros(6)), _execution(offsets)
    assert plain.place_cmd[:2] == pytest.approx([0.15, 0.05])  # nothing learned: sent as asked
    centre = shifted.action.block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2]

    def lands(ex: PickPlaceExecution) -> np.ndarray:  # under the offsets, with the plan's angles
        return predicted_xy(Landing(ex.plan.pick.q_rad, centre, ex.plan.place.q_rad, ex.place_cmd[:2], np.zeros(2)), offsets)

    target = np.array([0.15, 0.05])
    assert np.hypot(*(lands(plain) - target)) > 0.002  # unshifted, millimetres off
    assert np.hypot(*(lands(shifted) - target)) < 0.0005
    assert np.hypot(*(shifted.place_cmd[:2] - target)) > 0.002
