"""``rexarm perceive --layout LAYOUT.toml``: blocks in the twin, camera, calibration, detection;
prints the detections and, in the twin, how they compare with the ground truth.

Before it looks, the arm goes to the state machine's look pose and, where its hand still hides
board a block could stand on, leans away for a second look (control/look.py): on the twin
(``--backend sim``, or ``hw --port virtual``) and on the robot (``--camera kinect --backend hw
--port PORT``), through the Arm interface, torque released on exit. ``--no-park`` looks with
the arm where it stands (masked from its joint readings where there is an arm)."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

import numpy as np

from ..camera import make_camera
from ..camera.base import Frame
from ..camera.replay import FrameWriter
from ..control.look import Looker, View
from ..errors import BackendError, FileFormatError
from ..layout import load_layout
from ..perception import BlockDetector, load_calibration
from ..perception.evaluate import compare
from ..record import Recorder, calibration_camera_pose
from ..twin import Twin
from ..workcell import COLOUR_NAMES, HW_CALIBRATION, TWIN_CALIBRATION
from .common import (
    EStopKey,
    add_backend_option,
    add_plant_option,
    open_arm,
    plant_of,
    write_json,
)
from .view import add_seeing_options, check_seeing_options, recorder_for

SETTLE_S = 0.3  # let the placed blocks come to rest before the first frame


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("perceive", help="detect blocks: place a layout in the twin, or read a camera")
    p.add_argument("--layout", help="layout TOML to place in the twin (sim camera); also the ground truth")
    p.add_argument("--camera", default="sim", choices=["sim", "replay", "kinect"], help="camera backend (default sim)")
    p.add_argument("--replay", metavar="DIR", help="frames directory for --camera replay")
    p.add_argument("--frames", type=int, default=1, help="frames to fuse (default 1)")
    p.add_argument("--calibration", help=f"calibration TOML (default: {TWIN_CALIBRATION.name} for sim, hw/calibration/kinect.toml otherwise)")
    p.add_argument("--no-noise", action="store_true", help="sim camera without sensor noise and lens distortion")
    p.add_argument("--save-frames", metavar="DIR", help="also write the first look's frames (for --camera replay later)")
    p.add_argument("--no-park", action="store_true", help="look with the arm where it stands: no move to the look pose, "
                   "no second look (what the arm hides is masked from its joint readings, where there is an arm)")
    p.add_argument("--json", metavar="FILE", help='write {"blocks": [...]} (and the ground-truth comparison)')
    add_backend_option(p)
    add_plant_option(p)
    add_seeing_options(p, "rerun recording of the frames, depth and detections")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.frames < 1:
        raise FileFormatError(f"--frames must be >= 1, got {args.frames}")
    layout = load_layout(args.layout) if args.layout else None
    if args.camera == "sim" and layout is None:
        raise FileFormatError("--camera sim needs --layout (what to place in the twin)")
    if args.camera == "replay" and not args.replay:
        raise FileFormatError("--camera replay needs --replay DIR")
    check_seeing_options(args)
    if args.plant is not None and args.camera != "sim":
        raise FileFormatError(f"--plant sets the twin's physics: it needs --camera sim, got --camera {args.camera}")
    _check_arm_options(args)
    plant = plant_of(args)
    cal_path = Path(args.calibration) if args.calibration else (TWIN_CALIBRATION if args.camera == "sim" else HW_CALIBRATION)
    detector = BlockDetector(load_calibration(cal_path))
    twin = None

    with contextlib.ExitStack() as stack:
        arm = None
        if args.camera == "sim":
            twin = Twin(blocks=layout.twin_blocks(), plant=plant)
            arm = stack.enter_context(open_arm(args, twin=twin))
            arm.wait(SETTLE_S)
            cam = make_camera("sim", twin=twin, noise=not args.no_noise, distortion=not args.no_noise)
        elif args.camera == "replay":
            cam = make_camera("replay", directory=args.replay)
        else:
            if args.backend == "hw":
                arm = stack.enter_context(open_arm(args))
            cam = make_camera("kinect")
        cam = stack.enter_context(cam)
        print(f"camera: {cam.describe()}; calibration: {cal_path}", flush=True)
        if arm is None and args.camera == "kinect":
            print("no arm (--no-park without --backend hw): its pose is unknown, nothing masked", flush=True)
        stack.enter_context(EStopKey(arm, announce=arm is not None and not args.no_park))
        view = Looker(detector, cam, args.frames, say=lambda s: print(s, flush=True)).view(arm, park=not args.no_park)
    frames = view.looks[0].frames
    if args.save_frames:
        writer = FrameWriter(args.save_frames)
        for f in frames:
            writer.write(f)
    dets, occluded = view.blocks, view.occluded
    with recorder_for(args) as rec:
        _record(rec, detector, [f for look in view.looks for f in look.frames], dets, twin)

    looks = f"{len(view.looks)} look{'s' if len(view.looks) > 1 else ''}"
    print(f"{len(dets)} blocks ({looks}, {args.frames} frame{'s' if args.frames > 1 else ''} fused each)")
    print(f"{'color':<8}{'x_mm':>9}{'y_mm':>9}{'z_mm':>8}{'yaw_deg':>9}{'level':>6}{'conf':>6}")
    for d in sorted(dets, key=lambda d: (COLOUR_NAMES.index(d.colour), d.xyz_m[0])):
        j = d.as_dict()
        print(f"{j['color']:<8}{j['x_mm']:>9.1f}{j['y_mm']:>9.1f}{j['z_mm']:>8.1f}{j['yaw_deg']:>9.1f}{j['level']:>6}{j['confidence']:>6.2f}")
    for d in occluded:
        print(f"{d.colour:<8} occluded: partly hidden by the arm (visible part near "
              f"{d.xyz_m[0] * 1e3:.0f}, {d.xyz_m[1] * 1e3:.0f} mm); no centre reported")
    _print_blocked(view)
    doc: dict = {"blocks": [d.as_dict() for d in dets], "occluded": [d.colour for d in occluded],
                 "looks": [{"q_deg": np.degrees(look.q_rad).round(2).tolist(), "frames": len(look.frames)} for look in view.looks],
                 "hidden_from_every_look": None if view.blocked is None else {
                     "area_mm2": round(view.blocked.area_m2 * 1e6, 1), "could_hide_block": view.blocked.could_hide_block,
                     "near_mm": None if view.blocked.xy_m is None else (view.blocked.xy_m * 1e3).round(1).tolist()}}
    if layout is not None and args.camera == "sim":
        cmp = compare(dets, layout)
        s = cmp.summary()
        print("ground truth (visible blocks):")
        print(f"{'color':<8}{'visible':>8}{'correct':>8}{'wrong':>6}{'missed':>7}{'accuracy':>9}")
        for c in COLOUR_NAMES:
            d = s["per_colour"][c]
            if d["visible"]:
                print(f"{c:<8}{d['visible']:>8}{d['correct']:>8}{d['wrong_colour']:>6}{d['missed']:>7}{100 * d['accuracy']:>8.0f}%")
        print(f"false positives: {s['false_positives']}, wrong levels: {s['level_errors']}")
        if cmp.xy_err_mm:
            print(f"localisation: xy mean {np.mean(cmp.xy_err_mm):.2f} mm, max {np.max(cmp.xy_err_mm):.2f} mm; "
                  f"z mean {np.mean(cmp.z_err_mm):.2f} mm; yaw mean {np.mean(cmp.yaw_err_deg):.2f} deg")
        doc["ground_truth"] = s
    if args.json:
        write_json(args.json, doc)
    return 0


def _check_arm_options(args: argparse.Namespace) -> None:
    """The arm that moves out of the view must be the one the camera sees."""
    port = getattr(args, "port", None)
    if args.camera == "sim" and args.backend == "hw" and port != "virtual":
        raise BackendError(f"--camera sim sees the twin: its arm is --backend sim or --backend hw --port virtual, got --port {port}")
    if args.camera == "kinect":
        if args.backend == "hw" and port == "virtual":
            raise BackendError("--camera kinect sees the real board: --port virtual is the twin's arm; give the robot's port")
        if args.backend != "hw" and not args.no_park:
            raise BackendError("--camera kinect: the arm leaves the camera's view first, so give --backend hw --port PORT "
                               "(or --no-park to look with the arm where it stands)")
    if args.camera == "replay" and (args.backend != "sim" or port is not None):
        raise BackendError("--camera replay reads recorded frames: there is no arm to move (leave out --backend and --port)")


def _print_blocked(view: View) -> None:
    b = view.blocked
    if b is None:
        return
    if b.could_hide_block:
        n = "both looks" if len(view.looks) == 2 else "the look"
        print(f"view blocked: the arm hid {b.describe()} in {n}: a block there would be missed")
    elif b.area_m2 > 0:
        print(f"the arm hid {b.area_m2 * 1e4:.1f} cm2 of the board from every look, too little to hide a block")


def _record(rec: Recorder, detector: BlockDetector, frames: list[Frame], dets: list, twin: Twin | None) -> None:
    """Every frame with its registered depth, at its own time; the detections at the last one;
    the arm from the twin when there is one. The camera pose is the calibration's (where the
    detector believes the camera is), so replayed and Kinect frames are placed too."""
    if not rec.enabled:
        return
    T = calibration_camera_pose(detector.cal)
    for f in frames:
        rec.set_time(f.t_s)
        rec.log_frame(f, detector.cal.K, T, detector.mapper.registered_depth_m(detector.cal.raw_to_m(f.depth_raw)))
    rec.log_detections(dets)
    if twin is not None:
        rec.log_arm(twin)
