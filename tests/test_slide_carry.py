"""A tall column's first stroke, in the twin: with params.column_grip the cage's boards close
on the lowest block and carry the column, its blocks staying one over another, to where the
stroke was planned to end (only a tall column's cage does); a board that does not steer it
stops where the camera sees it turn."""

import math
from dataclasses import replace

import numpy as np
import pytest

from rexarm_sim.arm.sim import SimArm
from rexarm_sim.control.skills import EMPTY_GRIP_RAD
from rexarm_sim.control.slide import Slide, Slider, SlideParams
from rexarm_sim.control.slide.geometry import HALF_BLOCK_M, PUSHERS, Stroke
from rexarm_sim.control.slide.lines import shorter_steps
from rexarm_sim.control.slide.strategies import Column, ColumnTop, SingleBlock
from rexarm_sim.perception.detect import Detection
from rexarm_sim.robot import GRIPPER_OPEN_RAD
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_SIZE_M

START, END = (-0.2, 0.2), (0.2, 0.2)  # the 3-stack's first side
NAMES = ("b0", "b1", "b2")


def _first_stroke(params: SlideParams, seen_yaw=lambda moved_m: 0.0):
    """The 3-stack on the first corner, its first stroke entered and pushed (or carried), the
    camera seeing the top's yaw as seen_yaw(how far the top has moved) [rad]. Returns the
    stroke, the blocks' poses after it, the highest any block rose [m], the gripper's largest
    angle and its angle at the end [rad]."""
    x, y = START
    twin = Twin(blocks=[Block(n, (x, y, k * BLOCK_SIZE_M), colour=c)
                        for k, (n, c) in enumerate(zip(NAMES, ("red", "green", "blue")))])
    twin.step(int(0.3 / twin.timestep_s))
    arm = SimArm(twin)
    rest = {n: twin.body_pose(n)[2, 3] for n in NAMES}
    rose, shut = [0.0], [0.0]  # the highest any block rose [m], the gripper's largest angle [rad]
    wait = arm._wait

    def watched_wait(duration_s):
        wait(duration_s)
        rose[0] = max(rose[0], *(twin.body_pose(n)[2, 3] - rest[n] for n in NAMES))
        shut[0] = max(shut[0], float(arm.feedback().positions_rad[6]))

    arm._wait = watched_wait

    def look():
        T = twin.body_pose("b2")
        yaw = seen_yaw(float(np.hypot(T[0, 3] - x, T[1, 3] - y)))
        return [Detection("blue", T[:3, 3] + [0, 0, HALF_BLOCK_M], yaw, 2, 1.0, (0.0, 0.0), 1.0)]

    slider = Slider(arm, Slide(look()[0], (START, END), params=params), look)
    q = slider.engage(arm.feedback().positions_rad[:6])
    slider._push(q)
    poses = {n: twin.body_pose(n) for n in NAMES}
    grip = float(arm.feedback().positions_rad[6])
    arm.close()
    return slider._stroke, poses, rose[0], shut[0], grip


def _apart_m(poses) -> float:
    """How far the lower blocks stand off the top in xy, the larger [m]."""
    top = poses["b2"][:2, 3]
    return max(float(np.hypot(*(poses[n][:2, 3] - top))) for n in ("b0", "b1"))


def _yaw_deg(T: np.ndarray) -> float:
    return math.degrees(math.atan2(T[1, 0], T[0, 0]))


def test_a_carried_column_moves_as_one_and_is_let_go():
    st, poses, rose, shut, grip = _first_stroke(SlideParams())
    assert st.pusher.name == "cage"
    assert math.radians(120.0) < shut < EMPTY_GRIP_RAD  # closed on the block (pushed: it stays open)
    moved = float((poses["b2"][:2, 3] - START) @ st.d)
    assert moved > 0.05  # the first stroke's reach, 70 mm nominal
    assert np.hypot(*(poses["b2"][:2, 3] - st.end_xy)) < 0.005  # where the stroke was planned to end
    assert _apart_m(poses) < 0.003  # one column: pushed, its lower blocks come to lead the top by 3-5 mm over a side
    assert rose < 0.002  # never lifted: the scorer's threshold is 5 mm
    assert all(abs(_yaw_deg(T)) < 2.0 for T in poses.values())
    assert grip == pytest.approx(GRIPPER_OPEN_RAD, abs=math.radians(5.0))  # let go before leaving


def test_only_a_tall_columns_cage_carries():
    p = SlideParams()
    st = Stroke(PUSHERS["cage"], 1.0, 0.0, np.array([1.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.zeros(2), np.zeros(6))
    assert Column(p).grips(st)
    assert not Column(p).grips(replace(st, pusher=PUSHERS["heel"]))  # its outer face: nothing to close on
    assert not ColumnTop(p, 3 * BLOCK_SIZE_M).grips(st)  # the boards at the top alone: pushed
    assert not Column(replace(p, column_grip=False)).grips(st)
    assert not SingleBlock(p).grips(st)


def test_a_step_that_cannot_be_taken_is_tried_shorter_down_to_the_least():
    assert shorter_steps(0.025, 0.008) == [0.025, 0.0125]
    assert shorter_steps(0.04, 0.008) == [0.04, 0.02, 0.01]
    assert shorter_steps(0.005, 0.008) == [0.005]  # a step already under the least is still tried


def test_only_the_heel_backs_off_further_before_it_rises_out_of_a_stroke():
    p = SlideParams()
    st = Stroke(PUSHERS["heel"], 1.0, 0.0, np.array([1.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.zeros(2), np.zeros(6))
    assert Column(p).exit_back_m(st) == p.column_heel_exit_back_m > 0.0  # the top may overhang its board
    assert Column(p).exit_back_m(replace(st, pusher=PUSHERS["cage"])) == 0.0  # its leading board is a few mm ahead
    assert SingleBlock(p).exit_back_m(st) == 0.0


def test_a_board_that_does_not_steer_the_column_stops_where_the_camera_sees_it_turned(monkeypatch):
    """The cage pushing (not carrying), taken as a board that may not steer the column in: seen
    turned column_turn_rad once it has moved, the stroke ends after its first step; seen
    square, it goes on to where it was planned to end."""
    p = replace(SlideParams(), column_grip=False)
    monkeypatch.setattr(Column, "steers_in", lambda self, st, xy: False)
    turn = p.column_turn_rad + math.radians(1.0)
    pushed = {}
    for turned in (False, True):
        st, poses, *_ = _first_stroke(p, lambda moved_m, t=turned: turn if t and moved_m > 0.005 else 0.0)
        pushed[turned] = float(poses["b2"][0, 3] - START[0])
        planned = float(st.end_xy[0] - START[0])
    assert pushed[False] > planned - 2 * p.arrive_m  # square: the whole stroke
    assert pushed[True] < p.step_m + 0.01 < pushed[False]  # turned: one step
