"""Looking at the board with the arm out of the camera's way, on any Arm backend.

The arm goes to the state machine's look pose (home, straight up). Its hand still hides a patch
of board near the base from the overhead camera; where that patch could hold a whole block, or a
block is seen only in part, a second look follows with the arm leaning away (the state machine's
second-look pose), in the base direction that leaves the least board hidden from both looks,
and the arm comes home again (no lean that would come near a block or stack seen is tried).
The views are merged; what stays hidden from every look is reported, so a block there is known
to be possible rather than silently missed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..arm.base import Arm
from ..camera.base import Camera, Frame
from ..perception.arm_mask import ArmSilhouette, Hidden
from ..perception.detect import BlockDetector, BoardPatch, Detection
from ..planning.pick_place import HOME_Q, Obstacle, Waypoint
from ..planning.transit import look_sweeps
from ..robot import ARM_JOINTS, LOWER_RAD, UPPER_RAD
from ..workcell import BLOCK_SIZE_M
from .skills import go_home, run_waypoints
from .state_machine import HOME_TOL_RAD, LEAN_MAX_TOP_M, LEAN_SHOULDER_RAD, grab_look, lean_pose

__all__ = ["Look", "LookSettings", "Looker", "View"]


@dataclass(frozen=True)
class LookSettings:
    #: Lean directions tried for the second look, every this much of the base's range [rad]
    #: (a block subtends ~15 deg of base angle at 150 mm: finer finds nothing new).
    base_step_rad: float = math.radians(15.0)
    #: A second-look detection this near one of the first is the same block [m] (under a
    #: block's side, so two touching blocks stay two).
    same_block_m: float = 0.6 * BLOCK_SIZE_M
    #: Leaning looks at most after the one from home (each hides a sector of its own: a ring
    #: of blocks close round the base can need two).
    max_leans: int = 2
    #: Wait after arriving at a look pose before the frames, for the arm's sway to die down [s].
    settle_s: float = 0.5


@dataclass
class Look:
    q_rad: np.ndarray  # all joints (JOINTS order) when the frames were taken
    frames: list[Frame]
    hidden: Hidden | None  # None: the arm's pose is unknown (no arm)


@dataclass
class View:
    blocks: list[Detection]  # seen whole in some look
    occluded: list[Detection]  # seen only in part in every look that saw them
    looks: list[Look] = field(default_factory=list)
    blocked: BoardPatch | None = None  # board hidden from every look (None: not known)


class Looker:
    """Takes the looks for one detector and camera; ``say`` is told each move before it starts."""

    def __init__(self, detector: BlockDetector, camera: Camera, frames: int = 1, *,
                 settings: LookSettings = LookSettings(), say: Callable[[str], None] = lambda _: None) -> None:
        self.detector, self.camera, self.frames = detector, camera, frames
        self.settings, self.say = settings, say
        self.silhouette = ArmSilhouette(detector.cal)

    def view(self, arm: Arm | None, park: bool = True) -> View:
        """Detections from the look pose (``park``) or where the arm stands; with ``park``, up to
        max_leans leaning looks while some block is seen only in part or the board hidden from
        every look could hold one, the arm home after each. ``arm`` None: one look, unmasked
        (the arm's pose is unknown)."""
        if arm is None:
            first = Look(np.full(7, np.nan), self._frames(None), None)
            dets = self.detector.detect(first.frames)
            return View([d for d in dets if not d.occluded], [d for d in dets if d.occluded], [first])
        if park:
            self._park(arm)
        first = self._look(arm)
        dets = self.detector.detect(first.frames, hidden=first.hidden)
        blocks, occluded = [d for d in dets if not d.occluded], [d for d in dets if d.occluded]
        view = View(blocks, occluded, [first])
        hidden_all = first.hidden.rgb.copy()  # hidden from every look so far
        for _ in range(self.settings.max_leans if park else 0):
            blocked = self.detector.hidden_board(hidden_all)
            if not (view.occluded or blocked.could_hide_block):
                break
            base = self._lean_direction(first.q_rad, hidden_all, view.occluded, view.blocks + view.occluded)
            if base is None:  # every lean would come near a block or stack seen
                break
            n = len(view.occluded)
            why = f"{n} block{'s' if n != 1 else ''} seen in part" if n else f"the arm hid {blocked.describe()}"
            self.say(f"look {len(view.looks) + 1} ({why}): leaning {math.degrees(LEAN_SHOULDER_RAD):.0f} deg "
                     f"at the shoulder, base {math.degrees(base):.0f} deg")
            q_lean = lean_pose(base)
            run_waypoints(arm, [Waypoint("look", q_lean)], q_start=HOME_Q)
            arm.wait(self.settings.settle_s)
            lean = self._look(arm)
            self.say("back home")
            go_home(arm, q_lean)
            view.looks.append(lean)
            more = self.detector.detect(lean.frames, hidden=lean.hidden)
            self._merge(view, [d for d in more if d.xyz_m[2] <= LEAN_MAX_TOP_M])
            hidden_all &= lean.hidden.rgb
        view.blocked = self.detector.hidden_board(hidden_all)
        return view

    # --- the steps --------------------------------------------------------------------------
    def _park(self, arm: Arm) -> None:
        q = arm.feedback().positions_rad[: len(ARM_JOINTS)]
        if np.max(np.abs(q - HOME_Q)) <= HOME_TOL_RAD:
            self.say("arm at home (the look pose): looking")
            return
        self.say(f"moving the arm home (straight up, the look pose) from {np.degrees(q).round(0).tolist()} deg")
        go_home(arm, q)
        arm.wait(self.settings.settle_s)

    def _frames(self, arm: Arm | None) -> list[Frame]:
        return grab_look(self.camera, self.frames, arm)

    def _look(self, arm: Arm) -> Look:
        frames = self._frames(arm)
        q = arm.feedback().positions_rad.copy()
        return Look(q, frames, self.silhouette.mask(q))

    def _lean_direction(self, q_rad: np.ndarray, hidden_all: np.ndarray, occluded: list[Detection],
                        seen: list[Detection]) -> float | None:
        """Of the base angles whose lean from home keeps clear of the blocks seen (None when
        none does), the one whose leaning silhouette (the model's, at the commanded joints)
        covers the least around the blocks seen in part, then leaves no spot a block could hide
        in from every look, then the least board hidden from every look."""
        columns = [Obstacle(float(d.xyz_m[0]), float(d.xyz_m[1]), float(d.xyz_m[2])) for d in seen]
        lo, hi = float(LOWER_RAD[0]), float(UPPER_RAD[0])
        n = max(1, int((hi - lo) / self.settings.base_step_rad))
        reach_px = BLOCK_SIZE_M * self.detector.px_per_m  # a block's side around its visible part
        h, w = hidden_all.shape
        vv, uu = np.ogrid[:h, :w]
        near_parts = [(uu - d.pixel[0]) ** 2 + (vv - d.pixel[1]) ** 2 <= reach_px**2 for d in occluded]
        scored = []
        for base in np.linspace(lo, hi, n + 1):
            if look_sweeps(lean_pose(float(base)), columns):
                continue
            q = q_rad.copy()
            q[: len(ARM_JOINTS)] = lean_pose(float(base))
            lean = self.silhouette.mask(q).rgb
            covers = sum(int(np.count_nonzero(lean & part)) for part in near_parts)
            both = self.detector.hidden_board(hidden_all & lean)
            scored.append((covers, both.could_hide_block, both.area_m2, abs(float(base)), float(base)))
        return min(scored)[-1] if scored else None

    def _merge(self, view: View, more: list[Detection]) -> None:
        """Second-look detections into the view: a block new to it, or seen whole where the
        first look saw it only in part."""
        near = self.settings.same_block_m

        def close(a: Detection, b: Detection) -> bool:
            return float(np.hypot(*(a.xyz_m[:2] - b.xyz_m[:2]))) < near

        for d in more:
            if any(close(d, o) for o in view.blocks):
                continue
            part = [o for o in view.occluded if close(d, o)]
            if d.occluded:
                if not part:
                    view.occluded.append(d)
                continue
            for o in part:
                view.occluded.remove(o)
            view.blocks.append(d)
