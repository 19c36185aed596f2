"""Event 2, wacky pick n' place: each pair's block from its source pocket into its target pocket,
turned to the target's yaw (REFERENCE.md 6.2).

The pockets' 10 mm walls leave 2 mm around the cube, so a plain pick and place does not do:

* The boards must stay above the walls. Every grasp is planned on a block centre raised by
  params.grip_raise_m, which lifts the whole grasp (the boards grip the cube's upper part); the block
  then hangs that much lower in the hand than the planner thinks. The policy plans each move
  itself first (the planner is a pure function of what the state machine will give it) and
  moves the place target against the offset, so the cube itself lands on the pocket's centre.
  Only level plans are made, where the offset stays vertical: a place grasp turned a quarter
  about the closing axis from the pick (a tilted pick, a near-horizontal place) turns it
  sideways, and the cube, held above its centre in a horizontal hand, swings about the
  closing axis. Near the edge of reach the planner offers such a place exactly where the
  level one runs out; aiming against it flipped the plan back and put cubes on the walls.
  Where the first release height has no level plan, a lower one is tried (the wrist is then
  nearer the shoulder).
* The arm's own errors (sag under load, mostly) are a few mm where the pocket allows 2: a
  cube carried from afar landed on a wall about half the time. So each block is first set
  down beside its target, at the target's yaw (a verified move of its own), and goes into the
  pocket from there: pick and place then share nearly one arm pose and its errors cancel.
  After a miss the block goes out beside the pocket and in again, aimed against the miss
  (policies/pocket_aim.py).
  On the way down into a pocket the servos lag their goals sideways, so the cube would come
  down on a wall's edge; skills.hold_at takes the lag out at the bottom, before the boards
  open.
  A block that keeps missing waits for the others, and is given up after params.max_misses tries.
* A pocket's pose comes from the camera when frames are given to ``observe`` (see
  perception/pockets.py); until then, from the briefing (where staff were told to put it).

Moves the planner can only make through a re-grasp are likewise split in two verified moves
(aside, then on), each from a fresh detection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..camera.base import Frame
from ..control.state_machine import NeedAnotherLook, PickPlace, Policy
from ..errors import PlanningError
from ..perception.detect import BlockDetector, Detection, yaw_apart_rad
from ..perception.pockets import Pocket, match_pockets, pockets_in_frames
from ..planning.pick_place import HOME_Q, Obstacle, plan_pick_place
from ..rehearsal.types import Briefing, Fixture
from ..workcell import BLOCK_SIZE_M, POCKET_HEIGHT_M, POCKET_OUTER_HALF_M, POCKET_WALL_M
from .pocket_aim import PocketAim, PocketAimParams
from .spots import free_spots

__all__ = ["WackyPickNPlace", "WackyParams"]


@dataclass(frozen=True)
class WackyParams:
    """WackyPickNPlace's tunables."""

    #: Grasps are planned this far above the block's centre [m]: the boards' lower edge then
    #: stays ~17 mm above the board (planning/grasps.py: 7 mm at a plain grasp), over the 10 mm
    #: walls with room for the arm's ~5 mm sag at full reach.
    grip_raise_m: float = 0.010
    #: A place into a pocket is planned no lower than this above the board [m] (the boards' edge
    #: 10 mm above that, so 18 mm up), even when the cube hangs level with the planner's idea.
    min_place_raise_m: float = 0.008
    #: Pockets are obstacles this much higher than their walls [m]: a carried cube arrived low
    #: enough at a pocket to catch its walls on the way in, the arm sagging under it.
    wall_margin_m: float = 0.015
    #: A place into a pocket releases the cube this much higher than a plain place [m]: the arm
    #: ends lower than planned at long reach and a cube pressed onto a wall tips.
    pocket_release_m: float = 0.005
    #: A block counts as in its pocket, as the camera sees it, within this [m] ...
    in_pocket_m: float = 0.0035
    #: ... and this [rad] (the scorer allows 5 mm and 5 deg; a block resting on a wall is off by more).
    in_pocket_yaw_rad: float = math.radians(4.0)
    #: A block set aside counts as there within this of the spot [m]: well inside a block side.
    aside_tol_m: float = 0.025
    #: A block farther than this from its target is first set down beside it [m]: nearer, the
    #: move into the pocket starts from nearly the pose it ends in.
    near_target_m: float = 0.085
    #: Staging spots are this far from the pocket's centre [m] (a pocket's corner is 34 mm out,
    #: a cube's 27 mm) ...
    stage_m: float = 0.068
    #: ... every this many degrees round it [deg] ...
    stage_step_deg: float = 15.0
    #: ... within these distances of the base [m] (the generator's pockets reach 220 mm) ...
    stage_radii_m: tuple[float, float] = (0.10, 0.23)
    #: ... and the least tilted of the first this many that work is taken.
    stage_candidates: int = 6
    #: A measured pocket is taken for the briefed one within this [m]: the staff's placing error.
    match_m: float = 0.020
    #: A detection this close (xy) to the moving block is that block [m].
    same_block_m: float = 0.010
    #: Where each pocket's next try is aimed, learned from its misses (policies/pocket_aim.py).
    pocket_aim: PocketAimParams = PocketAimParams()
    #: A pair whose block missed its pocket this many times waits until the others are done ...
    defer_after_misses: int = 2
    #: ... and after this many misses, or max_moves moves planned for it, it is given up (the
    #: state machine's retry count restarts at every verified move, and setting a block down
    #: beside its pocket is one; a pair takes two moves, and two more per miss).
    max_misses: int = 5
    max_moves: int = 14
    #: A plan is level when it moves the hanging cube's centre at most this far sideways from
    #: where the planner puts it [m] (a face-down landing allows 5 deg: 0.9 mm at grip_raise_m).
    level_off_m: float = 0.0015
    #: A place target counts as a fixed point of plan-and-correct within this [m] ...
    fixed_point_m: float = 2e-4
    #: ... reached in at most this many plans.
    shift_iterations: int = 4
    #: A place into a pocket with no level plan is tried released this much lower, in turn [m]:
    #: lower, the wrist is nearer the shoulder and a pocket at the edge of reach gets the place
    #: at the pick's tilt (the cube is then 2-8 mm inside the walls when let go).
    lower_release_m: tuple[float, ...] = (0.0, 0.002, 0.004, 0.006)
    #: Re-grasp spots (a move that needs one is two moves here, via a spot): rings a
    #: straight-down grasp reaches [m] ...
    aside_radii_m: tuple[float, ...] = (0.16, 0.22)
    #: ... with no detection or pocket within this, room for the open hand [m].
    aside_clear_m: float = 0.065


class WackyPickNPlace(Policy):
    """Three pairs: the pair's colour goes from wherever it is seen into its target pocket."""

    def __init__(self, briefing: Briefing, params: WackyParams = WackyParams()) -> None:
        self.params = params
        self.targets: dict[int, Fixture] = {f.pair: f for f in briefing.fixtures if f.role == "target"}
        missing = sorted(set(briefing.pair_colours) ^ set(self.targets))
        if not self.targets or missing:
            raise PlanningError(f"the briefing needs a target pocket and a colour per pair (pairs without both: {missing})")
        self.colours = dict(briefing.pair_colours)
        self.fixtures = tuple(briefing.fixtures)
        #: Pocket name -> (x, y) [m], yaw [rad]: the briefing's until measured.
        self.pockets = {f.name: (np.array([f.x_m, f.y_m]), f.yaw_rad) for f in self.fixtures}
        self.measured: dict[str, Pocket] = {}
        self._aside: PickPlace | None = None
        self._aim = {pair: PocketAim(params.pocket_aim) for pair in self.targets}  # learnt from misses
        self._restage: set[int] = set()  # pairs whose last try missed: out to the side again first
        self._misses = {pair: 0 for pair in self.targets}  # tries into the pocket that missed
        self._moves = {pair: 0 for pair in self.targets}  # moves planned (into the pocket, beside it)

    # --- the camera's view of the pockets -------------------------------------------------
    def observe(self, frames: list[Frame], detector: BlockDetector) -> None:
        """Measure the pockets in the first look's frames (all targets empty then)."""
        if self.measured:
            return
        seen = pockets_in_frames(frames, detector, wall_height_m=POCKET_HEIGHT_M,
                                 outer_side_m=2 * POCKET_OUTER_HALF_M, wall_m=POCKET_WALL_M)
        briefed = {n: xy for n, (xy, _) in self.pockets.items()}
        self.measured = match_pockets(briefed, seen, self.params.match_m) if seen else {}
        for name, p in self.measured.items():
            self.pockets[name] = (p.xy_m.copy(), p.yaw_rad)

    def _target(self, pair: int) -> tuple[np.ndarray, float]:
        return self.pockets[self.targets[pair].name]

    # --- Policy ---------------------------------------------------------------------------
    def _in_target(self, pair: int, d: Detection) -> bool:
        xy, yaw = self._target(pair)
        p = self.params
        return (d.level == 0 and abs(float(d.xyz_m[2]) - BLOCK_SIZE_M) < p.pocket_aim.flat_tol_m
                and float(np.hypot(*(d.xyz_m[:2] - xy))) < p.in_pocket_m and yaw_apart_rad(d.yaw_rad, yaw) < p.in_pocket_yaw_rad)

    def next_action(self, seen: list[Detection], final: bool = False) -> PickPlace | None:
        todo, unseen = [], []
        for pair in sorted(self.targets):
            d = max((d for d in seen if d.colour == self.colours[pair]), key=lambda d: d.confidence, default=None)
            if d is None:
                unseen.append(self.colours[pair])
            elif not self._in_target(pair, d):
                todo.append((pair, d))
        if unseen:
            if not final:
                raise NeedAnotherLook(f"no {'/'.join(unseen)} block in view")
            raise PlanningError(f"the {'/'.join(unseen)} block(s) are nowhere to be seen")
        if not todo:
            return None
        if all(self._given_up(pair) for pair, _ in todo):
            raise PlanningError("gave up on " + ", ".join(
                f"the {d.colour} block ({self._misses[pair]} misses of its pocket in {self._moves[pair]} moves)" for pair, d in todo))
        errors: list[str] = []
        # Nearest its pocket first; a pair that keeps missing waits for the others.
        live = [t for t in todo if not self._given_up(t[0])]
        for pair, d in sorted(live, key=lambda t: (self._misses[t[0]] >= self.params.defer_after_misses,
                                                   float(np.hypot(*(t[1].xyz_m[:2] - self._target(t[0])[0]))))):
            move = self._next_move(pair, d, seen, errors)
            if move is not None:
                self._moves[pair] += 1
                return move
        pair, d = live[0]
        self._moves[pair] += 1
        return self._set_aside(pair, d, seen, "; ".join(errors))

    def _next_move(self, pair: int, d: Detection, seen: list[Detection], errors: list[str]) -> PickPlace | None:
        """Into the pocket when near it (and not just missed), else beside it first; None, with
        the reasons added to errors, when neither can be planned."""
        near = (pair not in self._restage
                and float(np.hypot(*(d.xyz_m[:2] - self._target(pair)[0]))) <= self.params.near_target_m)
        if near:
            try:
                return self._into_pocket(pair, d, seen)
            except PlanningError as e:  # no level move from here: set it down beside again
                errors.append(f"{d.colour}: {e}")
        staged = self._stage(pair, d, seen)
        if staged is not None or near:
            return staged
        try:
            return self._into_pocket(pair, d, seen)
        except PlanningError as e:
            errors.append(f"{d.colour}: {e}")
        return None

    def _given_up(self, pair: int) -> bool:
        return self._misses[pair] >= self.params.max_misses or self._moves[pair] >= self.params.max_moves

    def verify(self, action: PickPlace, seen: list[Detection]) -> bool:
        near = [d for d in seen if d.colour == action.block.colour]
        if action is self._aside:
            spot = action.place_bottom_m[:2]
            return any(d.level == 0 and float(np.hypot(*(d.xyz_m[:2] - spot))) < self.params.aside_tol_m for d in near)
        pair = next(p for p, c in self.colours.items() if c == action.block.colour)
        if any(self._in_target(pair, d) for d in near):
            return True
        xy, _ = self._target(pair)
        self._restage.add(pair)
        self._misses[pair] += 1
        if near:  # aim the next try against the miss
            self._aim[pair].missed(max(near, key=lambda d: d.confidence).xyz_m, xy)
        return False

    def completed(self, action: PickPlace, seen: list[Detection]) -> None:
        if action is self._aside:
            self._restage.discard(next(p for p, c in self.colours.items() if c == action.block.colour))
        self._aside = None

    def obstacles(self, seen: list[Detection], moving: Detection) -> list[Obstacle]:
        """Other blocks (their tops) and every pocket's walls (with a margin)."""
        out = [Obstacle(float(d.xyz_m[0]), float(d.xyz_m[1]), float(d.xyz_m[2])) for d in seen
               if not (d.colour == moving.colour
                       and float(np.hypot(*(d.xyz_m[:2] - moving.xyz_m[:2]))) < self.params.same_block_m)]
        top = POCKET_HEIGHT_M + self.params.wall_margin_m
        return out + [Obstacle(float(xy[0]), float(xy[1]), top) for xy, _ in self.pockets.values()]

    def regrasp_spots(self, seen: list[Detection]) -> list[np.ndarray]:
        return []  # a re-grasp is two moves of its own here (_set_aside)

    # --- moves ----------------------------------------------------------------------------
    def _move(self, d: Detection, xy: np.ndarray, yaw: float | None, seen: list[Detection], label: str,
              floor_m: float = 0.0, lift_m: float = 0.0, lower_m: tuple[float, ...] = (0.0,),
              into_pocket: bool = False) -> PickPlace:
        """A PickPlace whose cube lands on xy, released lift_m higher than a plain place: the
        grasp raised by params.grip_raise_m, the target moved against the offset that the planned
        grasps turn the hanging cube by, and planned no lower than floor_m. The state machine
        plans again from that target, so it must be a fixed point (the plan made for it
        shifts the cube by what the target allows for), and the plan must be level (see the
        module's docstring). Where the first release height has none, it is tried lower by
        each of ``lower_m``. ``into_pocket``: the policy's pocket aim is the place's only
        correction (the machine's landing correction neither moves it nor learns from it).
        Raises PlanningError when no direct, level, settled plan exists."""
        held = replace(d, xyz_m=d.xyz_m + [0.0, 0.0, self.params.grip_raise_m])
        obstacles = self.obstacles(seen, held)
        why = ""
        for lower in lower_m:
            goal = np.array([xy[0], xy[1], max(floor_m, lift_m - lower + self.params.grip_raise_m)])
            for _ in range(self.params.shift_iterations):
                plan = plan_pick_place(held.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2], held.yaw_rad, goal, HOME_Q,
                                       place_yaw_rad=yaw, obstacles=obstacles)
                R_pick, R_place = plan.pick.T_world_tcp[:3, :3], plan.place.T_world_tcp[:3, :3]
                off = R_place @ R_pick.T @ np.array([0.0, 0.0, -self.params.grip_raise_m])  # true - planned cube centre
                new = np.array([xy[0] - off[0], xy[1] - off[1], max(floor_m, lift_m - lower - off[2])])
                if float(np.hypot(*off[:2])) > self.params.level_off_m:
                    why = (f"the plan places with the hand turned (pick tilt {math.degrees(plan.pick.tilt_rad):.0f} deg, "
                           f"place tilt {math.degrees(plan.place.tilt_rad):.0f} deg)")
                    break
                if np.linalg.norm(new - goal) < self.params.fixed_point_m:
                    self.last_plan = plan  # what the state machine will plan for this move
                    return PickPlace(held, goal, yaw, label, landing_correction=not into_pocket)
                goal = new
            else:
                why = "the place target does not settle"
        raise PlanningError(f"no level move of the {d.colour} block to ({xy[0] * 1e3:.0f}, {xy[1] * 1e3:.0f}) mm: {why}")

    def _into_pocket(self, pair: int, d: Detection, seen: list[Detection]) -> PickPlace:
        xy, yaw = self._target(pair)
        xy = xy + self._aim[pair].offset
        name = self.targets[pair].name
        src = "measured" if name in self.measured else "briefed"
        return self._move(d, xy, yaw, seen, f"{d.colour} into {name} ({xy[0] * 1e3:.0f}, {xy[1] * 1e3:.0f}) mm, "
                          f"{math.degrees(yaw):.0f} deg ({src})", self.params.min_place_raise_m,
                          self.params.pocket_release_m, self.params.lower_release_m, into_pocket=True)

    def _stage(self, pair: int, d: Detection, seen: list[Detection]) -> PickPlace | None:
        """Set the block down beside its target first, turned to the target's yaw: the move into
        the pocket then starts from nearly the arm pose it ends in, and the arm's pose-dependent
        errors (its sag, mostly) cancel between the pick and the place. None when no spot
        beside the target is free, reachable and has a level move on into the pocket."""
        xy_t, yaw_t = self._target(pair)
        others = [o.xyz_m[:2] for o in seen if o is not d] + [xy for xy, _ in self.pockets.values()]
        r_t = float(np.hypot(*xy_t))
        spots = []
        par = self.params
        for a in np.radians(np.arange(0.0, 360.0, par.stage_step_deg)):
            p = xy_t + par.stage_m * np.array([math.cos(a), math.sin(a)])
            r = float(np.hypot(*p))
            if (par.stage_radii_m[0] <= r <= par.stage_radii_m[1]
                    and all(np.hypot(*(p - o)) >= par.stage_m - 1e-9 for o in others)):
                spots.append((abs(r - r_t), float(np.hypot(*(p - d.xyz_m[:2]))), p))
        best: tuple[float, PickPlace] | None = None
        tried = 0
        for _, _, p in sorted(spots, key=lambda t: (round(t[0], 2), t[1])):
            try:
                move = self._move(d, p, yaw_t, seen, f"{d.colour} beside {self.targets[pair].name}, to "
                                  f"({p[0] * 1e3:.0f}, {p[1] * 1e3:.0f}) mm at the pocket's yaw")
            except PlanningError:
                continue
            # Tilted grasps land less accurately and have wedged the hand: the least tilted of
            # the first few spots that work, and from which a level move into the pocket exists.
            tilt = max(self.last_plan.pick.tilt_rad, self.last_plan.place.tilt_rad)
            landed = replace(d, xyz_m=np.array([p[0], p[1], BLOCK_SIZE_M]), yaw_rad=yaw_t % (math.pi / 2))
            try:
                self._into_pocket(pair, landed, [landed if s is d else s for s in seen])
            except PlanningError:
                continue
            if best is None or tilt < best[0] - 1e-6:
                best = (tilt, move)
            tried += 1
            if tilt < 1e-6 or tried >= self.params.stage_candidates:
                break
        if best is None:
            return None
        self._aside = best[1]
        return self._aside

    def _set_aside(self, pair: int, d: Detection, seen: list[Detection], why: str) -> PickPlace:
        """No direct move into the pocket: put the block down first where it can go on from."""
        avoid = [np.array([xy[0], xy[1], 0.0]) for xy, _ in self.pockets.values()]
        spots = sorted(free_spots(seen, avoid, radii_m=self.params.aside_radii_m, clear_m=self.params.aside_clear_m),
                       key=lambda p: float(np.hypot(*(p[:2] - d.xyz_m[:2]))))
        xy_t, yaw_t = self._target(pair)
        for spot in spots:
            for yaw_at in (math.atan2(spot[1], spot[0]), None):
                try:
                    first = self._move(d, spot[:2], yaw_at, seen, f"{d.colour} aside to "
                                       f"({spot[0] * 1e3:.0f}, {spot[1] * 1e3:.0f}) mm (no direct move: re-grasp)")
                    landed = replace(d, xyz_m=np.array([spot[0], spot[1], BLOCK_SIZE_M]),
                                     yaw_rad=yaw_at % (math.pi / 2) if yaw_at is not None else d.yaw_rad)
                    self._into_pocket(pair, landed, [landed if s is d else s for s in seen])
                except PlanningError:
                    continue
                self._aside = first
                return first
        raise PlanningError(f"no move of the {d.colour} block into its pocket, directly ({why}) or via any free spot")
