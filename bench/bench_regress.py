"""Regression speed: one suite of pick n' stack runs (built-in controller) through `rexarm
regress` in this process (--jobs 1), in worker processes (--jobs 2, ...) and on local Ray,
side by side in one run, each as a user runs it (start-up included). Prints wall times, the
speed-up over --jobs 1 and whether the runs agree field for field; asserts nothing.

    python bench/bench_regress.py [RUNS] [--no-ray]

On a shared machine the ratios move with the other load: compare only within one run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _regress(suite: Path, out: Path, extra: list[str], env: dict[str, str] | None = None) -> float:
    cmd = [
        sys.executable,
        "-m",
        "rexarm_sim",
        "regress",
        str(suite),
        "--no-progress",
        "--json",
        str(out),
        *extra,
    ]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, env={**os.environ, **(env or {})})
    return time.perf_counter() - t0


def _rows(path: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in json.loads(path.read_text())["runs"]]


def main() -> None:
    runs = int(next((a for a in sys.argv[1:] if a.isdigit()), "8"))
    with_ray = "--no-ray" not in sys.argv
    cores = len(os.sched_getaffinity(0))
    configs = [
        ("--jobs 1", ["--jobs", "1"], None),
        ("--jobs 1, LP_NUM_THREADS=1", ["--jobs", "1"], {"LP_NUM_THREADS": "1"}),
    ]
    configs += [(f"--jobs {j}", ["--jobs", str(j)], None) for j in sorted({2, cores}) if j > 1]
    if with_ray:
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray not installed: pip install 'rexarm_sim[cluster]' for the --ray line")
        else:
            configs.append(("--ray (local)", ["--ray"], None))
    with tempfile.TemporaryDirectory() as tmp:
        suite = Path(tmp) / "suite.toml"
        suite.write_text(f'[[run]]\ntask = "{ROOT / "tasks" / "pick_n_stack.toml"}"\ncount = {runs}\n')
        print(f"{runs} pick n' stack runs on {cores} cores (load average {os.getloadavg()[0]:.1f} at start)")
        print(f"{'how':<28} {'wall_s':>7} {'vs --jobs 1':>12}  runs agree with --jobs 1")
        base, first, walls = None, None, {}
        for label, extra, env in configs:
            out = Path(tmp) / f"{len(label)}_{abs(hash(label))}.json"
            wall = _regress(suite, out, extra, env)
            rows = _rows(out) if out.exists() else None
            if base is None:
                base, first = wall, rows
            same = (
                "yes" if rows is not None and rows == first else "no" if rows is not None else "(no output)"
            )
            walls[label] = wall
            print(f"{label:<28} {wall:>7.1f} {base / wall:>11.2f}x  {same}", flush=True)
        jobs = f"--jobs {cores}"
        if "--ray (local)" in walls and jobs in walls:
            print(f"--ray (local) takes {walls['--ray (local)'] / walls[jobs]:.2f}x the wall time of {jobs}")
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
