"""``rexarm rehearse TASK.toml``: rehearse a competition event in the twin, scored from ground
truth and from the camera alone; a row per run, a summary, optional JSON and rerun recording."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import FileFormatError
from ..layout import load_layout
from ..rehearsal.controller import BUILTIN, check_event, load_controller
from ..rehearsal.layouts import check_reach
from ..rehearsal.spec import load_task
from ..rehearsal.types import StartState
from .common import (
    EStopKey,
    add_log_option,
    add_plant_option,
    add_randomize_options,
    plant_of,
    randomization_of,
    speed_of,
    write_json,
)
from .view import add_seeing_options, check_seeing_options, recorder_for


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rehearse", help="rehearse a competition task in the twin and score it")
    p.add_argument("task", help="task TOML (see tasks/)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--seed", type=int, help="one run from this seed (default 0)")
    g.add_argument("--seeds", type=int, help="runs from seeds 0 .. N-1")
    p.add_argument("--layout", help="start from this layout file instead of the task's generator")
    p.add_argument("--backend", default="sim", choices=["sim", "hw"],
                   help="sim: the twin's actuators; hw: the Dynamixel bridge over --port virtual (a bus on the same twin)")
    p.add_argument("--port", help="with --backend hw: 'virtual' (an in-process virtual bus on the twin the camera sees)")
    p.add_argument("--faults", default="", help="with --port virtual: fault injection, as `rexarm bus serve --faults`")
    add_plant_option(p)
    add_randomize_options(p)
    add_log_option(p)
    add_seeing_options(p, "rerun recording (several seeds: FILE_seedN.rrd)")
    p.add_argument("--controller", default=BUILTIN, metavar="FILE.py:NAME",
                   help=f"the controller, NAME(arm, camera, task) in a file or package.module:NAME (default: {BUILTIN})")
    p.add_argument("--json", metavar="FILE", help="write the runs as JSON")
    p.set_defaults(run=run)


def _record_path(base: str, seed: int, several: bool) -> Path:
    p = Path(base)
    return p.with_name(f"{p.stem}_seed{seed}{p.suffix}") if several else p


def run(args: argparse.Namespace) -> int:
    spec = load_task(args.task)
    if args.seeds is not None and args.seeds < 1:
        raise FileFormatError(f"--seeds must be >= 1, got {args.seeds}")
    seeds = list(range(args.seeds)) if args.seeds is not None else [args.seed if args.seed is not None else 0]
    start = None
    if args.layout:
        layout = load_layout(args.layout)
        check_reach(layout, args.layout)  # the course's 60-300 mm rule for task layouts
        start = StartState(layout, spec.start(seeds[0]).fixtures, spec.start(seeds[0]).path_m)
    if args.backend == "hw" and args.port != "virtual":
        raise FileFormatError(
            "--backend hw rehearses over --port virtual: the simulated camera must see the twin the bus moves "
            f"(a bus in another process has its own twin), got --port {args.port!r}"
        )
    if args.backend == "sim" and args.log:
        raise FileFormatError("--log records the Dynamixel bridge's cycles: it needs --backend hw --port virtual")
    if args.backend == "sim" and (args.port or args.faults):
        raise FileFormatError("--port and --faults are for --backend hw")
    check_seeing_options(args)
    speed = speed_of(args)
    plant = plant_of(args)
    randomize = randomization_of(args)
    controller = load_controller(args.controller)
    check_event(controller, spec.event)
    from ..rehearsal.run import rehearse

    what = "MuJoCo twin" if args.backend == "sim" else "Dynamixel bridge over an in-process virtual bus on the twin"
    print(f"backend: {args.backend} ({what}); camera: sim (simulated Kinect v1); task: {spec.name} ({spec.event}); "
          f"controller: {args.controller}", flush=True)
    print(f"{'seed':>5} {'ok':>3} {'score':>13} {'camera':>8} {'sim_s':>7} {'wall_s':>7}  reason")
    runs = []
    for seed in seeds:
        print(f"  ... seed {seed}", end="\r", file=sys.stderr, flush=True)
        rec = recorder_for(args, _record_path(args.record, seed, len(seeds) > 1) if args.record else None)
        with rec, EStopKey():  # the arm lives inside rehearse(): its context releases torque
            r = rehearse(spec, seed, start=start, recorder=rec if rec.enabled else None, backend=args.backend,
                         faults=args.faults, controller=controller, plant=plant, randomize=randomize, speed_scale=speed,
                         bridge_log=str(_record_path(args.log, seed, len(seeds) > 1)) if args.log else None)
        runs.append(r)
        d = r.as_dict()
        print(f"{seed:>5} {'yes' if d['success'] else 'no':>3} {d['score']:>6.1f} / {d['max_score']:<4g} {d['camera_score']:>8.1f} "
              f"{d['sim_time_s']:>7.1f} {d['wall_time_s']:>7.1f}  {d['reason']}", flush=True)
    ok = sum(r.score.success for r in runs)
    mean = sum(r.score.score for r in runs) / len(runs)
    mean_cam = sum(r.camera_score.score for r in runs) / len(runs)
    sim = sum(r.episode.sim_time_s for r in runs)
    wall = sum(r.episode.wall_time_s for r in runs)
    print(f"success {ok}/{len(runs)} ({100 * ok / len(runs):.0f} %), mean score {mean:.1f} / {spec.max_score:g} "
          f"(camera {mean_cam:.1f}), {sim / wall:.1f} simulated s per wall s")
    if args.json:
        doc = {"task": spec.name, "controller": args.controller, "runs": [r.as_dict() for r in runs]}
        if plant is not None:
            doc["plant"] = plant.to_dict()
        if randomize is not None:
            doc["randomize"] = args.randomize
        if speed != 1.0:
            doc["speed"] = speed
        write_json(args.json, doc)
    return 0 if ok == len(runs) else 1
