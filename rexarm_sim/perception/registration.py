"""From a raw frame to world coordinates: depth registered to the RGB grid (seed eq. 17), then
every RGB pixel's world point under the calibration's method.

Per-pixel rays are computed once per calibration, so a frame costs one warp and three
multiply-adds per pixel: world = Z * ray_world(u, v) + offset.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..camera.base import DEPTH_INVALID, FRAME_SHAPE, Frame
from ..errors import PerceptionError
from .calibration import SEED_K, Calibration, apply_affine

__all__ = ["WorldMapper", "fuse_frames"]


def fuse_frames(frames: list[Frame], cal: Calibration) -> tuple[np.ndarray, np.ndarray]:
    """Several frames of a still scene -> (mean RGB uint8, mean depth [m] in the IR grid, NaN
    where no frame had data). Averaging N frames divides the depth noise by sqrt(N)."""
    if not frames:
        raise PerceptionError("no frames to fuse")
    if len(frames) == 1:
        z1 = cal.raw_to_m(frames[0].depth_raw)
        if not np.isfinite(z1).any():
            raise PerceptionError("the depth frame is invalid everywhere (2047): is the sensor covered?")
        return frames[0].rgb, z1
    # Sums in frame order, as a NaN-skipping sum of the metric frames would: raw_to_m is NaN
    # exactly at 2047, so a table with 0 there gives the same float32 sums.
    to_m = np.nan_to_num(cal.raw_to_m(np.arange(DEPTH_INVALID + 1)), nan=0.0)
    total = np.zeros(frames[0].depth_raw.shape, np.float32)
    count = np.zeros(frames[0].depth_raw.shape, np.float32)
    for f in frames:
        total += to_m.take(f.depth_raw)
        count += f.depth_raw != DEPTH_INVALID
    if not count.any():
        raise PerceptionError(f"all {len(frames)} depth frames are invalid (2047 everywhere): is the sensor covered?")
    with np.errstate(invalid="ignore"):  # 0 / 0: no frame had data there, NaN
        z_mean = total / count  # float32 division rounds as float64's rounded to float32
    # the mean RGB rounded half to even, from integer sums: S / n in float32 is exact where it
    # is a half and otherwise further than float32's error from one
    rgb_sum = np.zeros(frames[0].rgb.shape, np.uint16)
    for f in frames:
        rgb_sum += f.rgb
    rgb = np.rint(rgb_sum.astype(np.float32) / np.float32(len(frames))).astype(np.uint8)
    return rgb, z_mean


#: WorldMapper's rays by calibration (read-only arrays).
_RAYS: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


def _rays_key(cal: Calibration) -> bytes:
    parts = [cal.K, cal.dist, cal.R_cam_world, cal.t_cam_world, cal.corner_affine, cal.corner_plane]
    return cal.method.encode() + b"".join(b"|" if a is None else np.asarray(a, float).tobytes()
                                         for a in parts)


def _rays(cal: Calibration) -> tuple[np.ndarray, np.ndarray]:
    """(3, H, W) gain and (3,) offset: world point = depth * gain[:, v, u] + offset."""
    h, w = FRAME_SHAPE
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    if cal.method == "pnp":
        pts = np.stack([uu.ravel(), vv.ravel()], axis=1)[:, None, :]
        n = cv2.undistortPoints(pts, cal.K, cal.dist)[:, 0, :]
        rays_cam = np.c_[n, np.ones(len(n))]  # camera frame, z = 1
        Rt = cal.R_cam_world.T
        # R^T ray, stored plane by plane (the product's layout interleaves x, y, z per pixel)
        gain = np.ascontiguousarray((rays_cam @ Rt.T).T.reshape(3, h, w), dtype=np.float32)
        offset = (-Rt @ cal.t_cam_world).astype(np.float32)
    else:
        X1 = (uu - SEED_K[0, 2]) / SEED_K[0, 0]  # camera X per metre of depth
        Y1 = (vv - SEED_K[1, 2]) / SEED_K[1, 1]
        A, p = cal.corner_affine, cal.corner_plane
        gx = A[0, 0] * X1 + A[0, 1] * Y1
        gy = A[1, 0] * X1 + A[1, 1] * Y1
        gz = p[0] * X1 + p[1] * Y1 - 1.0  # height = plane depth - Z
        gain = np.stack([gx, gy, gz]).astype(np.float32)
        offset = np.array([A[0, 2], A[1, 2], p[2]], np.float32)
    gain.setflags(write=False)
    offset.setflags(write=False)
    return gain, offset


class WorldMapper:
    """World coordinates of RGB pixels for one calibration."""

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        key = _rays_key(cal)
        if key not in _RAYS:  # every run of a rehearsal builds a detector on the same calibration
            if len(_RAYS) >= 8:
                _RAYS.clear()
            _RAYS[key] = _rays(cal)
        self._gain, self._offset = _RAYS[key]

    def registered_raw(self, raw: np.ndarray) -> np.ndarray:
        """Raw depth of the IR grid warped onto the RGB grid (nearest; 2047 = no data)."""
        h, w = FRAME_SHAPE
        return cv2.warpAffine(
            raw, self.cal.depth_to_rgb.astype(np.float64), (w, h), flags=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT, borderValue=DEPTH_INVALID,
        )

    def registered_raw_window(self, raw: np.ndarray, rows: slice, cols: slice) -> np.ndarray:
        """registered_raw(raw)[rows, cols] as one gather: the nearest IR pixel of each RGB pixel
        is found once per window, by warping the IR pixels' indices the same way."""
        key = (rows.start, rows.stop, cols.start, cols.stop)
        gather = self.__dict__.setdefault("_gathers", {}).get(key)
        if gather is None:
            h, w = FRAME_SHAPE
            index = np.arange(h * w, dtype=np.float32).reshape(h, w)  # exact in float32 (< 2**24)
            warped = cv2.warpAffine(index, self.cal.depth_to_rgb.astype(np.float64), (w, h), flags=cv2.INTER_NEAREST,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=-1.0)[rows, cols]
            outside = warped < 0
            gather = (np.where(outside, 0, warped).astype(np.intp), outside if outside.any() else None)
            self._gathers[key] = gather
        flat, outside = gather
        out = raw.ravel().take(flat, mode="clip")  # (all in the frame: the default mode's values, faster)
        if outside is not None:
            out[outside] = DEPTH_INVALID
        return out

    def registered_depth_m(self, z_ir_m: np.ndarray) -> np.ndarray:
        """Depth [m] of the IR grid warped onto the RGB grid (nearest, NaN = no data)."""
        h, w = FRAME_SHAPE
        return cv2.warpAffine(
            z_ir_m.astype(np.float32),
            self.cal.depth_to_rgb.astype(np.float64),
            (w, h),
            flags=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=float("nan"),
        )

    def world_maps(self, z_rgb_m: np.ndarray, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """(3, H, W) world x, y, z [m] of the RGB pixels (optionally a sub-window)."""
        g = self._gain[:, rows, cols]
        return g * z_rgb_m[None, rows, cols] + self._offset[:, None, None]

    def height_map(self, z_rgb_m: np.ndarray, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """World z [m] of the RGB pixels (the one map detection needs for every pixel)."""
        return self._gain[2, rows, cols] * z_rgb_m[rows, cols] + self._offset[2]

    def height_map_window(self, z_window_m: np.ndarray, rows: slice, cols: slice) -> np.ndarray:
        """height_map of a window's depth (z_window_m holds only the pixels [rows, cols])."""
        key = (rows.start, rows.stop, cols.start, cols.stop)
        gain = self.__dict__.setdefault("_gain_z_windows", {}).get(key)
        if gain is None:  # the window's gain, contiguous (the products then run faster)
            gain = self._gain_z_windows[key] = np.ascontiguousarray(self._gain[2, rows, cols])
        h = np.multiply(gain, z_window_m)
        h += self._offset[2]
        return h

    def xy_on_plane(self, vs: np.ndarray, us: np.ndarray, z_world_m: float | np.ndarray) -> np.ndarray:
        """(N, 2) world x, y [m] where the rays of RGB pixels (vs, us) meet the plane z = z_world_m
        (one height, or each pixel's as an (N,) float32 array)."""
        flat = np.asarray(vs) * FRAME_SHAPE[1] + np.asarray(us)
        g = self._gain.reshape(3, -1).take(flat, axis=1)  # float32 throughout, as the per-plane form
        depth = (z_world_m - self._offset[2]) / g[2]
        xy = g[:2] * depth
        xy += self._offset[:2, None]
        return np.ascontiguousarray(xy.T)  # (N, 2) rows, as callers reduce over them

    def pixel_to_world(self, u: float, v: float, z_m: float) -> np.ndarray:
        """World point [m] of one RGB pixel (sub-pixel positions interpolate the rays)."""
        ui, vi = int(np.clip(round(u), 0, FRAME_SHAPE[1] - 1)), int(np.clip(round(v), 0, FRAME_SHAPE[0] - 1))
        if self.cal.method == "pnp":
            n = cv2.undistortPoints(np.array([[[u, v]]], float), self.cal.K, self.cal.dist)[0, 0]
            return self.cal.R_cam_world.T @ (z_m * np.array([n[0], n[1], 1.0]) - self.cal.t_cam_world)
        return self._gain[:, vi, ui] * z_m + self._offset

    def depth_pixel_to_rgb(self, uv_depth: np.ndarray) -> np.ndarray:
        return apply_affine(self.cal.depth_to_rgb, uv_depth)
