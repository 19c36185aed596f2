"""planning/pick_place's IK shortcuts give the same bits as the plain formulation: a grasp pair
solved with ik_nearest as with ik(...)[0] and grasps.solve, raised() the same."""

import math

import numpy as np

from rexarm_sim.errors import UnreachableError
from rexarm_sim.kinematics import ik
from rexarm_sim.planning import pick_place as P
from rexarm_sim.planning.grasps import grasp_candidates, solve
from rexarm_sim.planning.transit import raised


def _solve_pair_plain(g, q_ref):
    if P.near_full_stretch(g.T_world_tcp):
        return None
    for up in P.APPROACH_M:
        try:
            pre = ik(P._above(g.T_world_tcp, up), q_ref)[0]
            at = solve(g, pre)
        except UnreachableError:
            continue
        if np.max(np.abs(at.q_rad - pre)) < math.radians(60) and P.links_clear(at.q_rad) and P.links_clear(pre):
            return at, pre
    return None


def test_solve_pair_is_the_plain_formulation_bit_for_bit():
    rng = np.random.default_rng(5)
    found = lost = 0
    for _ in range(25):
        centre = np.array([*rng.uniform(-0.38, 0.38, 2), 0.02])
        q_ref = P.HOME_Q + rng.normal(0.0, 0.3, 6)
        for g in grasp_candidates(centre, float(rng.uniform(0.0, math.pi / 2))):
            got, want = P._solve_pair_uncached(g, q_ref), _solve_pair_plain(g, q_ref)
            assert (got is None) == (want is None)
            if got is None:
                lost += 1
            else:
                found += 1
                assert got[0].q_rad.tobytes() == want[0].q_rad.tobytes() and got[1].tobytes() == want[1].tobytes()
                assert got[0].T_world_tcp is g.T_world_tcp and (got[0].tilt_rad, got[0].closing_rad) == (g.tilt_rad, g.closing_rad)
    assert found and lost  # both outcomes exercised


def test_raised_is_ik_first_at_each_reachable_height():
    rng = np.random.default_rng(6)
    for _ in range(60):
        q = rng.uniform(-1.2, 1.2, 6)
        T = P.fk_frames(q)[6]
        heights = (0.0, 0.1, 0.3, 0.6)
        want = []
        for h in heights:
            T_up = T.copy()
            T_up[2, 3] += h
            try:
                want.append((h, ik(T_up, q)[0].tobytes()))
            except UnreachableError:
                pass
        assert [(h, x.tobytes()) for h, x in raised(q, T, heights)] == want
