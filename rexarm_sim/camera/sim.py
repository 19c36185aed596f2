"""The simulated Kinect v1: RGB and IR depth rendered from the twin, then the sensor model.

Per frame: the RGB camera renders the ideal pinhole image, which is remapped through the lens
distortion and given sensor noise; the IR camera (25 mm along the baseline, narrower field)
renders metric z-depth, which gets the projector's shadows, axial noise ~ Z^2, the near/far
range and the 11-bit quantisation of seed eq. (16). Depth stays in the IR camera's pixel grid:
registering it to RGB is calibration's job, as on the real device.
"""

from __future__ import annotations

import collections
import concurrent.futures
import functools
import os

import cv2
import mujoco
import numpy as np

from ..twin import Twin
from .base import FRAME_SHAPE, Camera, Frame, register_camera
from .kinect import RGB_DISTORTION, camera_matrix, depth_to_raw, distortion_maps, projector_shadow, sigma_z_m
from .render import OffscreenRenderer

__all__ = ["SimKinect", "RGB_CAMERA", "IR_CAMERA", "RGB_NOISE_SIGMA"]

RGB_CAMERA = "kinect_rgb"
IR_CAMERA = "kinect_ir"
#: RGB sensor noise, grey levels (one sigma) [infer: a typical webcam-class sensor].
RGB_NOISE_SIGMA = 2.0
#: Noise comes from banks of this many frames' worth of draws (RGB: N(0, RGB_NOISE_SIGMA)
#: rounded, split in +/- parts for saturating uint8 adds; depth: N(0, 1)), each frame read
#: from a random offset: every pixel's draw is independent of its neighbours' and, but for a
#: one-in-a-million offset repeat, of the other frames'.
_RGB_NOISE_FRAMES = 2
_DEPTH_NOISE_FRAMES = 4
#: grab's RGB sensor model runs in this many row bands, shared between the worker and the caller.
_RGB_BANDS = 4


@functools.lru_cache(maxsize=1)
def _worker() -> concurrent.futures.ThreadPoolExecutor:
    """One thread for the RGB half of the sensor model (OpenCV releases the GIL)."""
    return concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-kinect")


# A forked child has the pool but not its thread: it makes its own (work sent to the copy would wait forever).
os.register_at_fork(after_in_child=_worker.cache_clear)


@functools.lru_cache(maxsize=4)
def _fixed_point_maps(K: tuple[float, ...], dist: tuple[float, ...],
                      shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The lens distortion's remap maps in OpenCV's fixed-point form (half the remap's time),
    reading the image bottom row first as OpenGL delivers it: the vertical flip folded in.

    A fixed-point map holds each source point as integer pixel (x, y) plus fractions of
    1/INTER_TAB_SIZE; mirroring y exactly (row h - 1 - y, fraction 1 - f) in those integers
    gives the bilinear weights of the flipped image's rows, value for value."""
    mx, my = distortion_maps(np.array(K).reshape(3, 3), dist, shape)
    xy, frac = cv2.convertMaps(mx, my, cv2.CV_16SC2)
    bits = int(np.log2(cv2.INTER_TAB_SIZE))
    fx, fy = frac & (cv2.INTER_TAB_SIZE - 1), frac >> bits
    xy[..., 1] = shape[0] - 1 - xy[..., 1] - (fy > 0)
    frac = ((-fy & (cv2.INTER_TAB_SIZE - 1)) << bits | fx).astype(frac.dtype)
    for a in (xy, frac):
        a.setflags(write=False)
    return xy, frac


def _render_option() -> mujoco.MjvOption:
    """What a camera sees: visual geoms (groups 0-2), no sites, no collision geoms."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[:3] = 1
    opt.sitegroup[:] = 0
    return opt


@register_camera("sim")
class SimKinect(Camera):
    """Frames of the twin as the Kinect would deliver them. Noise and distortion can be off."""

    backend = "sim"

    def __init__(
        self,
        twin: Twin | None = None,
        *,
        noise: bool = True,
        distortion: bool = True,
        shadows: bool = True,
        seed: int = 0,
    ) -> None:
        self.twin = twin if twin is not None else Twin()
        m = self.twin.model
        self.K_rgb = camera_matrix(m, RGB_CAMERA)
        self.K_ir = camera_matrix(m, IR_CAMERA)
        self.noise, self.distortion, self.shadows = noise, distortion, shadows
        #: The plant's depth noise relative to the sensor model's sigma_z_m.
        self.depth_noise_scale = self.twin.plant.camera.depth_noise_scale
        h, w = FRAME_SHAPE
        self._renderer = OffscreenRenderer(m, h, w, _render_option())  # one GL context for both cameras
        self._dz = np.empty((h, w), np.float32)  # the depth noise, then the noisy depth
        self._rng = np.random.default_rng(seed)
        self._maps = None
        if distortion:
            self._maps = _fixed_point_maps(tuple(self.K_rgb.ravel()), RGB_DISTORTION, FRAME_SHAPE)
        self._noise_pos = self._noise_neg = self._depth_noise = None
        if noise:
            draws = self._rng.standard_normal(_RGB_NOISE_FRAMES * h * w * 3, dtype=np.float32)
            n = np.rint(draws * RGB_NOISE_SIGMA)
            self._noise_pos = np.clip(n, 0, 255).astype(np.uint8)
            self._noise_neg = np.clip(-n, 0, 255).astype(np.uint8)
            self._depth_noise = self._rng.standard_normal(_DEPTH_NOISE_FRAMES * h * w, dtype=np.float32)

    def describe(self) -> str:
        parts = ["noise" if self.noise else "no noise", "distortion" if self.distortion else "no distortion"]
        return f"sim (simulated Kinect v1 in the twin: {', '.join(parts)})"

    def render_rgb(self) -> np.ndarray:
        """The RGB image as the sensor delivers it (distorted, noisy when enabled)."""
        gl = self._renderer.rgb_gl(self.twin.data, RGB_CAMERA)
        return self._sensor_rgb(gl, self._noise_start(self._noise_pos, gl.size))

    def render_depth_m(self) -> np.ndarray:
        """Ideal metric z-depth [m] of the IR camera (before the sensor model)."""
        return self._renderer.depth_m(self.twin.data, IR_CAMERA)

    def grab(self) -> Frame:
        gl = self._renderer.rgb_gl(self.twin.data, RGB_CAMERA)
        rgb_start = self._noise_start(self._noise_pos, gl.size)  # the draws in render_rgb's order
        # The RGB sensor model on the second core from here, while this one renders, linearises
        # and models the depth (the depth pass writes no colour: its own submission and read-back
        # leave that core idle), in row bands: this thread then does the bands the worker has not
        # started (on a busy machine it may not have been scheduled yet). deque.popleft is
        # atomic: each band is taken once. (The depth render does not touch ``gl``'s buffer.)
        rgb = np.empty(gl.shape, np.uint8)
        edges = np.linspace(0, gl.shape[0], _RGB_BANDS + 1).astype(int).tolist()
        bands = collections.deque(zip(edges[:-1], edges[1:]))

        def model_bands() -> None:
            while bands:
                try:
                    r0, r1 = bands.popleft()
                except IndexError:  # the other thread took the last one
                    return
                self._sensor_rgb_rows(gl, rgb_start, rgb, r0, r1)

        worker = _worker().submit(model_bands)
        try:
            depth_gl = self._renderer.depth_gl(self.twin.data, IR_CAMERA)
            raw = self._sensor_depth(self._renderer.linear_depth_m(depth_gl))
            model_bands()
        finally:
            worker.result()  # (also before an error leaves: the next render reuses the buffer)
        return Frame(rgb, raw, self.twin.time_s)

    def _sensor_depth(self, z: np.ndarray) -> np.ndarray:
        """The depth sensor model on an ideal z-depth image [m]: shadows, noise, quantisation."""
        depth_start = self._noise_start(self._depth_noise, z.size)
        invalid = projector_shadow(z, self.K_ir[0, 0]) if self.shadows else None
        if depth_start is not None:
            dz = sigma_z_m(z, out=self._dz)
            if self.depth_noise_scale != 1.0:
                dz *= np.float32(self.depth_noise_scale)
            dz *= self._depth_noise[depth_start : depth_start + z.size].reshape(z.shape)
            z = np.add(dz, z, out=dz)
        return depth_to_raw(z, invalid)

    def _noise_start(self, bank: np.ndarray | None, size: int) -> int | None:
        """A frame's random offset into a noise bank for ``size`` values (None: noise off)."""
        return None if bank is None else int(self._rng.integers(bank.size - size + 1))

    def _sensor_rgb(self, gl: np.ndarray, noise_start: int | None) -> np.ndarray:
        """The RGB sensor model on an image read bottom row first: flip, distortion, noise."""
        rgb = np.empty(gl.shape, np.uint8)
        self._sensor_rgb_rows(gl, noise_start, rgb, 0, gl.shape[0])
        return rgb

    def _sensor_rgb_rows(self, gl: np.ndarray, noise_start: int | None, rgb: np.ndarray, r0: int, r1: int) -> None:
        """_sensor_rgb's rows r0 to r1 of ``rgb`` (each output pixel is its own: bands give the
        whole image's values)."""
        out = rgb[r0:r1]
        if self._maps is not None:  # (the maps read the image bottom row first)
            cv2.remap(gl, self._maps[0][r0:r1], self._maps[1][r0:r1], cv2.INTER_LINEAR, dst=out,
                      borderMode=cv2.BORDER_REPLICATE)
        else:
            h = gl.shape[0]
            cv2.flip(gl[h - r1 : h - r0], 0, dst=out)
        if noise_start is not None:
            window = slice(noise_start + r0 * out[0].size, noise_start + r1 * out[0].size)
            cv2.add(out, self._noise_pos[window].reshape(out.shape), dst=out)
            cv2.subtract(out, self._noise_neg[window].reshape(out.shape), dst=out)

    def close(self) -> None:
        self._renderer.close()
