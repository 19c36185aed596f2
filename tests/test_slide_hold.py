"""control/slide's hold: it settles on a configuration, measures the servos' sag there and keeps
the correction for the next lines; between two steps of a stroke it makes one correction only
(SlideParams.step_hold_iterations)."""

import numpy as np
import pytest
from kinematic_arm import KinematicArm

from rexarm_sim.arm import Arm
from rexarm_sim.control.skills import HOLD_ITERATIONS, HOLD_WAIT_S
from rexarm_sim.control.slide import SlideParams
from rexarm_sim.control.slide.lines import Lines
from rexarm_sim.planning.pick_place import HOME_Q

SAG = np.radians([0.0, 0.6, -0.4, 0.3, 0.0, 0.0])  # what gravity leaves each joint short of its goal


class Sags(KinematicArm):
    """An arm that settles each goal short by a fixed sag, and counts its waits."""

    def __init__(self, q0: np.ndarray) -> None:
        super().__init__(np.asarray(q0, dtype=float) - SAG)

    def reached(self, q, idx):
        q = q.copy()
        q[idx] -= np.r_[SAG, 0.0][idx]
        return q


def _lines(arm: Arm) -> Lines:
    lines = Lines()
    lines.arm, lines.params, lines.abort = arm, SlideParams(), None
    lines._bias, lines._slower_m_s = np.zeros(6), {}
    return lines


def test_one_correction_between_steps_cancels_a_steady_sag_with_a_single_wait():
    q = np.array(HOME_Q, dtype=float)
    arm = Sags(q)
    lines = _lines(arm)
    lines._hold(q, SlideParams().step_hold_iterations)
    assert arm.waits == 1 and arm.now() == pytest.approx(HOLD_WAIT_S)
    np.testing.assert_allclose(lines._bias, SAG, atol=1e-12)  # the next lines aim past the sag


def test_the_entrys_hold_stops_waiting_once_the_arm_stands_on_its_goal():
    q = np.array(HOME_Q, dtype=float)
    arm = Sags(q)
    lines = _lines(arm)
    lines._hold(q)  # corrected after the first wait, within tolerance at the second
    assert arm.waits == 2 < HOLD_ITERATIONS
    np.testing.assert_allclose(lines._bias, SAG, atol=1e-12)


def test_step_hold_iterations_must_be_a_count():
    with pytest.raises(ValueError, match="step_hold_iterations must be an integer >= 1, got 0"):
        SlideParams(step_hold_iterations=0)
    assert SlideParams().step_hold_iterations == 1
