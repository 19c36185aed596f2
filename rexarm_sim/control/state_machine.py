"""The state machine that governs a task run (seed section VI, course GUI habits).

States: idle, calibrate, detect, plan, pick, place, verify, recover, estop, done, failed.
Every transition is logged with the backend's time and a reason. E-stop is reachable from
every state (request_estop(), e.g. from a Ctrl-C handler or a fault): torque is released at
once and the run ends. After each place the scene is perceived again; a missed grasp or a
block that is not where it was put is retried from a fresh detection, up to max_retries.

The controller sees only camera frames and arm feedback; what to do next is the policy's call,
how to carry it out the executor's of that kind of action (executors.py); one Observer
(observer.py) is told every transition, look and grasp.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..arm.base import Arm
from ..arm.offset import OffsetArm
from ..camera.base import Camera
from ..errors import PlanningError, RexarmError, TimeUp
from ..perception.calibration import register_to_board
from ..perception.detect import BlockDetector, Detection
from ..planning.pick_place import HOME_Q, Obstacle, Waypoint
from ..planning.transit import look_sweeps
from ..robot import LOWER_RAD, UPPER_RAD
from .actions import PickPlace
from .executors import EXECUTORS, ActionFailed, Execution, Executor, Retry
from .follow import Aborted
from .horn_offsets import HornOffsets
from .observer import Observer
from .place_correction import PlaceCorrection
from .skills import go_home, resync, retreat_up, run_waypoints
from .slide import Slide

__all__ = ["State", "Transition", "PickPlace", "Slide", "Policy", "StateMachine", "Outcome", "NeedAnotherLook",
           "Observer", "FRAME_PERIOD_S", "lean_pose", "lean_base", "grab_look"]

#: Kinect v1 frame period [s] (30 Hz).
FRAME_PERIOD_S = 1.0 / 30.0
#: The arm counts as home (out of the camera's way) within this of every joint's zero.
HOME_TOL_RAD = np.radians(5.0)


class State(enum.Enum):
    IDLE = "idle"
    CALIBRATE = "calibrate"
    DETECT = "detect"
    PLAN = "plan"
    PICK = "pick"
    PLACE = "place"
    VERIFY = "verify"
    RECOVER = "recover"
    ESTOP = "estop"
    DONE = "done"
    FAILED = "failed"


_TERMINAL = {State.ESTOP, State.DONE, State.FAILED}


@dataclass(frozen=True)
class Transition:
    t_s: float
    old: State
    new: State
    reason: str


class NeedAnotherLook(RexarmError):
    """A policy misses blocks it expects: the arm at home hides the board's centre from the
    camera (its hand is half-way up to it), so look again with the arm leaning away."""


#: Look poses for a second look: the arm leaning 40 deg at the shoulder, over the blocks
#: already seen (hiding those costs nothing: the view from home has them).
LEAN_SHOULDER_RAD = np.radians(40.0)
#: During a leaning look, detections higher than this may be the arm itself [m].
LEAN_MAX_TOP_M = 0.12
#: Other lean directions are tried this far apart in base angle when the one wanted would come
#: near a column (a block subtends ~15 deg of base angle at 150 mm) [rad].
LEAN_BASE_STEP_RAD = np.radians(15.0)


class Policy(ABC):
    """What an event wants done next, from what the camera sees."""

    @abstractmethod
    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | Slide | None:
        """The next move (a pick-and-place, or a slide along the board), or None when the event
        is complete. May raise NeedAnotherLook when blocks it expects are missing (not when
        ``final``: then it fails with PlanningError)."""

    @abstractmethod
    def verify(self, action: PickPlace | Slide, seen: list[Detection]) -> bool:
        """Did the last move end as intended?"""

    def observe(self, frames: list, detector: BlockDetector) -> None:
        """Called with the raw frames of every look, before detection (e.g. to measure the
        event's fixtures, which are not blocks)."""

    def obstacles(self, seen: list[Detection], moving: Detection) -> list[Obstacle]:
        return [Obstacle(float(d.xyz_m[0]), float(d.xyz_m[1]), float(d.xyz_m[2])) for d in seen if d is not moving]

    def regrasp_spots(self, seen: list[Detection]) -> list[np.ndarray]:
        return []

    def completed(self, action: PickPlace, seen: list[Detection]) -> None:
        """Called after a verified move."""


@dataclass
class Outcome:
    state: State
    reason: str
    transitions: list[Transition] = field(default_factory=list)
    moves: int = 0
    observations: list[tuple[float, list[Detection]]] = field(default_factory=list)


def grab_look(camera: Camera, n: int, arm: Arm | None = None) -> list:
    """n frames of one look, a Kinect frame period apart on the arm's clock (back to back
    without an arm)."""
    frames = []
    for _ in range(n):  # the Kinect delivers 30 frames per second
        if arm is not None:
            arm.wait(FRAME_PERIOD_S)
        frames.append(camera.grab())
    return frames


def lean_pose(base_rad: float) -> np.ndarray:
    """The second look's pose: leaning LEAN_SHOULDER_RAD at the shoulder towards base angle
    ``base_rad``, the rest straight."""
    q = HOME_Q.copy()
    q[0], q[1] = base_rad, LEAN_SHOULDER_RAD
    return q


def lean_base(wanted_rad: float, obstacles: list[Obstacle]) -> float | None:
    """The base angle for a leaning look: of ``wanted_rad`` and the angles LEAN_BASE_STEP_RAD
    apart either side of it within the base's range, the nearest it whose lean from home keeps
    clear of the obstacles (a tall stack stands where the forearm leans); None when none does."""
    lo, hi = float(LOWER_RAD[0]), float(UPPER_RAD[0])
    wanted = min(max(float(wanted_rad), lo), hi)
    n = int((hi - lo) / LEAN_BASE_STEP_RAD) + 1
    tries = sorted({min(max(wanted + k * LEAN_BASE_STEP_RAD, lo), hi) for k in range(-n, n + 1)},
                   key=lambda b: abs(b - wanted))
    return next((b for b in tries if not look_sweeps(lean_pose(b), obstacles)), None)


class StateMachine:
    def __init__(
        self,
        arm: Arm,
        camera: Camera,
        detector: BlockDetector,
        policy: Policy,
        *,
        time_limit_s: float,
        frames: int = 3,
        max_retries: int = 3,
        observer: Observer | None = None,
        executors: Mapping[type, Executor] = EXECUTORS,
        correction: PlaceCorrection | None = None,
        horn_offsets: HornOffsets | None = None,
    ) -> None:
        """``executors``: how each type of action the policy returns is carried out (default
        the pick-and-place and the slide); ``observer`` is told of every event of the run;
        ``horn_offsets``: the arm's horn offsets learned so far (default none yet), which every
        command and reading of the machine's arm goes through; ``correction``: the landing
        errors they leave unexplained (default none; replaced by the residuals of the offsets'
        landings at the first landing kept)."""
        self.horn_offsets = horn_offsets if horn_offsets is not None else HornOffsets()
        self.arm = OffsetArm(arm, lambda: self.horn_offsets.offsets_rad)
        self.camera, self.detector, self.policy = camera, detector, policy
        self.time_limit_s = time_limit_s
        self.frames, self.max_retries = frames, max_retries
        self.observer = observer if observer is not None else Observer()
        self.executors = dict(executors)
        self.state = State.IDLE
        self.outcome = Outcome(State.IDLE, "")
        self._estop_reason: str | None = None
        self._retries = 0
        self._pending: list | None = None  # frames grabbed and not yet detected
        self.last_frames: list = []  # the frames of the last look
        self.correction = correction if correction is not None else PlaceCorrection()
        self._t0 = arm.now()

    # --- transitions ----------------------------------------------------------------------
    def _go(self, new: State, reason: str = "") -> None:
        tr = Transition(self.arm.now(), self.state, new, reason)
        self.outcome.transitions.append(tr)
        self.state = new
        self.observer.on_transition(tr)

    def request_estop(self, reason: str) -> None:
        """E-stop from any state: torque off now; the run loop stops at its next check."""
        self._estop_reason = reason
        self.arm.disable_torque()

    def stopping(self) -> bool:
        """Checked before every trajectory sample (an executor's abort): E-stop and the time
        limit end a move."""
        if self._estop_reason is not None:
            return True
        if self.arm.now() - self._t0 > self.time_limit_s:
            raise TimeUp(f"time limit of {self.time_limit_s:g} s reached")
        self.observer.on_step()
        return False

    def _check(self) -> None:
        if self._estop_reason is not None:
            raise _EStop(self._estop_reason)
        if self.arm.now() - self._t0 > self.time_limit_s:
            raise TimeUp(f"time limit of {self.time_limit_s:g} s reached")
        self.observer.on_step()

    # --- the loop -------------------------------------------------------------------------
    def run(self) -> Outcome:
        seen: list[Detection] = []
        action: PickPlace | Slide | None = None
        execution: Execution | None = None
        q_cmd: np.ndarray | None = None
        self._go(State.CALIBRATE, "start")
        try:
            while self.state not in _TERMINAL:
                self._check()
                if self.state is State.CALIBRATE:
                    # The arm leaves the view; the camera's pose is found again from the board's tags.
                    q_cmd = go_home(self.arm, abort=self.stopping)
                    self._go(State.DETECT, self._register())
                elif self.state is State.DETECT:
                    seen = self.perceive()
                    self._go(State.PLAN, f"{len(seen)} blocks seen")
                elif self.state is State.PLAN:
                    try:
                        try:
                            action = self.policy.next_action(seen)
                        except NeedAnotherLook as e:
                            self._go(State.DETECT, f"{e}: looking again with the arm leaning away")
                            seen = self._second_look(seen)
                            q_cmd = HOME_Q.copy()
                            self._go(State.PLAN, f"{len(seen)} blocks seen from both poses")
                            action = self.policy.next_action(seen, final=True)
                    except PlanningError as e:
                        self._go(State.FAILED, str(e))
                        break
                    if action is None:
                        self._go(State.DONE, "event complete")
                        break
                    make = next((self.executors[t] for t in type(action).__mro__ if t in self.executors), None)
                    if make is None:
                        known = ", ".join(sorted(t.__name__ for t in self.executors))
                        self._go(State.FAILED, f"no executor for a {type(action).__name__} (known: {known})")
                        break
                    try:
                        execution = make(self, action, seen, q_cmd)
                    except ActionFailed as e:
                        self._go(State.FAILED, str(e))
                        break
                    self._go(State.PICK, execution.reason)
                elif self.state is State.PICK:
                    try:
                        q_cmd, why = execution.first(q_cmd)
                    except Retry as e:
                        self._go(State.RECOVER, str(e))
                        continue
                    self._go(State.PLACE, why)
                elif self.state is State.PLACE:
                    try:
                        q_cmd, why = execution.second(q_cmd)
                    except Retry as e:
                        self._go(State.RECOVER, str(e))
                        continue
                    self._go(State.VERIFY, why)
                elif self.state is State.VERIFY:
                    seen = self.perceive()
                    self.outcome.moves += 1
                    execution.seen_after(seen)
                    if self.policy.verify(action, seen):
                        self.policy.completed(action, seen)
                        self._retries = 0
                        self._go(State.PLAN, f"{action.label}: verified")
                    else:
                        self._go(State.RECOVER, f"{action.label}: not where it was put")
                elif self.state is State.RECOVER:
                    self._retries += 1
                    if self._retries > self.max_retries:
                        self._go(State.FAILED, f"gave up after {self.max_retries} retries")
                        break
                    # From wherever the failure left the arm: open, rise, home (out of the view).
                    self.arm.open_gripper()
                    self.arm.wait(0.5)
                    q_here = resync(self.arm)
                    q_cmd = go_home(self.arm, retreat_up(self.arm, q_here, abort=self.stopping), abort=self.stopping)
                    self._go(State.DETECT, f"retry {self._retries} of {self.max_retries}")
        except (_EStop, Aborted):
            self.arm.disable_torque()
            self._go(State.ESTOP, self._estop_reason or "e-stop")
        except TimeUp as e:  # ours, or the harness's at an arm call past the limit
            self._go(State.FAILED, str(e))
        except RexarmError as e:  # a fault below (hardware, perception): stop safely
            self.arm.disable_torque()
            self._go(State.FAILED, f"{type(e).__name__}: {e}")
        self.outcome.state = self.state
        self.outcome.reason = self.outcome.transitions[-1].reason if self.outcome.transitions else ""
        return self.outcome

    def _register(self) -> str:
        """Solve the camera's extrinsics again from the board's tags, seen from home."""
        self._pending = self._grab()  # the first detection's look: the arm stays put
        cal, what = register_to_board(self.detector.cal, self._pending)
        if cal is not self.detector.cal:
            self.detector = BlockDetector(cal)
        return what

    def _grab(self) -> list:
        return grab_look(self.camera, self.frames, self.arm)

    def _second_look(self, seen: list[Detection]) -> list[Detection]:
        """Look with the arm leaning over the blocks already seen (or as near that as keeps it
        clear of them; no second look when nothing does); merge with the view from home."""
        xy = np.array([d.xyz_m[:2] for d in seen]) if seen else np.array([[-1.0, 0.0]])
        c = xy.mean(axis=0)
        columns = [Obstacle(float(d.xyz_m[0]), float(d.xyz_m[1]), float(d.xyz_m[2])) for d in seen]
        base = lean_base(float(np.arctan2(c[1], c[0])), columns)
        if base is None:
            return list(seen)
        q_lean = lean_pose(base)
        run_waypoints(self.arm, [Waypoint("look", q_lean)], q_start=HOME_Q, abort=self.stopping)
        more = self.perceive(at_home=False)
        go_home(self.arm, q_lean, abort=self.stopping)
        merged = list(seen)
        for d in more:
            if d.xyz_m[2] <= LEAN_MAX_TOP_M and all(np.hypot(*(d.xyz_m[:2] - o.xyz_m[:2])) > 0.025 for o in seen):
                merged.append(d)
        return merged

    def perceive(self, at_home: bool = True) -> list[Detection]:
        """A look: frames from the camera (the arm at home unless ``at_home`` is False), shown to
        the policy, detected."""
        q = self.arm.feedback().positions_rad[:6]
        if at_home and np.max(np.abs(q - HOME_Q)) > HOME_TOL_RAD:  # the arm would be in the picture
            self.arm.wait(1.0)
            q = self.arm.feedback().positions_rad[:6]
            if np.max(np.abs(q - HOME_Q)) > HOME_TOL_RAD:
                raise PlanningError(f"the arm did not get home to look (stuck at {np.degrees(q).round(0).tolist()} deg)")
        frames, self._pending = (self._pending or self._grab()), None
        self.last_frames = frames  # what the last look saw, for a closer look at part of it
        self.observer.on_frames(frames)
        self.policy.observe(frames, self.detector)
        seen = self.detector.detect(frames, stack_tops=at_home)  # away from home, the arm's faces are in view
        self.outcome.observations.append((self.arm.now(), seen))
        self.observer.on_detections(self.arm.now(), seen)
        return seen


class _EStop(Exception):
    pass

