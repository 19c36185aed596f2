"""``rexarm perceive --layout LAYOUT.toml``: blocks in the twin, camera, calibration, detection;
prints the detections and, in the twin, how they compare with the ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..camera import make_camera
from ..camera.base import Frame
from ..camera.replay import FrameWriter
from ..errors import FileFormatError
from ..layout import load_layout
from ..perception import BlockDetector, load_calibration
from ..perception.arm_mask import ArmSilhouette
from ..perception.evaluate import compare
from ..record import Recorder, calibration_camera_pose
from ..twin import Twin
from ..workcell import COLOUR_NAMES, HW_CALIBRATION, TWIN_CALIBRATION
from .common import add_plant_option, plant_of, write_json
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
    p.add_argument("--save-frames", metavar="DIR", help="also write the frames (for --camera replay later)")
    p.add_argument("--json", metavar="FILE", help='write {"blocks": [...]} (and the ground-truth comparison)')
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
    plant = plant_of(args)
    cal_path = Path(args.calibration) if args.calibration else (TWIN_CALIBRATION if args.camera == "sim" else HW_CALIBRATION)
    detector = BlockDetector(load_calibration(cal_path))
    twin = None

    if args.camera == "sim":
        twin = Twin(blocks=layout.twin_blocks(), plant=plant)
        twin.step(int(SETTLE_S / twin.timestep_s))
        cam = make_camera("sim", twin=twin, noise=not args.no_noise, distortion=not args.no_noise)
    elif args.camera == "replay":
        cam = make_camera("replay", directory=args.replay)
    else:
        cam = make_camera("kinect")
    with cam:
        print(f"camera: {cam.describe()}; calibration: {cal_path}", flush=True)
        frames = [cam.grab() for _ in range(args.frames)]
    if args.save_frames:
        writer = FrameWriter(args.save_frames)
        for f in frames:
            writer.write(f)
    # The arm's silhouette from its joints (the twin's; a replayed or real frame carries none):
    # what it hides is left out, and a block it partly hides is reported occluded.
    hidden = ArmSilhouette(detector.cal).mask(twin.joint_positions()) if twin is not None else None
    dets = detector.detect(frames, hidden=hidden)
    occluded = [d for d in dets if d.occluded]
    dets = [d for d in dets if not d.occluded]
    with recorder_for(args) as rec:
        _record(rec, detector, frames, dets, twin)

    print(f"{len(dets)} blocks ({args.frames} frame{'s' if args.frames > 1 else ''} fused)")
    print(f"{'color':<8}{'x_mm':>9}{'y_mm':>9}{'z_mm':>8}{'yaw_deg':>9}{'level':>6}{'conf':>6}")
    for d in sorted(dets, key=lambda d: (COLOUR_NAMES.index(d.colour), d.xyz_m[0])):
        j = d.as_dict()
        print(f"{j['color']:<8}{j['x_mm']:>9.1f}{j['y_mm']:>9.1f}{j['z_mm']:>8.1f}{j['yaw_deg']:>9.1f}{j['level']:>6}{j['confidence']:>6.2f}")
    for d in occluded:
        print(f"{d.colour:<8} occluded: partly hidden by the arm (visible part near "
              f"{d.xyz_m[0] * 1e3:.0f}, {d.xyz_m[1] * 1e3:.0f} mm); no centre reported")
    doc: dict = {"blocks": [d.as_dict() for d in dets], "occluded": [d.colour for d in occluded]}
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
