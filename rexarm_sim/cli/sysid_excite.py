"""``rexarm sysid excite``: the identification excitation through the bridge, logged."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import BackendError, FileFormatError
from ..sysid.excite import ExciteParams, excitation_plan, plan_duration_s, run_excitation
from .common import EStopKey, add_plant_option, bridge_log, open_arm, plant_of


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("excite", help="run the identification excitation through the bridge and log it")
    p.add_argument(
        "--port", required=True, help="the servo bus: a serial port, a `rexarm bus serve` pty, or 'virtual'"
    )
    add_plant_option(p)
    p.add_argument("--out", required=True, metavar="LOG.h5", help="the bridge log to write (HDF5)")
    p.add_argument(
        "--camera",
        choices=["auto", "sim", "kinect", "none"],
        default="auto",
        help="camera for the hand looks (auto: the twin's simulated Kinect on --port virtual, none otherwise)",
    )
    p.add_argument(
        "--short", action="store_true", help="3 holds, 2 sweep speeds, the MX-28 joints only (~35 s)"
    )
    p.add_argument(
        "--torque-limit",
        type=float,
        default=ExciteParams.torque_limit,
        help=f"servo torque limit, fraction of stall (default {ExciteParams.torque_limit:g})",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not 0.1 <= args.torque_limit <= 1.0:
        raise FileFormatError(f"--torque-limit must be 0.1..1, got {args.torque_limit:g}")
    out = Path(args.out)
    if not out.parent.resolve().is_dir():
        raise FileFormatError(f"{out}: folder {out.parent} does not exist")
    camera_kind = args.camera if args.camera != "auto" else ("sim" if args.port == "virtual" else "none")
    if camera_kind == "sim" and args.port != "virtual":
        raise BackendError(
            "--camera sim sees the twin of --port virtual; on a real bus use --camera kinect or none"
        )
    steps = excitation_plan(short=args.short)  # checked against limits and the board before anything moves
    args.backend = "hw"
    plant = plant_of(args) if args.port == "virtual" else None
    if args.plant is not None and args.port != "virtual":
        raise BackendError(
            f"--plant sets the stand-in arm's physics: it needs --port virtual, got --port {args.port}"
        )
    if args.port == "virtual":
        from ..dynamixel.checks import fast_profile
        from ..twin import Twin

        # The in-process bus may wait for a core on a loaded machine; its clock is lockstep, so
        # a wider retry window costs wall time only.
        arm_ctx = open_arm(
            argparse.Namespace(backend="hw", port="virtual"), twin=Twin(plant=plant), profile=fast_profile()
        )
    else:
        arm_ctx = open_arm(args)
    with arm_ctx as arm:
        camera = None
        if camera_kind == "sim":
            from ..camera.sim import SimKinect

            camera = SimKinect(arm.bus.twin)
        elif camera_kind == "kinect":
            from ..camera import make_camera

            camera = make_camera("kinect")
        print(f"camera: {camera.describe() if camera else 'none (no looks: horn offsets stay unidentified)'}")
        print(
            f"excitation: {len(steps)} moves, {plan_duration_s(steps, arm.feedback().positions_rad):.0f} s of arm time, "
            f"torque limit {args.torque_limit:g}; E-stop: 'e', space or Ctrl-C"
        )
        try:
            with bridge_log(arm, str(out), plant) as log, EStopKey(arm):
                looks = run_excitation(arm, camera, log, steps, torque_limit=args.torque_limit)
        finally:
            if camera is not None:
                camera.close()
        print(f"wrote {out}: {log.cycles} cycles over {arm.now():.1f} s, {looks} camera looks")
    return 0
