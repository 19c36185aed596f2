"""``rexarm calibrate``: find the camera calibration and write it as one TOML file.

In the twin (default) every correspondence is found automatically; ``--eval`` then measures
both RGB-to-world methods like the seed's Table III. On the real robot, give the hand-picked
pixels (--picks), chessboard images (--chessboard) and a recorded frame (--frame).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from ..errors import FileFormatError
from ..files import read_toml
from ..perception.calibration import calibrate_from_picks
from ..perception.calibration_file import save_calibration
from ..workcell import TWIN_CALIBRATION
from .common import write_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="calibrate the camera (automatic in the twin; from picks on the robot)")
    p.add_argument("--out", default=str(TWIN_CALIBRATION), help=f"calibration TOML to write (default {TWIN_CALIBRATION})")
    p.add_argument("--eval", action="store_true", help="twin only: Table III points + random points, both methods")
    p.add_argument("--random", type=int, default=30, help="random evaluation points (default 30)")
    p.add_argument("--views", type=int, default=12, help="chessboard views in the twin (default 12)")
    p.add_argument("--picks", help="real robot: TOML of hand-picked [[registration]] and [[corner]] pixels")
    p.add_argument("--pair", nargs=4, type=float, action="append", metavar=("DU", "DV", "RU", "RV"),
                   help="real robot: one hand-picked registration pair, depth pixel then RGB pixel (repeat >= 3 times)")
    p.add_argument("--chessboard", metavar="DIR", help="real robot: folder of chessboard images (png/jpg)")
    p.add_argument("--frame", metavar="FILE.npz", help="real robot: a recorded frame (rexarm perceive --save-frames)")
    p.add_argument("--json", metavar="FILE", help="also write the report (and evaluation) as JSON")
    p.set_defaults(run=run)


def _load_picks(args: argparse.Namespace):
    if not args.frame:
        raise FileFormatError("--picks/--pair need --frame FILE.npz (a recorded frame of the board)")
    picks: dict = {}
    if args.picks:
        _, _, picks = read_toml(args.picks, "picks")
    for du, dv, ru, rv in args.pair or []:
        picks.setdefault("registration", []).append({"depth_px": [du, dv], "rgb_px": [ru, rv]})
    try:
        with np.load(args.frame) as z:
            rgb, raw = z["rgb"], z["depth_raw"]
    except (OSError, KeyError, ValueError) as e:
        raise FileFormatError(f"{args.frame}: not a recorded frame ({e})") from e
    images = []
    if args.chessboard:
        files = sorted(p for p in Path(args.chessboard).glob("*") if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
        if not files:
            raise FileFormatError(f"{args.chessboard}: no png/jpg chessboard images")
        images = [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in files]
    return calibrate_from_picks(picks, images, rgb, raw, source=args.picks or "--pair")


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if not out.parent.is_dir():
        raise FileFormatError(f"--out: folder {out.parent} does not exist")
    if args.picks or args.pair:
        if args.eval:
            raise FileFormatError("--eval needs the twin's ground truth; it cannot be used with --picks/--pair")
        cal, report = _load_picks(args)
        comment = f"From hand-picked pixels ({args.picks or 'command line'})."
    else:
        from ..perception.twin_calibration import calibrate_in_twin

        print("camera: sim (calibrating in the twin)", flush=True)
        cal, report = calibrate_in_twin(n_views=args.views)
        comment = "Found automatically in the twin by `rexarm calibrate`."
    for k, v in report.items():
        print(f"  {k}: {json.dumps(v) if isinstance(v, (list, dict)) else v}")
    doc: dict = {"report": report}
    if args.eval:
        from ..perception.twin_calibration import SEED_TABLE_III, evaluate, random_targets

        sets = {"table_iii": SEED_TABLE_III, "random": random_targets(args.random)}
        cals = {"pnp": cal, "corners": cal.with_method("corners")}
        doc["evaluation"] = {}
        for set_name, pts in sets.items():
            res = evaluate(cals, pts)
            doc["evaluation"][set_name] = res
            print(f"{set_name}: L2 error [mm] per point, pnp (chessboard + AprilTags) vs corners (seed's 4-corner affine)")
            print(f"  {'x_gt':>7}{'y_gt':>9}{'z_gt':>8} | {'pnp':>6} {'corners':>8}")
            for a, b in zip(res["pnp"], res["corners"]):
                g = a["gt_mm"]
                errs = "  top face not fully in the image" if a["err_mm"] is None else f"{a['err_mm']:>6.2f} {b['err_mm']:>8.2f}"
                print(f"  {g[0]:>7.1f}{g[1]:>9.1f}{g[2]:>8.1f} | {errs}")
            for m, rows in res.items():
                e = np.array([r["err_mm"] for r in rows if r["err_mm"] is not None])
                out = len(rows) - len(e)
                print(f"  {m:<8} max {e.max():.2f} mm, mean {e.mean():.2f} mm over {len(e)} points"
                      + (f" ({out} out of view)" if out else ""))
    save_calibration(out, cal, comment)
    print(f"wrote {out}")
    if args.json:
        write_json(args.json, doc)
    return 0
