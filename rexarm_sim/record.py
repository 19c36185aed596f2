"""The one rerun logger: what every command shows (rehearse, perceive, execute), on a
simulated-time timeline.

``Recorder(path)`` writes an .rrd (atomically: into a temporary file next to it, renamed on a
clean ``close()``; a failed run leaves no half-written recording; no rerun footer, so a long
run is not held in memory: check one with ``rerun rrd verify --check-footers=false``, add the
footer with ``rerun rrd optimize``); ``spawn=True`` streams to a rerun viewer
(``ViewerUnavailable`` first when no viewer can start: no display, no ``rerun`` executable);
with neither it is a no-op, so callers never test for it. Timeline ``sim_time``
[s] (``set_time``; the backend clock). Entities::

    world/kinect              Transform3D: T_world_rgbcam, MuJoCo camera axes (rehearse: the twin's
                              camera; perceive: where the calibration puts it)
    world/kinect/rgb          Pinhole (K, 640 x 480, camera_xyz RUB: MuJoCo cameras look down -z
                              with image up +y), /image the RGB frame, /depth depth [m] registered
                              to the RGB pixels (drawn over the image)
    kinect/ir_depth           the IR camera's raw depth [m] (2D, its own pixel grid)
    world/detections          Boxes3D, one per detected block, in its colour, labelled
    world/arm/<body>          Transform3D + axes per link; world/arm/skeleton, /boxes, /cylinders
                              (from the twin), or world/arm/dh_<i> frames + skeleton from FK
    joints/<joint>/planned    Scalars [rad]: the trajectory sample sent as the goal
    joints/<joint>/measured   Scalars [rad]: present position read back
    joints/<joint>/shadow     Scalars [rad]: a shadow twin's joint (sysid shadow); world/shadow its
                              links, shadow/<joint> the divergence [deg], shadow/tcp [mm]
    state                     TextLog "old -> new: reason"
    faults                    TextLog: the Dynamixel bridge's retries and reported servo faults
    score                     TextLog of each ScoreResult; score/<label> Scalars
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

# The file sink writes no footer (see Recorder); rerun warns about that on every recording, naming
# the temporary file. The warning is silenced here, before rerun starts its logger, unless the
# user sets RUST_LOG.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")  # warn: rerun's own default
import rerun as rr  # noqa: E402

from .camera.base import DEPTH_INVALID, Frame
from .camera.kinect import raw_to_m
from .kinematics import fk_frames
from .robot import ARM_JOINTS, JOINTS
from .viewer import ViewerUnavailable, default_blueprint, require_display, rerun_viewer
from .workcell import BLOCK_COLOURS, BLOCK_SIZE_M

__all__ = [
    "Recorder",
    "ViewerUnavailable",
    "default_blueprint",
    "camera_pose",
    "calibration_camera_pose",
    "require_display",
    "rerun_viewer",
    "TIMELINE",
]

#: The timeline every entity is logged on: simulated seconds.
TIMELINE = "sim_time"
_ARM_ROOT = "turntable"
_VISUAL_GROUP = 2  # rexarm.xml: visual geoms in group 2, collision in 3
_FLUSH_TIMEOUT_S = 30.0  # a viewer that went away must not hang close()
_PLANNED_RGB = (230, 140, 20)
_MEASURED_RGB = (30, 110, 220)
_SHADOW_RGB = (80, 190, 120)
_RUB_FROM_RDF = np.diag([1.0, -1.0, -1.0])  # OpenCV camera axes (x right, y down, z ahead) -> MuJoCo's


def camera_pose(twin: Any, camera: str = "kinect_rgb") -> np.ndarray:
    """T_world_cam (4x4) of an MJCF camera in the twin: MuJoCo's camera frame (looks along -z,
    image up +y), what ``log_frame`` expects."""
    cid = twin.model.camera(camera).id
    T = np.eye(4)
    T[:3, :3] = twin.data.cam_xmat[cid].reshape(3, 3)
    T[:3, 3] = twin.data.cam_xpos[cid]
    return T


def calibration_camera_pose(cal: Any) -> np.ndarray:
    """T_world_cam (4x4, MuJoCo camera axes as ``log_frame`` expects) from a perception
    Calibration's extrinsics (R_cam_world, t_cam_world in OpenCV axes): the pose the detector
    believes, so a backend without a twin (replay, Kinect) still places its camera."""
    T = np.eye(4)
    R = np.asarray(cal.R_cam_world, dtype=float)
    T[:3, :3] = R.T @ _RUB_FROM_RDF
    T[:3, 3] = -R.T @ np.asarray(cal.t_cam_world, dtype=float)
    return T


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return np.array([q[1], q[2], q[3], q[0]])


class Recorder:
    """Logs a run to an .rrd file and/or a spawned viewer; a no-op when both are off."""

    def __init__(self, path: Path | str | None = None, *, spawn: bool = False, application_id: str = "rexarm_sim") -> None:
        self.path = Path(path) if path is not None else None
        self._tmp: Path | None = None
        self._rec: rr.RecordingStream | None = None
        self._series_styled = False
        self._shadow_styled = False
        self._retries_seen = 0
        self._fault_log_started = False
        self._faults_seen: dict[str, list[str]] = {}
        self._watched: list[Any] = []
        if self.path is None and not spawn:
            return
        viewer = rerun_viewer() if spawn else None  # before anything is created: fail cleanly
        rec = rr.RecordingStream(application_id)
        bp = default_blueprint()
        sinks: list[Any] = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            # No footer: rerun builds its manifest (a row per chunk, a column per component) in
            # memory until close, so a long recording would grow without bound. The file is a
            # footerless .rrd (as rerun wrote before footers), which viewer and CLI read whole.
            sinks.append(rr.FileSink(str(self._tmp), write_footer=False))
        if viewer is not None:
            rr.spawn(connect=False, executable_path=viewer, default_blueprint=bp, recording=rec)
            sinks.append(rr.GrpcSink())
        rec.set_sinks(*sinks, default_blueprint=bp)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._rec = rec

    @property
    def enabled(self) -> bool:
        return self._rec is not None

    # --- time -----------------------------------------------------------------------------
    def set_time(self, t_s: float) -> None:
        """Everything logged next is at t_s [s] of simulated time."""
        if self._rec is not None:
            self._rec.set_time(TIMELINE, duration=float(t_s))

    # --- camera ---------------------------------------------------------------------------
    def log_frame(self, frame: Frame, K_rgb: np.ndarray, T_world_rgbcam: np.ndarray, depth_m_rgb: np.ndarray | None = None) -> None:
        """The RGB image, depth [m] and the camera. ``T_world_rgbcam`` is the MuJoCo camera frame
        (x right, y up in the image, looking along -z), e.g. from the twin's cam_xpos/cam_xmat;
        ``depth_m_rgb`` is depth registered to the RGB pixels [m] (0 or NaN = none), drawn over
        the image. The IR camera's raw depth is always logged too, as a 2D image in metres."""
        rec = self._rec
        if rec is None:
            return
        T = np.asarray(T_world_rgbcam, dtype=float)
        h, w = frame.rgb.shape[:2]
        rec.log("world/kinect", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        rec.log("world/kinect/rgb", rr.Pinhole(image_from_camera=np.asarray(K_rgb, dtype=float), resolution=[w, h], camera_xyz=rr.ViewCoordinates.RUB))
        rec.log("world/kinect/rgb/image", rr.Image(frame.rgb))
        if depth_m_rgb is not None:
            d = np.nan_to_num(np.asarray(depth_m_rgb, dtype=np.float32), nan=0.0)
            rec.log("world/kinect/rgb/depth", rr.DepthImage(d, meter=1.0))
        raw = frame.depth_raw
        d = np.where(raw == DEPTH_INVALID, 0.0, raw_to_m(raw)).astype(np.float32)
        rec.log("kinect/ir_depth", rr.DepthImage(d, meter=1.0))

    def log_detections(self, dets: Iterable[Any]) -> None:
        """Detected blocks (perception Detection or rehearsal BlockPose: colour, xyz_m of the top
        face, yaw_rad, level) as 3D boxes in their colours, labelled colour / level / confidence."""
        rec = self._rec
        if rec is None:
            return
        dets = list(dets)
        h = BLOCK_SIZE_M / 2
        centres = [np.asarray(d.xyz_m, dtype=float) - [0.0, 0.0, h] for d in dets]
        quats = [rr.Quaternion(xyzw=[0.0, 0.0, math.sin(d.yaw_rad / 2), math.cos(d.yaw_rad / 2)]) for d in dets]
        colours = [BLOCK_COLOURS.get(d.colour, (255, 255, 255)) for d in dets]
        labels = []
        for d in dets:
            conf = getattr(d, "confidence", None)
            labels.append(f"{d.colour} L{d.level}" + (f" {conf:.2f}" if conf is not None else ""))
        rec.log(
            "world/detections",
            rr.Boxes3D(centers=centres, half_sizes=[[h, h, h]] * len(dets), quaternions=quats, colors=colours, labels=labels),
        )

    # --- arm ------------------------------------------------------------------------------
    def log_arm(self, twin: Any, root: str = "world/arm", rgba: tuple[int, int, int, int] | None = None) -> None:
        """The arm's links from the twin's body poses: a frame per link, the skeleton through the
        link origins to the tcp, and the visual box and cylinder geoms; under ``root`` (a second
        arm, e.g. a shadow twin, under its own), in the model's colours or all in ``rgba``."""
        rec = self._rec
        if rec is None:
            return
        m, d = twin.model, twin.data
        base = m.body(_ARM_ROOT).id
        bodies = [i for i in range(m.nbody) if m.body_rootid[i] == base]
        for i in bodies:
            rec.log(f"{root}/{m.body(i).name}", rr.Transform3D(translation=d.xpos[i], mat3x3=d.xmat[i].reshape(3, 3)), rr.TransformAxes3D(0.03))
        chain = [i for i in bodies if m.body_parentid[i] in ([0] + bodies) and m.body(i).name not in ("board_left", "board_right", "gripper_horn")]
        pts = [d.xpos[i] for i in chain] + [twin.tcp_pose()[:3, 3]]
        rec.log(f"{root}/skeleton", rr.LineStrips3D([pts], radii=0.003, colors=[rgba or (60, 60, 60)]))
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies and m.geom_group[g] == _VISUAL_GROUP]
        boxes = [g for g in geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        cyls = [g for g in geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER]

        def colour(g: int) -> tuple[int, int, int, int]:
            if rgba is not None:
                return rgba
            mat = m.geom_matid[g]
            c = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
            return tuple(int(round(255 * x)) for x in c)  # type: ignore[return-value]

        rec.log(
            f"{root}/boxes",
            rr.Boxes3D(
                centers=[d.geom_xpos[g] for g in boxes], half_sizes=[m.geom_size[g] for g in boxes],
                quaternions=[rr.Quaternion(xyzw=_quat_xyzw(d.geom_xmat[g])) for g in boxes], colors=[colour(g) for g in boxes],
                fill_mode="solid",
            ),
        )
        rec.log(
            f"{root}/cylinders",
            rr.Cylinders3D(
                lengths=[2 * m.geom_size[g][1] for g in cyls], radii=[m.geom_size[g][0] for g in cyls],
                centers=[d.geom_xpos[g] for g in cyls], quaternions=[rr.Quaternion(xyzw=_quat_xyzw(d.geom_xmat[g])) for g in cyls],
                colors=[colour(g) for g in cyls], fill_mode="solid",
            ),
        )

    def log_arm_frames(self, q_rad: Sequence[float] | np.ndarray) -> None:
        """The arm from forward kinematics (any backend, no twin needed): the DH frames
        world/arm/dh_0 .. dh_6 (dh_6 = tcp) with axes, and the skeleton through them."""
        rec = self._rec
        if rec is None:
            return
        frames = fk_frames(np.asarray(q_rad, dtype=float)[: len(ARM_JOINTS)])
        for i, T in enumerate(frames):
            rec.log(f"world/arm/dh_{i}", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), rr.TransformAxes3D(0.03))
        rec.log("world/arm/skeleton", rr.LineStrips3D([[T[:3, 3] for T in frames]], radii=0.003, colors=[(60, 60, 60)]))

    def log_joints(self, planned_rad: Sequence[float] | np.ndarray | None, measured_rad: Sequence[float] | np.ndarray | None) -> None:
        """Planned (the trajectory sample sent as the goal) and measured joint angles [rad],
        robot.JOINTS order (6 or 7 values; None skips that series)."""
        rec = self._rec
        if rec is None:
            return
        if not self._series_styled:
            for j in JOINTS:
                rec.log(f"joints/{j}/planned", rr.SeriesLines(colors=[_PLANNED_RGB], names=[f"{j} planned"]), static=True)
                rec.log(f"joints/{j}/measured", rr.SeriesLines(colors=[_MEASURED_RGB], names=[f"{j} measured"]), static=True)
            self._series_styled = True
        for kind, q in (("planned", planned_rad), ("measured", measured_rad)):
            if q is None:
                continue
            for j, v in zip(JOINTS, np.asarray(q, dtype=float).reshape(-1)):
                rec.log(f"joints/{j}/{kind}", rr.Scalars([float(v)]))

    def log_shadow(self, q_shadow_rad: Sequence[float] | np.ndarray, divergence_rad: Sequence[float] | np.ndarray,
                   tcp_m: float) -> None:
        """A shadow twin's joints [rad] (joints/<joint>/shadow, beside planned and measured), the
        arm's divergence from it (shadow/<joint> [deg], arm - shadow) and the tcp's (shadow/tcp [mm])."""
        rec = self._rec
        if rec is None:
            return
        if not self._shadow_styled:
            for j in JOINTS:
                rec.log(f"joints/{j}/shadow", rr.SeriesLines(colors=[_SHADOW_RGB], names=[f"{j} shadow"]), static=True)
            self._shadow_styled = True
        for j, q, e in zip(JOINTS, np.asarray(q_shadow_rad, dtype=float), np.asarray(divergence_rad, dtype=float)):
            rec.log(f"joints/{j}/shadow", rr.Scalars([float(q)]))
            rec.log(f"shadow/{j}", rr.Scalars([math.degrees(float(e))]))
        rec.log("shadow/tcp", rr.Scalars([float(tcp_m) * 1e3]))

    def watch(self, arm: Any, twin: Any = None) -> None:
        """Log every feedback read of ``arm`` from now until ``close()``: planned (goal) and
        measured joints, new fault-log entries, and the arm itself (the twin's links when a twin
        is given, else the DH frames) at most every 0.1 s. For commands that drive an Arm through
        code with no hook of its own (``execute_waypoints``)."""
        if self._rec is None:
            return
        read = arm.feedback
        last = [-math.inf]

        def feedback() -> Any:
            fb = read()
            self.set_time(fb.t_s)
            self.log_joints(arm.goals(), fb.positions_rad)
            self.log_faults(arm)
            if fb.t_s - last[0] >= 0.1:
                self.log_arm(twin) if twin is not None else self.log_arm_frames(fb.positions_rad)
                last[0] = fb.t_s
            return fb

        arm.feedback = feedback
        self._watched.append(arm)

    # --- text -----------------------------------------------------------------------------
    def log_faults(self, arm: Any) -> None:
        """New entries of the fault log of an arm on the Dynamixel bridge (``arm.bridge``): each
        retried transaction and why (bridge.retry_log), and each change in the faults the servos
        report in their status packets. The first call logs which bus the log is of (an arm
        without a bridge, the twin's actuators, has none)."""
        rec, bridge = self._rec, getattr(arm, "bridge", None)
        if rec is None:
            return
        if not self._fault_log_started:
            where = f"Dynamixel bus {bridge.port_name}" if bridge is not None else "no servo bus, no faults to report"
            rec.log("faults", rr.TextLog(f"fault log: backend {getattr(arm, 'backend', '?')} ({where})", level="INFO"))
            self._fault_log_started = True
        if bridge is None:
            return
        new = bridge.stats["retries"] - self._retries_seen
        if new > 0:
            for line in bridge.retry_log[-min(new, len(bridge.retry_log)):]:
                rec.log("faults", rr.TextLog(f"retry: {line}", level="WARN"))
            self._retries_seen = bridge.stats["retries"]
        state = getattr(arm, "last_state", None)
        faults = dict(state.faults) if state is not None else {}
        if faults != self._faults_seen:
            text = bridge.describe_faults(faults) if faults else "servos report no fault"
            rec.log("faults", rr.TextLog(f"status: {text}", level="ERROR" if faults else "INFO"))
            self._faults_seen = faults

    def log_fault(self, text: str) -> None:
        """One fault-log line from the caller (e.g. the error that stopped a run)."""
        if self._rec is not None:
            self._rec.log("faults", rr.TextLog(text, level="ERROR"))

    def log_state(self, old: str, new: str, reason: str = "") -> None:
        """A state-machine transition as text."""
        if self._rec is not None:
            self._rec.log("state", rr.TextLog(f"{old} -> {new}" + (f": {reason}" if reason else ""), level="INFO"))

    def log_score(self, result: Any, label: str = "") -> None:
        """A ScoreResult: a text line with its breakdown, and the total as a scalar."""
        rec = self._rec
        if rec is None:
            return
        parts = ", ".join(f"{k} {v:g}" for k, v in result.breakdown.items())
        head = f"{label}: " if label else ""
        text = f"{head}{result.score:g} / {result.max_score:g} ({parts})" + ("" if result.success else f"; {result.reason}")
        rec.log("score", rr.TextLog(text, level="INFO" if result.success else "WARN"))
        rec.log(f"score/{label or 'total'}", rr.Scalars([float(result.score)]))

    # --- end ------------------------------------------------------------------------------
    def close(self) -> None:
        """Finish: flush and move the recording into place. Safe to call twice. A live viewer
        that is gone by then (closed, or it could not start: e.g. a GPU without the features
        it needs) is a ViewerUnavailable, raised after the file is in place."""
        self._unwatch()
        rec, self._rec = self._rec, None
        if rec is None:
            return
        try:
            rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)
            lost = None
        except RuntimeError as e:  # the gRPC sink: the viewer was closed, or never came up
            lost = e
        rec.disconnect()
        kept = ""
        if self._tmp is not None and self.path is not None:
            os.replace(self._tmp, self.path)
            self._tmp = None
            kept = f"; the recording is complete in {self.path}"
        if lost is not None:
            raise ViewerUnavailable(f"the rerun viewer went away or could not start ({str(lost).splitlines()[0]}){kept}") from lost

    def abort(self) -> None:
        """Stop without keeping anything: the temporary file is removed, ``path`` untouched."""
        self._unwatch()
        rec, self._rec = self._rec, None
        if rec is not None:
            rec.disconnect()
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None

    def _unwatch(self) -> None:
        for arm in self._watched:
            del arm.feedback  # the instance attribute set by watch(): the class's method again
        self._watched.clear()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
