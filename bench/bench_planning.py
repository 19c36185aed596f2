"""Planning speed: wall time of plan_pick_place on cases from the rehearsals that need the whole
search (a high pick far out, a far pick onto a stack, the top of an eight-high stack from the
floor, which only works through a re-grasp). Prints; asserts nothing.

    python bench/bench_planning.py [REPEATS]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from rexarm_sim.errors import PlanningError
from rexarm_sim.planning import pick_place as pp
from rexarm_sim.planning.clearance import clearance

#: (label, pick centre [mm], block yaw [deg], place bottom [mm], place yaw [deg])
CASES = (
    ("3rd level at 158 mm onto the board", (157.7, 11.2, 94.1), 83.6, (-122.2, 44.5, 0.0), 70.0),
    ("floor at 204 mm onto a 2-stack", (202.4, 24.0, 18.8), 27.3, (-130.0, 0.0, 75.2), 0.0),
    ("floor at 197 mm onto a 7-stack", (-185.0, -68.0, 18.8), 20.0, (125.0, -32.0, 263.2), 76.0),
)
OBSTACLES = [pp.Obstacle(0.1, 0.1, 0.0376), pp.Obstacle(-0.1, -0.1, 0.075), pp.Obstacle(0.0, 0.15, 0.0376)]
SPOTS = [np.array([0.16 * math.cos(a), 0.16 * math.sin(a), 0.0]) for a in np.radians(np.arange(-180.0, 180.0, 20.0))]


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    clearance()  # its model compiled before the clock starts
    for label, c, yaw, place, place_yaw in CASES:
        times, outcome = [], ""
        for _ in range(repeats):
            pp._SOLVED.clear()  # each repeat from a cold cache, as a new move would be
            pp._candidates.cache_clear()
            pp._PLANS.clear()
            clearance().forget()
            t0 = time.perf_counter()
            try:
                plan = pp.plan_pick_place(np.array(c) / 1e3, math.radians(yaw), np.array(place) / 1e3, np.zeros(6),
                                          place_yaw_rad=math.radians(place_yaw), obstacles=OBSTACLES, regrasp_spots=SPOTS)
                outcome = (f"pick tilt {math.degrees(plan.pick.tilt_rad):.0f}, place tilt {math.degrees(plan.place.tilt_rad):.0f}"
                           + (", via a re-grasp" if plan.regrasp_at is not None else ""))
            except PlanningError as e:
                outcome = f"no plan: {e}"
            times.append(time.perf_counter() - t0)
        print(f"{label:<36} {min(times) * 1e3:7.1f} ms best of {repeats}  ({outcome})")


if __name__ == "__main__":
    main()
