"""``rexarm robustness TASK.toml --vary KEY=LO:HI:N``: a one-factor sweep of a plant key (or of
the controller's speed setting), success rate and mean score per value, a table, JSON and a
plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..arm import backend_names
from ..errors import FileFormatError
from ..rehearsal.controller import BUILTIN, check_event, load_controller
from ..rehearsal.spec import load_task
from .common import write_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robustness", help="sweep one plant key (or the speed setting) and report success and score")
    p.add_argument("task", help="task TOML (see tasks/)")
    p.add_argument("--vary", required=True, metavar="KEY=LO:HI:N",
                   help="the factor: a plant key (blocks.friction, joints.all.offset_deg, ...) or speed (the "
                        "controller's speed setting), N values from LO to HI")
    p.add_argument("--seeds", type=int, default=4, help="runs per value, from seeds 0 .. N-1 (default 4)")
    p.add_argument("--randomize", nargs="?", const="default", metavar="SPEC",
                   help="draw the other plant keys per seed (as rehearse --randomize); default: nominal")
    p.add_argument("--controller", default=BUILTIN, metavar="FILE.py:NAME", help=f"the controller (default: {BUILTIN})")
    p.add_argument("--backend", default="sim", choices=backend_names(), help="sim, or hw: the bridge on a virtual bus")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--json", metavar="FILE", help="write the values' summaries and every run as JSON")
    p.add_argument("--png", metavar="FILE", help="plot success rate and mean score against the factor")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..regress.sweep import parse_vary, plot_points, points, sweep_runs
    from ..regress.workers import run_local

    for flag in ("json", "png"):
        path = getattr(args, flag)
        if path is not None and not Path(path).resolve().parent.is_dir():
            raise FileFormatError(f"--{flag} {path}: folder {Path(path).parent} does not exist")
    if args.seeds < 1:
        raise FileFormatError(f"--seeds must be >= 1, got {args.seeds}")
    if args.jobs < 1:
        raise FileFormatError(f"--jobs must be >= 1, got {args.jobs}")
    vary = parse_vary(args.vary)
    spec = load_task(args.task)
    check_event(load_controller(args.controller), spec.event)
    runs = sweep_runs(vary, str(Path(args.task).resolve()), list(range(args.seeds)), randomize=args.randomize,
                      controller=args.controller, backend=args.backend, root=Path.cwd())
    world = f"randomize {args.randomize}" if args.randomize else "nominal plant"
    print(f"task: {spec.name} ({spec.event}); vary {vary.key} over {len(vary.values)} values x {args.seeds} seeds; "
          f"{world}; controller: {args.controller}; backend: {args.backend}", flush=True)

    def progress(r, row: dict) -> None:  # noqa: ANN001
        print(f"  ... {vary.key} {r.speed if vary.key == 'speed' else r.randomize.rpartition('=')[2]} "
              f"seed {r.seed}: {'ok' if row['success'] else 'failed'}", end="\r", file=sys.stderr, flush=True)

    rows = run_local(runs, args.jobs, progress)
    pts = points(vary, rows)
    print(f"{vary.key:>24} {'success':>14} {'mean score':>14} {'camera':>8} {'sim_s':>7}")
    for p in pts:
        print(f"{p.value:>24g} {p.successes:>4}/{p.runs:<3} ({100 * p.success_rate:3.0f} %) "
              f"{p.mean_score:>6.1f} / {p.max_score:<5g} {p.mean_camera_score:>8.1f} {p.mean_sim_time_s:>7.1f}")
    if args.json:
        write_json(args.json, {"task": spec.name, "task_file": args.task, "vary": vary.key,
                               "randomize": args.randomize or "", "seeds": args.seeds, "controller": args.controller,
                               "backend": args.backend, "points": [p.as_dict() for p in pts], "runs": rows})
    if args.png:
        plot_points(args.png, vary, pts, f"{spec.name}: {vary.key}, {args.seeds} seeds per value, {world}")
    return 0
