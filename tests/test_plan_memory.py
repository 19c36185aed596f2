"""plan_pick_place answers from memory exactly what it would work out again, and a direct plan
found under full_only is what the planner finds without it, whatever the re-grasp spots."""

import math
import pickle

import numpy as np

from rexarm_sim.planning import pick_place as pp
from rexarm_sim.workcell import BLOCK_SIZE_M

HALF = BLOCK_SIZE_M / 2
SPOTS = [np.array([0.16 * math.cos(a), 0.16 * math.sin(a), 0.0]) for a in np.radians(np.arange(-180.0, 180.0, 30.0))]
OBSTACLES = [pp.Obstacle(0.1, -0.12, 0.0376)]
#: (pick centre, block yaw, place bottom, place yaw): a direct move onto the board, onto a
#: 2-stack, and one that needs a re-grasp spot.
MOVES = (
    (np.array([0.14, 0.12, HALF]), 1.28, np.array([-0.13, 0.0, 0.0]), 0.0),
    (np.array([0.145, -0.127, HALF]), 0.85, np.array([-0.13, 0.0, 2 * BLOCK_SIZE_M]), 0.0),
    (np.array([-0.185, -0.068, HALF]), math.radians(20.0), np.array([0.125, -0.032, 7 * BLOCK_SIZE_M]), math.radians(76.0)),
)


def _fresh() -> None:
    pp._PLANS.clear()


def _outcome(fn, *args, **kwargs):
    try:
        return pickle.dumps(fn(*args, **kwargs))
    except pp.PlanningError as e:
        return str(e)


def test_a_direct_full_only_plan_is_the_plan_without_full_only():
    plan = pp.plan_pick_place.__wrapped__  # the planner itself, nothing remembered
    direct = 0
    for centre, yaw, place, place_yaw in MOVES:
        full = _outcome(plan, centre, yaw, place, np.zeros(6), place_yaw_rad=place_yaw, obstacles=OBSTACLES,
                        full_only=True)
        if isinstance(full, bytes) and pickle.loads(full).regrasp_at is None:
            direct += 1
            for spots in (None, SPOTS):
                assert _outcome(plan, centre, yaw, place, np.zeros(6), place_yaw_rad=place_yaw, obstacles=OBSTACLES,
                                regrasp_spots=spots) == full
    assert direct >= 1


def test_answers_from_memory_are_what_the_planner_works_out():
    plan = pp.plan_pick_place.__wrapped__
    for centre, yaw, place, place_yaw in MOVES:
        for kw in ({"full_only": True}, {"regrasp_spots": SPOTS}):
            _fresh()
            want = _outcome(plan, centre, yaw, place, np.zeros(6), place_yaw_rad=place_yaw, obstacles=OBSTACLES, **kw)
            first = _outcome(pp.plan_pick_place, centre, yaw, place, np.zeros(6), place_yaw_rad=place_yaw,
                             obstacles=OBSTACLES, **kw)
            again = _outcome(pp.plan_pick_place, centre.copy(), yaw, place.copy(), np.zeros(6), place_yaw_rad=place_yaw,
                             obstacles=list(OBSTACLES), **kw)
            assert first == want and again == want


def test_a_remembered_plan_is_a_copy():
    centre, yaw, place, place_yaw = MOVES[0]
    _fresh()
    a = pp.plan_pick_place(centre, yaw, place, np.zeros(6), place_yaw_rad=place_yaw)
    b = pp.plan_pick_place(centre, yaw, place, np.zeros(6), place_yaw_rad=place_yaw)
    assert len(pp._PLANS) == 1 and pickle.dumps(a) == pickle.dumps(b)
    assert all(u.q_rad is not v.q_rad for u, v in zip(a.waypoints, b.waypoints))  # a caller may scribble on its own
