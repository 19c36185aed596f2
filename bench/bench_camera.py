"""Camera and perception figures. Prints; asserts nothing.

- simulated Kinect frames per second (RGB + IR depth render, distortion, noise, shadows,
  quantisation) at 640 x 480, against bare mujoco.Renderer renders of the same scene, timed
  interleaved, on the seed's Table V set-up and on varied scenes (16 blocks in columns of up
  to 3, fresh seeds);
- detection + colour milliseconds per frame with 16 blocks, on both, and a digest of every
  detection's fields bit for bit (a change meant to keep detections must keep it);
- rendered vs real median RGB of each block colour;
- the Table V experiment: 10 frames, per-colour accuracy, false negatives/positives,
  localisation error (seed: black and orange 70 %, others 100 %; mean 9 mm, max < 15 mm).
Calibration accuracy is printed by `rexarm calibrate --eval`.

    python bench/bench_camera.py [--timing-only]
"""

from __future__ import annotations

import argparse
import hashlib
import time
from pathlib import Path

import mujoco
import numpy as np

from rexarm_sim.camera.sim import IR_CAMERA, RGB_CAMERA, SimKinect
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.evaluate import Comparison, compare
from rexarm_sim.rehearsal.layouts import StacksGen
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import BLOCK_COLOURS, BLOCK_SIZE_M, COLOUR_NAMES, TWIN_CALIBRATION

ROOT = Path(__file__).resolve().parents[1]
N = 60


#: Varied scenes: all eight colours twice, in columns 1-3 high, 10 mm apart.
VARIED = StacksGen(tuple(COLOUR_NAMES) * 2, (110.0, 250.0), 10.0, max_height=3)


def grab_vs_bare(twin: Twin, reps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seconds per SimKinect.grab, per bare RGB render and per bare RGB + depth pair, the three
    timed in turn ``reps`` times on one scene."""
    cam = SimKinect(twin, seed=1)
    bare = mujoco.Renderer(twin.model, 480, 640)
    bare_d = mujoco.Renderer(twin.model, 480, 640)
    bare_d.enable_depth_rendering()

    def bare_rgb():
        bare.update_scene(twin.data, camera=RGB_CAMERA)
        bare.render()

    def bare_both():
        bare_rgb()
        bare_d.update_scene(twin.data, camera=IR_CAMERA)
        bare_d.render()

    fns = (cam.grab, bare_rgb, bare_both)
    out = np.zeros((3, reps))
    for f in fns:
        f()
    for k in range(reps):
        for i, f in enumerate(fns):
            t0 = time.perf_counter()
            f()
            out[i, k] = time.perf_counter() - t0
    for r in (cam, bare, bare_d):
        r.close()
    return out[0], out[1], out[2]


def detect_ms(det: BlockDetector, frames: list, reps: int = 5) -> float:
    """Median over repetitions of the mean milliseconds per frame of detection + colour."""
    for f in frames[:2]:
        det.detect(f)
    per = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for f in frames:
            det.detect(f)
        per.append((time.perf_counter() - t0) / len(frames) * 1e3)
    return float(np.median(per))


def detections_digest(det: BlockDetector, frames: list) -> str:
    """sha256 (first 16 hex digits) of every detection's fields, full precision, over the frames."""
    h = hashlib.sha256()
    for f in frames:
        for d in det.detect(f):
            h.update(repr((d.colour, np.asarray(d.xyz_m, float).tobytes(), float(d.yaw_rad), d.level,
                           float(d.confidence), tuple(map(float, d.pixel)), float(d.area_ratio), d.occluded)).encode())
    return h.hexdigest()[:16]


def print_speed(label: str, grab: np.ndarray, rgb: np.ndarray, pair: np.ndarray) -> None:
    print(f"  {label}: SimKinect.grab {1 / np.median(grab):5.1f} frames/s, bare RGB {1 / np.median(rgb):5.1f}/s, "
          f"bare RGB + depth {1 / np.median(pair):5.1f} pairs/s; grab / pair {np.median(grab / pair):.2f} "
          f"(grab / RGB {np.median(grab / rgb):.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4, help="varied scenes (seeds 100..)")
    ap.add_argument("--reps", type=int, default=20, help="timed frames per scene and kind")
    ap.add_argument("--timing-only", action="store_true", help="the speeds and the digest only (no colour or accuracy)")
    args = ap.parse_args()
    layout = load_layout(ROOT / "examples" / "table_v_layout.toml")
    twin = Twin(blocks=layout.twin_blocks())
    twin.step(300)
    det = BlockDetector(load_calibration(TWIN_CALIBRATION))  # sets OpenCV's threads, as in a run
    print("simulated Kinect at 640 x 480 (render + sensor model), medians of interleaved timings:")
    print_speed("Table V set-up ", *grab_vs_bare(twin, args.reps))
    runs = []
    varied_frames = []
    for seed in range(100, 100 + args.scenes):
        t = Twin(blocks=VARIED.generate(seed).layout.twin_blocks())
        t.step(300)
        runs.append(grab_vs_bare(t, args.reps))
        cam = SimKinect(t, seed=seed)
        varied_frames += [cam.grab() for _ in range(5)]
        cam.close()
    print_speed(f"varied, {args.scenes} scenes", *(np.concatenate(x) for x in zip(*runs)))

    cam = SimKinect(twin, seed=1)
    frames = [cam.grab() for _ in range(10)]
    print(f"detection + colour, 16 blocks: {detect_ms(det, frames):.2f} ms per frame on the Table V set-up, "
          f"{detect_ms(det, varied_frames):.2f} ms on {args.scenes} varied scenes (columns up to 3)")
    print(f"detections digest over those {len(frames) + len(varied_frames)} frames: {detections_digest(det, frames + varied_frames)}")
    if args.timing_only:
        return

    quiet = SimKinect(twin, noise=False, distortion=False)
    rgb = quiet.render_rgb()
    m, d = twin.model, twin.data
    cid = m.camera(RGB_CAMERA).id
    print("rendered vs real median RGB of the top faces (noise and distortion off):")
    seen: dict[str, list[np.ndarray]] = {}
    for b in layout.blocks:
        pc = d.cam_xmat[cid].reshape(3, 3).T @ (np.array([b.x_m, b.y_m, BLOCK_SIZE_M]) - d.cam_xpos[cid])
        u = int(round(quiet.K_rgb[0, 2] + quiet.K_rgb[0, 0] * pc[0] / -pc[2]))
        v = int(round(quiet.K_rgb[1, 2] - quiet.K_rgb[1, 1] * pc[1] / -pc[2]))
        seen.setdefault(b.colour, []).append(np.median(rgb[v - 4 : v + 5, u - 4 : u + 5].reshape(-1, 3), axis=0))
    for c in COLOUR_NAMES:
        r = np.median(seen[c], axis=0)
        print(f"  {c:<7} rendered ({r[0]:3.0f}, {r[1]:3.0f}, {r[2]:3.0f})  real {BLOCK_COLOURS[c]}  "
              f"max |diff| {np.max(np.abs(r - BLOCK_COLOURS[c])):.0f}")

    total = Comparison()
    for f in frames:
        total.add(compare(det.detect(f), layout))
    print("seed Table V set-up, 16 blocks, 10 frames each detected alone, noise on:")
    print(f"  {'color':<8}{'accuracy':>9}{'false neg':>10}")
    for c in COLOUR_NAMES:
        pc_ = total.per_colour[c]
        print(f"  {c:<8}{100 * total.accuracy(c):>8.0f}%{pc_['missed'] / 10:>10.1f}")
    print(f"  false positives per frame: {total.false_positives / 10:.1f}; wrong levels: {total.level_errors}")
    print(f"  localisation (xy of the top-face centre): mean {np.mean(total.xy_err_mm):.2f} mm, "
          f"max {np.max(total.xy_err_mm):.2f} mm; z mean {np.mean(total.z_err_mm):.2f} mm; "
          f"yaw mean {np.mean(total.yaw_err_deg):.2f} deg, max {np.max(total.yaw_err_deg):.2f} deg")


if __name__ == "__main__":
    main()
