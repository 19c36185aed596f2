"""What a slide asks of the kind of column it pushes (the Strategy interface); the two kinds,
a single block and a tall column, are in strategies.py."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from .geometry import Pusher, Stroke
from .params import DEFAULT_PARAMS, SlideParams

__all__ = ["EntryPlan", "Strategy"]

#: An entry plan: the gaps off the face to try (None: the strategy's entry_gaps_m) and the
#: least gap of an entry that moves in sideways [m]; optionally, True: only entries whose boards
#: pass the block's edge clear of it (Strategy.entry_leads_m).
EntryPlan = tuple[tuple[float, ...] | None, float] | tuple[tuple[float, ...] | None, float, bool]


class Strategy(ABC):
    """The questions a slide asks of the kind of column it pushes."""

    def __init__(self, params: SlideParams = DEFAULT_PARAMS) -> None:
        self.params = params

    @property
    @abstractmethod
    def corner_cut_m(self) -> float:
        """How far short of its end corner a side (not the last) ends [m]."""

    @abstractmethod
    def side_arrive_m(self, last_side: bool) -> float:
        """A side is done when the block is this close to its end along the push [m]."""

    @abstractmethod
    def stroke_arrive_m(self, short_of_side_m: float, steps: int) -> float:
        """A stroke that ends short_of_side_m before its side's end is done, after ``steps``
        steps, when the block is this close to its end along the push [m]."""

    @property
    @abstractmethod
    def entry_gaps_m(self) -> tuple[float, ...]:
        """The gaps off the face a stroke's entry comes down at, widest first [m]."""

    @abstractmethod
    def entry_plans(self, side: int, new_side: bool) -> list[EntryPlan]:
        """The entry plans a stroke on side ``side`` (the first of it when new_side) tries, in
        order; the last only where none of the others finds a stroke."""

    @abstractmethod
    def elbow_bases(self, facing_rad: float) -> tuple[float, ...]:
        """Base angles of the IK seeds a stroke's entry is solved from [rad]."""

    @property
    @abstractmethod
    def tilts_rad(self) -> tuple[float, ...]:
        """Every tool tilt a stroke may use [rad]."""

    @abstractmethod
    def pusher_tilts_rad(self, pusher: Pusher) -> tuple[float, ...]:
        """The tilts tried with this pusher, in order [rad]."""

    @property
    @abstractmethod
    def lateral_groups(self) -> list[list[tuple[float, float]]]:
        """(lateral offset [m], raise of the board [m]) tool poses, in groups tried in order."""

    @property
    @abstractmethod
    def narrow_first_m(self) -> float:
        """A stroke of an earlier lateral group that pushes this far is kept [m]."""

    @property
    @abstractmethod
    def entries_per_pose(self) -> int:
        """How many entries of a tool pose that gets nowhere a stroke's planning tries."""

    @abstractmethod
    def contact_ok(self, st: Stroke, xy: np.ndarray) -> bool:
        """Does the stroke's board touch the face of the block at xy where it may push it?"""

    @abstractmethod
    def steers_in(self, st: Stroke, xy: np.ndarray) -> bool:
        """May the stroke's board drag the block at xy in towards the base?"""

    @abstractmethod
    def planned_outwards(self, outwards: Callable[[float], float]) -> Callable[[float], float] | None:
        """The steering a stroke is planned along, given the push's (None: straight along the side)."""

    @abstractmethod
    def bow_m(self, s: float, length_m: float, last_side: bool) -> float:
        """How far outwards of a side's line (length_m long) the block is steered s along it [m]."""

    @abstractmethod
    def steer_error_m(self, e: float) -> float:
        """How far to steer a block that stands e outwards of where it is steered [m]."""

    @property
    @abstractmethod
    def descends_fast(self) -> bool:
        """Does an entry starting above above_m come down to it fast first (at rise_m_s)?"""

    @property
    @abstractmethod
    def peek_m(self) -> float:
        """How far the tool moves aside for a look [m]."""

    @property
    def watches_turn(self) -> bool:
        """Is a stroke whose board may not steer it in stopped where it turns the column, and
        a turned column pushed by a board that steers it first (params.column_turn_rad)?"""
        return False

    @property
    def guards_descent(self) -> bool:
        """Does an entry's descent stop where the tool meets something above its line?"""
        return False

    def exit_back_m(self, st: Stroke) -> float:
        """How much further back along the push than gap_m the stroke's tool backs off before
        its way out, where it can [m]."""
        return 0.0

    def grips(self, st: Stroke) -> bool:
        """Does the stroke close the gripper on the block and carry it, rather than push it?"""
        return False

    def met_entries(self, pusher: str, gap_m: float) -> frozenset[tuple[str, float]]:
        """The (pusher, gap) entries not to try again after the one of pusher at gap_m met
        something on its way down."""
        return frozenset({(pusher, gap_m)})

    @property
    def short_peek_m(self) -> float | None:
        """The shorter look aside tried where no stroke has peek_m's [m]; None: no other."""
        return None

    @property
    def replans_before_entry(self) -> int:
        """How many times a stroke is planned again when a look from its entry's top sees the
        block moved (0: no look there)."""
        return 0

    @property
    def moved_before_entry_m(self) -> float:
        """... moved further than this from where its stroke was planned [m]."""
        return math.inf

    def entry_leads_m(self, st: Stroke, gap_m: float, up_m: float, top_m: float,
                      clear_only: bool = False) -> tuple[float, ...]:
        """How much further back along the push than its foot (gap_m off the face) a stroke's
        entry may start, up_m above it, its descent a slant, in order [m]; 0: straight down.
        clear_only: only those whose boards pass the block's edge clear of it."""
        return (0.0,)
