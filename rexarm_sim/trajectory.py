"""Joint-space trajectories per seed section III: cubic or quintic per joint, zero end
velocities (and accelerations for quintic), all joints arriving together.

Duration T = alpha * 2 * max|dq| / v_max. alpha is chosen so the fastest joint's peak speed
equals v_max exactly: a cubic's peak speed is 1.5 dq / T, so alpha = 0.75; a quintic's is
1.875 dq / T, so alpha = 0.9375. Samples every 0.05 s, each sent as position + speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import CommandError, UnreachableError

__all__ = ["Trajectory", "ALPHA", "SAMPLE_DT_S", "segment_duration_s", "plan_segment", "plan_path", "plan_line"]

#: Sample period of the course's trajectory follower [s] (seed III-A).
SAMPLE_DT_S = 0.05
#: alpha per profile: the peak speed of the fastest joint equals v_max.
ALPHA = {"cubic": 0.75, "quintic": 0.9375}


@dataclass(frozen=True)
class Trajectory:
    """Samples t [s] (N,), q [rad] (N, J), qd [rad/s] (N, J); t[0] = 0."""

    t_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def __len__(self) -> int:
        return len(self.t_s)


def segment_duration_s(q0: np.ndarray, qf: np.ndarray, v_max_rad_s: float, alpha: float) -> float:
    """T = alpha * 2 * max|qf - q0| / v_max (seed eq. 1)."""
    if not v_max_rad_s > 0:
        raise CommandError(f"v_max must be > 0 rad/s, got {v_max_rad_s}")
    return float(alpha * 2.0 * np.max(np.abs(np.asarray(qf) - np.asarray(q0))) / v_max_rad_s)


def _profile(kind: str, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised position s(tau) and ds/dtau for tau in [0, 1]."""
    if kind == "cubic":  # solution of seed eq. 2 with v0 = vf = 0
        return 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2
    if kind == "quintic":  # also a0 = af = 0
        return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    raise CommandError(f"unknown trajectory profile {kind!r}; available: {', '.join(ALPHA)}")


def plan_segment(
    q0: Sequence[float] | np.ndarray,
    qf: Sequence[float] | np.ndarray,
    v_max_rad_s: float,
    *,
    kind: str = "cubic",
    alpha: float | None = None,
    dt_s: float = SAMPLE_DT_S,
) -> Trajectory:
    """One rest-to-rest segment q0 -> qf, sampled every dt_s (last sample exactly at T)."""
    q0 = np.asarray(q0, dtype=float)
    qf = np.asarray(qf, dtype=float)
    if q0.shape != qf.shape:
        raise CommandError(f"segment ends differ in length: {q0.size} vs {qf.size}")
    _profile(kind, np.zeros(1))  # validate kind before using ALPHA
    T = segment_duration_s(q0, qf, v_max_rad_s, ALPHA[kind] if alpha is None else alpha)
    if T == 0.0:
        return Trajectory(np.zeros(1), q0[None, :].copy(), np.zeros((1, q0.size)))
    n = max(1, int(np.ceil(T / dt_s - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt_s, T)
    s, ds = _profile(kind, t / T)
    dq = qf - q0
    return Trajectory(t, q0 + s[:, None] * dq, (ds[:, None] / T) * dq)


def plan_path(
    waypoints: Sequence[Sequence[float]] | np.ndarray,
    v_max_rad_s: float,
    *,
    kind: str = "cubic",
    alpha: float | None = None,
    dt_s: float = SAMPLE_DT_S,
    pause_s: float = 0.0,
) -> Trajectory:
    """Rest-to-rest segments through every waypoint, optionally pausing at each."""
    wps = np.asarray(waypoints, dtype=float)
    if wps.ndim != 2 or len(wps) < 1:
        raise CommandError("plan_path needs a (N, joints) array of waypoints")
    ts, qs, qds = [np.zeros(1)], [wps[:1]], [np.zeros((1, wps.shape[1]))]
    t0 = 0.0
    for a, b in zip(wps[:-1], wps[1:]):
        if pause_s > 0:
            t0 += pause_s
            ts.append(np.array([t0]))
            qs.append(a[None, :])
            qds.append(np.zeros((1, wps.shape[1])))
        seg = plan_segment(a, b, v_max_rad_s, kind=kind, alpha=alpha, dt_s=dt_s)
        ts.append(t0 + seg.t_s[1:])
        qs.append(seg.q_rad[1:])
        qds.append(seg.qd_rad_s[1:])
        t0 += seg.duration_s
    return Trajectory(np.concatenate(ts), np.concatenate(qs), np.concatenate(qds))


#: Most any joint may turn between two samples of a straight line [rad]: more means the
#: nearest IK solution jumped to another branch.
LINE_MAX_STEP_RAD = math.radians(10.0)


def plan_line(
    T_from: np.ndarray,
    T_to: np.ndarray,
    q_from: np.ndarray,
    v_max_m_s: float,
    ik_fn,
    *,
    kind: str = "cubic",
    dt_s: float = SAMPLE_DT_S,
) -> Trajectory:
    """A straight tcp line from T_from to T_to (same orientation), rest to rest: the seed's
    profile on the distance, each sample solved by ik_fn(T, q_ref) nearest the previous one.
    Joint speeds are finite differences of the samples."""
    p0, p1 = np.asarray(T_from)[:3, 3], np.asarray(T_to)[:3, 3]
    dist = float(np.linalg.norm(p1 - p0))
    q0 = np.asarray(q_from, dtype=float)
    if dist < 1e-9:
        return Trajectory(np.zeros(1), q0[None, :].copy(), np.zeros((1, q0.size)))
    _profile(kind, np.zeros(1))
    T = ALPHA[kind] * 2.0 * dist / v_max_m_s
    n = max(1, int(np.ceil(T / dt_s - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt_s, T)
    s, _ = _profile(kind, t / T)
    qs = [q0]
    for sk in s[1:]:
        Tk = np.array(T_to, dtype=float)
        Tk[:3, 3] = p0 + sk * (p1 - p0)
        qs.append(ik_fn(Tk, qs[-1]))
        jump = float(np.max(np.abs(qs[-1] - qs[-2])))
        if jump > LINE_MAX_STEP_RAD:  # the IK branch ends here (a joint limit): no straight line
            raise UnreachableError(
                f"the straight line leaves its IK branch {sk * dist * 1e3:.0f} mm along "
                f"(a joint would turn {math.degrees(jump):.0f} deg in one sample)"
            )
    q = np.array(qs)
    qd = np.zeros_like(q)
    qd[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    return Trajectory(t, q, qd)
