"""Skills: what the state machine asks the arm to do, on any Arm backend.

A plan's waypoints are joined by cubic joint trajectories (seed section III) from one commanded
configuration to the next; transit segments run at TRANSIT_RAD_S, approach and retreat at
APPROACH_RAD_S, each times the run's speed setting (pace.py). The gripper acts on arrival at a
waypoint. After closing, the gripper's own angle says whether a block is between the boards (an
empty gripper closes fully).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..arm.base import Arm
from ..arm.guard import offset_within_guard
from ..errors import RexarmError, UnreachableError
from ..kinematics import fk, ik
from ..planning.pick_place import HOME_Q, PickPlacePlan, Waypoint
from ..planning.transit import raised
from ..robot import ARM_JOINTS, GRIPPER_CLOSED_RAD, GRIPPER_OPEN_RAD
from ..trajectory import plan_line, plan_segment
from .follow import follow
from .pace import scaled

__all__ = ["GraspMissed", "run_waypoints", "go_home", "hold_at", "retreat_up", "resync", "TRANSIT_RAD_S", "APPROACH_RAD_S", "EMPTY_GRIP_RAD",
           "GRIPPER_RAD_S", "gripper_wait"]

#: Peak joint speed of transit moves [rad/s] (the MX-28's no-load speed is 5.8 rad/s; the
#: course's speed fraction 0.25 of the register is about 3 rad/s) [infer: fast but tracked].
TRANSIT_RAD_S = 3.0
#: Peak joint speed while approaching or leaving a block [rad/s].
APPROACH_RAD_S = 0.8
#: Gripper servo speed [rad/s] (the XL-320 does 11.9 at no load) and the time allowed for a
#: full open or close at it.
GRIPPER_RAD_S = 6.0
GRIPPER_ACT_S = 0.6
_OPEN_TOL_RAD = math.radians(5.0)
#: The gripper counts as done once it is this close to its goal, or has not moved by more than
#: GRIPPER_STILL_RAD in a GRIPPER_POLL_S (closed on a block, or blocked) [rad, s].
GRIPPER_DONE_RAD = math.radians(3.0)
GRIPPER_STILL_RAD = math.radians(0.5)
GRIPPER_POLL_S = 0.05
#: A closed gripper past this angle holds nothing: a 37.6 mm cube stops it near 137 deg, a
#: 40 mm one near 119 deg (the slider geometry), an empty one at 150 deg.
EMPTY_GRIP_RAD = GRIPPER_CLOSED_RAD - math.radians(4.0)


#: Before the gripper acts, joint errors larger than this are fed back into the goal [rad].
HOLD_TOL_RAD = math.radians(0.15)
HOLD_ITERATIONS = 3
HOLD_WAIT_S = 0.15
HOLD_SPEED_RAD_S = 0.5
#: Sag is a few tenths of a degree to ~2 deg (bench/table2_ik.py); a larger error means the arm
#: is blocked, and feeding it back would only drive the servo's setpoint away [rad].
HOLD_MAX_CORRECTION_RAD = math.radians(3.0)


class GraspMissed(RexarmError):
    """The gripper closed on nothing."""


#: tcp speed of approach and retreat lines [m/s].
APPROACH_M_S = 0.15


def _nearest_ik(T: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return ik(T, q_ref)[0]


def _segment(arm: Arm, q_from: np.ndarray, q_to: np.ndarray, slow: bool, abort: Callable[[], bool] | None = None) -> None:
    """Transit in joint space; approach and retreat (slow, same tcp orientation at both ends)
    on a straight tcp line, so the open boards never swing into a block."""
    if slow:
        T_a, T_b = fk(q_from), fk(q_to)
        if np.allclose(T_a[:3, :3], T_b[:3, :3], atol=1e-6):
            try:
                follow(arm, plan_line(T_a, T_b, q_from, scaled(APPROACH_M_S), _nearest_ik), abort=abort)
                return
            except UnreachableError:
                pass  # the line leaves the workspace somewhere: fall back to joint space
    follow(arm, plan_segment(q_from, q_to, scaled(APPROACH_RAD_S if slow else TRANSIT_RAD_S)), abort=abort)


def run_waypoints(
    arm: Arm,
    waypoints: tuple[Waypoint, ...] | list[Waypoint],
    *,
    q_start: np.ndarray | None = None,
    check_grasp: bool = True,
    on_waypoint: Callable[[Waypoint], None] | None = None,
    abort: Callable[[], bool] | None = None,
) -> np.ndarray:
    """Drive through waypoints; returns the last commanded configuration. Raises GraspMissed,
    or follow.Aborted when ``abort`` says so."""
    q_cmd = arm.feedback().positions_rad[: len(ARM_JOINTS)] if q_start is None else np.asarray(q_start)
    for wp in waypoints:
        _segment(arm, q_cmd, wp.q_rad, wp.slow, abort)
        q_cmd = wp.q_rad
        opening = wp.gripper == "open" and arm.feedback().positions_rad[6] > _OPEN_TOL_RAD
        if opening or wp.gripper == "close":  # the gripper acts here: settle on the spot first
            hold_at(arm, wp.q_rad)
        if on_waypoint is not None:
            on_waypoint(wp)
        if opening:
            _gripper_speed(arm)
            arm.open_gripper()
            gripper_wait(arm, GRIPPER_OPEN_RAD)
        elif wp.gripper == "close":
            _gripper_speed(arm)
            arm.close_gripper()
            gripper_wait(arm, GRIPPER_CLOSED_RAD)
            if check_grasp and arm.feedback().positions_rad[6] > EMPTY_GRIP_RAD:
                raise GraspMissed(f"the gripper closed on nothing at {wp.name}")
    return q_cmd


def hold_at(arm: Arm, q_rad: np.ndarray) -> np.ndarray:
    """Settle on q_rad despite gravity: each servo's steady-state error (its P loop sags under
    load, and its own encoder measures that) is added back to its goal, a few times.
    Returns the final goal sent."""
    goal = np.asarray(q_rad, float).copy()
    arm.set_speeds(np.full(6, HOLD_SPEED_RAD_S))  # not the trajectory's last, near-zero speed
    for _ in range(HOLD_ITERATIONS):
        arm.wait(HOLD_WAIT_S)
        err = q_rad - arm.feedback().positions_rad[: len(ARM_JOINTS)]
        if np.max(np.abs(err)) < HOLD_TOL_RAD:
            break
        correction = np.clip(goal - q_rad + err, -HOLD_MAX_CORRECTION_RAD, HOLD_MAX_CORRECTION_RAD)
        goal = np.asarray(q_rad) + offset_within_guard(arm.to_servo(q_rad), correction)  # never a goal the guard refuses
        arm.set_positions(goal)
    return goal


def resync(arm: Arm, speed_rad_s: float = TRANSIT_RAD_S, settle_s: float = 0.3) -> np.ndarray:
    """After a disturbance, make the servos' goals (and their internal profiles) the present
    position again, so the next trajectory starts where the arm really is."""
    q = arm.feedback().positions_rad[: len(ARM_JOINTS)]
    arm.set_speeds(np.full(6, speed_rad_s))
    arm.set_positions(q)
    arm.wait(settle_s)
    return arm.feedback().positions_rad[: len(ARM_JOINTS)]


def gripper_wait(arm: Arm, goal_rad: float, timeout_s: float = GRIPPER_ACT_S, moved_first: bool = False) -> float:
    """Wait until the gripper reaches goal_rad or stops (on a block), at most timeout_s; its
    angle then [rad]. moved_first: "stops" only once it has moved GRIPPER_DONE_RAD (the bus's
    latency can leave it still at the first poll)."""
    t_end = arm.now() + timeout_s
    g0 = g = float(arm.feedback().positions_rad[6])
    while arm.now() < t_end - 1e-9:
        arm.wait(GRIPPER_POLL_S)
        g_now = float(arm.feedback().positions_rad[6])
        moved = not moved_first or abs(g_now - g0) > GRIPPER_DONE_RAD
        if abs(g_now - goal_rad) < GRIPPER_DONE_RAD or (moved and abs(g_now - g) < GRIPPER_STILL_RAD):
            return g_now
        g = g_now
    return g


def _gripper_speed(arm: Arm) -> None:
    """Set the gripper's moving speed (the arm joints, at rest at a waypoint, get the approach one)."""
    arm.set_speeds(np.r_[np.full(6, APPROACH_RAD_S), GRIPPER_RAD_S])


def split_plan(plan: PickPlacePlan) -> tuple[list[Waypoint], list[Waypoint]]:
    """The pick half (up to and including the retreat after the first close) and the rest."""
    wps = list(plan.waypoints)
    k = next(i for i, w in enumerate(wps) if w.gripper == "close")
    return wps[: k + 2], wps[k + 2 :]


#: After a place the hand first rises straight up by the first of these that is reachable [m]:
#: the swing home from a low C4 would otherwise sweep the boards through the placed block.
RETREAT_UP_M = (0.10, 0.07, 0.045, 0.025)


def retreat_up(arm: Arm, q_from: np.ndarray, abort: Callable[[], bool] | None = None) -> np.ndarray:
    """Raise the tcp vertically from q_from (same orientation); returns the configuration reached."""
    for _, q_up in raised(q_from, fk(q_from), RETREAT_UP_M):
        _segment(arm, q_from, q_up, slow=True, abort=abort)
        return q_up
    return q_from


def go_home(arm: Arm, q_from: np.ndarray | None = None, abort: Callable[[], bool] | None = None) -> np.ndarray:
    """Straight up: out of the camera's way and clear of every stack."""
    q = arm.feedback().positions_rad[: len(ARM_JOINTS)] if q_from is None else q_from
    _segment(arm, q, HOME_Q, slow=False, abort=abort)
    return HOME_Q.copy()


__all__.append("split_plan")
