"""``rexarm sysid shadow``: waypoints on the arm with a twin of it driven alongside, compared."""

from __future__ import annotations

import argparse
import math

from ..control import execute_waypoints
from ..errors import FileFormatError
from ..plant import load_plant
from ..robot import JOINTS
from ..sysid.shadow import ShadowAlarm, ShadowedArm
from ..waypoints import load_waypoints
from .common import EStopKey, add_plant_option, open_arm, write_json
from .view import add_seeing_options, check_seeing_options, recorder_for


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``shadow`` to the ``rexarm sysid`` actions."""
    p = sub.add_parser("shadow", help="run waypoints on the arm with a twin (--model) driven by the same commands; "
                       "print the divergence")
    p.add_argument("waypoints", help="waypoint TOML file (e.g. examples/shadow_waypoints.toml)")
    p.add_argument("--port", required=True, help="the arm's Dynamixel bus: a serial port, the pty of "
                   "`rexarm bus serve`, or 'virtual' (a virtual bus in this process on a twin built from --plant)")
    add_plant_option(p)
    p.add_argument("--model", metavar="FILE", help="plant file the shadow twin is built from: what the code predicts "
                   "with (default nominal)")
    p.add_argument("--alarm-deg", type=float, metavar="X",
                   help="stop the arm, torque off, when an arm joint diverges from the shadow by more than X deg")
    p.add_argument("--json", metavar="FILE", help="also write the divergence report as JSON")
    add_seeing_options(p, "rerun recording of the arm and its shadow together")
    p.set_defaults(run=run, backend="hw")


def run(args: argparse.Namespace) -> int:
    wf = load_waypoints(args.waypoints)
    model = load_plant(args.model)
    if args.alarm_deg is not None and not (math.isfinite(args.alarm_deg) and args.alarm_deg > 0):
        raise FileFormatError(f"--alarm-deg must be a number > 0, got {args.alarm_deg:g}")
    check_seeing_options(args)
    alarm = f"alarm: torque off when an arm joint diverges more than {args.alarm_deg:g} deg" if args.alarm_deg else ""
    with recorder_for(args) as rec:
        try:
            with open_arm(args) as arm, ShadowedArm(arm, model, alarm_deg=args.alarm_deg, recorder=rec) as shadowed:
                print(f"shadow: {shadowed.shadow.describe()}, model {model.source}", flush=True)
                print(f"tcp: {shadowed.tcp_source}", flush=True)
                if alarm:
                    print(alarm, flush=True)
                rec.watch(shadowed, shadowed.arm_twin)
                with EStopKey(shadowed):
                    execute_waypoints(shadowed, wf)
        except ShadowAlarm:
            rec.close()  # torque is off: keep the recording of what led to the alarm
            raise
    report = shadowed.divergence.as_dict()
    print(f"{report['cycles']} control cycles, {shadowed.divergence.t_s[-1] - shadowed.divergence.t_s[0]:.2f} s")
    print(f"{'joint':<9}{'rms deg':>10}{'max deg':>10}")
    for j in JOINTS:
        e = report["joints"][j]
        print(f"{j:<9}{e['rms_deg']:>10.3f}{e['max_deg']:>10.3f}")
    print(f"tcp      {report['tcp_rms_mm']:>10.3f}{report['tcp_max_mm']:>10.3f}  mm (rms, max)")
    if args.json:
        write_json(args.json, {
            "waypoints": str(wf.path), "port": args.port, "plant": args.plant or ("nominal" if args.port == "virtual" else None), "model": model.source,
            "tcp_source": shadowed.tcp_source, "alarm_deg": args.alarm_deg, **report,
        })
    return 0
