"""Rehearsal speed: simulated seconds per wall second for each task that has a controller,
with perception in the loop (3 fused Kinect frames per look). Prints; asserts nothing.

    python bench/bench_rehearse.py [SEEDS]
"""

from __future__ import annotations

import sys
from pathlib import Path

from rexarm_sim.policies import available
from rexarm_sim.rehearsal.run import rehearse
from rexarm_sim.rehearsal.spec import load_task

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    for path in sorted((ROOT / "tasks").glob("*.toml")):
        spec = load_task(path)
        if spec.event not in available():
            print(f"{spec.name:<22} no controller yet")
            continue
        runs = [rehearse(spec, s) for s in range(seeds)]
        sim = sum(r.episode.sim_time_s for r in runs)
        wall = sum(r.episode.wall_time_s for r in runs)
        ok = sum(r.score.success for r in runs)
        print(f"{spec.name:<22} {sim / wall:6.1f} simulated s per wall s over {seeds} seeds "
              f"({sim:.0f} s simulated, {wall:.1f} s wall; {ok}/{seeds} succeeded)")


if __name__ == "__main__":
    main()
