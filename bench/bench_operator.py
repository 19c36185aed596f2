"""Click-to-grab / click-to-place accuracy in the twin: a block grabbed at the pixel of its
top-face centre and placed at the pixel of a target on the board; prints, per pair, how far
the block ends from the target (ground truth) and from the point the camera measured.

    python bench/bench_operator.py [--backend sim|hw]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from rexarm_sim.cli import main
from rexarm_sim.operator import load_session, restore_twin
from rexarm_sim.perception import load_calibration
from rexarm_sim.workcell import BLOCK_SIZE_M, TWIN_CALIBRATION

#: (block x, y [mm], yaw [deg]) -> target x, y [mm] on the board.
PAIRS = [((150, 0, 20), (120, 100)), ((-120, 90, 0), (0, -160)), ((60, -170, 35), (-150, -60)),
         ((0, 200, 10), (180, 40)), ((-180, -60, 45), (90, 150))]


def pixel(cal, p_m) -> list[str]:
    rvec, _ = cv2.Rodrigues(cal.R_cam_world)
    uv = cv2.projectPoints(np.array([p_m], float), rvec, cal.t_cam_world, cal.K, cal.dist)[0].ravel()
    return [f"{uv[0]:.2f}", f"{uv[1]:.2f}"]


def run(backend: list[str]) -> None:
    cal = load_calibration(TWIN_CALIBRATION)
    print(f"{'block mm':>18} {'target mm':>12} {'to target mm':>13} {'to measured mm':>15} {'wall s':>7}")
    errs = []
    with tempfile.TemporaryDirectory() as d:
        for (bx, by, yaw), (tx, ty) in PAIRS:
            layout = Path(d) / "l.toml"
            layout.write_text(f'[[block]]\ncolor = "red"\nx_mm = {bx}\ny_mm = {by}\nyaw_deg = {yaw}\n')
            sess = ["--session", str(Path(d) / "s.json"), *backend]
            t0 = time.perf_counter()
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                rc = main(["grab", "--layout", str(layout), "--pixel", *pixel(cal, (bx / 1e3, by / 1e3, BLOCK_SIZE_M)), *sess])
                rc = rc or main(["place", "--pixel", *pixel(cal, (tx / 1e3, ty / 1e3, 0.0)), *sess])
            wall = time.perf_counter() - t0
            if rc:
                print(f"{f'({bx}, {by}) {yaw} deg':>18} {f'({tx}, {ty})':>12}  failed (exit {rc})")
                continue
            out = buf.getvalue()
            used = out.split("bottom-face centre (")[1].split(")")[0]
            ux, uy, _ = (float(v) for v in used.split(","))
            T = restore_twin(load_session(Path(d) / "s.json")).body_pose("block0")
            x, y = T[0, 3] * 1e3, T[1, 3] * 1e3
            e = math.hypot(x - tx, y - ty)
            errs.append(e)
            print(f"{f'({bx}, {by}) {yaw} deg':>18} {f'({tx}, {ty})':>12} {e:>13.2f} {math.hypot(x - ux, y - uy):>15.2f} {wall:>7.1f}")
    if errs:
        print(f"{len(errs)}/{len(PAIRS)} placed; block to clicked target: mean {np.mean(errs):.2f} mm, max {np.max(errs):.2f} mm")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="sim", choices=["sim", "hw"])
    a = ap.parse_args()
    run(["--backend", "sim"] if a.backend == "sim" else ["--backend", "hw", "--port", "virtual"])
    sys.exit(0)
