"""What the harness sees of a run while any controller drives it: the arm and camera it hands
over, wrapped, and one observer that turns their calls into the run log.

The observer is the referee: the camera's looks (the frames a controller grabbed between two
motion commands) are detected here, with the run's own detector, for the camera scorer. Like the
controller's own looks, the referee leaves out what the arm may hide, from the joints' readings
(the arm's silhouette), so it neither takes the arm for blocks nor a face the arm cuts for a
whole one, and it notes where the arm hid the board (a column there is not seen cleared).
Watchers the caller adds see the simulator after every wait: LiftWatch notes, from ground
truth, each block that rose off where it stood, for the ground-truth scorer. The controller
sees none of it.
"""

from __future__ import annotations

import numpy as np

from ..arm.base import Arm, Feedback
from ..camera.base import Camera, Frame
from ..camera.sim import RGB_CAMERA
from ..errors import TimeUp
from ..perception.arm_mask import ArmSilhouette, Hidden
from ..perception.calibration import register_to_board
from ..perception.detect import MAX_LEVELS, BlockDetector, Detection
from ..twin import Twin
from ..workcell import BLOCK_SIZE_M
from .types import BlockPose, Observation, RunLog, StartState

__all__ = ["RunWatch", "Watcher", "LiftWatch", "WatchedArm", "WatchedCamera", "LIFT_M", "TRACK_M"]

#: Scoring only: a block whose centre rises this far above where it stood at the start counts
#: as lifted (ground truth; a tipped cube's centre rises ~1.5 mm per 5 deg) [m].
LIFT_M = 0.005
#: Block mover: the moved column's top is the detection of its colour and level nearest the
#: previous camera sample, within this (a faster "move" is a lift, not a slide) [m].
TRACK_M = 0.06
#: The recorder draws the arm at 10 Hz of simulated time [s].
_ARM_LOG_PERIOD_S = 0.1
#: Where the arm hid the board is kept on a grid of this pitch [px] (~2 mm on the board: a
#: fraction of a block side, and a few hundred points a look).
_HIDDEN_STEP_PX = 3
#: Joint readings this close give the same silhouette (the hand moves ~0.3 mm per mrad) [rad].
_SAME_POSE_RAD = 1e-3


def _poses(dets: list[Detection]) -> tuple[BlockPose, ...]:
    return tuple(BlockPose(d.colour, d.xyz_m.copy(), d.yaw_rad, d.level) for d in dets)


class Watcher:
    """Something the harness runs beside a controller, with the simulator in view (ground truth
    for a scorer, say); every method a no-op here."""

    def started(self, twin: Twin, start: StartState) -> None:
        """The run's twin is built and its blocks have settled; the controller starts next."""

    def waited(self) -> None:
        """Simulated time passed: the controller's arm waited."""


class LiftWatch(Watcher):
    """Ground truth for the scorer: the colours of the blocks whose centre rose LIFT_M above
    where it stood when the controller started, in the order they first did."""

    def __init__(self) -> None:
        self.picked: list[str] = []

    def started(self, twin: Twin, start: StartState) -> None:
        self.twin, self._colours = twin, [b.colour for b in start.layout.blocks]
        self._names = list(twin.block_names)
        self._seat_z = [float(twin.body_pose(n)[2, 3]) for n in self._names]
        self._ids = [twin.model.body(n).id for n in self._names]  # body_pose's: its height is xpos's z

    def waited(self) -> None:
        xpos = self.twin.data.xpos
        for i, bid in enumerate(self._ids):
            colour = self._colours[i]
            if colour not in self.picked and xpos[bid, 2] - self._seat_z[i] > LIFT_M:
                self.picked.append(colour)


class RunWatch:
    """The run log of one run, kept from the calls of the arm and camera handed over; each of
    ``watchers`` is told of every wait."""

    def __init__(
        self, twin: Twin, start: StartState, detector: BlockDetector, arm: Arm, recorder=None, watchers=()
    ) -> None:
        self.twin, self.start, self.detector, self.arm, self.recorder = twin, start, detector, arm, recorder
        self.watchers: tuple[Watcher, ...] = tuple(watchers)
        self.log = RunLog()
        self.bridge_log = None  # a BridgeLog (rexarm_sim.sysid.log) that also gets every frame, or None
        self._look: list[Frame] = []
        self._look_q: list[np.ndarray | None] = []  # the joints' readings at each frame of the look
        self._registered = False
        self._silhouette: ArmSilhouette | None = None
        self._hidden_cache: dict[bytes, tuple[Hidden, tuple[np.ndarray, ...]]] = {}
        self._last_arm_log = -1.0
        self._cam_id = twin.model.camera(RGB_CAMERA).id
        top = max(start.layout.blocks, key=lambda b: b.level) if start.path_m else None
        self._moved = (top.colour, top.level) if top is not None else None

    # --- what the wrappers report -----------------------------------------------------------
    def frame(self, frame: Frame) -> None:
        self._look.append(frame)
        self._look_q.append(self._joints())
        if self.bridge_log is not None:
            self.bridge_log.look(frame.t_s, self.arm.feedback().positions_rad, frame.rgb, frame.depth_raw)

    def command(self) -> None:
        """The arm is told to move: the frames grabbed since the last command were one look."""
        self.end_look()

    def waited(self) -> None:
        for w in self.watchers:
            w.waited()
        rec = self.recorder
        if rec is None:
            return
        t = self.arm.now()
        rec.set_time(t)
        rec.log_joints(self.arm.goals(), self.arm.feedback().positions_rad)
        rec.log_faults(self.arm)
        if t - self._last_arm_log >= _ARM_LOG_PERIOD_S:
            rec.log_arm(self.twin)
            self._last_arm_log = t

    def end_look(self) -> None:
        """Detect the pending look, if any, into the log's observations."""
        if not self._look:
            return
        frames, self._look = self._look, []
        qs, self._look_q = self._look_q, []
        if not self._registered:  # the referee finds the camera's pose from the board, once
            self._registered = True
            cal, _ = register_to_board(self.detector.cal, frames)
            if cal is not self.detector.cal:
                self.detector = BlockDetector(cal)
            self._silhouette = ArmSilhouette(self.detector.cal)
        hidden, hidden_m = self._hidden(qs)
        seen = self.detector.detect(frames, hidden=hidden)
        t = frames[-1].t_s
        whole, partial = [d for d in seen if not d.occluded], [d for d in seen if d.occluded]
        self.log.observations.append(Observation(t, _poses(whole), _poses(partial), hidden_m))
        if self._moved is not None:
            self._track(seen)
        if self.recorder is not None:
            self._record_look(t, frames[-1], seen)

    # --- internals ---------------------------------------------------------------------------
    def _joints(self) -> np.ndarray | None:
        """The arm's joints [rad] as last read, without a bus read of its own on the hw backend
        (which reads every servo each cycle of its waits); None when the arm cannot say."""
        if hasattr(self.arm, "last_state"):
            state = self.arm.last_state
            return None if state is None else np.asarray(state.positions_rad, float).copy()
        return np.asarray(self.arm.feedback().positions_rad, float).copy()

    def _hidden(self, qs: list[np.ndarray | None]) -> tuple[Hidden | None, tuple[np.ndarray, ...]]:
        """What the arm may hide in a look taken at these readings (the first frame's; a look is
        taken with the arm still), and, per level, the top-face points it hid or shaded from the
        projector (Observation.hidden_m)."""
        q = qs[0] if qs else None
        if q is None or self._silhouette is None or not np.all(np.isfinite(q)):
            return None, ()
        key = np.round(q / _SAME_POSE_RAD).astype(np.int64).tobytes()
        if key not in self._hidden_cache:
            hid = self._silhouette.mask(q)
            det = self.detector
            win = (hid.rgb | hid.shadow)[det.rows, det.cols]  # no depth in the shadow: a block there goes unseen
            vs, us = np.nonzero(win[::_HIDDEN_STEP_PX, ::_HIDDEN_STEP_PX])
            vs, us = vs * _HIDDEN_STEP_PX + det.rows.start, us * _HIDDEN_STEP_PX + det.cols.start
            per_level = tuple(det.mapper.xy_on_plane(vs, us, (lv + 1) * BLOCK_SIZE_M) for lv in range(MAX_LEVELS))
            if len(self._hidden_cache) > 64:  # the poses a run looks from are few; keep memory bounded
                self._hidden_cache.clear()
            self._hidden_cache[key] = (hid, per_level)
        return self._hidden_cache[key]

    def _track(self, seen: list[Detection]) -> None:
        colour, level = self._moved
        path = self.log.slid_path_m
        ref = path[-1] if path else np.asarray(self.start.path_m[0], dtype=float)
        same = [d for d in seen if d.colour == colour and d.level == level]
        if not same:
            return
        near = min(same, key=lambda d: float(np.hypot(*(d.xyz_m[:2] - ref))))
        if float(np.hypot(*(near.xyz_m[:2] - ref))) <= TRACK_M:
            path.append(np.asarray(near.xyz_m[:2], dtype=float).copy())

    def _record_look(self, t: float, frame: Frame, seen: list[Detection]) -> None:
        rec, d = self.recorder, self.twin.data
        rec.set_time(t)
        T = np.eye(4)
        T[:3, :3] = d.cam_xmat[self._cam_id].reshape(3, 3)
        T[:3, 3] = d.cam_xpos[self._cam_id]
        z_rgb = self.detector.mapper.registered_depth_m(self.detector.cal.raw_to_m(frame.depth_raw))
        rec.log_frame(frame, self.detector.cal.K, T, z_rgb)
        rec.log_detections(seen)


class WatchedArm(Arm):
    """The Arm a controller gets: the backend's arm behind the same interface, reporting to the
    watch, and stopping the controller at its first command or wait past the time limit.

    A wait is cut at the deadline. Reads (feedback, now) stay free, so a controller can still
    look at where it is. Nothing else of the backend (its twin, its bus) is reachable."""

    def __init__(self, inner: Arm, watch: RunWatch, time_limit_s: float) -> None:
        self._inner, self._watch = inner, watch
        self.backend = inner.backend
        self.time_limit_s = float(time_limit_s)
        self.deadline_s = inner.now() + self.time_limit_s

    def _guard(self, waiting: bool = False) -> None:
        now = self._inner.now()
        if now > self.deadline_s + 1e-9 or (waiting and now >= self.deadline_s - 1e-9):
            raise TimeUp(f"time limit of {self.time_limit_s:g} s reached")

    def _write_goals(self, idx: np.ndarray, q_rad: np.ndarray) -> None:
        self._guard()
        self._watch.command()
        self._inner._write_goals(idx, q_rad)

    def _write_speeds(self, idx: np.ndarray, speed_rad_s: np.ndarray) -> None:
        self._guard()
        self._inner._write_speeds(idx, speed_rad_s)

    def _write_torque_limits(self, idx: np.ndarray, fraction: np.ndarray) -> None:
        self._guard()
        self._inner._write_torque_limits(idx, fraction)

    def _write_torque_enable(self, enabled: bool) -> None:
        if enabled:  # releasing torque is always allowed
            self._guard()
        self._inner._write_torque_enable(enabled)

    def feedback(self) -> Feedback:
        return self._inner.feedback()

    def now(self) -> float:
        return self._inner.now()

    def _wait(self, duration_s: float) -> None:
        self._guard(waiting=True)
        self._inner.wait(min(duration_s, self.deadline_s - self._inner.now()))
        self._watch.waited()

    def goals(self) -> np.ndarray:
        return self._inner.goals()

    def estop(self) -> None:
        """Release torque now (the hw backend within one control cycle, from any thread)."""
        stop = getattr(self._inner, "estop", None)
        if callable(stop):
            stop()
        else:
            self._inner.disable_torque()

    def describe(self) -> str:
        return self._inner.describe()

    def close(self) -> None:
        """The harness owns the backend: it releases torque when the run ends."""


class WatchedCamera(Camera):
    """The Camera a controller gets: the backend's frames, each shown to the watch."""

    def __init__(self, inner: Camera, watch: RunWatch) -> None:
        self._inner, self._watch = inner, watch
        self.backend = inner.backend

    def grab(self) -> Frame:
        frame = self._inner.grab()
        self._watch.frame(frame)
        return frame

    def describe(self) -> str:
        return self._inner.describe()

    def close(self) -> None:
        """The harness owns the device: it closes it when the run ends."""
