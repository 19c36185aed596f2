"""Line 'em up's line: the policy's tunables, the slots along a straight line and the corridor
kept free around it, and the choice of the line from the first look."""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from ..perception.detect import Detection
from ..workcell import BLOCK_SIZE_M, COLOUR_NAMES

__all__ = ["ORDER", "Line", "LineEmUpParams", "choose_line", "misfits", "side_aim"]

#: The handout's order along the line: black, red, orange, yellow, green, blue, violet, pink.
ORDER = COLOUR_NAMES


@dataclass(frozen=True)
class LineEmUpParams:
    """LineEmUp's tunables."""

    #: Gap between neighbours' faces [m]: the handout allows 10 mm. Less, and a block set down
    #: between two neighbours (the open boards a little wider than the block, the hand tilted far
    #: out) now and then knocks one of them.
    gap_m: float = 0.006
    #: Distances of the line from the base tried [m]: every slot within 200 mm, where
    #: straight-down grasps reach ...
    line_dist_m: tuple[float, ...] = (0.115, 0.12, 0.125)
    #: ... and the directions of its normal [rad].
    line_normals_rad: tuple[float, ...] = tuple(np.radians(np.arange(0.0, 360.0, 5.0)))
    #: The corridor kept free around the line: half its width (the open boards reach 34 mm from a
    #: held block's centre, plus half a turned block beside them) [m] ...
    corridor_half_m: float = 0.062
    #: ... and how far past the end slots [m].
    corridor_end_m: float = 0.045
    #: A block goes to its slot, moved (along the line) to within this band of gaps to each placed
    #: neighbour's faces where one position does for both (else half-way between them): a
    #: neighbour seen off its slot does not widen the gap, and a landing ~1 mm off keeps it under
    #: max_gap_m [m].
    gap_band_m: tuple[float, float] = (0.005, 0.0065)
    #: A block this close (xy) to a slot stands on it [m]: well inside a block side.
    on_slot_m: float = 0.025
    #: It counts as placed within this of the line [m] (the handout allows 10 mm off one straight
    #: line; a landing block closing across the line now and then slides 5-7 mm across it, and
    #: taking it out again disturbs its neighbours) ...
    place_tol_m: float = 0.0075
    #: ... and within this of its slot along the line [m].
    along_tol_m: float = 0.006
    #: Neighbours' faces further apart than this, as the camera sees them, are not both placed:
    #: the handout allows 10 mm, and the camera reads the gap between two neighbours to under a
    #: millimetre (their errors are alike); less, and a block between two placed neighbours must
    #: land within ~2 mm of its target, which a randomised arm misses again and again [m] ...
    max_gap_m: float = 0.009
    #: ... nor nearer than this: the boards are 40 mm wide, 1.2 mm past a square block's faces
    #: on either side, and a pick of one of two touching blocks drags the other along [m].
    min_gap_m: float = 0.0025
    #: Placed blocks with empty slots between them leave room to fill them with every gap
    #: within min_gap_m .. max_gap_m and this to spare: a block lands ~1 mm off its target [m].
    fill_margin_m: float = 0.001
    #: A block picked in the line with a neighbour's face nearer than this is aimed away from
    #: it, so that the boards' overhang clears it (the planner sets it down as it is held) [m] ...
    pick_side_clear_m: float = 0.004
    #: ... by at most this [m].
    max_side_aim_m: float = 0.003
    #: A face cut by what the arm hides has hidden points this close to its centre as seen (less
    #: than hidden_clear_m: a block in a slot is never taken for one) [m].
    cut_face_near_m: float = 0.028
    #: Every slot's centre keeps this far (xy) from the board points the camera cannot see with
    #: the arm at home: a block's half diagonal plus a margin [m].
    hidden_clear_m: float = 0.03
    #: A detection this close (xy) to an aside spot is the block put there [m].
    on_spot_m: float = 0.025
    #: Aside spots: rings a straight-down grasp reaches [m] ...
    aside_radii_m: tuple[float, ...] = (0.13, 0.155, 0.18)
    #: ... with no detection or slot within this, room for the open hand [m].
    aside_clear_m: float = 0.065
    #: A move aside tries the nearest this many spots (each costs a plan).
    aside_tries: int = 6
    #: A block set down turned tries the nearest this many spots, each at every turn_yaws_rad.
    turn_tries: int = 4
    #: A pick the planner would reach only by its last resort, a transit from home straight to the
    #: pre-grasp pose that nothing checks for sweeps (far out, on a tall stack), swings the open
    #: hand into the stack. Aimed this much nearer the base, the same pick gets a checked
    #: approach [m].
    pick_shifts_m: tuple[float, ...] = (0.0, 0.004, 0.008)
    #: A block whose pick would bring the open boards down on a neighbour (the planner's choice,
    #: by least joint motion; in the line: closing along it) is aimed at these few degrees off its
    #: yaw, which tips the choice the other way; the closing boards turn the block square to
    #: them [rad].
    pick_yaw_nudges_rad: tuple[float, ...] = tuple(np.radians((4.0, -4.0, 8.0, -8.0)))
    #: The open boards reach this far past a block side along their closing axis [m] (they stand
    #: 7-15 mm beyond the block's faces).
    boards_reach_m: float = 0.02
    #: A detection this close (xy) to a move's aim is the block it moves [m].
    same_place_m: float = 0.015
    #: A block goes aside when no other move is left (or as the neighbour of one that open boards
    #: cannot reach) at most this often.
    rescues: int = 2
    #: A block set down next to a placed neighbour by a hand tilted more than this (the pick's
    #: tilt, from a tall stack or far out) lands a few mm off now and then and knocks the
    #: neighbour: it is set down at a free spot first [rad].
    max_beside_tilt_rad: float = math.radians(20.0)
    #: A slot's block is aimed along the line against the mean of its landings there (seen
    #: minus aimed, along the line), by at most this [m]: landings at one slot, between the same
    #: neighbours, err alike (how the hand holds it, the arm's bias there), and a block that
    #: lands a little off between two placed neighbours otherwise misses again.
    reaim_max_m: float = 0.003
    #: Yaws tried for a block set down to be re-grasped across the line [rad].
    turn_yaws_rad: tuple[float, ...] = tuple(np.radians((0.0, 45.0, 22.5, 67.5)))


@dataclass(frozen=True)
class Line:
    """Slots along a straight line: the middle (x, y), the unit direction from slot 0 on, the
    slot count, the pitch between centres and the corridor kept free around it (half its
    width, how far past the end slots) [m]."""

    centre_m: np.ndarray
    dir_xy: np.ndarray
    n: int = len(ORDER)
    pitch_m: float = BLOCK_SIZE_M + LineEmUpParams.gap_m
    corridor_half_m: float = LineEmUpParams.corridor_half_m
    corridor_end_m: float = LineEmUpParams.corridor_end_m

    @classmethod
    def of(cls, centre_m: np.ndarray, dir_xy: np.ndarray, n: int, params: LineEmUpParams) -> Line:
        return cls(centre_m, dir_xy, n, BLOCK_SIZE_M + params.gap_m, params.corridor_half_m, params.corridor_end_m)

    @property
    def normal_xy(self) -> np.ndarray:
        return np.array([-self.dir_xy[1], self.dir_xy[0]])

    @property
    def yaw_rad(self) -> float:
        """A block square to the line has this yaw (modulo 90 deg)."""
        return math.atan2(self.dir_xy[1], self.dir_xy[0]) % (math.pi / 2)

    def slot(self, i: int) -> np.ndarray:
        """Bottom-face centre of slot i on the board [m]."""
        xy = self.centre_m + (i - (self.n - 1) / 2) * self.pitch_m * self.dir_xy
        return np.array([xy[0], xy[1], 0.0])

    def slots(self) -> list[np.ndarray]:
        return [self.slot(i) for i in range(self.n)]

    def along_across(self, xy: np.ndarray) -> tuple[float, float]:
        """Position of xy along the line (0 = its middle) and its distance from it [m]."""
        v = np.asarray(xy[:2], float) - self.centre_m
        return float(v @ self.dir_xy), abs(float(v @ self.normal_xy))

    def in_corridor(self, xy: np.ndarray) -> bool:
        s, off = self.along_across(xy)
        end = (self.n - 1) / 2 * self.pitch_m + self.corridor_end_m
        return off < self.corridor_half_m and abs(s) < end


def choose_line(seen: list[Detection], n: int = len(ORDER), hidden: np.ndarray | None = None,
                params: LineEmUpParams = LineEmUpParams()) -> Line:
    """The line with the fewest slots near a point the camera cannot see (``hidden``: none, as
    a rule), then in the way of the fewest blocks (counted by column height: each must be moved
    aside), then nearest the base; slot 0 at the end turned clockwise seen from above."""
    hidden = np.zeros((0, 2)) if hidden is None else np.asarray(hidden, float).reshape(-1, 2)

    def cost(line: Line) -> tuple[int, int, int]:
        unseen = sum(1 for p in line.slots()
                     if len(hidden) and np.hypot(*(hidden - p[:2]).T).min() < params.hidden_clear_m)
        in_way = sum(d.level + 1 for d in seen if line.in_corridor(d.xyz_m))
        near = sum(1 for d in seen if line.along_across(d.xyz_m)[1] < 2 * line.corridor_half_m)
        return unseen, in_way, near

    lines = []
    for d_m in params.line_dist_m:  # nearest the base first: min keeps the first of equal costs
        for th in params.line_normals_rad:
            nrm = np.array([math.cos(th), math.sin(th)])
            lines.append(Line.of(d_m * nrm, np.array([nrm[1], -nrm[0]]), n, params))
    return min(lines, key=cost)


def misfits(line: Line, placed: dict[int, Detection], params: LineEmUpParams = LineEmUpParams()
            ) -> list[tuple[float, int, int]]:
    """(by how much [m], i, j) for each two placed blocks i < j (slot -> its block) with none
    placed between them whose faces are too far apart or too near: neighbours outside
    min_gap_m .. max_gap_m; with empty slots between them, too little or too much room to fill
    those with every gap in that band and fill_margin_m to spare."""
    p, out = params, []
    idx = sorted(placed)
    for i, j in pairwise(idx):
        k = j - i  # gaps between them once the slots between are filled
        room = line.along_across(placed[j].xyz_m)[0] - line.along_across(placed[i].xyz_m)[0] - k * BLOCK_SIZE_M
        margin = 0.0 if k == 1 else p.fill_margin_m  # the blocks between share the room evenly
        lo, hi = k * p.min_gap_m + margin, k * p.max_gap_m - margin
        if room > hi or room < lo:
            out.append((max(room - hi, lo - room), i, j))
    return out


def side_aim(line: Line, block: Detection, seen: list[Detection], params: LineEmUpParams = LineEmUpParams()) -> float:
    """How far along the line to aim a pick of ``block`` away from the blocks beside it in the
    line whose faces are nearer than params.pick_side_clear_m (signed, along the line's
    direction; at most params.max_side_aim_m) [m]."""
    p, (s0, x0) = params, line.along_across(block.xyz_m)
    aim = 0.0
    for o in seen:
        s, x = line.along_across(o.xyz_m)
        gap = abs(s - s0) - BLOCK_SIZE_M
        if o is not block and abs(s - s0) > 1e-9 and abs(x - x0) < BLOCK_SIZE_M and gap < p.pick_side_clear_m:
            aim += math.copysign(p.pick_side_clear_m - max(gap, 0.0), s0 - s)
    return float(np.clip(aim, -p.max_side_aim_m, p.max_side_aim_m))
