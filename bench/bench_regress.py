"""Regression speed: one suite of pick n' stack runs (built-in controller) through `rexarm
regress` in this process (--jobs 1), in worker processes (--jobs 2, ...) and on local Ray,
side by side in one run, each as a user runs it (start-up included). Prints wall times, the
speed-up over --jobs 1 and whether the runs agree field for field; asserts nothing.

    python bench/bench_regress.py [RUNS] [--repeat R] [--no-ray]

Each way runs R times (default 2), in rounds, and its fastest is kept: on a shared machine the
ratios still move with the other load, so compare only within one run, and read the CPU
seconds too (the work, whatever the load).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _regress(suite: Path, out: Path, extra: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of one `rexarm regress`; the CPU time is that of the processes it
    waited for (its worker processes; not Ray's, which outlive it)."""
    cmd = [sys.executable, "-m", "rexarm_sim", "regress", str(suite), "--no-progress", "--json", str(out), *extra]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _rows(path: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in json.loads(path.read_text())["runs"]]


def main() -> None:
    ap = argparse.ArgumentParser(description="rexarm regress speed: --jobs 1, --jobs N, local Ray")
    ap.add_argument("runs", nargs="?", type=int, default=8, help="pick n' stack runs in the suite (default 8)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each way; the fastest is kept (default 2)")
    ap.add_argument("--no-ray", action="store_true", help="leave out local Ray")
    args = ap.parse_args()
    runs, repeat, with_ray = args.runs, args.repeat, not args.no_ray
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
        print(f"{runs} pick n' stack runs on {cores} cores, fastest of {repeat} "
              f"(load average {os.getloadavg()[0]:.1f} at start)", flush=True)
        best: dict[str, tuple[float, float]] = {}
        rows: dict[str, list[dict] | None] = {}
        for _ in range(repeat):
            for label, extra, env in configs:
                out = Path(tmp) / f"{configs.index((label, extra, env))}.json"
                wall, cpu = _regress(suite, out, extra, env)
                if label not in best or wall < best[label][0]:
                    best[label] = (wall, cpu)
                rows[label] = _rows(out) if out.exists() else None
        base, first = best[configs[0][0]][0], rows[configs[0][0]]
        print(f"{'how':<28} {'wall_s':>7} {'cpu_s':>7} {'vs --jobs 1':>12}  runs agree with --jobs 1")
        for label, _, _ in configs:
            wall, cpu = best[label]
            same = "yes" if rows[label] == first else "no" if rows[label] is not None else "(no output)"
            cpu_text = f"{cpu:>7.1f}" if "ray" not in label else f"{'-':>7}"
            print(f"{label:<28} {wall:>7.1f} {cpu_text} {base / wall:>11.2f}x  {same}")
        jobs = f"--jobs {cores}"
        if "--ray (local)" in best and jobs in best:
            print(f"--ray (local) takes {best['--ray (local)'][0] / best[jobs][0]:.2f}x the wall time of {jobs}")
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
