"""control/slide's stroke planning shortcuts give the same bits as the plain formulation:
links_high's heights on floats, walk's direct use of solve's cache, solve's branch-jump check."""

import math

import numpy as np

from rexarm_sim.control.slide.geometry import links_high
from rexarm_sim.control.slide.params import DEFAULT_PARAMS
from rexarm_sim.control.slide.strokes import solve, walk
from rexarm_sim.kinematics import fk, fk_frames, ik, wrap_angle


def _links_high_arrays(q, clearance_m):
    f = fk_frames(q, last=4)
    pts = (f[2][:3, 3], f[4][:3, 3], 0.5 * (f[1][:3, 3] + f[2][:3, 3]), 0.5 * (f[2][:3, 3] + f[4][:3, 3]))
    return all(p[2] > clearance_m for p in pts)


def test_links_high_answers_as_the_points_arrays_do():
    rng = np.random.default_rng(0)
    qs = rng.uniform(-2.0, 2.0, (400, 6))
    answers = [links_high(q, 0.03) for q in qs]
    assert answers == [_links_high_arrays(q, 0.03) for q in qs]
    assert any(answers) and not all(answers)  # both outcomes exercised


def _walk_plain(q, T_to, params, margin=True):
    T = fk(q)
    p0, p1 = T[:3, 3], T_to[:3, 3]
    n = max(1, int(math.ceil(float(np.linalg.norm(p1 - p0)) / params.walk_step_m)))
    for k in range(1, n + 1):
        T_k = T_to.copy()
        T_k[:3, 3] = p0 + (k / n) * (p1 - p0)
        q = solve(T_k, q, params, margin=margin or k < n)
        if q is None:
            return None
    return q


def test_walk_gives_the_same_bits_as_solving_each_point():
    q0 = np.array([math.pi / 2, 0.3, 1.0, 0.0, 1.2, 0.0])
    T0 = fk(q0)
    found = lost = 0
    for dx in np.linspace(-0.3, 0.3, 7):
        for dz in (-0.25, 0.0, 0.05):
            T_to = T0.copy()
            T_to[:3, 3] += (dx, 0.5 * dx, dz)
            got, want = walk(q0, T_to), _walk_plain(q0, T_to, DEFAULT_PARAMS)
            assert (got is None) == (want is None)
            if got is None:
                lost += 1
            else:
                found += 1
                assert got.tobytes() == want.tobytes()
    assert found and lost  # both outcomes exercised


def test_solve_refuses_a_branch_jump_as_wrap_angle_does():
    T = fk(np.array([0.3, 0.4, 0.5, 0.1, 0.6, 0.2]))
    for q_ref in (np.array([0.3, 0.4, 0.5, 0.1, 0.6, 0.2]), np.array([0.3, 0.4, 0.5, 0.1 + math.pi, -0.6, 0.2 + math.pi])):
        q = ik(T, q_ref)[0]
        jumps = float(np.max(np.abs(wrap_angle(q - q_ref)))) > DEFAULT_PARAMS.branch_jump_rad
        assert (solve(T, q_ref) is None) == (jumps or not links_high(q, DEFAULT_PARAMS.link_clearance_m))


def test_solve_each_is_solve_for_each_reference():
    """The entries' IK solved once for both base seeds: solve's answer (same_branch=False) for
    each, bit for bit, None where solve has none."""
    from rexarm_sim.control.slide.strokes import solve_each

    rng = np.random.default_rng(3)
    found = lost = 0
    for _ in range(300):
        T = fk(rng.uniform([-2.5, -1.5, -1.8, -2.5, -1.8, -2.5], [2.5, 1.5, 1.8, 2.5, 1.8, 2.5]))
        T[:3, 3] += rng.normal(0.0, 0.02, 3)
        b = math.atan2(T[1, 3], T[0, 3])
        refs = [np.array([b, 0.0, 0.0, 0.0, 0.0, 0.0]), np.array([b + math.pi, 0.0, 0.0, 0.0, 0.0, 0.0])]
        for q_ref, got in zip(refs, solve_each(T, refs)):
            want = solve(T, q_ref, same_branch=False)
            assert (got is None) == (want is None)
            if got is None:
                lost += 1
            else:
                found += 1
                assert got.tobytes() == want.tobytes() and not got.flags.writeable
    assert found and lost  # both outcomes exercised


def _transit_plain(q_a, q_b, column_xy, top_m, params=DEFAULT_PARAMS):
    from rexarm_sim.control.slide.strokes import _upright, transit_clear
    from rexarm_sim.planning.pick_place import HOME_Q

    for via in ([], [HOME_Q.copy()], [_upright(q_a), HOME_Q.copy(), _upright(q_b)]):
        way = [np.asarray(q, dtype=float) for q in [q_a] + via + [q_b]]
        if all(transit_clear(u, v, column_xy, top_m, params.transit_clear_m, params.transit_samples)
               for u, v in zip(way, way[1:])):
            return way[1:]
    return None


def test_transit_out_of_a_pose_not_clear_is_none_as_checking_its_legs():
    """transit's shortcut (none out of a start not clear of the column) answers as its legs do,
    and a leg out of such a start is never clear."""
    from rexarm_sim.control.slide.strokes import _start_clear, transit, transit_clear

    rng = np.random.default_rng(4)
    outcomes = set()
    for _ in range(150):
        q_a = np.array([0.8, 0.3, 1.3, 0.0, 1.2, 0.0]) + rng.normal(0.0, 0.25, 6)
        q_b = rng.uniform(-1.5, 1.5, 6)
        p = fk(q_a)[:3, 3]
        column = p[:2] + rng.normal(0.0, 0.04, 2)
        top = float(rng.uniform(0.0, 0.12))
        got, want = transit(q_a, q_b, column, top), _transit_plain(q_a, q_b, column, top)
        assert (got is None) == (want is None)
        if got is not None:
            assert [q.tobytes() for q in got] == [q.tobytes() for q in want]
        start = _start_clear(q_a.tobytes(), column.tobytes(), top, DEFAULT_PARAMS.transit_clear_m)
        if not start:
            assert not transit_clear(q_a, q_b, column, top)
        outcomes.add((start, got is None))
    assert {(False, True), (True, True), (True, False)} <= outcomes  # every case exercised


def test_links_high_at_its_clearance_answers_as_the_exact_heights():
    """A clearance on (or a bit either side of) a height: the exact products decide."""
    from rexarm_sim.kinematics import frame_heights

    rng = np.random.default_rng(5)
    for q in rng.uniform(-2.0, 2.0, (300, 6)):
        z1, z2, _, z4 = frame_heights(q, 4)
        for c in (z2, z4, 0.5 * (z1 + z2), 0.5 * (z2 + z4)):
            for c in (c, float(np.nextafter(c, 1.0)), float(np.nextafter(c, -1.0)), c + 1e-12, c - 1e-12):
                assert links_high(q, c) == _links_high_arrays(q, c)


def test_transit_clear_answers_as_the_exact_poses():
    """Legs near the column, and columns put with a tool point on the edge of their box (the
    poses within rounding leave those undecided): the exact poses' answer every time."""
    from rexarm_sim.control.slide.geometry import TOOL_PTS, hand_clear, hand_clear_near
    from rexarm_sim.control.slide.strokes import transit_clear
    from rexarm_sim.fk_near import fk_many_near
    from rexarm_sim.kinematics import fk_many

    rng = np.random.default_rng(6)
    clear_m, n = DEFAULT_PARAMS.transit_clear_m, DEFAULT_PARAMS.transit_samples
    seen, undecided = set(), 0
    for _ in range(300):
        q_a = np.array([0.8, 0.3, 1.3, 0.0, 1.2, 0.0]) + rng.normal(0.0, 0.3, 6)
        q_b = q_a + rng.normal(0.0, 0.5, 6)
        column = fk(q_a)[:2, 3] + rng.normal(0.0, 0.05, 2)
        top = float(rng.uniform(0.0, 0.12))
        samples = q_a + np.linspace(0.0, 1.0, n)[:, None] * (q_b - q_a)
        want = _transit_clear_exact(q_a, q_b, column, top, clear_m, n)
        assert transit_clear(q_a, q_b, column, top) == want
        seen.add(want)
        # a column under the leg's lowest tool point, its box's top (with the clearance) through it
        pts = (fk_many(samples) @ TOOL_PTS.T).transpose(0, 2, 1).reshape(-1, 4)
        low = pts[int(np.argmin(pts[:, 2]))]
        under, top = low[:2].copy(), float(low[2]) - clear_m
        if hand_clear_near(fk_many_near(samples), under, top, TOOL_PTS, clear_m) is None:
            undecided += 1
        assert transit_clear(q_a, q_b, under, top) == _transit_clear_exact(q_a, q_b, under, top, clear_m, n)
    assert seen == {True, False} and undecided


def _transit_clear_exact(q_a, q_b, column, top, clear_m, n):
    """transit_clear on the exact poses: the same samples (resampled where a tool point moves
    further than clear_m between two, that distance taken as transit_clear takes it)."""
    from rexarm_sim.control.slide.geometry import TOOL_PTS, hand_clear
    from rexarm_sim.fk_near import fk_many_near
    from rexarm_sim.kinematics import fk_many

    for _ in range(3):
        samples = q_a + np.linspace(0.0, 1.0, n)[:, None] * (q_b - q_a)
        if not hand_clear(fk_many(samples), column, top, TOOL_PTS, clear_m):
            return False
        pts = fk_many_near(samples) @ TOOL_PTS.T
        moved = float(np.sqrt(np.max(np.sum(np.diff(pts[:, :3, :], axis=0) ** 2, axis=1))))
        if moved <= clear_m:
            return True
        n = int(np.ceil((n - 1) * moved / clear_m)) + 1
    return True


def test_transit_clear_sees_a_column_between_its_first_samples():
    """A fast leg whose tool points move several cm between the first samples (a base turn of
    half a circle with the wrist flipping, met in a 3-stack slide): a column it passes through
    is found, and every leg found clear keeps every tool point out of the column itself at
    2000 samples."""
    from rexarm_sim.control.slide.geometry import TOOL_PTS, hand_clear
    from rexarm_sim.control.slide.strokes import transit_clear
    from rexarm_sim.kinematics import fk_many

    q_a = np.array([-0.31, 0.35, 1.55, -1.41, 1.2, 0.26])
    q_b = np.array([2.96, -1.05, -0.52, 2.01, 1.4, -0.08])
    column, top = np.array([0.135, -0.200]), 0.1133
    coarse = q_a + np.linspace(0.0, 1.0, DEFAULT_PARAMS.transit_samples)[:, None] * (q_b - q_a)
    assert hand_clear(fk_many(coarse), column, top, TOOL_PTS, DEFAULT_PARAMS.transit_clear_m)  # missed there
    assert not transit_clear(q_a, q_b, column, top)

    rng = np.random.default_rng(7)
    s = np.linspace(0.0, 1.0, 2000)[:, None]
    found = set()
    for _ in range(200):
        q_a = rng.uniform(-2.5, 2.5, 6) * [1.2, 0.5, 0.6, 1.0, 0.7, 1.0]
        q_b = rng.uniform(-2.5, 2.5, 6) * [1.2, 0.5, 0.6, 1.0, 0.7, 1.0]
        dense = fk_many(q_a + s * (q_b - q_a))
        pts = (dense @ TOOL_PTS.T).transpose(0, 2, 1).reshape(-1, 4)
        column = pts[rng.integers(len(pts)), :2] + rng.normal(0.0, 0.02, 2)
        top = float(rng.uniform(0.0, 0.15))
        clear = transit_clear(q_a, q_b, column, top)
        found.add(clear)
        if clear:
            assert hand_clear(dense, column, top, TOOL_PTS, 0.0)
    assert found == {True, False}


def test_walk_refused_by_its_screen_is_refused_point_by_point():
    """Walks out past the arm's reach, and to the edge of full stretch: the screen's refusals
    (some points surely unsolvable) are the plain walk's, bit for bit otherwise."""
    from rexarm_sim.control.slide import strokes

    q0 = np.array([0.2, 0.4, 0.6, 0.0, 1.0, 0.0])
    T0 = fk(q0)
    refused = 0
    for reach in np.linspace(0.0, 0.45, 31):
        for lift in (0.0, 0.1):
            T_to = T0.copy()
            T_to[:3, 3] += (reach * math.cos(0.2), reach * math.sin(0.2), lift)
            for margin in (True, False):
                got, want = walk(q0, T_to, margin=margin), _walk_plain(q0, T_to, DEFAULT_PARAMS, margin)
                assert (got is None) == (want is None)
                if got is not None:
                    assert got.tobytes() == want.tobytes()
                p0 = fk(q0)[:3, 3]
                n = max(1, int(math.ceil(float(np.linalg.norm(T_to[:3, 3] - p0)) / DEFAULT_PARAMS.walk_step_m)))
                pts = p0 + (np.arange(1, n + 1) / n)[:, None] * (T_to[:3, 3] - p0)
                refused += strokes._stretch_screen(pts, T_to[:3, 2], margin) is None
    assert refused


def test_entry_hand_check_at_its_foot_answers_for_the_way_down():
    """_entries checks the hand at the entry's foot alone: hand_clear of the five poses on the
    way down answers the same (the poses differ only in height; the box has no floor)."""
    from rexarm_sim.control.slide.geometry import PUSHERS, Stroke, hand_clear
    from rexarm_sim.control.slide.strokes import _linspace

    rng = np.random.default_rng(7)
    outcomes = set()
    for _ in range(2000):
        d = rng.normal(size=2)
        d /= np.linalg.norm(d)
        st = Stroke(PUSHERS[str(rng.choice(["cage", "heel"]))], rng.uniform(0.0, 0.6), rng.uniform(-0.02, 0.02), d,
                    np.array([-d[1], d[0], 0.0]), np.zeros(2), np.zeros(6), high_m=float(rng.choice([0.0, 0.02])),
                    off_m=(float(rng.choice([0.0, 0.03])), 0.0))
        xy = rng.uniform([-0.1, 0.1], [0.1, 0.3])
        Ts = st.approaches(xy, _linspace(0.0, float(rng.choice([0.04, 0.08, 0.13])), 5))
        column, top = xy + rng.normal(0.0, 0.03, 2), float(rng.uniform(0.0, 0.15))
        got = hand_clear(st.approaches(xy, np.zeros(1)), column, top)
        assert got == hand_clear(Ts, column, top)
        outcomes.add(got)
    assert outcomes == {True, False}
