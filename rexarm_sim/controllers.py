"""The built-in controllers, under the plug-in contract ``NAME(arm, camera, task)``.

``rexarm rehearse TASK --controller rexarm_sim.controllers:builtin`` is what runs by default:
the state machine (control/state_machine.py) with the event's policy (policies/),
seeing only frames and feedback. A team can start from a copy of ``builtin``.
"""

from __future__ import annotations

from .arm.base import Arm
from .camera.base import Camera
from .control.pace import speed
from .control.state_machine import Observer, Outcome, StateMachine, Transition
from .errors import ControllerError, FileFormatError
from .perception.detect import BlockDetector
from .rehearsal.controller import TaskInfo
from .policies import available, policy_for
from .rehearsal.types import EVENTS

__all__ = ["builtin", *EVENTS]

#: Frames fused per look (the Kinect delivers 30 a second).
FRAMES_PER_LOOK = 3


class _StateLog(Observer):
    """Shows the machine's state changes in the run's recording (TaskInfo.log_state)."""

    def __init__(self, task: TaskInfo) -> None:
        self.task = task

    def on_transition(self, tr: Transition) -> None:
        self.task.log_state(tr.old.value, tr.new.value, tr.reason)


def builtin(arm: Arm, camera: Camera, task: TaskInfo) -> Outcome:
    """The state machine with the policy of ``task.event``. Returns its Outcome: the harness
    takes the run's end state, reason and transitions from it."""
    try:
        policy = policy_for(task.event, task.briefing)
    except FileFormatError as e:  # no policy for this event: the controller cannot run it at all
        raise ControllerError(str(e)) from e
    machine = StateMachine(
        arm,
        camera,
        BlockDetector(task.calibration),
        policy,
        time_limit_s=task.time_limit_s,
        frames=FRAMES_PER_LOOK,
        observer=_StateLog(task),
    )
    with speed(task.speed_scale):  # every move at the run's speed setting
        return machine.run()


builtin.events = tuple(available())  # type: ignore[attr-defined]  (checked before any run)


def _for_event(event: str):  # noqa: ANN202
    def control(arm: Arm, camera: Camera, task: TaskInfo) -> Outcome:
        if task.event != event:
            raise ControllerError(
                f"rexarm_sim.controllers:{event} is for event {event}, this task is {task.event}"
            )
        return builtin(arm, camera, task)

    control.__name__ = control.__qualname__ = event
    control.events = (event,)  # type: ignore[attr-defined]  (checked before any run)
    control.__doc__ = f"The built-in controller of {event} (builtin, for that event only)."
    return control


pick_n_stack = _for_event("pick_n_stack")
wacky_pick_n_place = _for_event("wacky_pick_n_place")
line_em_up = _for_event("line_em_up")
stack_em_high = _for_event("stack_em_high")
block_mover = _for_event("block_mover")
