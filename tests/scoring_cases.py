"""Shared cases for the scorer tests (test_scoring.py, test_scoring_camera.py): task files,
hand-built final states, what the camera sees of them, and the two scorers run on them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.rehearsal.scoring import score_camera, score_ground_truth
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.rehearsal.types import BlockPose, Observation, RunLog
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_SIZE_M

ROOT = Path(__file__).resolve().parents[1]
S = BLOCK_SIZE_M

State = dict[str, tuple[float, float, int, float]]  # colour -> x [m], y [m], level, yaw [rad]


def _task(name):
    return load_task(ROOT / "tasks" / f"{name}.toml")


def _state(start) -> State:
    return {b.colour: (b.x_m, b.y_m, b.level, b.yaw_rad) for b in start.layout.blocks}


def _twin(start, final: State) -> Twin:
    """A twin whose block{i} (start order) stands where `final` says."""
    blocks = []
    for i, b in enumerate(start.layout.blocks):
        x, y, level, yaw = final[b.colour]
        blocks.append(Block(f"block{i}", (x, y, level * S), yaw, colour=b.colour))
    return Twin(blocks=blocks)


def _tops(t: float, state: State) -> Observation:
    """What the camera sees of a state: the top block of each column."""
    cols: dict[tuple[float, float], tuple[int, str, float]] = {}
    for c, (x, y, level, yaw) in state.items():
        key = next((k for k in cols if math.hypot(k[0] - x, k[1] - y) < S / 2), (x, y))
        if key not in cols or cols[key][0] < level:
            cols[key] = (level, c, yaw)
    blocks = tuple(
        BlockPose(c, np.array([x, y, (lv + 1) * S]), yaw % (math.pi / 2), lv) for (x, y), (lv, c, yaw) in cols.items()
    )
    return Observation(t, blocks)


def _stack_moves(colours, x, y, yaw=0.3):
    """Each colour onto a stack at (x, y) in turn, as _run's moves."""
    return [(c, (x, y, i, yaw)) for i, c in enumerate(colours)]


def _run(spec, start, moves: list[tuple[str, tuple[float, float, int, float]]], t_end: float, **log_kw):
    """Apply moves one by one from the start; the camera observes after each (as the runner's
    verify step does). Returns (ground-truth result, camera result, final state)."""
    state = _state(start)
    obs = [_tops(0.0, state)]
    for k, (colour, pose) in enumerate(moves):
        state = {**state, colour: pose}
        obs.append(_tops(t_end * (k + 1) / len(moves), state))
    log = RunLog(sim_time_s=t_end, observations=obs, **log_kw)
    gt = score_ground_truth(spec, start, _twin(start, state), log)
    cam = score_camera(spec, start, log)
    return gt, cam


def _agree(gt, cam):
    assert gt.breakdown == pytest.approx(cam.breakdown) and gt.success == cam.success, (gt, cam)
    assert sum(gt.breakdown.values()) == pytest.approx(gt.score)




def _square_path(start, step_m=0.005, upto=3):
    pts = []
    c = np.array(start.path_m)
    for a, b in zip(c[:upto], c[1 : upto + 1]):
        n = int(np.ceil(np.linalg.norm(b - a) / step_m))
        pts += [a + (b - a) * k / n for k in range(n)]
    pts.append(c[upto])
    return pts
