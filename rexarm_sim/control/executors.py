"""How the state machine carries out each kind of action: a registry, action type -> executor.

An executor is called in the plan state with the action, what was seen and the last commanded
configuration; it plans and returns an Execution, whose two phases the machine runs in the
pick and the place states. A pick-and-place grasps, then carries and places; a slide brings
the pusher against the block, then pushes it along the path.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import PlanningError, RexarmError
from ..perception.column import height_window, lower_lead_m
from ..perception.detect import Detection
from ..planning.pick_place import Waypoint, plan_pick_place
from ..workcell import BLOCK_SIZE_M
from .actions import PickPlace
from .horn_offsets import Landing
from .skills import GraspMissed, go_home, retreat_up, run_waypoints, split_plan
from .slide import Slide, Slider

if TYPE_CHECKING:
    from .state_machine import StateMachine

__all__ = ["Execution", "Executor", "EXECUTORS", "ActionFailed", "Retry", "PickPlaceExecution", "SlideExecution"]


class ActionFailed(RexarmError):
    """The action cannot be carried out at all: the run fails with this reason."""


class Retry(RexarmError):
    """A phase did not work out (a missed grasp): recover and look again."""


class Execution(ABC):
    """One action being carried out. ``reason`` says, for the transition to the pick state,
    what was planned."""

    reason: str = ""

    @abstractmethod
    def first(self, q_cmd: np.ndarray | None) -> tuple[np.ndarray, str]:
        """The pick state's phase; returns the last commanded configuration and the reason of
        the transition to the place state. May raise Retry."""

    @abstractmethod
    def second(self, q_cmd: np.ndarray) -> tuple[np.ndarray, str]:
        """The place state's phase, ending at home; returns the last commanded configuration and
        the reason of the transition to verify. May raise Retry."""

    def seen_after(self, seen: list[Detection]) -> None:
        """Called with the look after the action, before the policy verifies it."""


#: Plans an action: (machine, action, seen, last commanded configuration or None) -> Execution;
#: raises ActionFailed when there is no plan.
Executor = Callable[["StateMachine", object, list[Detection], "np.ndarray | None"], Execution]


class PickPlaceExecution(Execution):
    """Grasp (the plan up to the block in the hand), then carry and place, rise and go home."""

    def __init__(self, machine: StateMachine, action: PickPlace, seen: list[Detection], q_cmd: np.ndarray | None) -> None:
        self.machine, self.action = machine, action
        arm, policy = machine.arm, machine.policy
        # Sent where the block should land, less the landing error the machine has seen there.
        place = np.asarray(action.place_bottom_m, float)
        self.place_cmd = (np.r_[machine.correction.command_for(place), place[2]] if action.landing_correction
                          else place.copy())
        try:
            self.plan = plan_pick_place(
                self._centre(), action.block.yaw_rad, self.place_cmd,
                q_cmd if q_cmd is not None else arm.feedback().positions_rad[:6],
                place_yaw_rad=action.place_yaw_rad, obstacles=policy.obstacles(seen, action.block),
                regrasp_spots=policy.regrasp_spots(seen), pick_closing_rad=action.pick_closing_rad,
                grip_offset_m=action.grip_offset_m,
            )
        except PlanningError as e:
            raise ActionFailed(f"{action.label}: {e}") from e
        plan = self.plan
        self.reason = (f"{action.label} (pick tilt {np.degrees(plan.pick.tilt_rad):.0f} deg, "
                       f"place tilt {np.degrees(plan.place.tilt_rad):.0f} deg"
                       + (", via a re-grasp" if plan.regrasp_at is not None else "") + ")")
        self._first, self._rest = split_plan(plan)
        self._servos: dict[str, np.ndarray] = {}  # the servos' angles at the grasp and the release

    def first(self, q_cmd: np.ndarray | None) -> tuple[np.ndarray, str]:
        m = self.machine
        try:
            q_cmd = run_waypoints(m.arm, self._first, q_start=q_cmd, abort=m.stopping, on_waypoint=self._servos_at("close"))
        except GraspMissed as e:
            raise Retry(str(e)) from e
        m.observer.on_grasp(self.action)
        return q_cmd, f"holding the {self.action.block.colour} block"

    def second(self, q_cmd: np.ndarray) -> tuple[np.ndarray, str]:
        m = self.machine
        try:
            q_cmd = run_waypoints(m.arm, self._rest, q_start=q_cmd, abort=m.stopping, on_waypoint=self._servos_at("open"))
        except GraspMissed as e:  # a re-grasp that found nothing
            raise Retry(str(e)) from e
        q_cmd = retreat_up(m.arm, q_cmd, abort=m.stopping)
        return go_home(m.arm, q_cmd, abort=m.stopping), "placed"

    def seen_after(self, seen: list[Detection]) -> None:
        """Where the block landed against where the servos' angles at the grasp and the release
        would have put it: the horn offsets fitted again, and what they leave unexplained kept
        for the next places."""
        if not self.action.landing_correction:
            return
        level = int(round(self.action.place_bottom_m[2] / BLOCK_SIZE_M))
        same = [d for d in seen if d.colour == self.action.block.colour and d.level == level and not d.occluded]
        if not same:
            return
        d = min(same, key=lambda d: float(np.hypot(*(d.xyz_m[:2] - self.place_cmd[:2]))))
        m = self.machine
        if "close" not in self._servos or "open" not in self._servos or self.plan.regrasp_at is not None:
            return  # a re-grasp's landing also holds where the block was let go between: unknown
        landing = Landing(self._servos["close"], self._centre(), self._servos["open"], self.place_cmd[:2].copy(),
                          d.xyz_m[:2].copy())
        if m.horn_offsets.record(landing):
            # What the offsets leave unexplained is the landing error the next places allow for.
            m.correction.replace([l.commanded_xy_m for l in m.horn_offsets.landings], m.horn_offsets.residuals())

    def _centre(self) -> np.ndarray:
        """The block's centre before the pick, as seen [m]."""
        return self.action.block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2]

    def _servos_at(self, gripper: str) -> Callable[[Waypoint], None]:
        """An on_waypoint keeping the servos' own arm angles where the gripper first acts so."""
        def at(wp: Waypoint) -> None:
            if wp.gripper == gripper and gripper not in self._servos:
                self._servos[gripper] = self.machine.arm.servo_feedback().positions_rad[:6].copy()
        return at


class SlideExecution(Execution):
    """The pusher against the block (nothing gripped, nothing lifted), then the push along the
    path with a look every step, and home."""

    def __init__(self, machine: StateMachine, action: Slide, seen: list[Detection], q_cmd: np.ndarray | None) -> None:
        self.machine, self.action = machine, action
        self.slider = Slider(machine.arm, action, lambda: machine.perceive(at_home=False), machine.stopping,
                             machine.observer.on_slide_sample, lower_lead=lambda top, d: lower_lead_m(
                                 machine.detector, height_window(machine.detector, machine.last_frames), top, d))
        self.reason = f"{action.label} (pushed, a look every {self.slider.step_m * 1e3:.0f} mm)"

    def first(self, q_cmd: np.ndarray | None) -> tuple[np.ndarray, str]:
        q = q_cmd if q_cmd is not None else self.machine.arm.feedback().positions_rad[:6]
        block = self.action.block
        return self.slider.engage(q), f"pushing the {block.colour} {'stack' if block.level else 'block'}"

    def second(self, q_cmd: np.ndarray) -> tuple[np.ndarray, str]:
        return go_home(self.machine.arm, self.slider.slide(q_cmd), abort=self.machine.stopping), "slid"


#: The built-in executors, by action type.
EXECUTORS: dict[type, Executor] = {PickPlace: PickPlaceExecution, Slide: SlideExecution}
