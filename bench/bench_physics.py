"""Physics step cost with MuJoCo's sleep on (the scene's setting) and off, side by side, on each
task's start scene once the blocks have settled, the arm holding home. Prints; asserts nothing.

    python bench/bench_physics.py [--steps 3000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco

from rexarm_sim.rehearsal.fixtures import build_twin
from rexarm_sim.rehearsal.spec import load_task

ROOT = Path(__file__).resolve().parents[1]
SLEEP = int(mujoco.mjtEnableBit.mjENBL_SLEEP)


def us_per_step(task: Path, sleep: bool, steps: int) -> tuple[float, int]:
    twin = build_twin(load_task(task).start(0))
    m, d = twin.model, twin.data
    m.opt.enableflags = (m.opt.enableflags | SLEEP) if sleep else (m.opt.enableflags & ~SLEEP)
    twin.step(500)  # settle, and let the resting blocks fall asleep
    t = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return (time.process_time() - t) / steps * 1e6, int(d.nbody_awake)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    print(f"{'task':<22} {'sleep on us/step':>17} {'off':>8} {'ratio':>6}  bodies awake (on)")
    for task in sorted((ROOT / "tasks").glob("*.toml")):
        on, awake = us_per_step(task, True, args.steps)
        off, _ = us_per_step(task, False, args.steps)
        print(f"{task.stem:<22} {on:17.1f} {off:8.1f} {off / on:6.2f}  {awake}")


if __name__ == "__main__":
    main()
