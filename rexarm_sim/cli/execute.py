"""``rexarm execute WAYPOINTS.toml``: run a waypoint file and print per-joint tracking error."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from dataclasses import replace

import numpy as np

from ..control import execute_waypoints
from ..errors import FileFormatError
from ..plant import load_plant
from ..robot import ARM_JOINTS
from ..trajectory import ALPHA
from ..waypoints import cap_speed, load_waypoints
from .common import EStopKey, add_backend_option, add_log_option, add_plant_option, bridge_log, open_arm, write_json
from .view import add_seeing_options, check_seeing_options, recorder_for


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("execute", help="run a waypoint file (joint angles in degrees)")
    p.add_argument("waypoints", help="waypoint TOML file (see examples/course_waypoints.toml)")
    add_backend_option(p)
    add_plant_option(p)
    add_log_option(p)
    p.add_argument("--model", metavar="FILE", help="with --backend hw: a plant file for the twin the code predicts with; "
                   "the twin runs beside the arm on the same commands and the divergence is printed (as `sysid shadow`)")
    p.add_argument("--speed-deg-s", type=float, help="override the file's speed_deg_s (fastest joint's peak speed)")
    p.add_argument("--profile", choices=sorted(ALPHA), help="override the file's trajectory profile")
    p.add_argument("--json", metavar="FILE", help="also write the tracking report as JSON")
    add_seeing_options(p, "rerun recording of the planned and measured joints, the arm and the fault log")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    wf = load_waypoints(args.waypoints)
    if args.speed_deg_s is not None:
        if not args.speed_deg_s > 0 or not math.isfinite(args.speed_deg_s):
            raise FileFormatError(f"--speed-deg-s must be a finite number > 0, got {args.speed_deg_s:g}")
        speed_rad_s, note = cap_speed(args.speed_deg_s, "--speed-deg-s")
        wf = replace(wf, speed_rad_s=speed_rad_s, note=note)
    if args.profile is not None:
        wf = replace(wf, profile=args.profile)
    if wf.note:
        print(f"note: {wf.note}", file=sys.stderr, flush=True)
    check_seeing_options(args)
    if args.model is not None and args.backend != "hw":
        raise FileFormatError(f"--model is the twin beside a real (or virtual-bus) arm: it needs --backend hw, got {args.backend}")
    model = load_plant(args.model) if args.model is not None else None
    with contextlib.ExitStack() as stack:
        arm = stack.enter_context(open_arm(args))
        stack.enter_context(bridge_log(arm, args.log))
        if model is not None:
            from ..sysid.shadow import ShadowedArm

            arm = stack.enter_context(ShadowedArm(arm, model))
            print(f"model: {model.source} (a twin beside the arm, on the same commands)", flush=True)
        report = _run(args, wf, arm)
    _print_report(wf, report)
    if model is not None:
        div = arm.divergence.as_dict()
        print(f"model vs arm: tcp {div['tcp_rms_mm']:.2f} mm rms, {div['tcp_max_mm']:.2f} mm max; "
              + ", ".join(f"{j} {div['joints'][j]['rms_deg']:.3f}" for j in ARM_JOINTS) + " deg rms")
    if args.json:
        doc = {"waypoints": str(wf.path), "profile": wf.profile, **report.as_dict()}
        if model is not None:
            doc["model"] = {"source": model.source, **arm.divergence.as_dict()}
        write_json(args.json, doc)
    return 0


def _run(args: argparse.Namespace, wf, arm):  # noqa: ANN001, ANN202
    with recorder_for(args) as rec, EStopKey(arm):
        n = len(wf.waypoints)
        twin = (getattr(arm, "arm_twin", None) or getattr(arm, "twin", None)
                or getattr(getattr(arm, "bus", None), "twin", None))
        rec.watch(arm, twin)

        def progress(i: int, name: str) -> None:
            print(f"  [{i + 1}/{n}] {name}", file=sys.stderr, flush=True)
            rec.log_state(wf.waypoints[i - 1].name if i else "start", name, f"waypoint {i + 1}/{n}")

        return execute_waypoints(arm, wf, on_waypoint=progress)


def _print_report(wf, report) -> None:  # noqa: ANN001
    mx, rms = np.degrees(report.max_abs_error_rad()), np.degrees(report.rms_error_rad())
    fin = np.degrees(report.final_error_rad)
    print(f"{len(report.t_s)} samples, {wf.profile} profile, v_max {math.degrees(wf.speed_rad_s):g} deg/s")
    print(f"{'joint':<9}{'max |err| deg':>15}{'rms deg':>10}{'final deg':>11}")
    for j, a, b, c in zip(ARM_JOINTS, mx, rms, fin):
        print(f"{j:<9}{a:>15.3f}{b:>10.3f}{c:>11.3f}")
    print(
        f"simulated {report.sim_time_s:.2f} s in {report.wall_time_s:.2f} s wall "
        f"(real-time factor {report.realtime_factor:.1f})"
    )
