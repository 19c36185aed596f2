"""A straight tcp line through the points the stroke planner checked on it (strokes.walk's, every
params.walk_step_m), for where the finely sampled line (trajectory.plan_line) leaves its IK
branch between two of them: a joint just past its limit there (the elbow, folded near the
base) makes the nearest solution jump to another branch, where a few hundredths of a degree
less would not. Between the checked points the arm moves in joint space, as long as that
keeps the tcp within params.knot_line_dev_m of the line.
"""

from __future__ import annotations

import math

import numpy as np

from ...kinematics import fk, fk_many
from ...trajectory import SAMPLE_DT_S, Trajectory, plan_segment
from .params import DEFAULT_PARAMS, SlideParams
from .strokes import solve

__all__ = ["knot_line", "line_knots"]


def line_knots(q: np.ndarray, T_to: np.ndarray, params: SlideParams = DEFAULT_PARAMS) -> np.ndarray | None:
    """Configurations at the straight tcp line's points from q's pose to T_to (same orientation),
    every params.walk_step_m, q first: each solved nearest the last on its IK branch, the links
    clear (strokes.solve); None where some point is not."""
    q = np.asarray(q, dtype=float)
    p0 = fk(q)[:3, 3]
    dp = np.asarray(T_to, dtype=float)[:3, 3] - p0
    n = max(1, math.ceil(float(np.linalg.norm(dp)) / params.walk_step_m))
    knots = [q]
    for k in range(1, n + 1):
        T = np.array(T_to, dtype=float)
        T[:3, 3] = p0 + (k / n) * dp
        q_k = solve(T, knots[-1], params, margin=k < n)
        if q_k is None:
            return None
        knots.append(np.asarray(q_k, dtype=float))
    return np.array(knots)


def knot_line(q: np.ndarray, T_to: np.ndarray, v_m_s: float, params: SlideParams = DEFAULT_PARAMS,
              dt_s: float = SAMPLE_DT_S) -> Trajectory | None:
    """The line q's pose -> T_to, rest to rest at up to v_m_s [m/s] along it as plan_line times
    it, through line_knots' configurations (joint-space between them); None where they do not
    exist, or where the tcp between two of them strays more than params.knot_line_dev_m off the
    line, or a joint would turn more than params.branch_jump_rad between two samples."""
    knots = line_knots(q, T_to, params)
    if knots is None:
        return None
    n = len(knots) - 1
    if n == 0:
        return Trajectory(np.zeros(1), knots[:1].copy(), np.zeros((1, knots.shape[1])))
    p0, p1 = fk(knots[0])[:3, 3], np.asarray(T_to, dtype=float)[:3, 3]
    dist = float(np.linalg.norm(p1 - p0))
    # the distance along the line as one coordinate: plan_segment's profile and duration are plan_line's
    u = plan_segment(np.zeros(1), np.array([float(n)]), v_m_s * n / dist, dt_s=dt_s)
    s = np.clip(u.q_rad[:, 0], 0.0, float(n))
    k = np.minimum(np.floor(s).astype(int), n - 1)
    qs = knots[k] + (s - k)[:, None] * (knots[k + 1] - knots[k])
    mid = 0.5 * (knots[:-1] + knots[1:])  # the tcp strays furthest from the chord about halfway
    along = p0 + ((np.arange(n) + 0.5) / n)[:, None] * (p1 - p0)
    if float(np.max(np.linalg.norm(fk_many(mid)[:, :3, 3] - along, axis=1))) > params.knot_line_dev_m:
        return None
    if len(qs) > 1 and float(np.max(np.abs(np.diff(qs, axis=0)))) > params.branch_jump_rad:
        return None
    qd = np.zeros_like(qs)
    qd[1:-1] = (qs[2:] - qs[:-2]) / (u.t_s[2:] - u.t_s[:-2])[:, None]
    return Trajectory(u.t_s, qs, qd)
