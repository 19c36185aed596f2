"""Forward kinematics of the rexarm from the seed's DH table (section IV-A).

Pure functions of arrays. Angles [rad], lengths [m], poses as 4x4 homogeneous matrices
``T_world_tcp`` (the gripper centre point, DH frame 6, in the world frame). ``kinematics``
re-exports these beside the IK.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .errors import KinematicsError
from .robot import ARM_JOINTS, DH

__all__ = ["dh_matrix", "fk", "fk_frames", "frame_heights", "fk_many", "fk_frames_many", "wrap_angle", "pose_error"]

_N = len(ARM_JOINTS)

def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha) (seed eq. 3)."""
    return _dh(math.cos(theta), math.sin(theta), d, a, math.cos(alpha), math.sin(alpha))


def _dh(ct: float, st: float, d: float, a: float, ca: float, sa: float) -> np.ndarray:
    """dh_matrix from the cosines and sines of theta and alpha."""
    return np.array([ct, -st * ca, st * sa, a * ct, st, ct * ca, -ct * sa, a * st, 0.0, sa, ca, d, 0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def _as_q(q_rad: Sequence[float] | np.ndarray, n: int = _N) -> np.ndarray:
    q = np.asarray(q_rad, dtype=float).reshape(-1)
    if q.shape != (n,):
        raise KinematicsError(f"expected {n} joint angles ({', '.join(ARM_JOINTS[:n])}), got {q.size}")
    if not all(map(math.isfinite, q.tolist())):  # np.isfinite's answer, without its overhead
        raise KinematicsError(f"joint angles must be finite, got {q.tolist()}")
    return q


#: DH rows with cos(alpha), sin(alpha) worked out once: (offset, d, a, cos alpha, sin alpha).
_DH_TRIG = tuple((offset, d, a, math.cos(alpha), math.sin(alpha)) for offset, d, a, alpha in DH)
#: The same as columns (offset, d, a, cos alpha, sin alpha), one entry per joint.
_DH_COLUMNS = tuple(np.array(c) for c in zip(*_DH_TRIG))


_EYE4 = np.eye(4)
_EYE4.setflags(write=False)


def fk_frames(q_rad: Sequence[float] | np.ndarray, last: int = _N) -> list[np.ndarray]:
    """The DH frames T_world_i for i = 0..last (seed eq. 4; default all, the last one
    T_world_tcp). Frame i depends on the first i joint angles only."""
    # the alphas' trigonometry worked out once: stroke planning runs this ~10^5 times a slide,
    # where it cost as much as the products
    T = _EYE4.copy()
    frames = [T]
    for qi, (offset, d, a, ca, sa) in zip(_as_q(q_rad).tolist()[:last], _DH_TRIG):
        T = T @ _dh(math.cos(qi + offset), math.sin(qi + offset), d, a, ca, sa)
        frames.append(T)
    return frames


def frame_heights(q_rad: np.ndarray, last: int = _N) -> list[float]:
    """The heights of DH frames 1..last at q_rad (6 finite angles, unchecked) [m]: fk_frames'
    values (the first frame not multiplied into the identity, which can only flip the sign of
    a zero), for checks that compare them with a number."""
    flat = []  # _dh's entries of every joint, built as one array
    for qi, (offset, d, a, ca, sa) in zip(q_rad.tolist()[:last], _DH_TRIG):
        ct, st = math.cos(qi + offset), math.sin(qi + offset)
        flat += (ct, -st * ca, st * sa, a * ct, st, ct * ca, -ct * sa, a * st, 0.0, sa, ca, d, 0.0, 0.0, 0.0, 1.0)
    A = np.array(flat).reshape(-1, 4, 4)
    T = A[0]
    z = [float(T[2, 3])]
    for j in range(1, len(A)):
        T = T @ A[j]
        z.append(float(T[2, 3]))
    return z


def fk(q_rad: Sequence[float] | np.ndarray) -> np.ndarray:
    """T_world_tcp (4x4, metres) for the six arm joint angles [rad]."""
    return fk_frames(q_rad)[-1]


def fk_many(q_rad: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    """T_world_tcp for each row of an (N, 6) array of joint angles [rad], as (N, 4, 4): the
    same values as fk() row by row, ~5x faster for a path's samples."""
    return fk_frames_many(q_rad)[:, _N]


def fk_frames_many(q_rad: Sequence[Sequence[float]] | np.ndarray, last: int = _N) -> np.ndarray:
    """fk_frames for each row of an (N, 6) array of joint angles [rad]: (N, last + 1, 4, 4),
    frame i of row k equal to fk_frames(q_rad[k])[i]."""
    Q = np.asarray(q_rad, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != _N:
        raise KinematicsError(f"expected rows of {_N} joint angles ({', '.join(ARM_JOINTS)}), got shape {Q.shape}")
    if not np.isfinite(Q).all():
        raise KinematicsError("joint angles must be finite")
    n = len(Q)
    # _dh's entries for every row and joint at once, with math's cos and sin, as fk's (numpy's
    # may differ in the last bit on other machines)
    theta = (Q[:, :last] + _DH_COLUMNS[0][:last]).ravel().tolist()
    ct = np.fromiter(map(math.cos, theta), float, len(theta)).reshape(n, last)
    st = np.fromiter(map(math.sin, theta), float, len(theta)).reshape(n, last)
    _, d, a, ca, sa = (c[:last] for c in _DH_COLUMNS)
    A = np.zeros((n, last, 4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, d
    A[..., 3, 3] = 1.0
    frames = np.empty((n, last + 1, 4, 4))
    frames[:, 0] = np.eye(4)
    T = frames[:, 0]
    for j in range(last):
        T = T @ A[:, j]
        frames[:, j + 1] = T
    return frames


def wrap_angle(x: np.ndarray | float) -> np.ndarray | float:
    """Wrap angle(s) to [-pi, pi)."""
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation error [m], rotation error [rad]) between two poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    R = T_a[:3, :3].T @ T_b[:3, :3]
    # atan2 of (sin, cos) of the rotation angle: exact near 0, where acos(trace) is not.
    s = 0.5 * math.sqrt((R[2, 1] - R[1, 2]) ** 2 + (R[0, 2] - R[2, 0]) ** 2 + (R[1, 0] - R[0, 1]) ** 2)
    return dp, math.atan2(s, (np.trace(R) - 1.0) / 2.0)
