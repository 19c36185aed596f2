"""ik, fk_frames and their helpers give bit for bit what the straightforward numpy formulation
(kept here) gives: their fast paths must not move a last bit, which would change which grasps
and strokes the planners choose."""

import math

import numpy as np
import pytest

from rexarm_sim import fk_near
from rexarm_sim import kinematics as K
from rexarm_sim import planner_ik
from rexarm_sim.errors import UnreachableError
from rexarm_sim.robot import DH, L0_M, L1_M, L2_M, L3_M, LOWER_RAD, UPPER_RAD


def _ref_wrap(x):
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


def _ref_rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ref_rot_y(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _ref_wrist(R36, q4_hint):
    s5 = math.hypot(R36[0, 2], R36[1, 2])
    q5 = math.atan2(s5, R36[2, 2])
    if s5 < K._WRIST_SINGULAR_SIN:
        q5 = 0.0 if R36[2, 2] > 0 else math.pi
        q4 = q4_hint
        M = _ref_rot_y(q5).T @ _ref_rot_z(q4).T @ R36
        return [(q4, q5, math.atan2(M[1, 0], M[0, 0]))]
    q4 = math.atan2(R36[1, 2], R36[0, 2])
    q6 = math.atan2(R36[2, 1], -R36[2, 0])
    return [(q4, q5, q6), (q4 + math.pi, -q5, q6 + math.pi)]


def _ref_dedupe(Q):
    if len(Q) < 2:
        return Q
    d = np.abs(_ref_wrap(Q[:, None, :] - Q[None, :, :])).max(axis=2)
    dup = ((d < 1e-9) & np.tri(8, k=-1, dtype=bool)[: len(Q), : len(Q)]).any(axis=1)
    return Q[~dup] if dup.any() else Q


def _ref_ik(T, q_ref=None, lo=LOWER_RAD[:6], hi=UPPER_RAD[:6]):
    """The numpy formulation ik had before its scalar work moved to Python floats."""
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    x, y, z = (T[:3, 3] - L3_M * R[:, 2]).tolist()
    r = math.hypot(x, y)
    s = z - L0_M
    c3 = (r * r + s * s - L1_M**2 - L2_M**2) / (2 * L1_M * L2_M)
    if c3 > 1.0 + 1e-12 or c3 < -1.0 - 1e-12:
        raise UnreachableError("out of reach")
    c3 = min(1.0, max(-1.0, c3))
    if abs(c3) > K._STRAIGHT_ELBOW_COS:
        c3 = math.copysign(1.0, c3)
    q1_front = (float(q_ref[0]) if q_ref is not None else 0.0) if r < K._SINGULAR_EPS else math.atan2(y, x)
    q4_hint = float(q_ref[3]) if q_ref is not None else 0.0
    rows = []
    for q1, rho in ((q1_front, r), (q1_front + math.pi, -r)):
        Rz = _ref_rot_z(-q1)
        for q3 in (math.acos(c3), -math.acos(c3)):
            q2 = math.atan2(rho, s) - math.atan2(L2_M * math.sin(q3), L1_M + L2_M * math.cos(q3))
            R36 = _ref_rot_y(-(q2 + q3)) @ Rz @ R
            rows += [(q1, q2, q3, *w) for w in _ref_wrist(R36, q4_hint)]
            if abs(c3) == 1.0:
                break
    C = _ref_wrap(np.array(rows))
    ok = ((C >= lo - K._LIMIT_TOL_RAD) & (C <= hi + K._LIMIT_TOL_RAD)).all(axis=1)
    if not ok.any():
        raise UnreachableError(K._limit_report(list(C), lo, hi))
    Q = _ref_dedupe(np.minimum(np.maximum(C[ok], lo), hi))
    if q_ref is not None:
        Q = Q[np.argsort(np.abs(Q - _ref_wrap(q_ref)).sum(axis=1), kind="stable")]
    return list(Q)


def _ref_fk_frames(q, last=6):
    T = np.eye(4)
    frames = [T]
    for qi, (offset, d, a, alpha) in zip(list(q)[:last], DH):
        ct, st, ca, sa = math.cos(qi + offset), math.sin(qi + offset), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d],
                          [0.0, 0.0, 0.0, 1.0]])
        frames.append(T)
    return frames


def _outcome(fn, *args, **kwargs):
    try:
        return [q.tobytes() for q in fn(*args, **kwargs)]
    except UnreachableError as e:
        return str(e) if "limits" in str(e) else "out of reach"


def _poses(rng, n):
    """Poses the planners ask for: reachable ones from in-limit joints (some snapped onto the
    singular and the limit values), near ones perturbed off them, random ones in a box."""
    out = []
    for k in range(n):
        q = rng.uniform(LOWER_RAD[:6], UPPER_RAD[:6])
        if k % 7 == 1:
            q[4] = 0.0  # wrist singular
        if k % 7 == 2:
            q[2] = 0.0  # elbow straight
        if k % 7 == 3:
            j = rng.integers(6)
            q[j] = (LOWER_RAD if rng.random() < 0.5 else UPPER_RAD)[j]  # on a limit
        T = K.fk(q)
        if k % 7 == 4:
            T[:3, 3] += rng.normal(0.0, 0.01, 3)
        if k % 7 == 5:
            T[:3, 3] = rng.uniform([-0.45, -0.45, -0.1], [0.45, 0.45, 0.5])
        if k % 7 == 6:
            T[:2, 3] = 0.0  # wrist centre near the base axis
        out.append((T, q))
    return out


def test_ik_is_the_numpy_formulation_bit_for_bit():
    rng = np.random.default_rng(17)
    for T, q in _poses(rng, 1500):
        q_ref = q + rng.normal(0.0, 0.3, 6)
        assert _outcome(K.ik, T) == _outcome(_ref_ik, T)
        assert _outcome(K.ik, T, q_ref) == _outcome(_ref_ik, T, q_ref)


def test_ik_with_wide_limits_is_the_numpy_formulation_bit_for_bit():
    rng = np.random.default_rng(18)
    wide = np.full(6, 10.0)
    for T, q in _poses(rng, 300):
        assert (_outcome(K.ik, T, q, lower_rad=-wide, upper_rad=wide)
                == _outcome(_ref_ik, T, q, lo=-wide, hi=wide))


def test_dedupe_is_the_numpy_formulation_bit_for_bit():
    rng = np.random.default_rng(19)
    for _ in range(500):
        Q = rng.uniform(-math.pi, math.pi, (int(rng.integers(1, 9)), 6))
        for i in range(1, len(Q)):
            if rng.random() < 0.4:  # an earlier row again, nudged within or beyond 1e-9, maybe across +-pi
                j = int(rng.integers(i))
                Q[i] = Q[j] + rng.choice([0.0, 5e-10, -5e-10, 2e-9, 1e-6]) * rng.integers(0, 2, 6)
                if rng.random() < 0.3:
                    Q[i, 0] = math.pi if Q[i, 0] > 0 else -math.pi
                    Q[j, 0] = -Q[i, 0] + rng.choice([0.0, 5e-10, 1e-8])
        assert K._dedupe(Q).tobytes() == _ref_dedupe(Q).tobytes()


def test_fk_frames_is_the_numpy_formulation_bit_for_bit():
    rng = np.random.default_rng(20)
    for q in rng.uniform(-4.0, 4.0, (500, 6)):
        for last in (4, 6):
            assert [f.tobytes() for f in K.fk_frames(q, last)] == [f.tobytes() for f in _ref_fk_frames(q, last)]


@pytest.mark.parametrize("x", [0.0, math.pi, -math.pi, 2 * math.pi, 1e-17, -1e-17, 3 * math.pi - 1e-15, 7.5, -1e300])
def test_scalar_wrap_is_numpy_wrap(x):
    assert np.float64(K._wrap(x)).tobytes() == _ref_wrap(x).tobytes()


def test_scalar_wrap_is_numpy_wrap_on_random_values():
    x = np.random.default_rng(21).normal(0.0, 5.0, 20000)
    assert np.array([K._wrap(v) for v in x.tolist()]).tobytes() == _ref_wrap(x).tobytes()


def test_ik_each_is_ik_for_each_reference_bit_for_bit():
    """The branches solved once for references that share them, sorted for each: ik's lists,
    ties in joint travel kept in ik's branch order, the base-axis case solved per base."""
    rng = np.random.default_rng(22)
    for T, q in _poses(rng, 800):
        b = math.atan2(T[1, 3], T[0, 3])
        refs = [np.array([b, 0.0, 0.0, 0.0, 0.0, 0.0]), np.array([b + math.pi, 0.0, 0.0, 0.0, 0.0, 0.0]),
                q + rng.normal(0.0, 0.3, 6), np.array([-0.0, 0.0, 0.0, -0.0, 0.0, 0.0]), np.zeros(6)]
        for q_ref, got in zip(refs, planner_ik.ik_each(T, refs)):
            want = _outcome(K.ik, T, q_ref)
            assert (None if isinstance(want, str) else want) == (None if got is None else [x.tobytes() for x in got])


def _ties() -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(T, one solution, another, the reference halfway between them: equidistant in joint
    travel from both, up to rounding) for every pair of ik's solutions of one pose."""
    T = K.fk(np.array([0.4, 0.2, 0.9, 0.5, 0.7, -0.3]))
    rows = K.ik(T)
    return [(T, rows[i], rows[j], 0.5 * (rows[i] + rows[j])) for i in range(len(rows)) for j in range(i + 1, len(rows))]


def test_ik_each_keeps_ik_tie_breaks():
    """Two solutions as far from the reference (a wrist flip mirrored about it): ik's stable
    order, not the first reference's."""
    ties = _ties()
    assert ties
    for T, a, b, mid in ties:
        got = [x.tobytes() for x in planner_ik.ik_each(T, [b, mid, a])[1]]
        assert got == [x.tobytes() for x in K.ik(T, mid)]


def test_ik_nearest_is_ik_first_bit_for_bit():
    rng = np.random.default_rng(23)
    for T, q in _poses(rng, 1500):
        q_ref = q + rng.normal(0.0, 0.3, 6)
        want = _outcome(K.ik, T, q_ref)
        got = planner_ik.ik_nearest(T, q_ref)
        assert (None if isinstance(want, str) else want[0]) == (None if got is None else got.tobytes())


def test_frame_heights_are_fk_frames_heights():
    """Equal as numbers (the sign of a zero aside), on angles with exact zeros and right angles too."""
    rng = np.random.default_rng(24)
    qs = rng.uniform(-4.0, 4.0, (1500, 6))
    qs[::3, 1:3] = 0.0
    qs[1::3, 4] = rng.choice([0.0, math.pi / 2, -math.pi / 2], len(qs[1::3]))
    for q in qs:
        for last in (4, 6):
            assert K.frame_heights(q, last) == [float(f[2, 3]) for f in K.fk_frames(q, last)[1:]]


def test_ik_nearest_with_and_without_every_arm_branch_solved(monkeypatch):
    """References near the front base, the back one and between them: arm branches left
    without their wrist solved (some calls) or all solved (others), ik's first answer either way."""
    solves = []
    wrist = K._wrist_solutions
    monkeypatch.setattr(K, "_wrist_solutions", lambda *a: solves.append(1) or wrist(*a))
    rng = np.random.default_rng(25)
    counts = []
    for T, q in _poses(rng, 500):
        b = math.atan2(T[1, 3], T[0, 3])
        for dq1 in (0.0, math.pi, math.pi / 2, -math.pi / 2 + 1e-3):
            q_ref = q + rng.normal(0.0, 0.2, 6)
            q_ref[0] = b + dq1
            solves.clear()
            want = _outcome(K.ik, T, q_ref)
            n_ik = len(solves)
            solves.clear()
            got = planner_ik.ik_nearest(T, q_ref)
            counts.append((len(solves), n_ik))
            assert (None if isinstance(want, str) else want[0]) == (None if got is None else got.tobytes())
    assert any(n < n_ik for n, n_ik in counts) and any(n == n_ik > 1 for n, n_ik in counts)  # both ways exercised


def test_ik_nearest_and_nearest_each_keep_ik_tie_breaks():
    """References equidistant (in joint travel) from two solutions: ik's first, as ik's stable
    sort has it, from ik_nearest's and nearest_each's own distances on floats."""
    ties = _ties()
    assert ties
    for T, _, b, mid in ties:
        want = K.ik(T, mid)[0].tobytes()
        assert planner_ik.ik_nearest(T, mid).tobytes() == want
        assert planner_ik.nearest_each(T, [b, mid])[1][1].tobytes() == want


def test_nearest_each_is_ik_first_for_each_reference_bit_for_bit():
    rng = np.random.default_rng(26)
    for T, q in _poses(rng, 600):
        b = math.atan2(T[1, 3], T[0, 3])
        refs = [np.array([b, 0.0, 0.0, 0.0, 0.0, 0.0]), np.array([b + math.pi, 0.0, 0.0, 0.0, 0.0, 0.0]),
                q + rng.normal(0.0, 0.3, 6), np.zeros(6)]
        for q_ref, got in zip(refs, planner_ik.nearest_each(T, refs)):
            want = _outcome(K.ik, T, q_ref)
            assert (None if isinstance(want, str) else want[0]) == (None if got is None else got[1].tobytes())


def test_travel_is_numpys_row_sum():
    """planner_ik's joint travel on floats: np.abs(Q - w).sum(axis=1)'s bits, rows of any scale."""
    rng = np.random.default_rng(27)
    for m in (1, 2, 4):
        Q = rng.uniform(-3.0, 3.0, (4000, m, 6)) * rng.choice([1.0, 1e-3, 1e3], (4000, m, 6))
        w = rng.uniform(-3.0, 3.0, (4000, 6))
        for Qk, wk in zip(Q, w):
            want = np.abs(Qk - wk).sum(axis=1).tolist()
            assert [planner_ik._travel(row, wk.tolist()) for row in Qk.tolist()] == want


def test_near_fk_and_heights_are_within_rounding():
    """fk_many_near and frame_heights_near, which only decide with a margin of 1e-12 m: far closer."""
    rng = np.random.default_rng(28)
    qs = rng.uniform(-4.0, 4.0, (2000, 6))
    assert float(np.abs(fk_near.fk_many_near(qs) - K.fk_many(qs)).max()) < 1e-14
    for q in qs[:500]:
        near, exact = fk_near.frame_heights_near(q, 4), K.frame_heights(q, 4)
        assert max(abs(a - b) for a, b in zip(near, exact)) < 1e-15


def test_tool_below_answers_as_the_lowest_corner():
    """The guard's check on floats: tool_lowest_z_m's answer, floors at the corner's height too."""
    from rexarm_sim.arm.guard import tool_below, tool_lowest_z_m

    rng = np.random.default_rng(29)
    for q in rng.uniform(LOWER_RAD[:6], UPPER_RAD[:6], (300, 6)):
        z = tool_lowest_z_m(q)
        assert fk_near.tcp_height_row_near(q)[3] == pytest.approx(K.fk(q)[2, 3], abs=1e-15)
        for floor in (0.0, z, float(np.nextafter(z, 1.0)), float(np.nextafter(z, -1.0)), z + 1e-12, z - 0.01):
            assert tool_below(q, floor) == (z < floor)
