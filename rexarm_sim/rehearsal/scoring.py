"""Scoring a run, twice: from the twin's ground truth and from the camera alone.

Both scorers first build the same thing, the final scene: every block they know of as colour,
(x, y) of its centre, yaw modulo 90 deg, level and uprightness. Ground truth reads it from the
twin's block bodies; the camera scorer rebuilds it from the run's verify observations (it sees
only tops, so a stack's colours come from the sequence of tops seen at that spot, and a block
it never saw on top has colour None). One set of rules per event (rules.py) then scores that
scene, with the points and tolerances of the task file (``[scoring]``), so the two scorers
differ only in what they could see.

Interpretations of the handout (REFERENCE.md section 6) are documented in rules.py and in
tasks/*.toml.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..workcell import BLOCK_SIZE_M
from .rules import COLUMN_RADIUS_M, SCORERS, SceneBlock, ScorerDef, ScoringRules, TimeBonus, time_bonus_points
from .types import BlockPose, Observation, RunLog, ScoreResult, StartState

if TYPE_CHECKING:
    from ..twin import Twin
    from .spec import TaskSpec

__all__ = [
    "TimeBonus",
    "ScoringRules",
    "SceneBlock",
    "ScorerDef",
    "SCORERS",
    "time_bonus_points",
    "max_points",
    "scene_from_twin",
    "scene_from_observations",
    "score_scene",
    "score_ground_truth",
    "score_camera",
]

#: A block is upright when one of its axes is within this of vertical [interpretation].
_UPRIGHT_COS = math.cos(math.radians(10.0))
#: A column's top whose centre the arm hid within this may stand there unseen: with its centre
#: in view, the camera would see at least a part of its face (the detector reports parts down to
#: a small fraction of a face) [m].
_HIDDEN_CENTRE_M = BLOCK_SIZE_M / 4


# --- the final scene --------------------------------------------------------------------------
def _pose_to_block(colour: str | None, T: np.ndarray) -> SceneBlock:
    R = T[:3, :3]
    vertical = int(np.argmax(np.abs(R[2, :])))
    upright = bool(abs(R[2, vertical]) >= _UPRIGHT_COS)
    horiz = R[:, (vertical + 1) % 3]
    yaw = math.atan2(horiz[1], horiz[0]) % (math.pi / 2)
    level = max(0, int(round((T[2, 3] - BLOCK_SIZE_M / 2) / BLOCK_SIZE_M)))
    return SceneBlock(colour, T[:2, 3].copy(), yaw, level, upright)


def scene_from_twin(start: StartState, twin: Twin) -> list[SceneBlock]:
    """Ground truth: every block of the start layout, read from body ``block{i}`` of the twin."""
    return [_pose_to_block(b.colour, twin.body_pose(f"block{i}")) for i, b in enumerate(start.layout.blocks)]


def scene_from_observations(log: RunLog) -> list[SceneBlock]:
    """Camera only: replay the verify observations in order. Each observed top continues the
    column seen before at that spot (keeping what was seen below its level, which stands under
    it), or, when a column's spot is now empty and a top of the same colour and level appears
    elsewhere, that column moved (a slid stack); otherwise it starts a new column. A column with
    no top in an observation has been cleared, unless the arm may hide it there: a top seen
    only in part stands at its spot, or the arm hid its top's centre; then it stays as it was;
    or a stack's top of its colour and level is seen only in part elsewhere, away from every
    other top (a slid stack the pusher hides in part): it moved there, as it was.
    Two detections closer than half a side in one observation are one top (the higher is kept)."""
    cols: list[dict] = []  # {"xy": top (x, y), "levels": {level: (colour, yaw)}}
    for obs in log.observations:
        tops: list[tuple[np.ndarray, BlockPose]] = []
        for bp in sorted(obs.blocks, key=lambda b: -b.level):  # one top per place: a second
            xy = np.asarray(bp.xyz_m, dtype=float)[:2]  # detection there is a duplicate
            if all(np.hypot(*(xy - q)) >= COLUMN_RADIUS_M for q, _ in tops):
                tops.append((xy, bp))
        free = set(range(len(cols)))
        matched: list[int | None] = []
        for xy, bp in tops:  # continuations: the same spot
            near = [(float(np.hypot(*(cols[i]["xy"] - xy))), i) for i in free]
            near = [n for n in near if n[0] < COLUMN_RADIUS_M]
            i = min(near)[1] if near else None
            if i is not None:
                free.discard(i)
            matched.append(i)
        for k, (xy, bp) in enumerate(tops):  # moved columns: spot left empty, same top elsewhere
            if matched[k] is None and bp.level > 0:
                same = [i for i in free if cols[i]["levels"].get(bp.level, (None,))[0] == bp.colour and max(cols[i]["levels"]) == bp.level]
                if same:
                    matched[k] = same[0]
                    free.discard(same[0])
        new: list[dict] = []
        for (xy, bp), i in zip(tops, matched):
            levels = {lv: v for lv, v in cols[i]["levels"].items() if lv < bp.level} if i is not None else {}
            levels[bp.level] = (bp.colour, float(bp.yaw_rad))
            new.append({"xy": xy, "levels": levels})
        for i in sorted(free):
            col = cols[i]
            if _in_part_at(obs, col):
                new.append(col)
            elif (xy := _moved_in_part(obs, col, [c["xy"] for c in new])) is not None:
                new.append({"xy": xy, "levels": col["levels"]})
            elif obs.hides(col["xy"], max(col["levels"]), _HIDDEN_CENTRE_M):
                new.append(col)
        cols = new
    scene = []
    for col in cols:
        for lv in range(max(col["levels"]) + 1):
            colour, yaw = col["levels"].get(lv, (None, 0.0))
            scene.append(SceneBlock(colour, col["xy"], yaw % (math.pi / 2), lv, True))
    return scene


def _moved_in_part(obs: Observation, col: dict, others: list[np.ndarray]) -> np.ndarray | None:
    """Where a stack's top of the column's top colour and level is seen only in part, nearest
    the column and not at any of the other columns' spots (x, y) [m]; None where none is."""
    top = max(col["levels"])
    colour = col["levels"][top][0]
    xys = [np.asarray(bp.xyz_m, float)[:2] for bp in obs.partial
           if top > 0 and bp.level == top and bp.colour == colour]
    xys = [xy for xy in xys if all(np.hypot(*(xy - o)) >= COLUMN_RADIUS_M for o in others)]
    return min(xys, key=lambda xy: float(np.hypot(*(xy - col["xy"])))) if xys else None


def _in_part_at(obs: Observation, col: dict) -> bool:
    """Is a top seen only in part at the column's spot (it still stands, partly behind the arm)?"""
    return any(float(np.hypot(*(np.asarray(bp.xyz_m, float)[:2] - col["xy"]))) < COLUMN_RADIUS_M
               for bp in obs.partial)


def max_points(rules: ScoringRules, start: StartState) -> float:
    """The most a run can score under these rules from this start (time bonus included)."""
    _, mx, _ = SCORERS[rules.scorer].rules(rules, start, [], RunLog())
    return float(sum(mx.values()) + (rules.time_bonus.max_points if rules.time_bonus else 0.0))


def score_scene(spec: TaskSpec, start: StartState, scene: list[SceneBlock], log: RunLog) -> ScoreResult:
    """Score a final scene under the task's rules and success condition."""
    rules = spec.scoring
    pts, mx, why = SCORERS[rules.scorer].rules(rules, start, scene, log)
    success = all(pts[c] >= mx[c] - 1e-9 for c in spec.success_full_points)
    if SCORERS[rules.scorer].time_bonus:
        pts["time_bonus"] = time_bonus_points(rules.time_bonus, log.sim_time_s) if success else 0.0
    if log.failure and not why:
        why = log.failure
    return ScoreResult(float(sum(pts.values())), spec.max_score, success, pts, "" if success else (why or "not complete"))


def score_ground_truth(spec: TaskSpec, start: StartState, twin: Twin, log: RunLog) -> ScoreResult:
    """Score from the simulator: the blocks' true poses (twin.body_pose("block{i}")) + the log."""
    return score_scene(spec, start, scene_from_twin(start, twin), log)


def score_camera(spec: TaskSpec, start: StartState, log: RunLog) -> ScoreResult:
    """Score from the camera alone: log.observations (in order), log.slid_path_m (the path the
    camera recorded) and log.sim_time_s, nothing else of the log; the start gives only the
    task's geometry (fixtures, path, which colour each pair or stack holds)."""
    seen = RunLog(sim_time_s=log.sim_time_s, observations=list(log.observations), slid_path_m=list(log.slid_path_m))
    return score_scene(spec, start, scene_from_observations(seen), seen)
