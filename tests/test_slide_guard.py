"""control/slide's guarded descent: a tall column's entry comes down until the tool stands on
something the camera cannot see (a lower block drifted off the top's footprint), then stops."""

import math

import numpy as np
import pytest
from kinematic_arm import KinematicArm

from rexarm_sim.control.slide import PUSHERS, Slide, Slider, push_pose
from rexarm_sim.control.slide.guard import Met
from rexarm_sim.control.slide.strokes import raised
from rexarm_sim.kinematics import fk, ik
from rexarm_sim.planning.pick_place import HOME_Q
from rexarm_sim.perception.detect import Detection
from rexarm_sim.workcell import BLOCK_SIZE_M


class StandsOn(KinematicArm):
    """An arm that goes where it is sent at once, except that its tcp stands on a floor floor_m
    high (it stays at the last goal above it)."""

    def __init__(self, q0: np.ndarray, floor_m: float) -> None:
        super().__init__(q0)
        self.floor_m = floor_m

    def reached(self, q, idx):
        return q if fk(q[:6])[2, 3] >= self.floor_m else self.q


def _slider(arm, top_levels=3):
    xyz = np.array([0.1, 0.2, top_levels * BLOCK_SIZE_M])
    det = Detection("blue", xyz, 0.0, top_levels - 1, 0.9, (0.0, 0.0), 1.0)
    return Slider(arm, Slide(det, ((0.1, 0.2), (0.2, 0.2))), lambda: [])


def _above_the_board():
    """The cage over a push on a block at (100, 200) mm, 60 mm up."""
    T = push_pose(np.array([0.1, 0.2]), np.array([1.0, 0.0]), PUSHERS["cage"], math.radians(60), 0.008)
    T = raised(T, 0.06)
    return ik(T, HOME_Q)[0], T


def test_a_guarded_descent_stops_where_the_tool_stands_on_something_and_a_free_one_goes_down():
    q, T = _above_the_board()
    floor = T[2, 3] - 0.02
    arm = StandsOn(q, floor)
    slider = _slider(arm)
    slider._bias = np.zeros(6)
    with pytest.raises(Met) as met:
        slider._line(q, raised(T, -0.05), 0.08, guard=True)
    assert fk(met.value.q)[2, 3] > floor  # above where it met it, on the line
    assert fk(arm.q[:6])[2, 3] > floor
    assert np.allclose(arm.sent[-1], met.value.q, atol=0.005)  # sent back up off it (to the servos' ticks)
    assert len(arm.sent) < 20  # it stopped well before the line's end

    free = StandsOn(q, 0.0)
    slider = _slider(free)
    slider._bias = np.zeros(6)
    q_end = slider._line(q, raised(T, -0.05), 0.08, guard=True)
    assert fk(q_end)[2, 3] == pytest.approx(T[2, 3] - 0.05, abs=1e-6)
