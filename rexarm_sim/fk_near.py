"""Forward kinematics to within rounding (~1e-15), cheaper than kinematics' exact products:
for checks that compare a height or a point with a bound and decide only where the number is
further from it than that (the exact values decide the rest), so their answers stay the
exact ones'.
"""

from __future__ import annotations

import math

import numpy as np

from .fk import _DH_COLUMNS, _DH_TRIG, _N

__all__ = ["frame_heights_near", "tcp_height_row_near", "fk_many_near"]


def frame_heights_near(q_rad: np.ndarray | list[float], last: int = _N) -> list[float]:
    """frame_heights' values to within rounding (a few 1e-17 m: sums in another order, no
    matrices), for checks that decide only where the number is not that close [m]."""
    return [row[3] for row in _height_rows(q_rad, last)]


def tcp_height_row_near(q_rad: np.ndarray) -> list[float]:
    """The third row of fk(q_rad) (how high the tcp's axes reach, and its origin) to within
    rounding, as frame_heights_near's."""
    return _height_rows(q_rad, _N)[-1]


def _height_rows(q_rad: np.ndarray | list[float], last: int) -> list[list[float]]:
    """The third rows of T_world_i for i = 1..last, summed on floats (q_rad: an array, or its floats)."""
    rows = []
    r0, r1, r2, r3 = 0.0, 0.0, 1.0, 0.0  # frame 0's
    for qi, (offset, d, a, ca, sa) in zip((q_rad if isinstance(q_rad, list) else q_rad.tolist())[:last], _DH_TRIG):
        ct, st = math.cos(qi + offset), math.sin(qi + offset)
        r0, r1, r2, r3 = (r0 * ct + r1 * st, (r1 * ct - r0 * st) * ca + r2 * sa, (r0 * st - r1 * ct) * sa + r2 * ca,
                          (r0 * ct + r1 * st) * a + r2 * d + r3)
        rows.append([r0, r1, r2, r3])
    return rows


def fk_many_near(q_rad: np.ndarray) -> np.ndarray:
    """fk_many's poses to within rounding (~1e-15: numpy's cos and sin, the identity not
    multiplied in) for an (N, 6) array of finite angles (unchecked), for checks that decide
    only where the numbers are not that close."""
    n = len(q_rad)
    theta = q_rad + _DH_COLUMNS[0]
    ct, st = np.cos(theta), np.sin(theta)
    _, d, a, ca, sa = _DH_COLUMNS
    A = np.zeros((n, _N, 4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, d
    A[..., 3, 3] = 1.0
    T = A[:, 0]
    for j in range(1, _N):
        T = T @ A[:, j]
    return T
