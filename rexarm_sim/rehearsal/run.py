"""One rehearsal run: the twin from a start state, the controller (state machine + the event's
policy) seeing only camera frames and arm feedback, then scoring.

Ground truth is read from the simulator only to fill the run log's "picked" list (a block left
the board while held; for the block mover, a block that rose off what it stood on) and for the
ground-truth scorer; the controller never sees it. The block mover's path (RunLog.slid_path_m)
is the camera's: the positions of the slid block at the controller's looks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..arm.sim import SimArm
from ..camera.sim import SimKinect
from ..control.state_machine import Outcome, PickPlace, State, StateMachine, Transition
from ..errors import BackendError
from ..perception import BlockDetector, load_calibration
from ..perception.detect import Detection
from ..camera.sim import RGB_CAMERA
from ..plant import Plant
from ..twin import Twin  # noqa: F401  (type of Episode.twin)
from ..workcell import BLOCK_SIZE_M, TWIN_CALIBRATION
from .fixtures import build_twin
from .policies import policy_for
from .scoring import score_camera, score_ground_truth
from .spec import TaskSpec
from .types import BlockPose, Briefing, Observation, RunLog, ScoreResult, StartState

__all__ = ["Episode", "RunRecord", "run_episode", "rehearse", "LIFT_M"]

#: Scoring only (block mover): a block whose centre rises this far above where it stood at
#: the start counts as lifted (ground truth; a tipped cube's centre rises ~1.5 mm per 5 deg) [m].
LIFT_M = 0.005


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


def _poses(dets: list[Detection]) -> tuple[BlockPose, ...]:
    return tuple(BlockPose(d.colour, d.xyz_m.copy(), d.yaw_rad, d.level) for d in dets)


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
    plant: Plant | None = None,
) -> Episode:
    """Run one event from a start state in a fresh twin; returns the outcome and the run log.

    backend "sim" drives the twin's actuators directly; "hw" drives them through the Dynamixel
    bridge and an in-process virtual bus on the same twin (``faults`` as `rexarm bus serve
    --faults`), so the camera renders the world the bus moves. ``plant`` sets the world's
    physics (default nominal); the controller's own models stay nominal."""
    policy = policy_for(event, Briefing.of(event, start))
    twin = build_twin(start, plant=plant)
    twin.step(int(0.3 / twin.timestep_s))  # let the blocks settle
    if backend == "sim":
        arm = SimArm(twin)
    elif backend == "hw":
        from ..arm.dynamixel import VIRTUAL, DynamixelArm

        arm = DynamixelArm(VIRTUAL, twin=twin, faults=faults)
    else:
        raise BackendError(f"unknown backend {backend!r} for a rehearsal (accepted: sim, hw)")
    cam = SimKinect(twin, seed=seed)
    detector = BlockDetector(load_calibration(TWIN_CALIBRATION))
    log = RunLog()
    names = list(twin.block_names)

    def on_detections(t: float, dets: list[Detection]) -> None:
        log.observations.append(Observation(t, _poses(dets)))
        if recorder is not None:
            recorder.set_time(t)
            recorder.log_detections(dets)

    cam_id = twin.model.camera(RGB_CAMERA).id

    def on_frames(fr: list) -> None:
        if recorder is not None:
            recorder.set_time(arm.now())
            T = np.eye(4)
            T[:3, :3] = twin.data.cam_xmat[cam_id].reshape(3, 3)
            T[:3, 3] = twin.data.cam_xpos[cam_id]
            z_rgb = detector.mapper.registered_depth_m(detector.cal.raw_to_m(fr[-1].depth_raw))
            recorder.log_frame(fr[-1], detector.cal.K, T, z_rgb)

    last_logged = [-1.0]
    seat_z = [float(twin.body_pose(n)[2, 3]) for n in names]

    def watch_lifts() -> None:  # scoring only: a slid block must never leave what it stands on
        for i, n in enumerate(names):
            colour = start.layout.blocks[i].colour
            if colour not in log.picked and twin.body_pose(n)[2, 3] - seat_z[i] > LIFT_M:
                log.picked.append(colour)

    def step_hook() -> None:  # every trajectory sample: joints at 20 Hz, the arm at 10 Hz
        if start.path_m:
            watch_lifts()
        if recorder is None:
            return
        t = arm.now()
        recorder.set_time(t)
        recorder.log_joints(arm.goals(), arm.feedback().positions_rad)
        recorder.log_faults(arm)
        if t - last_logged[0] >= 0.1:
            recorder.log_arm(twin)
            last_logged[0] = t

    def on_grasp(action: PickPlace) -> None:
        # Scoring only: which block is between the boards, lifted off what it stood on?
        tcp = twin.tcp_pose()[:3, 3]
        held = [n for n in names if np.linalg.norm(twin.body_pose(n)[:3, 3] - tcp) < BLOCK_SIZE_M]
        if held:
            colour = start.layout.blocks[names.index(held[0])].colour
            log.picked.append(colour)

    def on_transition(tr: Transition) -> None:
        if recorder is not None:
            recorder.set_time(tr.t_s)
            recorder.log_state(tr.old.value, tr.new.value, tr.reason)

    def on_slide_sample(t: float, xy: np.ndarray) -> None:  # the camera's view of a sliding block
        log.slid_path_m.append(np.asarray(xy, dtype=float).copy())

    machine = StateMachine(
        arm, cam, detector, policy, time_limit_s=time_limit_s, frames=frames,
        on_transition=on_transition, on_detections=on_detections, on_grasp=on_grasp,
        on_frames=on_frames, step_hook=step_hook, on_slide_sample=on_slide_sample,
    )
    wall0 = time.perf_counter()
    with arm, cam:
        outcome = machine.run()
    wall = time.perf_counter() - wall0
    log.sim_time_s = arm.now()
    log.failure = "" if outcome.state is State.DONE else outcome.reason
    return Episode(outcome, log, twin, arm.now(), wall, outcome.transitions)


@dataclass
class RunRecord:
    """One rehearsal run, scored twice."""

    seed: int
    episode: Episode
    score: ScoreResult  # from the simulator's ground truth
    camera_score: ScoreResult  # from the camera's observations alone

    def as_dict(self) -> dict:
        return {
            "seed": self.seed,
            "success": bool(self.score.success),
            "score": round(self.score.score, 2),
            "max_score": self.score.max_score,
            "camera_score": round(self.camera_score.score, 2),
            "sim_time_s": round(self.episode.sim_time_s, 3),
            "wall_time_s": round(self.episode.wall_time_s, 3),
            "reason": self.score.reason or self.episode.log.failure,
            "controller": self.episode.outcome.state.value,
            "breakdown": self.score.breakdown,
            "camera_breakdown": self.camera_score.breakdown,
        }


def rehearse(spec: TaskSpec, seed: int, *, start: StartState | None = None, recorder=None,
             backend: str = "sim", faults: str = "", plant: Plant | None = None) -> RunRecord:
    """Run a task once from its seeded start (or a given one) and score it both ways."""
    start = start if start is not None else spec.start(seed)
    ep = run_episode(start, spec.event, spec.time_limit_s, seed=seed, recorder=recorder, backend=backend, faults=faults,
                     plant=plant)
    gt = score_ground_truth(spec, start, ep.twin, ep.log)
    cam = score_camera(spec, start, ep.log)
    if recorder is not None:
        recorder.set_time(ep.sim_time_s)
        recorder.log_score(gt, "ground_truth")
        recorder.log_score(cam, "camera")
    return RunRecord(seed, ep, gt, cam)
