"""Data shared by task files, the controller, the scorers and the recorder of a rehearsal.

Units: metres, radians, seconds inside; mm and degrees only in files and printed output.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..layout import Layout

__all__ = ["EVENTS", "Fixture", "StartState", "Briefing", "BlockPose", "Observation", "RunLog", "ScoreResult"]

#: The five Fall 2019 events (shared/REFERENCE.md section 6), as `event = "..."` in task files.
EVENTS = ("pick_n_stack", "wacky_pick_n_place", "line_em_up", "stack_em_high", "block_mover")


@dataclass(frozen=True)
class Fixture:
    """A pocket that holds one block at (x, y) [m] and yaw [rad] (wacky pick n' place)."""

    name: str
    x_m: float
    y_m: float
    yaw_rad: float
    role: str  # "source" (a block starts in it) or "target" (the block must end in it)
    pair: int  # source k and target k belong together


@dataclass(frozen=True)
class StartState:
    """Where a run starts: the blocks (a validated Layout) and, for some events, fixtures and a
    path (block mover corners, (x, y) [m])."""

    layout: Layout
    fixtures: tuple[Fixture, ...] = ()
    path_m: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Briefing:
    """What an event's rules tell a competitor before a run, and all a controller may know
    besides camera frames and arm feedback: where the fixtures' pockets are meant to be (their
    exact pose and yaw are for the camera to measure), which colour belongs to which pair, and
    the block mover's path. Never the blocks' poses."""

    event: str
    fixtures: tuple[Fixture, ...] = ()
    pair_colours: dict[int, str] = field(default_factory=dict)
    path_m: tuple[tuple[float, float], ...] = ()

    @classmethod
    def of(cls, event: str, start: StartState) -> Briefing:
        colours = {}
        for f in start.fixtures:
            if f.role == "source" and start.layout.blocks:
                near = min(start.layout.blocks, key=lambda b: (b.x_m - f.x_m) ** 2 + (b.y_m - f.y_m) ** 2)
                colours[f.pair] = near.colour
        return cls(event, tuple(start.fixtures), colours, tuple(start.path_m))


@dataclass(frozen=True)
class BlockPose:
    """One block as a scorer sees it: colour, centre of its top face [m], yaw [rad] modulo 90 deg,
    and its level (0 on the board). A camera sees only the top block of a stack."""

    colour: str
    xyz_m: np.ndarray
    yaw_rad: float
    level: int


@dataclass(frozen=True)
class Observation:
    """What the camera saw at one moment of the run (after each place, and at the end): the
    blocks whose top face it saw whole; ``partial``: those it saw only in part, cut by the arm
    (their centres are not to be trusted); ``hidden_m``: for each level L, (N, 2) points [m] on the
    plane of a level-L top face that the arm (at its joints' readings) hid, or shaded from the
    projector (no depth there), on a grid of a few mm (empty: nothing hidden, or the arm's pose
    unknown)."""

    t_s: float
    blocks: tuple[BlockPose, ...]
    partial: tuple[BlockPose, ...] = ()
    hidden_m: tuple[np.ndarray, ...] = ()

    def hides(self, xy_m: np.ndarray, level: int, radius_m: float) -> bool:
        """Did the arm hide a point within radius_m of xy_m [m] on a top face at ``level`` or above?"""
        xy = np.asarray(xy_m, float)[:2]
        return any(len(p) > 0 and float(np.min(np.hypot(p[:, 0] - xy[0], p[:, 1] - xy[1]))) < radius_m
                   for p in self.hidden_m[max(level, 0):])


@dataclass
class RunLog:
    """What happened in a run, for scoring. Filled by the rehearsal runner.

    picked: colours of blocks the controller lifted (ground truth: the block left the board
    while gripped; camera scorer: a block it saw placed somewhere new). placed: (colour, xyz of
    the top face after the place) per successful place, in order. observations: the camera's
    verify frames, in order, for a scorer that must work on the real robot.
    """

    sim_time_s: float = 0.0
    picked: list[str] = field(default_factory=list)
    placed: list[tuple[str, np.ndarray]] = field(default_factory=list)
    observations: list[Observation] = field(default_factory=list)
    slid_path_m: list[np.ndarray] = field(default_factory=list)  # block mover: (x, y) samples
    failure: str = ""


@dataclass(frozen=True)
class ScoreResult:
    score: float
    max_score: float
    success: bool
    breakdown: dict[str, float]
    reason: str = ""  # why it is not a success (empty when it is)
