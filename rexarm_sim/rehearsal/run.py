"""One rehearsal run: a fresh twin from a start state, a controller (the built-in state machine
or a plug-in, the same contract) driving the arm and camera it is handed, then scoring.

The controller sees only camera frames, arm feedback and the briefing (controller.TaskInfo).
The harness watches its calls (watch.RunWatch): the camera's looks, for the camera scorer.
What the ground-truth scorer needs besides the final twin (which blocks left where they
stood) is watched by rehearse(), with a watcher it hands to run_episode.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..arm import make_twin_arm
from ..camera.sim import SimKinect
from ..control.state_machine import Outcome, State, Transition
from ..errors import ControllerError, TimeUp
from ..perception import BlockDetector, load_calibration
from ..plant import Plant
from ..randomize import Randomization
from ..twin import Twin  # noqa: F401  (type of Episode.twin)
from ..workcell import TWIN_CALIBRATION
from .controller import BUILTIN, Controller, TaskInfo, load_controller
from .fixtures import build_twin
from .scoring import score_camera, score_ground_truth
from .spec import TaskSpec
from .types import Briefing, RunLog, ScoreResult, StartState
from .watch import LIFT_M, LiftWatch, RunWatch, WatchedArm, WatchedCamera, Watcher

__all__ = ["Episode", "RunRecord", "run_episode", "rehearse", "LIFT_M"]

_PACKAGE_DIR = Path(__file__).resolve().parents[1]


@dataclass
class Episode:
    outcome: Outcome
    log: RunLog
    twin: Twin
    sim_time_s: float
    wall_time_s: float
    transitions: list[Transition] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.outcome.state is State.DONE


def _where(e: BaseException, home: Path | None) -> str:
    """file:line an exception came from: its deepest frame in the controller's file, else the
    deepest outside this package, else the deepest."""
    frames = traceback.extract_tb(e.__traceback__)
    if not frames:
        return "?"
    mine = [f for f in frames if home is not None and Path(f.filename).resolve() == home]
    theirs = [f for f in frames if not Path(f.filename).resolve().is_relative_to(_PACKAGE_DIR)]
    f = (mine or theirs or frames)[-1]
    name = f.filename
    try:
        name = str(Path(name).resolve().relative_to(Path.cwd()))
    except ValueError:
        pass
    return f"{name}:{f.lineno}"


def _call(controller: Controller, arm: WatchedArm, camera: WatchedCamera, task: TaskInfo) -> Outcome:
    """Run the controller; its return (an Outcome, else success), its exception or the time
    limit decide the run's end state."""
    try:
        ret = controller.fn(arm, camera, task)
    except ControllerError:  # the controller cannot run this task at all: bad input, not a failed run
        raise
    except TimeUp as e:
        return Outcome(State.FAILED, str(e), [Transition(arm.now(), State.IDLE, State.FAILED, str(e))])
    except Exception as e:  # the controller's failure is the run's, with where it came from
        reason = f"{type(e).__name__}: {e} ({_where(e, controller.where)})"
        return Outcome(State.FAILED, reason, [Transition(arm.now(), State.IDLE, State.FAILED, reason)])
    if isinstance(ret, Outcome):
        return ret
    return Outcome(State.DONE, "returned", [Transition(arm.now(), State.IDLE, State.DONE, "returned")])


def run_episode(
    start: StartState,
    event: str,
    time_limit_s: float,
    *,
    seed: int = 0,
    recorder=None,
    frames: int = 3,
    backend: str = "sim",
    faults: str = "",
    controller: Controller | str = BUILTIN,
    task_name: str = "",
    plant: Plant | None = None,
    bridge_log: str | None = None,
    speed_scale: float = 1.0,
    watchers: Sequence[Watcher] = (),
) -> Episode:
    """Run one event from a start state in a fresh twin; returns the outcome and the run log.

    ``backend`` names an arm backend (arm.make_twin_arm): "sim" drives the twin's actuators
    directly; "hw" drives them through the Dynamixel bridge and an in-process virtual bus on
    the same twin (``faults`` as `rexarm bus serve --faults`), so the camera renders the world
    the bus moves. ``watchers`` (watch.Watcher) see the twin once it has settled and after
    every wait of the arm, e.g. for a scorer's ground truth. When the controller returns,
    raises or runs out of time, the harness takes a last look (``frames`` frames, the arm where
    the controller left it) and releases torque. ``plant`` sets the world's physics (default
    nominal); the controller's own models stay nominal. ``bridge_log`` (backend "hw") is a
    path for the bridge's log of the run, camera looks included. ``speed_scale`` is the run's
    speed setting, handed to the controller in TaskInfo (1: the speeds it was designed for)."""
    ctrl = controller if isinstance(controller, Controller) else load_controller(controller)
    twin = build_twin(start, plant=plant)
    twin.step(int(0.3 / twin.timestep_s))  # let the blocks settle
    inner = make_twin_arm(backend, twin, **({"faults": faults} if faults else {}))
    cam = SimKinect(twin, seed=seed)
    cal = load_calibration(TWIN_CALIBRATION)
    watch = RunWatch(twin, start, BlockDetector(cal), inner, recorder, watchers)
    for w in watch.watchers:
        w.started(twin, start)
    if bridge_log is not None:
        from ..sysid.log import open_bridge_log

        watch.bridge_log = open_bridge_log(inner, bridge_log, plant)
    log_state = None
    if recorder is not None:

        def log_state(old: str, new: str, reason: str) -> None:
            recorder.set_time(inner.now())
            recorder.log_state(old, new, reason)

    task = TaskInfo.of(task_name or event, time_limit_s, cal, Briefing.of(event, start), log_state, speed_scale)
    wall0 = time.perf_counter()
    with inner, cam:
        arm = WatchedArm(inner, watch, time_limit_s)
        outcome = _call(ctrl, arm, WatchedCamera(cam, watch), task)
        watch.end_look()
        sim_time = inner.now()
        for _ in range(frames):  # the referee's last look: the world as it stands
            watch.frame(cam.grab())
        watch.end_look()
    if watch.bridge_log is not None:
        watch.bridge_log.close()
    wall = time.perf_counter() - wall0
    log = watch.log
    log.sim_time_s = sim_time
    log.failure = "" if outcome.state is State.DONE else outcome.reason
    return Episode(outcome, log, twin, sim_time, wall, outcome.transitions)


@dataclass
class RunRecord:
    """One rehearsal run, scored twice."""

    seed: int
    episode: Episode
    score: ScoreResult  # from the simulator's ground truth
    camera_score: ScoreResult  # from the camera's observations alone
    plant: Plant | None = None  # the world's physics, when not nominal (a --plant or a draw)
    draw: str = ""  # the randomised draw in one line (Randomization.describe), when there is one

    @property
    def reason(self) -> str:
        """Why the run is not a success: the scorer's words, then the controller's failure."""
        failure = self.episode.log.failure
        if not self.score.reason or failure in self.score.reason:
            why = self.score.reason or failure
        else:
            why = f"{self.score.reason} ({failure})"
        return f"{why} [{self.draw}]" if self.draw and not self.score.success else why

    def as_dict(self) -> dict:
        return {
            "seed": self.seed,
            "success": bool(self.score.success),
            "score": round(self.score.score, 2),
            "max_score": self.score.max_score,
            "camera_score": round(self.camera_score.score, 2),
            "sim_time_s": round(self.episode.sim_time_s, 3),
            "wall_time_s": round(self.episode.wall_time_s, 3),
            "reason": self.reason,
            "end_state": self.episode.outcome.state.value,
            "breakdown": self.score.breakdown,
            "camera_breakdown": self.camera_score.breakdown,
            **({"plant": self.plant.to_dict()} if self.plant is not None else {}),
        }


def rehearse(
    spec: TaskSpec,
    seed: int,
    *,
    start: StartState | None = None,
    recorder=None,
    backend: str = "sim",
    faults: str = "",
    controller: Controller | str = BUILTIN,
    plant: Plant | None = None,
    bridge_log: str | None = None,
    randomize: Randomization | None = None,
    speed_scale: float = 1.0,
) -> RunRecord:
    """Run a task once from its seeded start (or a given one) and score it both ways. With
    ``randomize`` the world is the seed's draw over ``plant`` (default nominal)."""
    start = start if start is not None else spec.start(seed)
    draw = ""
    if randomize is not None:
        plant, draw = randomize.draw(seed, base=plant), randomize.describe(seed)
    lifts = LiftWatch()  # ground truth for the scorer: which blocks left the board
    ep = run_episode(
        start,
        spec.event,
        spec.time_limit_s,
        seed=seed,
        recorder=recorder,
        backend=backend,
        faults=faults,
        controller=controller,
        task_name=spec.name,
        plant=plant,
        bridge_log=bridge_log,
        speed_scale=speed_scale,
        watchers=(lifts,),
    )
    ep.log.picked = list(lifts.picked)
    gt = score_ground_truth(spec, start, ep.twin, ep.log)
    cam = score_camera(spec, start, ep.log)
    if recorder is not None:
        recorder.set_time(ep.sim_time_s)
        recorder.log_score(gt, "ground_truth")
        recorder.log_score(cam, "camera")
    return RunRecord(seed, ep, gt, cam, plant, draw)
