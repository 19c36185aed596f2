"""The rules of the five events, as functions of a final scene (scoring.py builds the scene,
from ground truth or from the camera). Points and tolerances come from the task file's
``[scoring]`` table (ScoringRules.values); each scorer declares the keys it needs and the
components it reports (ScorerDef). Interpretations of the handout (REFERENCE.md section 6) are
documented here and in tasks/*.toml.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..perception.detect import yaw_apart_rad
from ..workcell import BLOCK_SIZE_M
from .types import RunLog, StartState

__all__ = ["TimeBonus", "ScoringRules", "SceneBlock", "ScorerDef", "SCORERS", "time_bonus_points", "columns", "COLUMN_RADIUS_M"]

#: Two blocks belong to one column when their centres are closer than half a side [m].
COLUMN_RADIUS_M = BLOCK_SIZE_M / 2


@dataclass(frozen=True)
class TimeBonus:
    """``points`` for each whole ``step_s`` the run finished under ``under_s``, at most
    ``max_points``; only a successful run earns it [interpretation]."""

    points: float
    step_s: float
    under_s: float
    max_points: float


@dataclass(frozen=True)
class ScoringRules:
    """A task file's ``[scoring]`` table: which scorer, its numbers, colour order, time bonus."""

    scorer: str
    values: Mapping[str, float]
    order: tuple[str, ...] = ()
    time_bonus: TimeBonus | None = None


@dataclass(frozen=True)
class SceneBlock:
    """One block of a final scene: colour (None: never seen), centre (x, y) [m], yaw [rad]
    modulo 90 deg, level (0 on the board), upright (not toppled)."""

    colour: str | None
    xy_m: np.ndarray
    yaw_rad: float
    level: int
    upright: bool = True


def time_bonus_points(tb: TimeBonus | None, t_s: float) -> float:
    """Time bonus for finishing at t_s [s] of simulated time."""
    if tb is None or t_s >= tb.under_s:
        return 0.0
    steps = math.floor((tb.under_s - t_s) / tb.step_s + 1e-9)
    return float(min(tb.max_points, tb.points * steps))


def columns(scene: list[SceneBlock]) -> list[list[SceneBlock]]:
    """Blocks grouped into columns, bottom to top: a block continues the column whose top is
    one level below it and within half a side of it (the nearest, if two are), so a stack
    that leans a little per level is still one column, as it stands on the board (and as the
    camera scorer follows it, top after top); else it starts a column of its own."""
    cols: list[list[SceneBlock]] = []
    for b in sorted(scene, key=lambda b: b.level):
        under = [(float(np.hypot(*(c[-1].xy_m - b.xy_m))), i) for i, c in enumerate(cols) if c[-1].level == b.level - 1]
        under = [u for u in under if u[0] < COLUMN_RADIUS_M]
        if under:
            cols[min(under)[1]].append(b)
        else:
            cols.append([b])
    return cols


def _column_of(cols: list[list[SceneBlock]], colour: str) -> list[SceneBlock] | None:
    return next((c for c in cols if any(b.colour == colour for b in c)), None)


# --- the rules, per event ---------------------------------------------------------------------
Breakdown = tuple[dict[str, float], dict[str, float], str]  # points, maxima, why not full


def _pick_n_stack(r: ScoringRules, start: StartState, scene: list[SceneBlock], log: RunLog) -> Breakdown:
    """Picked: the block ends on the other half of the board (the side its start was not on).
    Stacked: it ends in a column of two or more blocks, all on the other half."""
    v = r.values
    colours = [b.colour for b in start.layout.blocks]
    side = 1.0 if np.mean([b.x_m for b in start.layout.blocks]) > 0 else -1.0
    cols = columns(scene)
    pick = stack = 0
    missing = []
    for c in colours:
        col = _column_of(cols, c)
        blk = next((b for b in col if b.colour == c), None) if col else None
        if blk is None or side * blk.xy_m[0] >= 0 or not blk.upright:
            missing.append(c)
            continue
        pick += 1
        if len(col) >= 2 and all(side * b.xy_m[0] < 0 and b.upright for b in col):
            stack += 1
    n = len(colours)
    pts = {"pick": pick * v["pick_points"], "stack": stack * v["stack_points"]}
    mx = {"pick": n * v["pick_points"], "stack": n * v["stack_points"]}
    why = f"not moved to the other half: {', '.join(missing)}" if missing else ("not all stacked" if stack < n else "")
    return pts, mx, why


def _wacky(r: ScoringRules, start: StartState, scene: list[SceneBlock], log: RunLog) -> Breakdown:
    """Per pair k: picked when the pair's block is no longer in its source pocket; placed when it
    rests on the board in target pocket k, centre within place_tol_mm, yaw within yaw_tol_deg."""
    v = r.values
    tol, yaw_tol = v["place_tol_mm"] / 1e3, math.radians(v["yaw_tol_deg"])
    src = {f.pair: f for f in start.fixtures if f.role == "source"}
    tgt = {f.pair: f for f in start.fixtures if f.role == "target"}
    pick = place = 0
    why = []
    for k in sorted(src):
        s = src[k]
        colour = min(start.layout.blocks, key=lambda b: math.hypot(b.x_m - s.x_m, b.y_m - s.y_m)).colour
        blk = next((b for b in scene if b.colour == colour), None)
        if blk is None:
            why.append(f"{colour} not seen")
            continue
        if math.hypot(*(blk.xy_m - [s.x_m, s.y_m])) > tol or blk.level > 0:
            pick += 1
        t = tgt[k]
        if (
            blk.level == 0 and blk.upright
            and math.hypot(*(blk.xy_m - [t.x_m, t.y_m])) <= tol
            and yaw_apart_rad(blk.yaw_rad, t.yaw_rad) <= yaw_tol
        ):
            place += 1
        else:
            why.append(f"{colour} not in {t.name}")
    n = len(src)
    pts = {"pick": pick * v["pick_points"], "place": place * v["place_points"]}
    mx = {"pick": n * v["pick_points"], "place": n * v["place_points"]}
    return pts, mx, "; ".join(why)


def _fit_line(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares line through points: (centroid, unit direction)."""
    c = xy.mean(axis=0)
    _, _, vt = np.linalg.svd(xy - c)
    return c, vt[0]


def _line_members(singles: list[SceneBlock], member_tol_m: float, chain_gap_m: float) -> list[SceneBlock]:
    """The longest chain of blocks on one straight line: over every line through two blocks,
    the blocks within member_tol of it, sorted along it and cut where two neighbours' faces are
    more than chain_gap apart; the longest such chain (then the straightest) wins."""
    xy = np.array([b.xy_m for b in singles])
    chains: list[list[int]] = []
    for i in range(len(singles)):
        for j in range(i + 1, len(singles)):
            d = (xy[j] - xy[i]) / np.linalg.norm(xy[j] - xy[i])
            normal = np.array([-d[1], d[0]])
            near = sorted((k for k in range(len(singles)) if abs((xy[k] - xy[i]) @ normal) <= member_tol_m), key=lambda k: (xy[k] - xy[i]) @ d)
            chain = [near[0]]
            for k in near[1:]:
                if (xy[k] - xy[chain[-1]]) @ d - BLOCK_SIZE_M > chain_gap_m:
                    chains.append(chain)
                    chain = []
                chain.append(k)
            chains.append(chain)
    chains = [c for c in chains if len(c) >= 2]
    if not chains:
        return []
    best = max(chains, key=lambda c: (len(c), -_spread(xy[c])))
    return [singles[k] for k in best]


def _spread(xy: np.ndarray) -> float:
    """Largest distance of the points from their least-squares line [m]."""
    c, d = _fit_line(xy)
    return float(np.abs((xy - c) @ np.array([-d[1], d[0]])).max())


def _line_up(r: ScoringRules, start: StartState, scene: list[SceneBlock], log: RunLog) -> Breakdown:
    """The line: the longest chain of blocks standing alone on the board along one straight
    line (members within member_tol_mm of it, neighbours' faces at most chain_gap_mm apart),
    read from whichever end matches the order better. Position i holding order[i] is in order;
    any other block in the line is out of place; blocks off the line score 0. Neatness only
    when every block of the order is in the line: neighbours' faces within gap_tol_mm, and
    every centre within line_tol_mm of the least-squares line through them."""
    v = r.values
    order = r.order
    singles = [c[0] for c in columns(scene) if len(c) == 1 and c[0].level == 0 and c[0].upright]
    pts = {"order": 0.0, "neat_gap": 0.0, "neat_line": 0.0}
    mx = {"order": len(order) * v["in_order_points"], "neat_gap": v["neat_gap_points"], "neat_line": v["neat_line_points"]}
    line = _line_members(singles, v["member_tol_mm"] / 1e3, v["chain_gap_mm"] / 1e3) if len(singles) >= 2 else []
    if not line:
        return pts, mx, "no line"
    xy = np.array([b.xy_m for b in line])
    c, d = _fit_line(xy)
    s = (xy - c) @ d
    ranked = [line[i] for i in np.argsort(s)]
    best = max((ranked, ranked[::-1]), key=lambda seq: sum(b.colour == o for b, o in zip(seq, order)))
    in_order = sum(1 for i, b in enumerate(best) if i < len(order) and b.colour == order[i])
    pts["order"] = in_order * v["in_order_points"] + (len(best) - in_order) * v["out_of_place_points"]
    why = [] if in_order == len(order) else [f"{in_order} of {len(order)} in order"]
    if sorted(b.colour or "" for b in line) == sorted(order):
        gaps = np.diff(np.sort(s)) - BLOCK_SIZE_M
        if np.all(gaps <= v["gap_tol_mm"] / 1e3):
            pts["neat_gap"] = v["neat_gap_points"]
        else:
            why.append(f"largest gap {gaps.max() * 1e3:.0f} mm")
        off = np.abs((xy - c) @ np.array([-d[1], d[0]]))
        if np.all(off <= v["line_tol_mm"] / 1e3):
            pts["neat_line"] = v["neat_line_points"]
        else:
            why.append(f"{off.max() * 1e3:.0f} mm off the line")
    else:
        why.append(f"{len(line)} of {len(order)} blocks in the line")
    return pts, mx, "; ".join(why)


def _stack_high(r: ScoringRules, start: StartState, scene: list[SceneBlock], log: RunLog) -> Breakdown:
    """The tallest column: level i holding order[i] (black at the bottom) is in order, any other
    block in it (a block whose colour was never seen included) is out of place."""
    v = r.values
    order = r.order
    cols = [c for c in columns(scene) if all(b.upright for b in c)]
    col = max(cols, key=len) if cols else []
    in_order = sum(1 for i, b in enumerate(col) if i < len(order) and b.colour == order[i])
    pts = {"order": in_order * v["in_order_points"] + (len(col) - in_order) * v["out_of_place_points"]}
    mx = {"order": len(order) * v["in_order_points"]}
    return pts, mx, "" if in_order == len(order) else f"{in_order} of {len(order)} in order in the tallest stack ({len(col)} high)"


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.hypot(*(p - a - t * ab)))


def _block_mover(r: ScoringRules, start: StartState, scene: list[SceneBlock], log: RunLog) -> Breakdown:
    """The moved column is the one holding the start's top colour. Corners: the path samples
    (log.slid_path_m, then the final centre) pass within corner_tol_mm of each corner after the
    first, in order. Path: every corner reached and every sample within path_tol_mm of the
    polyline. Upright (only once a corner is reached, so standing still earns nothing): never lifted (no sample-to-sample jump over jump_mm, no block of it in
    log.picked), final yaw within yaw_tol_deg of the start's, and the column intact: same
    colours bottom to top (a colour the camera never saw counts as unknown, not wrong), all
    upright."""
    v = r.values
    corners = np.array(start.path_m)
    want = [b.colour for b in sorted(start.layout.blocks, key=lambda b: b.level)]
    col = _column_of(columns(scene), want[-1]) or []
    samples = [np.asarray(p, dtype=float)[:2] for p in log.slid_path_m]
    if col:
        samples.append(col[0].xy_m)
    k = 1
    for p in samples:
        if k < len(corners) and np.hypot(*(p - corners[k])) <= v["corner_tol_mm"] / 1e3:
            k += 1
    reached = k - 1
    n = len(corners) - 1
    on_path = bool(samples) and all(
        min(_seg_dist(p, corners[i], corners[i + 1]) for i in range(n)) <= v["path_tol_mm"] / 1e3 for p in samples
    )
    jumps = [float(np.hypot(*(b - a))) for a, b in zip(samples, samples[1:])]
    lifted = any(j > v["jump_mm"] / 1e3 for j in jumps) or any(c in log.picked for c in want)
    start_yaw = max(start.layout.blocks, key=lambda b: b.level).yaw_rad  # the top, as a camera sees it
    # A colour the camera never saw (None) cannot disprove it: height and top colour decide.
    intact = len(col) == len(want) and all(b.colour in (None, w) for b, w in zip(col, want)) and all(b.upright for b in col)
    turned = not col or yaw_apart_rad(col[-1].yaw_rad, start_yaw) > math.radians(v["yaw_tol_deg"])
    pts = {
        "corners": reached * v["corner_points"],
        "path": v["path_points"] if reached == n and on_path else 0.0,
        "upright": v["upright_points"] if reached and intact and not lifted and not turned else 0.0,
    }
    mx = {"corners": n * v["corner_points"], "path": v["path_points"], "upright": v["upright_points"]}
    why: list[str] = []
    if reached < n:
        why.append(f"reached {reached} of {n} corners")
    if not on_path:
        why.append("left the path")
    if lifted:
        why.append("lifted")
    if turned:
        why.append("turned")
    if not intact:
        why.append("stack not intact" if len(want) > 1 else "block toppled or lost")
    return pts, mx, "; ".join(why)


@dataclass(frozen=True)
class ScorerDef:
    """A scorer's contract with task files: the numbers it needs in ``[scoring]``, whether it
    takes a colour order and a time bonus, and the components it reports."""

    keys: tuple[str, ...]
    components: tuple[str, ...]
    rules: Callable[[ScoringRules, StartState, list[SceneBlock], RunLog], Breakdown]
    order: bool = False
    time_bonus: bool = False
    doc: str = field(default="", compare=False)


#: Scorer names accepted as ``[scoring] scorer = "..."``.
SCORERS: dict[str, ScorerDef] = {
    "pick_n_stack": ScorerDef(("pick_points", "stack_points"), ("pick", "stack", "time_bonus"), _pick_n_stack, time_bonus=True),
    "wacky": ScorerDef(("pick_points", "place_points", "place_tol_mm", "yaw_tol_deg"), ("pick", "place"), _wacky),
    "line_up": ScorerDef(
        (
            "in_order_points", "out_of_place_points", "neat_gap_points", "neat_line_points",
            "gap_tol_mm", "line_tol_mm", "member_tol_mm", "chain_gap_mm",
        ),
        ("order", "neat_gap", "neat_line"), _line_up, order=True,
    ),
    "stack_high": ScorerDef(("in_order_points", "out_of_place_points"), ("order", "time_bonus"), _stack_high, order=True, time_bonus=True),
    "block_mover": ScorerDef(
        ("corner_points", "path_points", "upright_points", "corner_tol_mm", "path_tol_mm", "jump_mm", "yaw_tol_deg"),
        ("corners", "path", "upright"), _block_mover,
    ),
}


