"""Inverse kinematics of the rexarm from the seed's DH table, and the kinematics API: the
forward kinematics (``fk``) are re-exported here, so callers import both from one place.

Pure functions of arrays. Angles [rad], lengths [m], poses as 4x4 homogeneous matrices
``T_world_tcp`` (the gripper centre point, DH frame 6, in the world frame).

The IK follows the seed's decoupling (section IV-B): wrist centre -> shoulder/elbow by
geometry (two base branches x two elbow branches), then the spherical wrist as a ZYZ Euler
triple (two flips), then joint-limit filtering. The closed forms are re-derived for this DH
table rather than copied from the seed's equations, whose sign conventions differ.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

import numpy as np

from .errors import KinematicsError, UnreachableError
from .fk import _as_q, dh_matrix, fk, fk_frames, fk_frames_many, fk_many, frame_heights, pose_error, wrap_angle
from .robot import ARM_JOINTS, L0_M, L1_M, L2_M, L3_M, LOWER_RAD, UPPER_RAD

__all__ = ["dh_matrix", "fk", "fk_frames", "frame_heights", "fk_many", "fk_frames_many", "ik", "wrap_angle", "pose_error"]

_N = len(ARM_JOINTS)
_LIMIT_TOL_RAD = 1e-9
_SINGULAR_EPS = 1e-9
# acos() near +-1 turns rounding (1e-16) into ~1e-8 rad, so a straight elbow or wrist is
# snapped to exact when within these of singular; the pose error this costs is < 1e-7.
_STRAIGHT_ELBOW_COS = 1.0 - 1e-12
_WRIST_SINGULAR_SIN = 1e-7


def _rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]).reshape(3, 3)  # flat: quicker to build


def _rot_y(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c]).reshape(3, 3)


def _wrist_solutions(R36: np.ndarray, q4_hint: float) -> list[tuple[float, float, float]]:
    """Both (q4, q5, q6) with Rz(q4) Ry(q5) Rz(q6) = R36 (frames 3 -> 6 of this DH table)."""
    (_, _, r02), (_, _, r12), (r20, r21, r22) = R36.tolist()  # floats: numpy's indexing costs more than the maths
    s5 = math.hypot(r02, r12)
    q5 = math.atan2(s5, r22)
    if s5 < _WRIST_SINGULAR_SIN:
        q5 = 0.0 if r22 > 0 else math.pi
        # q5 = 0 or pi: only q4 +- q6 is fixed. Keep q4 at the hint, solve q6.
        q4 = q4_hint
        M = _rot_y(q5).T @ _rot_z(q4).T @ R36
        q6 = math.atan2(M[1, 0], M[0, 0])
        return [(q4, q5, q6)]
    q4 = math.atan2(r12, r02)
    q6 = math.atan2(r21, -r20)
    return [(q4, q5, q6), (q4 + math.pi, -q5, q6 + math.pi)]


_LOWER = LOWER_RAD[:_N]
_UPPER = UPPER_RAD[:_N]
#: The default limits with their tolerance, as floats (ik checks each branch in Python).
_LOWER_TOL = (_LOWER - _LIMIT_TOL_RAD).tolist()
_UPPER_TOL = (_UPPER + _LIMIT_TOL_RAD).tolist()
_TWO_PI = 2 * math.pi


def _wrap(x: float) -> float:
    """wrap_angle of one float: the same operations, so the same bits as numpy's."""
    return (x + math.pi) % _TWO_PI - math.pi


def ik(
    T_world_tcp: np.ndarray,
    q_current: Sequence[float] | np.ndarray | None = None,
    *,
    lower_rad: np.ndarray | None = None,
    upper_rad: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Every in-limit joint vector reaching ``T_world_tcp`` (up to 8), nearest-first.

    With ``q_current`` the list is sorted by joint-space distance to it (and singular
    degrees of freedom keep its values); without, in a fixed branch order. Raises
    UnreachableError saying why when there is none: how far out of reach the wrist centre
    is, or which joint limits exclude every branch.
    """
    # IK runs ~10^5 times a slide: the scalar work is done on Python floats (the same IEEE
    # operations as numpy's elementwise ones, so the same bits), numpy kept for the matrix
    # products and the sums, whose rounding order is numpy's own.
    T, (px, py, pz, r02, r12, r22) = _as_pose(T_world_tcp)
    if lower_rad is None:
        lo, lo_tol = _LOWER, _LOWER_TOL
    else:
        lo = np.asarray(lower_rad, dtype=float)
        lo_tol = np.broadcast_to(lo - _LIMIT_TOL_RAD, (_N,)).tolist()
    if upper_rad is None:
        hi, hi_tol = _UPPER, _UPPER_TOL
    else:
        hi = np.asarray(upper_rad, dtype=float)
        hi_tol = np.broadcast_to(hi + _LIMIT_TOL_RAD, (_N,)).tolist()
    q_ref = None if q_current is None else _as_q(q_current)

    R = T[:3, :3]
    r, s, c3 = _wrist_reach(px, py, pz, r02, r12, r22)
    Q = _solutions(R, _q1_front(px, py, r02, r12, r, q_ref), r, s, c3, _q4_hint(q_ref), lo, hi, lo_tol, hi_tol)
    return _nearest_first(Q, q_ref)


def _as_pose(T_world_tcp: np.ndarray) -> tuple[np.ndarray, tuple[float, ...]]:
    """T_world_tcp as a float array, checked finite 4x4, and its (px, py, pz, r02, r12, r22) as floats."""
    T = np.asarray(T_world_tcp, dtype=float)
    if T.shape != (4, 4):
        raise KinematicsError(f"T_world_tcp must be a finite 4x4 matrix, got shape {T.shape}")
    (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), last_row = T.tolist()
    if not all(map(math.isfinite, (r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz, *last_row))):
        raise KinematicsError(f"T_world_tcp must be a finite 4x4 matrix, got shape {T.shape}")
    return T, (px, py, pz, r02, r12, r22)


def _wrist_reach(px: float, py: float, pz: float, r02: float, r12: float, r22: float) -> tuple[float, float, float]:
    """The wrist centre's distance r from the base axis and height s over the shoulder, and the
    elbow's cosine c3, of a tcp at (px, py, pz) with approach (r02, r12, r22); raises
    UnreachableError saying how far out of reach the wrist centre is."""
    # p_wrist = p - L3 R[:, 2] (seed eq. 5)
    x, y, z = px - L3_M * r02, py - L3_M * r12, pz - L3_M * r22
    r = math.hypot(x, y)
    s = z - L0_M
    reach_sq = r * r + s * s
    c3 = (reach_sq - L1_M**2 - L2_M**2) / (2 * L1_M * L2_M)
    if c3 > 1.0 + 1e-12 or c3 < -1.0 - 1e-12:
        dist = math.sqrt(reach_sq)
        if c3 > 1.0:
            why = f"{(dist - (L1_M + L2_M)) * 1e3:.1f} mm beyond the arm's reach ({(L1_M + L2_M) * 1e3:.1f} mm)"
        else:
            why = f"{(abs(L1_M - L2_M) - dist) * 1e3:.1f} mm inside the arm's minimum reach"
        raise UnreachableError(
            f"pose out of reach: wrist centre at ({x * 1e3:.1f}, {y * 1e3:.1f}, {z * 1e3:.1f}) mm is "
            f"{dist * 1e3:.1f} mm from the shoulder axis, {why}"
        )
    c3 = min(1.0, max(-1.0, c3))
    if abs(c3) > _STRAIGHT_ELBOW_COS:
        c3 = math.copysign(1.0, c3)
    return r, s, c3


def _q1_front(px: float, py: float, r02: float, r12: float, r: float, q_ref: np.ndarray | None) -> float:
    """The front branch's base angle: towards the wrist centre, or where it is on the base
    axis (q1 free) q_ref's (0 without one)."""
    if r < _SINGULAR_EPS:
        return float(q_ref[0]) if q_ref is not None else 0.0
    return math.atan2(py - L3_M * r12, px - L3_M * r02)


def _q4_hint(q_ref: np.ndarray | None) -> float:
    """q4 where the wrist is singular: q_ref's (0 without one)."""
    return float(q_ref[3]) if q_ref is not None else 0.0


def _solutions(R: np.ndarray, q1_front: float, r: float, s: float, c3: float, q4_hint: float, lo: np.ndarray,
               hi: np.ndarray, lo_tol: list[float], hi_tol: list[float]) -> np.ndarray:
    """The in-limit branches, wrapped, clipped and deduplicated, one per row in the fixed
    branch order; raises _LimitsExclude when there is none."""
    branch = (R, q1_front, r, s, c3, q4_hint)
    rows = _branches(*branch, lo_tol, hi_tol)

    ok = _in_limits(rows, lo_tol, hi_tol)
    if not ok:
        raise _LimitsExclude((R.copy(), *branch[1:]), lo, hi)
    return _dedupe(np.minimum(np.maximum(np.array(ok), lo), hi))  # np.clip's values, without its overhead


def _in_limits(rows: list[tuple[float, ...]], lo_tol: list[float], hi_tol: list[float]) -> list[list[float]]:
    """The rows wrapped (_wrap, inline), those within the limits (with their tolerance)."""
    pi, two_pi = math.pi, _TWO_PI
    ok = []
    for row in rows:
        c = [(v + pi) % two_pi - pi for v in row]
        if all(map(operator.le, lo_tol, c)) and all(map(operator.le, c, hi_tol)):
            ok.append(c)
    return ok


def _nearest_first(Q: np.ndarray, q_ref: np.ndarray | None) -> list[np.ndarray]:
    """The solutions Q (rows, in branch order) as ik returns them: sorted by joint travel from
    q_ref (stable: ties keep the branch order), as they are without one."""
    if q_ref is not None and len(Q) > 1:
        # Joint travel, not the wrapped difference: every joint's limits lie within +-180 deg, so
        # a servo at 170 deg reaches -170 deg the long way round (340 deg), never across. (A
        # reference given unwrapped, e.g. a base direction of 315 deg, counts as -45.)
        dist = np.abs(Q - wrap_angle(q_ref)).sum(axis=1)
        Q = Q[np.argsort(dist, kind="stable")]
    return list(Q)


def _branches(R: np.ndarray, q1_front: float, r: float, s: float, c3: float, q4_hint: float,
              lo_tol: list[float] | None = None, hi_tol: list[float] | None = None) -> list[tuple[float, ...]]:
    """The IK branches (q1..q6, unwrapped) of a wrist centre r out from the base axis and s
    above the shoulder, the elbow's cosine c3, for the tcp rotation R: two bases x two elbows
    x two wrist flips. With limits (each with its tolerance), an arm branch whose base, shoulder
    or elbow is out of them is left out before its wrist is solved (ik would drop its rows)."""
    rows = _base_rows(R, q1_front, r, s, c3, q4_hint, lo_tol, hi_tol)
    rows += _base_rows(R, q1_front + math.pi, -r, s, c3, q4_hint, lo_tol, hi_tol)
    return rows


def _base_rows(R: np.ndarray, q1: float, rho: float, s: float, c3: float, q4_hint: float,
               lo_tol: list[float] | None, hi_tol: list[float] | None) -> list[tuple[float, ...]]:
    """_branches' rows of one base q1 (the wrist centre rho out along it): two elbows x two wrist flips."""
    pi, two_pi = math.pi, _TWO_PI
    rows: list[tuple[float, ...]] = []
    if lo_tol is not None and not lo_tol[0] <= (q1 + pi) % two_pi - pi <= hi_tol[0]:
        return rows
    Rz = None
    for q3 in (math.acos(c3), -math.acos(c3)):
        q2 = math.atan2(rho, s) - math.atan2(L2_M * math.sin(q3), L1_M + L2_M * math.cos(q3))
        if lo_tol is None or (lo_tol[1] <= (q2 + pi) % two_pi - pi <= hi_tol[1]
                              and lo_tol[2] <= (q3 + pi) % two_pi - pi <= hi_tol[2]):
            if Rz is None:
                Rz = _rot_z(-q1)
            # For this DH table R_world_3 = Rz(q1) Ry(q2 + q3), so R_3_6 = Ry(-(q2+q3)) Rz(-q1) R.
            R36 = _rot_y(-(q2 + q3)) @ Rz @ R  # seed eq. 10
            for q4, q5, q6 in _wrist_solutions(R36, q4_hint):
                rows.append((q1, q2, q3, q4, q5, q6))
        if abs(c3) == 1.0:
            break  # elbow straight: both elbow branches coincide
    return rows


def _dedupe(Q: np.ndarray) -> np.ndarray:
    """The rows of Q (solutions, one per row) not the same as an earlier row (every joint
    within 1e-9 rad, wrapped)."""
    if len(Q) < 2:
        return Q
    keep = _distinct(Q.tolist())
    return Q if len(keep) == len(Q) else Q[keep]


def _distinct(rows: list[list[float]]) -> list[int]:
    """_dedupe's rows kept, by index, of rows given as lists of floats."""
    pi, two_pi = math.pi, _TWO_PI
    keep = []
    for i, a in enumerate(rows):
        for b in rows[:i]:
            # every angle is within +-pi: a joint this far apart cannot wrap to within 1e-9 (the
            # base tells two bases apart, the shoulder two elbows, wrist1 two wrist flips)
            if (1e-6 < abs(a[0] - b[0]) < two_pi - 1e-6 or 1e-6 < abs(a[1] - b[1]) < two_pi - 1e-6
                    or 1e-6 < abs(a[3] - b[3]) < two_pi - 1e-6):
                continue
            if all(abs((u - v + pi) % two_pi - pi) < 1e-9 for u, v in zip(a, b)):  # _wrap(u - v)
                break
        else:
            keep.append(i)
    return keep


class _LimitsExclude(UnreachableError):
    """UnreachableError for a pose whose every branch breaks a joint limit, the message worked
    out when read: grasp searches raise and catch thousands of these and read none."""

    def __init__(self, branch: tuple, lo: np.ndarray, hi: np.ndarray) -> None:
        super().__init__()
        self._why = (branch, lo, hi)

    def __str__(self) -> str:
        branch, lo, hi = self._why
        return _limit_report(list(wrap_angle(np.array(_branches(*branch)))), lo, hi)  # every branch, wrapped

    def __reduce__(self):  # pickles as a plain UnreachableError carrying the message
        return UnreachableError, (str(self),)


def _limit_report(candidates: list[np.ndarray], lo: np.ndarray, hi: np.ndarray) -> str:
    """Name the joints whose limits exclude every branch, with the angles each branch needs."""
    violated: list[set[int]] = []
    needs: dict[int, list[float]] = {i: [] for i in range(_N)}
    for q in candidates:
        bad = {i for i in range(_N) if q[i] < lo[i] - _LIMIT_TOL_RAD or q[i] > hi[i] + _LIMIT_TOL_RAD}
        violated.append(bad)
        for i in bad:
            needs[i].append(math.degrees(q[i]))
    common = set.intersection(*violated) if violated else set()
    culprits = sorted(common) if common else sorted(set.union(*violated))
    detail = "; ".join(
        f"{ARM_JOINTS[i]} limits [{math.degrees(lo[i]):.1f}, {math.degrees(hi[i]):.1f}] deg, branches need "
        + ", ".join(f"{v:.1f}" for v in sorted(set(round(v, 1) for v in needs[i])))
        for i in culprits
    )
    who = "the limits of " + ", ".join(ARM_JOINTS[i] for i in culprits)
    if not common:
        who = "a mix of joint limits (" + ", ".join(ARM_JOINTS[i] for i in culprits) + ")"
    return f"pose reachable but {who} exclude every IK branch ({len(candidates)}): {detail}"
