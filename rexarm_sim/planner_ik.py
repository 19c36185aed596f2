"""IK as the planners ask it, thousands of times a plan: the nearest solution alone
(ik_nearest), or one pose for several references (ik_each, or nearest_each for the nearest alone). Each answer is kinematics.ik's,
bit for bit: the same branches, wrapped, clipped and deduplicated the same way, ties in
joint travel kept in ik's branch order; only work that cannot change it is left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from . import kinematics as K
from .errors import UnreachableError
from .robot import L1_M, L2_M

__all__ = ["ik_each", "ik_nearest", "nearest_each", "nearest_row"]

_LOWER_L, _UPPER_L = K._LOWER.tolist(), K._UPPER.tolist()


def ik_each(T_world_tcp: np.ndarray, q_refs: Sequence[Sequence[float] | np.ndarray]) -> list[list[np.ndarray] | None]:
    """ik(T_world_tcp, q_ref) for each of q_refs (the default limits), None where it raises
    UnreachableError: the branches solved once for the references that share them (the same
    wrist hint, and the same base where the wrist centre is on the base axis), each sorted
    from ik's own branch order, so each list is ik's, bit for bit."""
    T, (px, py, pz, r02, r12, r22) = K._as_pose(T_world_tcp)
    refs = [K._as_q(q) for q in q_refs]
    R = T[:3, :3]
    try:
        r, s, c3 = K._wrist_reach(px, py, pz, r02, r12, r22)
    except UnreachableError:
        return [None] * len(refs)
    solved: dict[tuple[str, str], np.ndarray | None] = {}  # by (q1_front, q4 hint), bit for bit (signed zeros apart)
    out: list[list[np.ndarray] | None] = []
    for q_ref in refs:
        q1_front, q4_hint = K._q1_front(px, py, r02, r12, r, q_ref), K._q4_hint(q_ref)
        key = (q1_front.hex(), q4_hint.hex())
        if key in solved:
            Q = None if solved[key] is None else solved[key].copy()  # each list its own arrays, as ik's
        else:
            try:
                Q = solved[key] = K._solutions(R, q1_front, r, s, c3, q4_hint, K._LOWER, K._UPPER, K._LOWER_TOL,
                                               K._UPPER_TOL)
            except UnreachableError:
                Q = solved[key] = None
        out.append(None if Q is None else K._nearest_first(Q, q_ref))
    return out


def nearest_each(T_world_tcp: np.ndarray, q_refs: Sequence[Sequence[float] | np.ndarray]
                 ) -> list[tuple[tuple[int, int], np.ndarray] | None]:
    """ik(T_world_tcp, q_ref)[0] for each of q_refs (the default limits), None where ik raises
    UnreachableError, as (which, row): ``which`` names the distinct rows, (branch set, row in
    it) (references whose nearest is the same row share it, read only). The branches solved once for the references
    that share them, as ik_each's, on floats; the nearest is the first row of the least joint
    travel, which ik's stable sort puts first."""
    T, (px, py, pz, r02, r12, r22) = K._as_pose(T_world_tcp)
    refs = [K._as_q(q).tolist() for q in q_refs]
    R = T[:3, :3]
    try:
        r, s, c3 = K._wrist_reach(px, py, pz, r02, r12, r22)
    except UnreachableError:
        return [None] * len(refs)
    pi, two_pi, lo_tol, hi_tol = math.pi, K._TWO_PI, K._LOWER_TOL, K._UPPER_TOL
    solved: dict[tuple[str, str], tuple[int, list[list[float]], dict[int, np.ndarray]] | None] = {}
    out: list[tuple[int, np.ndarray] | None] = []
    for q_ref in refs:
        q1_front, q4_hint = K._q1_front(px, py, r02, r12, r, q_ref), K._q4_hint(q_ref)
        key = (q1_front.hex(), q4_hint.hex())  # bit for bit (signed zeros apart)
        if key not in solved:  # kinematics._solutions' rows, on floats (np.clip's values, deduplicated)
            ok = K._in_limits(K._branches(R, q1_front, r, s, c3, q4_hint, lo_tol, hi_tol), lo_tol, hi_tol)
            rows = [[min(max(v, a), b) for v, a, b in zip(row, _LOWER_L, _UPPER_L)] for row in ok]
            if len(rows) > 1:
                rows = [rows[k] for k in K._distinct(rows)]
            solved[key] = (len(solved), rows, {}) if rows else None
        if solved[key] is None:
            out.append(None)
            continue
        which, rows, arrays = solved[key]
        i = 0
        if len(rows) > 1:  # kinematics._nearest_first's distances (_travel), the first of the least
            w = [(v + pi) % two_pi - pi for v in q_ref]
            least = math.inf
            for k, row in enumerate(rows):
                d = _travel(row, w)
                if d < least:
                    i, least = k, d
        if i not in arrays:
            arrays[i] = np.array(rows[i])
            arrays[i].flags.writeable = False
        out.append(((which, i), arrays[i]))
    return out


def ik_nearest(T_world_tcp: np.ndarray, q_ref: Sequence[float] | np.ndarray) -> np.ndarray | None:
    """ik(T_world_tcp, q_ref)[0] (the default limits), None where ik raises UnreachableError:
    the nearest solution, the rest left unsorted, and an arm branch (base and elbow) left
    without its wrist solved where its base, shoulder or elbow alone is further from q_ref
    than a solution found already."""
    T, pose = K._as_pose(T_world_tcp)
    row = nearest_row(T[:3, :3], *pose, K._as_q(q_ref).tolist())
    return None if row is None else np.array(row)


def nearest_row(R: np.ndarray, px: float, py: float, pz: float, r02: float, r12: float, r22: float,
                q: list[float]) -> list[float] | None:
    """ik_nearest's answer as floats, for a pose given as its rotation R (3 x 3), position and
    approach axis (R's last column) as floats and q_ref as floats, all finite (unchecked)."""
    try:
        r, s, c3 = K._wrist_reach(px, py, pz, r02, r12, r22)
    except UnreachableError:
        return None
    pi, two_pi = math.pi, K._TWO_PI
    w = [(v + pi) % two_pi - pi for v in q]  # wrap_angle's operations on floats: the same bits
    arms = _arm_branches(K._q1_front(px, py, r02, r12, r, q), r, s, c3, w[:3])
    # An arm branch's rows are never duplicates of another's (their bases differ by pi, or
    # their elbows by more than 1e-6), so each is deduplicated alone; and every row's distance
    # (a sum of non-negative terms) is at least its arm's bound.
    q4_hint = K._q4_hint(q)
    solved: dict[int, list[tuple[float, list[float]]]] = {}  # by arm: its rows, each with its travel from w
    best = math.inf
    for bound, i, q1, q2, q3 in sorted(arms):
        if bound > best:
            break  # this arm's rows and the rest's all further than a solution found
        R36 = K._rot_y(-(q2 + q3)) @ K._rot_z(-q1) @ R  # as kinematics._base_rows
        ok = K._in_limits([(q1, q2, q3, *wr) for wr in K._wrist_solutions(R36, q4_hint)], K._LOWER_TOL, K._UPPER_TOL)
        if ok:
            # np.clip's values (np.minimum(np.maximum(...))), on floats
            rows = [[min(max(v, a), b) for v, a, b in zip(row, _LOWER_L, _UPPER_L)] for row in ok]
            if len(rows) > 1:
                rows = [rows[k] for k in K._distinct(rows)]
            solved[i] = [(_travel(row, w), row) for row in rows]
            best = min(best, min(d for d, _ in solved[i]))
    if not solved:
        return None
    # ik's rows in its order (less some that cannot be nearest): the first of the least travel
    pick, least = None, math.inf
    for i in sorted(solved):
        for d, row in solved[i]:
            if d < least:
                pick, least = row, d
    return pick


def _travel(row: list[float], w: list[float]) -> float:
    """kinematics._nearest_first's joint travel, np.abs(row - w).sum(): on floats, numpy's
    sum of a row of six in its order (first to last)."""
    a0, a1, a2, a3, a4, a5 = (abs(u - v) for u, v in zip(row, w))
    return ((((a0 + a1) + a2) + a3) + a4) + a5


def _arm_branches(q1_front: float, r: float, s: float, c3: float, w: list[float]) -> list[tuple]:
    """(bound, index, q1, q2, q3) of each arm branch kinematics._base_rows solves a wrist for (the default
    limits), in its order: bound, the largest of the base's, shoulder's and elbow's travel from
    w (the reference's first three angles, wrapped), wrapped and clipped as ik's rows are."""
    pi, two_pi = math.pi, K._TWO_PI
    lo, hi, lo_tol, hi_tol = _LOWER_L, _UPPER_L, K._LOWER_TOL, K._UPPER_TOL
    arms = []
    for q1, rho in ((q1_front, r), (q1_front + math.pi, -r)):
        c1 = (q1 + pi) % two_pi - pi
        if not lo_tol[0] <= c1 <= hi_tol[0]:
            continue
        b1 = abs(min(max(c1, lo[0]), hi[0]) - w[0])
        for q3 in (math.acos(c3), -math.acos(c3)):
            q2 = math.atan2(rho, s) - math.atan2(L2_M * math.sin(q3), L1_M + L2_M * math.cos(q3))
            c2, c3w = (q2 + pi) % two_pi - pi, (q3 + pi) % two_pi - pi
            if lo_tol[1] <= c2 <= hi_tol[1] and lo_tol[2] <= c3w <= hi_tol[2]:
                bound = max(b1, abs(min(max(c2, lo[1]), hi[1]) - w[1]), abs(min(max(c3w, lo[2]), hi[2]) - w[2]))
                arms.append((bound, len(arms), q1, q2, q3))
            if abs(c3) == 1.0:
                break  # elbow straight: both elbow branches coincide
    return arms
