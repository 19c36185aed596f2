"""Soak: many pick-and-place cycles on one arm and one twin, looking for failures and leaks.

    python bench/soak.py [--twin-cycles 1000] [--bridge-cycles 200] [--faults drop=0.02,corrupt=0.005,seed=1]

Each cycle grasps the cube, carries it across the board and puts it down (the pick-n-stack
move of dynamixel/checks.py), then the next cycle carries it back. First on the sim backend,
then through the Dynamixel bridge on an in-process virtual bus with lost and corrupted status
packets. A cycle fails when it raises, the cube is not lifted 50 mm, or it lands more than
10 mm from where it was to go. Printed per phase: failures, RSS at cycle 100 (or half way
in a shorter run) and at the end, open file descriptors and threads before and after, and the slowest
cycle's wall time against the median.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import os
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rexarm_sim.arm.sim import SimArm  # noqa: E402
from rexarm_sim.dynamixel.checks import PICK_XY_M, PLACE_XY_M, fast_profile, pick_and_carry, virtual_arm  # noqa: E402
from rexarm_sim.errors import RexarmError  # noqa: E402
from rexarm_sim.twin import Block, Twin  # noqa: E402

LIFT_M = 0.05
PLACE_TOL_M = 0.010


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def soak(name: str, arm, twin: Twin, cycles: int) -> dict:
    mark = min(100, max(1, cycles // 2))
    fds0, threads0 = open_fds(), threading.active_count()
    walls, failures, rss_mark = [], [], float("nan")
    ends = (PLACE_XY_M, PICK_XY_M)
    for k in range(cycles):
        src = tuple(twin.body_pose("cube")[:2, 3])
        dst = ends[k % 2]
        t0 = time.perf_counter()
        try:
            lifted, xyz = pick_and_carry(arm, twin, src, dst)
            miss = float(np.hypot(*(xyz[:2] - dst)))
            if lifted < LIFT_M or miss > PLACE_TOL_M:
                failures.append(f"cycle {k + 1}: lifted {lifted * 1e3:.0f} mm, placed {miss * 1e3:.1f} mm off")
        except RexarmError as e:
            failures.append(f"cycle {k + 1}: {e}")
            walls.append(time.perf_counter() - t0)
            if hasattr(arm, "bridge"):  # the hw backend stays stopped after a fault, as on the robot
                failures.append(f"cycles {k + 2}-{cycles} not run")
                break
            arm.enable_torque()
            continue
        walls.append(time.perf_counter() - t0)
        if k + 1 == mark:
            gc.collect()
            rss_mark = rss_mb()
        if (k + 1) % max(1, cycles // 10) == 0:
            print(f"  {name}: {k + 1}/{cycles} cycles, {len(failures)} failures, RSS {rss_mb():.0f} MB", flush=True)
    gc.collect()
    rss_end = rss_mb()
    med = statistics.median(walls)
    return {"name": name, "cycles": cycles, "failures": failures, "mark": mark, "rss_mark": rss_mark, "rss_end": rss_end,
            "fds": (fds0, open_fds()), "threads": (threads0, threading.active_count()),
            "median_s": med, "slowest_s": max(walls), "slowest_cycle": walls.index(max(walls)) + 1}


def report(r: dict) -> None:
    growth = (r["rss_end"] / r["rss_mark"] - 1) * 100
    print(f"{r['name']}: {r['cycles']} cycles, {len(r['failures'])} failures; RSS {r['rss_mark']:.0f} MB at cycle "
          f"{r['mark']}, {r['rss_end']:.0f} MB at the end ({growth:+.1f} %); fds {r['fds'][0]} -> {r['fds'][1]}; "
          f"threads {r['threads'][0]} -> {r['threads'][1]}; median cycle {r['median_s']:.2f} s wall, slowest "
          f"{r['slowest_s']:.2f} s (cycle {r['slowest_cycle']}, {r['slowest_s'] / r['median_s']:.1f}x the median)")
    for f in r["failures"][:10]:
        print(f"    {f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--twin-cycles", type=int, default=1000)
    ap.add_argument("--bridge-cycles", type=int, default=200)
    ap.add_argument("--faults", default="drop=0.02,corrupt=0.005,seed=1")
    ap.add_argument("--retries", type=int, default=40, help="bridge tries per transaction (default 40)")
    args = ap.parse_args()
    cube = [Block("cube", (*PICK_XY_M, 0.0))]
    if args.twin_cycles:
        twin = Twin(blocks=cube)
        with SimArm(twin) as arm:
            report(soak("twin (sim backend)", arm, twin, args.twin_cycles))
    if args.bridge_cycles:
        # More tries than fast_profile's 10: on a loaded shared machine the bus thread can miss
        # ten 14 ms status timeouts in a row; the clock is lockstep, so this costs wall time only.
        prof = dataclasses.replace(fast_profile(), retries=args.retries)
        with virtual_arm(args.faults, blocks=cube, profile=prof) as (bus, arm):
            r = soak(f"bridge ({args.faults})", arm, bus.twin, args.bridge_cycles)
            report(r)
            print(f"    bus: {bus.stats}; bridge retries {arm.bridge.stats['retries']} of "
                  f"{arm.bridge.stats['transactions']} transactions")


if __name__ == "__main__":
    main()
