"""A plug-in controller for pick n' stack, written only against rexarm_sim's public API:

    rexarm rehearse tasks/pick_n_stack.toml --controller examples/controller/pick_n_stack.py:control

It looks from home, finds the red, green and blue blocks, and stacks them one by one on a free
spot of the left half: a grasp found by IK (straight down if reachable, else tilted), a joint
move above the block, a straight line down, close, up, the same at the stack, then a fresh look
to check the block is on top. The same function drives the real arm with --backend hw.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from rexarm_sim import Arm, fk, ik
from rexarm_sim.camera.base import Camera
from rexarm_sim.control.follow import follow
from rexarm_sim.errors import UnreachableError
from rexarm_sim.perception import BlockDetector, Detection
from rexarm_sim.planning.grasps import grasp_pose
from rexarm_sim.rehearsal.controller import TaskInfo
from rexarm_sim.trajectory import plan_line, plan_segment
from rexarm_sim.workcell import BLOCK_SIZE_M

COLOURS = ("red", "green", "blue")
HOME_Q = np.zeros(6)  # straight up: out of the camera's view


@dataclass(frozen=True)
class Tunables:
    """The controller's numbers, in one place: [rad/s], [m/s], [m], [deg], [s]."""

    transit_rad_s: float = 2.5  # joint moves between poses above the board
    line_m_s: float = 0.12  # straight lines down to a block and back up
    slow_rad_s: float = 0.8  # ... or a slow joint move where no straight line stays on one IK branch
    above_m: tuple[float, ...] = (0.07, 0.05, 0.035)  # approach heights above a grasp or place, highest first
    tilts_deg: tuple[float, ...] = (0, 15, 30, 45, 60)  # grasp tilts, straight down first
    stack_spots_m: tuple[tuple[float, float], ...] = ((-0.13, 0.0), (-0.13, 0.05), (-0.13, -0.05), (-0.16, 0.0))
    grip_s: float = 1.0  # time for the gripper to close or open
    settle_s: float = 0.3  # time for the arm to come to rest before a look
    free_m: float = 0.07  # a stack spot keeps this far from every other block seen
    on_top_m: float = 0.02  # a top seen this close to the stack spot is the stack's
    boards_half_m: float = 0.042  # the open boards reach this far from the tcp along the closing axis
    drop_m: float = 0.003  # the block is let go this far above where it lands
    inward_within_m: float = 0.13  # blocks closer to the base may be gripped leaning towards it
    lean_deg: float = 40.0  # the shoulder's lean for a second look (the hand at home hides the centre)


TUNE = Tunables()


def _facing(x: float, y: float) -> np.ndarray:
    """An IK reference with the base turned towards (x, y): the arm reaches forwards."""
    return np.array([math.atan2(y, x), 0.0, 0.0, 0.0, 0.0, 0.0])


def _nearest(T: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return ik(T, q_ref)[0]


def _above(T: np.ndarray, dz: float) -> np.ndarray:
    U = T.copy()
    U[2, 3] += dz
    return U


def _upright(xyz: np.ndarray, yaw: float) -> np.ndarray:
    """A block's pose standing upright at its centre xyz, turned by yaw."""
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = xyz
    return T


def _reach(T: np.ndarray):
    """(q at T, q above T, how far above), solved facing T; the highest approach the arm
    reaches (a stack's top is near the top of the workspace); None where there is none."""
    try:
        q = _nearest(T, _facing(T[0, 3], T[1, 3]))
    except UnreachableError:
        return None
    for dz in TUNE.above_m:
        try:
            return q, _nearest(_above(T, dz), q), dz
        except UnreachableError:
            continue
    return None


def _grasp(block: Detection, seen: list[Detection]):
    """The first reachable grasp, straight down first, on a pair of faces whose open boards
    (84 mm across) keep clear of the other blocks: (T_tcp, q, q above)."""
    centre = block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2]
    others = [d.xyz_m[:2] - centre[:2] for d in seen if d is not block]
    near_base = math.hypot(*centre[:2]) < TUNE.inward_within_m
    for tilt in TUNE.tilts_deg:
        for closing in (block.yaw_rad, block.yaw_rad + math.pi / 2):
            axis = np.array([math.cos(closing), math.sin(closing)])
            if any(
                abs(v @ axis) < TUNE.boards_half_m + BLOCK_SIZE_M and abs(v @ [-axis[1], axis[0]]) < BLOCK_SIZE_M
                for v in others
            ):
                continue  # a neighbour stands where a board would come down
            for outward in (
                (True, False) if near_base and tilt else (True,)
            ):  # close in: lean towards the base
                T = grasp_pose(centre, math.radians(tilt), closing, outward)
                got = _reach(T)
                if got is not None:
                    return (T, *got)  # T, q, q above, how far above
    return None


def _move(arm: Arm, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    follow(arm, plan_segment(q_from, q_to, TUNE.transit_rad_s))
    return q_to


def _line(arm: Arm, q_from: np.ndarray, T_to: np.ndarray) -> np.ndarray:
    """A straight tcp line, or a slow joint move where the line leaves the IK branch."""
    try:
        traj = plan_line(fk(q_from), T_to, q_from, TUNE.line_m_s, _nearest)
    except UnreachableError:
        traj = plan_segment(q_from, _nearest(T_to, q_from), TUNE.slow_rad_s)
    follow(arm, traj)
    return traj.q_rad[-1]


def _look(arm: Arm, camera: Camera, detector: BlockDetector, frames: int = 3) -> list[Detection]:
    shots = []
    for _ in range(frames):
        arm.wait(1 / 30)  # the Kinect's frame period
        shots.append(camera.grab())
    return detector.detect(shots)


def _plan(block: Detection, seen: list[Detection], spot: np.ndarray, level: int):
    """(T_pick, q above it, T_place, q above it) moving ``block`` onto ``spot`` at ``level``,
    or None where no grasp reaches both ends."""
    grasp = _grasp(block, seen)
    if grasp is None:
        return None
    T_pick, _, q_pick_up, pick_dz = grasp
    # The block keeps its pose in the hand: it lands upright where the hand is its pick pose
    # carried to an upright block on the stack, turned by any yaw the arm reaches.
    T_hand_block = np.linalg.inv(T_pick) @ _upright(block.xyz_m - [0.0, 0.0, BLOCK_SIZE_M / 2], block.yaw_rad)
    target = np.array([spot[0], spot[1], (level + 0.5) * BLOCK_SIZE_M + TUNE.drop_m])
    radial = math.atan2(spot[1], spot[0])
    for k in range(24):
        T_place = _upright(target, radial + math.radians(15 * ((k + 1) // 2) * (-1) ** k)) @ np.linalg.inv(
            T_hand_block
        )
        place = _reach(T_place)
        if place is not None:
            return T_pick, q_pick_up, pick_dz, T_place, place[1], place[2]
    return None


def _choose(
    todo: list[Detection], seen: list[Detection], level: int, spots
) -> tuple[np.ndarray, list[Detection]]:
    """A stack spot and an order of the blocks in which every move has a plan (a block that
    needs a tilted grasp may reach the stack's bottom but not its top)."""
    for spot in spots:
        for order in itertools.permutations(sorted(todo, key=lambda d: math.hypot(*d.xyz_m[:2]))):
            if all(_plan(d, seen, spot, level + k) is not None for k, d in enumerate(order)):
                return spot, list(order)
    raise RuntimeError(
        f"no stack spot and order of {', '.join(d.colour for d in todo)} with a plan for every move"
    )


def _move_block(arm: Arm, q: np.ndarray, plan) -> np.ndarray:
    """Carry out a plan of _plan; returns the arm's configuration (home)."""
    T_pick, q_pick_up, pick_dz, T_place, q_place_up, place_dz = plan
    arm.open_gripper()
    q = _move(arm, q, q_pick_up)
    q = _line(arm, q, T_pick)
    arm.close_gripper()
    arm.wait(TUNE.grip_s)
    q = _line(arm, q, _above(T_pick, pick_dz))
    q = _move(arm, q, q_place_up)
    q = _line(arm, q, T_place)
    arm.open_gripper()
    arm.wait(TUNE.grip_s)
    q = _line(arm, q, _above(T_place, place_dz))
    return _move(arm, q, HOME_Q)


def _look_around(arm: Arm, camera: Camera, detector: BlockDetector, visible: int) -> list[Detection]:
    """A look from home; when fewer than ``visible`` of the colours are seen, a second one with
    the arm leaning away from the blocks seen (the hand at home hides the board round the
    base), merged. (A stack shows only its top: the blocks under it are not missing.)"""
    seen = _look(arm, camera, detector)
    if len({d.colour for d in seen} & set(COLOURS)) >= visible:
        return seen
    xy = np.mean([d.xyz_m[:2] for d in seen], axis=0) if seen else np.array([1.0, 0.0])
    q_lean = np.array([math.atan2(-xy[1], -xy[0]), math.radians(TUNE.lean_deg), 0.0, 0.0, 0.0, 0.0])
    _move(arm, HOME_Q, q_lean)
    arm.wait(TUNE.settle_s)
    more = _look(arm, camera, detector)
    _move(arm, q_lean, HOME_Q)
    return seen + [
        d
        for d in more
        if d.xyz_m[2] < 0.12 and all(math.hypot(*(d.xyz_m[:2] - o.xyz_m[:2])) > 0.025 for o in seen)
    ]


def control(arm: Arm, camera: Camera, task: TaskInfo) -> None:
    detector = BlockDetector(task.calibration)
    q = _move(arm, arm.feedback().positions_rad[:6], HOME_Q)
    seen = _look_around(arm, camera, detector, len(COLOURS))
    spots = [
        np.array(xy)
        for xy in TUNE.stack_spots_m
        if all(math.hypot(d.xyz_m[0] - xy[0], d.xyz_m[1] - xy[1]) > TUNE.free_m for d in seen)
    ]
    level, tries = 0, 0
    while level < len(COLOURS):
        todo = [
            d
            for d in seen
            if d.colour in COLOURS and all(math.hypot(*(d.xyz_m[:2] - p)) > TUNE.on_top_m for p in spots[:1])
        ]
        if len(todo) < len(COLOURS) - level:
            raise RuntimeError(f"{len(COLOURS) - level - len(todo)} block(s) not in view")
        spot, order = _choose(todo, seen, level, spots)
        spots = [spot]  # from now on the stack stays where it is
        q = _move_block(arm, q, _plan(order[0], seen, spot, level))
        seen = _look_around(arm, camera, detector, len(COLOURS) - level)
        top = max(
            (d for d in seen if math.hypot(*(d.xyz_m[:2] - spot)) < TUNE.on_top_m),
            key=lambda d: d.level,
            default=None,
        )
        if top is not None and top.colour == order[0].colour and top.level == level:
            level, tries = level + 1, 0
        elif (tries := tries + 1) > 2:
            raise RuntimeError(f"the {order[0].colour} block did not land on the stack after 3 tries")
