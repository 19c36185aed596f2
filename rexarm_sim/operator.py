"""Operating the arm by clicks: click-to-grab, click-to-place, and the session that carries the
world from one command to the next.

A click is an RGB pixel. The registered depth there (median of the valid pixels in a 5 x 5
window, over a few fused frames) and the calibration give its world point. ``grab_at`` picks
the detected block nearest that point and carries it home; ``place_at`` puts the held block
down with its bottom face on the clicked surface: the board, or the top of a detected block
(then centred on that block, a stack). Both look with the arm at home, where the course's
controller looked, so the camera sees the board.

Session: in the twin (``--backend sim``, or ``hw`` over ``--port virtual``) each command ends by
saving the scene it built (its blocks), the full MuJoCo state, the last commanded arm
configuration and the grasp of the block held; the next command rebuilds the twin from it and
closes the gripper on the block again. A command that fails saves nothing, so the session
stays as it was before it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .arm.base import Arm
from .camera.base import FRAME_SHAPE, Camera, Frame
from .control.skills import go_home, retreat_up, run_waypoints, split_plan
from .control.state_machine import FRAME_PERIOD_S, HOME_TOL_RAD
from .errors import FileFormatError, PerceptionError, PlanningError
from .perception.detect import BlockDetector, Detection
from .perception.registration import fuse_frames
from .planning.grasps import Grasp
from .planning.pick_place import HOME_Q, Obstacle, Waypoint, plan_pick_place
from .planning.pick_place import plan_place as _plan_place
from .robot import ARM_JOINTS
from .twin import Block, Twin
from .workcell import BLOCK_SIZE_M

__all__ = [
    "Held", "Session", "Click", "default_session_path", "load_session", "fresh_twin", "restore_twin",
    "save_state", "look", "check_pixel", "click_point", "place_target", "plan_place", "grab_at", "place_at", "CLICK_WINDOW_PX", "GRAB_RADIUS_M", "LOOK_FRAMES",
]

_FORMAT = "rexarm_sim session 1"
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
#: Half-width of the depth window read around a clicked pixel [px] (a 5 x 5 window: the median
#: rides over the sensor's noise and single invalid pixels).
CLICK_WINDOW_PX = 2
#: Frames fused for one look (as the rehearsal controller fuses).
LOOK_FRAMES = 3
#: The block grabbed must have its top-face centre within this of the click, horizontally [m]:
#: a click anywhere on a top face (half-diagonal 27 mm) selects that block.
GRAB_RADIUS_M = BLOCK_SIZE_M
#: A clicked point higher than this above the board is on a block's top, not on the board [m].
_ON_BOARD_M = BLOCK_SIZE_M / 2
#: Time for freshly placed blocks to come to rest before the first look [s].
SETTLE_S = 0.3


@dataclass(frozen=True)
class Held:
    """The block between the boards: its colour, its yaw when picked and the grasp used."""

    colour: str
    pick_yaw_rad: float
    grasp: Grasp


@dataclass(frozen=True)
class Session:
    """What persists between two commands in the twin."""

    blocks: tuple[Block, ...]
    state: np.ndarray  # mj_getState(mjSTATE_INTEGRATION) of the twin built from blocks
    q_cmd_rad: np.ndarray  # last commanded arm configuration
    held: Held | None

    def as_dict(self) -> dict:
        g = self.held.grasp if self.held else None
        return {
            "format": _FORMAT,
            "blocks": [dataclasses.asdict(b) for b in self.blocks],
            "mujoco_state": self.state.tolist(),
            "q_cmd_rad": self.q_cmd_rad.tolist(),
            "held": None if self.held is None else {
                "colour": self.held.colour, "pick_yaw_rad": self.held.pick_yaw_rad,
                "T_world_tcp": g.T_world_tcp.tolist(), "tilt_rad": g.tilt_rad, "closing_rad": g.closing_rad,
                "q_rad": g.q_rad.tolist(),
            },
        }


def default_session_path() -> Path:
    """$XDG_CACHE_HOME/rexarm_sim/session.json (~/.cache when unset)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rexarm_sim" / "session.json"


def load_session(path: str | Path) -> Session:
    """Read a session file; FileFormatError when missing, unreadable or not a session."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileFormatError(f"no session at {path}: start one with `rexarm grab --layout LAYOUT.toml --pixel U V`") from None
    except (OSError, ValueError) as e:
        raise FileFormatError(f"{path}: cannot read the session ({e})") from e
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise FileFormatError(f"{path}: not a rexarm_sim session file (expected format {_FORMAT!r})")
    try:
        h = doc["held"]
        held = None if h is None else Held(
            str(h["colour"]), float(h["pick_yaw_rad"]),
            Grasp(np.array(h["T_world_tcp"], float), float(h["tilt_rad"]), float(h["closing_rad"]), np.array(h["q_rad"], float)),
        )
        blocks = tuple(Block(**{**b, "xyz_m": tuple(b["xyz_m"])}) for b in doc["blocks"])
        return Session(blocks, np.array(doc["mujoco_state"], float), np.array(doc["q_cmd_rad"], float), held)
    except (KeyError, TypeError, ValueError) as e:
        raise FileFormatError(f"{path}: malformed session ({type(e).__name__}: {e})") from e


def fresh_twin(blocks: tuple[Block, ...]) -> Twin:
    """A new scene with these blocks, left to settle."""
    twin = Twin(blocks=blocks)
    twin.step(int(SETTLE_S / twin.timestep_s))
    return twin


def restore_twin(session: Session, source: str = "<session>") -> Twin:
    """The twin of a session, in the state it was saved in."""
    twin = Twin(blocks=session.blocks)
    size = mujoco.mj_stateSize(twin.model, _STATE)
    if session.state.shape != (size,):
        raise FileFormatError(f"{source}: state of {session.state.size} values, the scene needs {size} (a session of another model?)")
    mujoco.mj_setState(twin.model, twin.data, session.state, _STATE)
    mujoco.mj_forward(twin.model, twin.data)
    return twin


def save_state(twin: Twin, blocks: tuple[Block, ...], q_cmd_rad: np.ndarray, held: Held | None) -> Session:
    """The session of a twin built from blocks, as it is now."""
    state = np.zeros(mujoco.mj_stateSize(twin.model, _STATE))
    mujoco.mj_getState(twin.model, twin.data, state, _STATE)
    return Session(tuple(blocks), state, np.asarray(q_cmd_rad, float).copy(), held)


# --- looking and clicking --------------------------------------------------------------------
@dataclass(frozen=True)
class Click:
    """A clicked pixel, the depth read there and its world point [m]."""

    u: float
    v: float
    depth_m: float
    xyz_m: np.ndarray

    def describe(self) -> str:
        x, y, z = self.xyz_m * 1e3
        return f"pixel ({self.u:g}, {self.v:g}) -> world ({x:.1f}, {y:.1f}, {z:.1f}) mm (depth {self.depth_m * 1e3:.0f} mm)"


def look(arm: Arm, camera: Camera, frames: int = LOOK_FRAMES) -> list[Frame]:
    """Frames of the board with the arm at home (out of the camera's way)."""
    q = arm.feedback().positions_rad[: len(ARM_JOINTS)]
    if np.max(np.abs(q - HOME_Q)) > HOME_TOL_RAD:
        go_home(arm, q)
        arm.wait(0.5)
    out = []
    for _ in range(frames):  # the Kinect delivers 30 frames per second
        arm.wait(FRAME_PERIOD_S)
        out.append(camera.grab())
    return out


def check_pixel(u: float, v: float) -> None:
    h, w = FRAME_SHAPE
    if not (math.isfinite(u) and math.isfinite(v) and 0 <= u <= w - 1 and 0 <= v <= h - 1):
        raise PerceptionError(f"pixel ({u:g}, {v:g}) is off the {w} x {h} image (u in 0..{w - 1}, v in 0..{h - 1})")


def click_point(detector: BlockDetector, frames: list[Frame], u: float, v: float) -> Click:
    """World point of RGB pixel (u, v) from the registered depth around it."""
    check_pixel(u, v)
    _, z_ir = fuse_frames(frames, detector.cal)
    z_rgb = detector.mapper.registered_depth_m(z_ir)
    ui, vi, r = int(round(u)), int(round(v)), CLICK_WINDOW_PX
    win = z_rgb[max(0, vi - r) : vi + r + 1, max(0, ui - r) : ui + r + 1]
    valid = win[np.isfinite(win)]
    if valid.size == 0:
        raise PerceptionError(
            f"pixel ({u:g}, {v:g}) has no valid depth (a shadow of the depth projector, or outside the depth "
            "camera's view): click where the depth image has data"
        )
    z = float(np.median(valid))
    return Click(u, v, z, detector.mapper.pixel_to_world(u, v, z))


def _obstacles(dets: list[Detection], skip: Detection | None = None) -> list[Obstacle]:
    return [Obstacle(float(d.xyz_m[0]), float(d.xyz_m[1]), float(d.xyz_m[2])) for d in dets if d is not skip]


def _xy_dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))


def _mm(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v * 1e3:.1f}" for v in p) + ") mm"


# --- grab and place --------------------------------------------------------------------------
def grab_at(arm: Arm, detector: BlockDetector, frames: list[Frame], click: Click, q_cmd: np.ndarray) -> tuple[Held, Detection, np.ndarray]:
    """Pick the detected block nearest the click and carry it home; returns what is held, the
    block as detected and the last commanded configuration. Raises PerceptionError when no
    block is near the click, PlanningError when it cannot be picked, GraspMissed."""
    dets = detector.detect(frames)
    if not dets:
        raise PerceptionError(f"no block detected on the board (clicked {_mm(click.xyz_m)})")
    target = min(dets, key=lambda d: _xy_dist(d.xyz_m, click.xyz_m))
    d = _xy_dist(target.xyz_m, click.xyz_m)
    if d > GRAB_RADIUS_M:
        raise PerceptionError(
            f"no block within {GRAB_RADIUS_M * 1e3:.0f} mm of the clicked point {_mm(click.xyz_m)}; nearest: the "
            f"{target.colour} block at {_mm(target.xyz_m)}, {d * 1e3:.0f} mm away"
        )
    centre = target.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2]
    # Face the block first (at home the arm is vertical: turning the base moves nothing over the
    # board). The planner solves IK nearest its start; from all-zero joints that can be the
    # branch reaching backwards over the base (blocks near the y axis), which sags off target.
    face = HOME_Q.copy()
    face[0] = math.atan2(target.xyz_m[1], target.xyz_m[0])
    if np.allclose(q_cmd, HOME_Q, atol=1e-6):
        q_cmd = run_waypoints(arm, [Waypoint("face the block", face)], q_start=q_cmd)
    try:  # the pick half of a plan that would put it back: any held grasp can be placed again
        plan = plan_pick_place(centre, target.yaw_rad, target.xyz_m - [0.0, 0.0, BLOCK_SIZE_M], q_cmd,
                               obstacles=_obstacles(dets, target))
    except PlanningError as e:
        raise PlanningError(f"cannot grab the {target.colour} block at {_mm(target.xyz_m)}: {e}") from e
    first, _ = split_plan(plan)
    q = run_waypoints(arm, first, q_start=q_cmd)
    return Held(target.colour, target.yaw_rad, plan.pick), target, go_home(arm, q)


def place_target(click: Click, dets: list[Detection]) -> tuple[np.ndarray, Detection | None]:
    """Where the held block's bottom face goes for a click: on the board at the clicked point,
    or centred on the block whose top was clicked. Raises PlanningError when the spot is taken."""
    p = click.xyz_m
    if p[2] > _ON_BOARD_M:
        under = [d for d in dets if _xy_dist(d.xyz_m, p) < BLOCK_SIZE_M / 2 * math.sqrt(2) and abs(d.xyz_m[2] - p[2]) < _ON_BOARD_M]
        if not under:
            raise PlanningError(
                f"the clicked point {_mm(p)} is {p[2] * 1e3:.0f} mm above the board but on no detected block's top: "
                "click the board or the top of a block"
            )
        d = min(under, key=lambda d: _xy_dist(d.xyz_m, p))
        return d.xyz_m.copy(), d
    bottom = np.array([p[0], p[1], 0.0])
    for d in dets:
        if _xy_dist(d.xyz_m, bottom) < BLOCK_SIZE_M:
            raise PlanningError(
                f"the clicked spot {_mm(bottom)} is taken: the {d.colour} block at {_mm(d.xyz_m)} is "
                f"{_xy_dist(d.xyz_m, bottom) * 1e3:.0f} mm away (a block needs {BLOCK_SIZE_M * 1e3:.1f} mm)"
            )
    return bottom, None


def plan_place(held: Held, bottom_m: np.ndarray, q_cmd: np.ndarray, obstacles: list[Obstacle]) -> list[Waypoint]:
    """Waypoints that put the held block down on bottom_m with the grasp it was picked with."""
    return _plan_place(held.grasp, held.pick_yaw_rad, bottom_m, q_cmd, obstacles=obstacles)


def place_at(arm: Arm, detector: BlockDetector, frames: list[Frame], click: Click, held: Held, q_cmd: np.ndarray) -> tuple[np.ndarray, Detection | None, np.ndarray]:
    """Put the held block down at the click and go home; returns the bottom-face centre used,
    the block it was stacked on (or None) and the last commanded configuration."""
    dets = detector.detect(frames)
    bottom, on = place_target(click, dets)
    try:
        wps = plan_place(held, bottom, q_cmd, _obstacles(dets))
    except PlanningError as e:
        raise PlanningError(f"cannot place the {held.colour} block at the clicked point: {e}") from e
    q = run_waypoints(arm, wps, q_start=q_cmd)
    return bottom, on, go_home(arm, retreat_up(arm, q))
