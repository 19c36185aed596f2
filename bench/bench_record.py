"""A long recorded rehearsal: does ``--record`` hold the run in memory?

    python bench/bench_record.py [--minutes 30] [--task tasks/pick_n_stack.toml] [--out DIR]

No task runs 30 simulated minutes (pick n' stack ends in ~25 s), so the bench rehearses the task
seed after seed into one recording, each run's timeline after the one before, until the
simulated time reaches --minutes: what `rehearse --record` writes for a run that long. Resident
memory is sampled after every run. Printed: runs, simulated time, the .rrd's size, and RSS at
the start (after the first run: the libraries and the render context are loaded by then), at a
tenth of the simulated time (warmed up: caches and allocator pools filled, as soak.py's cycle
100 of 1000), in the middle and at the end, with the growth to the end from the first and from
the tenth; and RSS once the recording is closed (what the open recording itself held).
"""

from __future__ import annotations

import argparse
import gc
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rexarm_sim.record import Recorder  # noqa: E402
from rexarm_sim.rehearsal.run import rehearse  # noqa: E402
from soak import rss_mb  # noqa: E402  (bench/ is the script's own folder on sys.path)
from rexarm_sim.rehearsal.spec import load_task  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


class Appending(Recorder):
    """A recorder whose timeline carries on from run to run (each run's clock starts at 0)."""

    offset_s = 0.0

    def set_time(self, t_s: float) -> None:
        super().set_time(self.offset_s + t_s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="simulated minutes to record (default 30)")
    ap.add_argument("--task", default=str(ROOT / "tasks" / "pick_n_stack.toml"))
    ap.add_argument("--no-record", action="store_true", help="the same runs without a recording (to tell its memory apart)")
    ap.add_argument("--out", help="folder for the .rrd (default: a temporary one, removed)")
    args = ap.parse_args()
    spec = load_task(args.task)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_record_"))
    path = out / "long.rrd"
    samples: list[tuple[float, float]] = []  # (simulated s, RSS MB) after each run
    t0 = time.perf_counter()
    rec = Appending(None if args.no_record else path)
    try:
        seed = 0
        while rec.offset_s < args.minutes * 60:
            r = rehearse(spec, seed, recorder=rec if rec.enabled else None)
            rec.offset_s += r.episode.sim_time_s
            seed += 1
            gc.collect()
            samples.append((rec.offset_s, rss_mb()))
            print(f"  run {seed}: {rec.offset_s / 60:6.2f} sim min, RSS {samples[-1][1]:.1f} MB", flush=True)
    finally:
        rec.close()
    gc.collect()
    closed = rss_mb()
    wall = time.perf_counter() - t0
    (t_a, a), (t_m, m), (t_b, b) = samples[0], samples[len(samples) // 2], samples[-1]
    t_w, w = next(s for s in samples if s[0] >= t_b / 10)
    size = "no recording" if args.no_record else f"{path.stat().st_size / 1e6:.0f} MB of .rrd"
    print(f"{spec.name}: {len(samples)} runs, {t_b / 60:.1f} simulated min in {wall / 60:.1f} min wall; {size}")
    print(f"RSS: start {a:.1f} MB (after run 1, {t_a / 60:.1f} min), tenth {w:.1f} MB ({t_w / 60:.1f} min), "
          f"middle {m:.1f} MB ({t_m / 60:.1f} min), end {b:.1f} MB ({t_b / 60:.1f} min); growth {100 * (b - a) / a:+.1f} % "
          f"from the start, {100 * (b - w) / w:+.1f} % from the tenth; {closed:.1f} MB once closed")
    if not args.out:
        path.unlink(missing_ok=True)
        out.rmdir()
    return 0


if __name__ == "__main__":
    sys.exit(main())
