"""``rexarm regress SUITE.toml``: the suite's runs in worker processes (or on Ray), a progress
bar, a per-task table, JSON / JUnit / markdown reports, and a comparison with a baseline."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import FileFormatError
from ..regress.baseline import SCORE_TOLERANCE, SUCCESS_TOLERANCE, load_baseline, regressions
from ..regress.report import markdown, summarize, table, write_junit
from ..regress.suite import load_suite
from ..regress.workers import default_jobs, run_local, run_ray
from .common import write_json, write_text


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("regress", help="run a suite of rehearsals (tasks x seeds x controllers) and report")
    p.add_argument("suite", help="suite TOML: [[run]] tables (task, seeds or count, controller, backend)")
    p.add_argument(
        "--jobs", type=int, help=f"worker processes (default: this machine's cores, {default_jobs()})"
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="run each run as a Ray task: no address = Ray on this machine, else that cluster",
    )
    p.add_argument("--baseline", metavar="FILE", help="an earlier --json: exit 1 when a task regressed")
    p.add_argument(
        "--success-tolerance",
        type=float,
        default=SUCCESS_TOLERANCE,
        metavar="FRACTION",
        help=f"allowed drop of a task's success rate (default {SUCCESS_TOLERANCE:g}: 5 points)",
    )
    p.add_argument(
        "--score-tolerance",
        type=float,
        default=SCORE_TOLERANCE,
        metavar="POINTS",
        help=f"allowed drop of a task's mean score (default {SCORE_TOLERANCE:g})",
    )
    p.add_argument(
        "--json", metavar="FILE", help="write the runs as JSON (the rehearse rows plus task and controller)"
    )
    p.add_argument("--junit", metavar="FILE", help="write JUnit XML: one testcase per run")
    p.add_argument("--markdown", metavar="FILE", help="write a markdown summary (for a pull-request comment)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _check_out(flag: str, path: str | None) -> None:
    if path is not None and not Path(path).resolve().parent.is_dir():
        raise FileFormatError(f"{flag} {path}: folder {Path(path).parent} does not exist")


def run(args: argparse.Namespace) -> int:
    for flag in ("json", "junit", "markdown"):
        _check_out(f"--{flag}", getattr(args, flag))
    if args.jobs is not None and args.jobs < 1:
        raise FileFormatError(f"--jobs must be >= 1, got {args.jobs}")
    if args.jobs is not None and args.ray is not None:
        raise FileFormatError(
            "--jobs and --ray exclude each other (Ray gives each run one of the cluster's CPUs)"
        )
    for flag, v in (
        ("--success-tolerance", args.success_tolerance),
        ("--score-tolerance", args.score_tolerance),
    ):
        if not v >= 0:
            raise FileFormatError(f"{flag} must be >= 0, got {v:g}")
    if args.success_tolerance > 1:
        raise FileFormatError(f"--success-tolerance is a fraction 0-1, got {args.success_tolerance:g}")
    suite = load_suite(args.suite)
    before = load_baseline(args.baseline) if args.baseline else None
    if args.ray is not None:
        from ..regress.workers import _import_ray

        _import_ray()  # says how to install it, before any run
    jobs = args.jobs or default_jobs()
    where = (
        f"Ray ({args.ray or 'local'})"
        if args.ray is not None
        else f"{jobs} worker process(es)"
        if jobs > 1
        else "this process"
    )
    print(f"suite {suite.path}: {len(suite.runs)} runs of {len(suite.tasks)} task(s) in {where}", flush=True)

    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(suite.runs), unit="run", file=sys.stderr, dynamic_ncols=True)

    def progress(r, row: dict) -> None:
        if bar is not None:
            bar.set_postfix_str(
                f"{row['task']} seed {row['seed']}: {'ok' if row['success'] else 'failed'}", refresh=False
            )
            bar.update(1)

    try:
        if args.ray is not None:
            rows = run_ray(suite.runs, args.ray or None, progress)
        else:
            rows = run_local(suite.runs, jobs, progress)
    finally:
        if bar is not None:
            bar.close()
    now = summarize(rows)
    print(table(now))
    failed = [r for r in rows if not r["success"]]
    for r in failed:
        print(f"failed: {r['task']} seed {r['seed']} ({r['controller']}, {r['backend']}): {r['reason']}")
    found = (
        regressions(now, before, args.success_tolerance, args.score_tolerance) if before is not None else []
    )
    if before is not None:
        print(f"baseline {args.baseline}: " + (f"{len(found)} regression(s)" if found else "no regression"))
        for line in found:
            print(f"regression: {line}")
    if args.json:
        write_json(args.json, {"suite": str(args.suite), "summary": [s.as_dict() for s in now], "runs": rows})
    if args.junit:
        write_junit(args.junit, rows, suite.path.stem)
    if args.markdown:
        write_text(args.markdown, markdown(now, found, f"rexarm regress {suite.path.name}"))
    if before is not None:
        return 1 if found else 0
    return 1 if failed else 0
