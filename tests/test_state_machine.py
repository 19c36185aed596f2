"""The state machine's wiring: actions carried out by the executor registered for their type,
every event told to the one observer, and an action type with no executor a clear failure."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rexarm_sim.arm import make_arm
from rexarm_sim.camera.base import FRAME_SHAPE, Frame
from rexarm_sim.control.executors import EXECUTORS, Execution
from rexarm_sim.control.state_machine import (
    Observer,
    Policy,
    State,
    StateMachine,
    lean_base,
    lean_pose,
)
from rexarm_sim.perception import load_calibration
from rexarm_sim.planning.clearance import clearance
from rexarm_sim.planning.transit import PARAMS, Obstacle
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import TWIN_CALIBRATION


@dataclass(frozen=True)
class Wave:
    """A made-up action: no block involved."""

    label: str = "wave"


class _OneWave(Policy):
    def __init__(self) -> None:
        self.done = False

    def next_action(self, seen, final=False):
        return None if self.done else Wave()

    def verify(self, action, seen):
        self.done = True
        return True


class _WaveExecution(Execution):
    calls: list[str] = []

    def __init__(self, machine, action, seen, q_cmd) -> None:
        self.reason = f"{action.label} planned"
        _WaveExecution.calls.append("plan")

    def first(self, q_cmd):
        _WaveExecution.calls.append("first")
        return q_cmd, "arm up"

    def second(self, q_cmd):
        _WaveExecution.calls.append("second")
        return q_cmd, "arm down"


class _Camera:
    """Blank frames: no board tags (the calibration's pose is kept), nothing to detect."""

    backend = "stub"

    def grab(self):
        return Frame(np.full((*FRAME_SHAPE, 3), 200, np.uint8), np.full(FRAME_SHAPE, 800, np.uint16), 0.0)


class _Detector:
    """Sees nothing; remembers whether each look allowed for tall stacks' tops."""

    def __init__(self) -> None:
        self.cal = load_calibration(TWIN_CALIBRATION)
        self.stack_tops: list[bool] = []

    def detect(self, frames, stack_tops=True):
        self.stack_tops.append(stack_tops)
        return []


class _Log(Observer):
    def __init__(self) -> None:
        self.events: list[str] = []

    def on_transition(self, tr):
        self.events.append(f"{tr.old.value}->{tr.new.value}: {tr.reason}")

    def on_frames(self, frames):
        self.events.append(f"frames {len(frames)}")

    def on_detections(self, t_s, seen):
        self.events.append(f"seen {len(seen)}")


def _machine(executors, observer=None) -> StateMachine:
    arm = make_arm("sim", twin=Twin())
    return StateMachine(arm, _Camera(), _Detector(), _OneWave(), time_limit_s=30.0, frames=2,
                        observer=observer, executors=executors)


def test_an_action_is_carried_out_by_the_executor_registered_for_its_type_and_the_observer_sees_it_all():
    log = _Log()
    _WaveExecution.calls.clear()
    out = _machine({**EXECUTORS, Wave: _WaveExecution}, log).run()
    assert out.state is State.DONE
    assert _WaveExecution.calls == ["plan", "first", "second"]
    transitions = [e for e in log.events if "->" in e]
    assert [t.split(":")[0] for t in transitions] == [
        "idle->calibrate", "calibrate->detect", "detect->plan", "plan->pick", "pick->place", "place->verify",
        "verify->plan", "plan->done"]
    assert "plan->pick: wave planned" in transitions and "pick->place: arm up" in transitions
    assert log.events.count("frames 2") == 2 and log.events.count("seen 0") == 2  # the first look, the verify
    assert "calibrate->detect: calibration" in transitions[1] and "not re-registered" in transitions[1]


def test_an_action_with_no_executor_fails_the_run_naming_the_known_types():
    out = _machine(EXECUTORS).run()
    assert out.state is State.FAILED
    assert out.reason == "no executor for a Wave (known: PickPlace, Slide)"
    assert np.isfinite(out.transitions[-1].t_s)


def test_a_leaning_look_turns_away_from_a_tall_stack_where_it_would_lean():
    # A seven-high stack 125 mm out (a stack 'em high run's, waiting for its last block): the
    # lean towards it put the forearm into the stack's top. Low blocks beside the base, which
    # the arm at home is as near, leave the lean where it was wanted.
    stack = Obstacle(0.110, -0.060, 0.262)
    wanted = float(np.arctan2(stack.y_m, stack.x_m))
    assert clearance().distance(lean_pose(wanted), [stack.column()]) < 0.0  # into it
    base = lean_base(wanted, [stack])
    assert base is not None and base != wanted
    assert clearance().distance(lean_pose(base), [stack.column()]) >= PARAMS.look_margin_m
    low = [Obstacle(0.085 * np.cos(a), 0.085 * np.sin(a), 0.038) for a in np.radians(np.arange(0, 360, 60))]
    assert lean_base(0.4, low) == 0.4


def test_a_look_away_from_home_takes_no_face_for_a_tall_stacks_top():
    # the arm is in the picture there: its faces near whole block heights are not stack tops
    machine = _machine({})
    machine.perceive()
    machine.perceive(at_home=False)
    assert machine.detector.stack_tops == [True, False]
