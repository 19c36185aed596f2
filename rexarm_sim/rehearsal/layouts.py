"""Seeded start layouts that obey each event's rules (shared/REFERENCE.md section 6).

A generator is a frozen config (parsed from a task file's ``[start]`` table by spec.py) with a
``generate(seed) -> StartState`` method; the same seed always gives the same start. Every
generated layout goes through ``layout.parse_layout`` and ``check_reach``, the validation that a
hand-written task layout gets, so a generator cannot produce what a file could not hold.

Reach: the course places blocks 60-300 mm from the base (REFERENCE.md 6). The arm reaches a
radius of about 200 mm at block height with the gripper pointing straight down and a little
more with a tilted grasp, so the task files ask for radii inside 100-230 mm [interpretation].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import FileFormatError
from ..layout import Layout, parse_layout
from ..workcell import BLOCK_SIZE_M, POCKET_OUTER_HALF_M, REACH_MAX_M, REACH_MIN_M
from .types import Fixture, StartState

__all__ = [
    "ScatteredGen",
    "StacksGen",
    "FixturesGen",
    "BlockMoverGen",
    "FixedGen",
    "GENERATORS",
    "check_reach",
    "layout_from_blocks",
]

_TRIES = 10_000
# A square of side s at any yaw fits in a circle of radius s / sqrt(2).
_BLOCK_CIRCLE_M = BLOCK_SIZE_M / math.sqrt(2.0)
_POCKET_CIRCLE_M = POCKET_OUTER_HALF_M * math.sqrt(2.0)


def check_reach(layout: Layout, where: str) -> None:
    """Every block centre within the course's 60-300 mm of the base axis (REFERENCE.md 6)."""
    for i, b in enumerate(layout.blocks):
        r = math.hypot(b.x_m, b.y_m)
        if not REACH_MIN_M <= r <= REACH_MAX_M:
            at = f"{where}:{b.line}" if b.line else where
            raise FileFormatError(
                f"{at}: block {i + 1} ({b.colour}) at ({b.x_m * 1e3:g}, {b.y_m * 1e3:g}) mm is {r * 1e3:.0f} mm from the base, "
                f"out of reach (blocks start {REACH_MIN_M * 1e3:g}-{REACH_MAX_M * 1e3:g} mm from the base)"
            )


def layout_from_blocks(blocks: list[dict], source: str) -> Layout:
    """A layout from block dicts in file units (color, x_mm, y_mm, yaw_deg, level), validated."""
    layout = parse_layout({"block": blocks}, source)
    check_reach(layout, source)
    return layout


def _polar(rng: np.random.Generator, r_mm: tuple[float, float], half: str) -> tuple[float, float]:
    """A uniform point (by area) in the annulus r_mm, restricted to a half of the board [mm]."""
    lo, hi = r_mm
    r = math.sqrt(rng.uniform(lo * lo, hi * hi))
    if half == "right":
        a = rng.uniform(-math.pi / 2, math.pi / 2)
    elif half == "left":
        a = rng.uniform(math.pi / 2, 3 * math.pi / 2)
    else:
        a = rng.uniform(-math.pi, math.pi)
    return r * math.cos(a), r * math.sin(a)


def _clear(p: tuple[float, float], others: list[tuple[float, float]], min_dist_mm: float) -> bool:
    return all(math.hypot(p[0] - o[0], p[1] - o[1]) >= min_dist_mm for o in others)


def _spread_points(rng: np.random.Generator, n: int, radius_mm: tuple[float, float], min_dist_mm: float) -> list[tuple[float, float]] | None:
    """n points in the radius band, pairwise at least min_dist_mm apart (rejection sampling,
    restarted up to _TRIES times); None when that fails."""
    for _ in range(_TRIES):
        pts: list[tuple[float, float]] = []
        for _k in range(n):
            for _t in range(200):
                p = _polar(rng, radius_mm, "any")
                if _clear(p, pts, min_dist_mm):
                    pts.append(p)
                    break
            else:
                break
        if len(pts) == n:
            return pts
    return None


@dataclass(frozen=True)
class ScatteredGen:
    """Single blocks (not stacked) on one half of the board, pairwise more than ``min_gap_mm``
    apart edge to edge whatever their yaws (pick n' stack: red, green, blue on the right half,
    > 25 mm apart, REFERENCE.md 6.1). ``half``: right (x > 0), left, any. On a half, the whole
    footprint stays on that side of x = 0 [interpretation of "on the right half"]."""

    colours: tuple[str, ...]
    radius_mm: tuple[float, float]
    min_gap_mm: float
    half: str = "right"

    def generate(self, seed: int, source: str = "<generator>") -> StartState:
        rng = np.random.default_rng(seed)
        min_dist = 2 * _BLOCK_CIRCLE_M * 1e3 + self.min_gap_mm
        edge = _BLOCK_CIRCLE_M * 1e3
        for _ in range(_TRIES):
            pts: list[tuple[float, float]] = []
            for _c in self.colours:
                for _t in range(200):
                    p = _polar(rng, self.radius_mm, self.half)
                    side_ok = (self.half != "right" or p[0] > edge) and (self.half != "left" or p[0] < -edge)
                    if side_ok and _clear(p, pts, min_dist):
                        pts.append(p)
                        break
                else:
                    break
            if len(pts) == len(self.colours):
                blocks = [
                    {"color": c, "x_mm": x, "y_mm": y, "yaw_deg": float(rng.uniform(0, 90))}
                    for c, (x, y) in zip(self.colours, pts)
                ]
                return StartState(layout_from_blocks(blocks, source))
        raise FileFormatError(f"{source}: cannot place {len(self.colours)} blocks {self.min_gap_mm:g} mm apart in radii {self.radius_mm} mm")


@dataclass(frozen=True)
class StacksGen:
    """All ``colours`` (one block each) in columns 1..``max_height`` high, at least one column
    of two or more (line 'em up / stack 'em high: eight blocks, some stacked at most 3 high,
    REFERENCE.md 6.3-6.4). Columns are ``min_gap_mm`` apart; stacked blocks sit on the block
    below with a small random yaw offset (up to ``yaw_jitter_deg``)."""

    colours: tuple[str, ...]
    radius_mm: tuple[float, float]
    min_gap_mm: float
    max_height: int = 3
    yaw_jitter_deg: float = 10.0

    def generate(self, seed: int, source: str = "<generator>") -> StartState:
        rng = np.random.default_rng(seed)
        n = len(self.colours)
        while True:  # column heights in 1..max_height summing to n, some stacked
            heights: list[int] = []
            while sum(heights) < n:
                heights.append(int(rng.integers(1, min(self.max_height, n - sum(heights)) + 1)))
            if max(heights) >= 2 or self.max_height < 2:
                break
        order = [self.colours[i] for i in rng.permutation(n)]
        pts = _spread_points(rng, len(heights), self.radius_mm, 2 * _BLOCK_CIRCLE_M * 1e3 + self.min_gap_mm)
        if pts is None:
            raise FileFormatError(f"{source}: cannot place {len(heights)} columns {self.min_gap_mm:g} mm apart in radii {self.radius_mm} mm")
        blocks, k = [], 0
        for (x, y), h in zip(pts, heights):
            yaw0 = float(rng.uniform(0, 90))
            for level in range(h):
                jitter = float(rng.uniform(-self.yaw_jitter_deg, self.yaw_jitter_deg)) if level else 0.0
                blocks.append({"color": order[k], "x_mm": x, "y_mm": y, "yaw_deg": yaw0 + jitter, "level": level})
                k += 1
        return StartState(layout_from_blocks(blocks, source))


@dataclass(frozen=True)
class FixturesGen:
    """Wacky pick n' place (REFERENCE.md 6.2): ``pairs`` source/target pockets, a block in each
    source at the source's yaw; the target's yaw differs from its source's by at least
    ``min_yaw_change_deg`` (modulo 90 deg, a cube's symmetry). Fixed pockets (``fixtures``,
    from ``[[start.fixture]]`` tables) are used as given; otherwise they are drawn per seed."""

    colours: tuple[str, ...]
    radius_mm: tuple[float, float]
    min_gap_mm: float
    min_yaw_change_deg: float
    pairs: int = 3
    fixtures: tuple[Fixture, ...] = ()

    def _draw(self, rng: np.random.Generator, source: str) -> tuple[Fixture, ...]:
        pts = _spread_points(rng, 2 * self.pairs, self.radius_mm, 2 * _POCKET_CIRCLE_M * 1e3 + self.min_gap_mm)
        if pts is None:
            raise FileFormatError(f"{source}: cannot place {2 * self.pairs} fixtures {self.min_gap_mm:g} mm apart in radii {self.radius_mm} mm")
        out = []
        for k in range(self.pairs):
            yaw_s = float(rng.uniform(0, 90))
            change = float(rng.uniform(self.min_yaw_change_deg, 90 - self.min_yaw_change_deg))
            yaw_t = (yaw_s + change) % 90
            (xs, ys), (xt, yt) = pts[2 * k], pts[2 * k + 1]
            out.append(Fixture(f"source{k}", xs / 1e3, ys / 1e3, math.radians(yaw_s), "source", k))
            out.append(Fixture(f"target{k}", xt / 1e3, yt / 1e3, math.radians(yaw_t), "target", k))
        return tuple(out)

    def generate(self, seed: int, source: str = "<generator>") -> StartState:
        rng = np.random.default_rng(seed)
        fixtures = self.fixtures or self._draw(rng, source)
        sources = sorted((f for f in fixtures if f.role == "source"), key=lambda f: f.pair)
        blocks = [
            {"color": self.colours[f.pair], "x_mm": f.x_m * 1e3, "y_mm": f.y_m * 1e3, "yaw_deg": math.degrees(f.yaw_rad)}
            for f in sources
        ]
        return StartState(layout_from_blocks(blocks, source), fixtures=fixtures)


@dataclass(frozen=True)
class BlockMoverGen:
    """Block mover (REFERENCE.md 6.5): a column of ``colours`` (bottom to top; one colour is the
    single-block run) at the path's first corner, square to the board axes, and the path's
    corners. Fully determined by the file: the seed is not used."""

    colours: tuple[str, ...]
    path_mm: tuple[tuple[float, float], ...]

    def generate(self, seed: int, source: str = "<generator>") -> StartState:
        x, y = self.path_mm[0]
        blocks = [{"color": c, "x_mm": x, "y_mm": y, "yaw_deg": 0.0, "level": i} for i, c in enumerate(self.colours)]
        path = tuple((px / 1e3, py / 1e3) for px, py in self.path_mm)
        return StartState(layout_from_blocks(blocks, source), path_m=path)


@dataclass(frozen=True)
class FixedGen:
    """A fixed layout (``[[start.block]]`` tables or ``layout = "file.toml"``), optional fixed
    fixtures and path; the same start for every seed."""

    layout: Layout
    fixtures: tuple[Fixture, ...] = ()
    path_m: tuple[tuple[float, float], ...] = ()

    def generate(self, seed: int, source: str = "<generator>") -> StartState:
        return StartState(self.layout, self.fixtures, self.path_m)


#: Generator names accepted as ``[start] generator = "..."``.
GENERATORS = {"scattered": ScatteredGen, "stacks": StacksGen, "fixtures": FixturesGen, "block_mover": BlockMoverGen}
