"""The slide's straight tcp lines: planned on one IK branch, run with the servos' sag last
measured added to every sample, optionally guarded; and the hold that measures that sag.
Slider (execute.py) runs every line of a stroke through these."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...arm.base import Arm
from ...arm.guard import offset_within_guard
from ...errors import PlanningError, UnreachableError
from ...kinematics import fk, ik
from ...trajectory import Trajectory, plan_line
from ..follow import follow
from ..pace import scaled
from ..skills import (
    HOLD_ITERATIONS,
    HOLD_MAX_CORRECTION_RAD,
    HOLD_SPEED_RAD_S,
    HOLD_TOL_RAD,
    HOLD_WAIT_S,
)
from .guard import Met, follow_guarded
from .knot_line import knot_line
from .params import SlideParams

__all__ = ["Lines", "shorter_steps"]


def shorter_steps(step_m: float, min_m: float) -> list[float]:
    """A step [m] and, to try where it cannot be taken, its halves down to min_m."""
    out = [step_m]
    while out[-1] / 2 >= min_m:
        out.append(out[-1] / 2)
    return out


def _ik_near(T: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return ik(T, q_ref)[0]


class Lines:
    """Straight lines for a slide's runner: it sets ``arm``, ``params``, ``abort``, ``_bias``
    (the sag correction [rad]) and ``_slower_m_s`` (a speed -> the slower one to retry at)."""

    arm: Arm
    params: SlideParams
    abort: Callable[[], bool] | None
    _bias: np.ndarray
    _slower_m_s: dict[float, float]

    def _hold(self, q: np.ndarray, iterations: int = HOLD_ITERATIONS) -> None:
        """Settle on q as skills.hold_at does (up to ``iterations`` waits and corrections),
        keeping the correction: the servos' sag there biases every sample of the next lines (it
        changes little over a stroke)."""
        self.arm.set_speeds(np.full(6, HOLD_SPEED_RAD_S))
        for _ in range(iterations):
            self.arm.wait(HOLD_WAIT_S)
            err = q - self.arm.feedback().positions_rad[:6]
            if np.max(np.abs(err)) < HOLD_TOL_RAD:
                break
            bias = np.clip(self._bias + err, -HOLD_MAX_CORRECTION_RAD, HOLD_MAX_CORRECTION_RAD)
            self._bias = offset_within_guard(self.arm.to_servo(q), bias)  # never a goal the board guard refuses
            self.arm.set_positions(q + self._bias)

    def _plan_line(self, q: np.ndarray, T_to: np.ndarray, v_m_s: float) -> tuple[Trajectory | None, str]:
        """The straight tcp line from q's pose to T_to on q's IK branch, or None and why not
        (it leaves the workspace or the branch)."""
        try:
            traj = plan_line(fk(q), T_to, q, scaled(v_m_s), _ik_near)
        except UnreachableError as e:
            if v_m_s in self._slower_m_s:  # fewer samples than a joint can turn between: slower
                return self._plan_line(q, T_to, self._slower_m_s[v_m_s])
            return None, f"a slide line leaves the workspace: {e}"
        if len(traj) > 1 and np.max(np.abs(np.diff(traj.q_rad, axis=0))) > self.params.branch_jump_rad:
            return None, (f"a slide line to ({T_to[0, 3] * 1e3:.0f}, {T_to[1, 3] * 1e3:.0f}) mm would flip the "
                          "arm to another IK branch next to the block")
        return traj, ""

    def _line(self, q: np.ndarray, T_to: np.ndarray, v_m_s: float, strict: bool = True,
              guard: bool = False) -> np.ndarray:
        """A straight tcp line from q's pose (the sag last measured added to every sample);
        returns the nominal configuration reached. A line that leaves the workspace or q's IK
        branch goes through the planner's checked points where it can (knot_line), else is not
        started: PlanningError, or (not strict) the arm stays at q. Guarded, it
        stops where the tcp stands params.column_guard_m above where it is sent: Met."""
        traj, why = self._plan_line(q, T_to, v_m_s)
        if traj is None and strict:  # a line not checked before: through the planner's points, if they hold
            traj = knot_line(q, T_to, scaled(v_m_s), self.params)
        if traj is None:
            if strict:
                raise PlanningError(why)
            return q
        bias = offset_within_guard(self.arm.to_servo(traj.q_rad), self._bias)
        cmd = Trajectory(traj.t_s, traj.q_rad + bias, traj.qd_rad_s)
        if not guard:
            follow(self.arm, cmd, abort=self.abort)
            return traj.q_rad[-1]
        k = follow_guarded(self.arm, cmd, self.params, self.abort)
        if k is not None:
            back = max(0, k - 2)  # on the line, above where it met it
            self.arm.set_speeds(np.full(6, scaled(self.params.transit_rad_s)))  # off it at once
            self.arm.set_positions(cmd.q_rad[back])
            raise Met(traj.q_rad[back])
        return traj.q_rad[-1]
