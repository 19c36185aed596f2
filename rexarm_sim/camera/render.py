"""One offscreen MuJoCo renderer for the two Kinect cameras, reading into reused buffers.

It renders what mujoco.Renderer renders, value for value (same framebuffer, flags and depth
linearisation), without its per-frame temporaries: the vertical flip, the float64 copy of
the depth buffer and the fresh arrays come once per frame each instead of three or four times.
The depth pass writes no colour (only its depth buffer is read), which leaves its depth as it was;
colour is read as RGBA, the framebuffer's own layout (the driver's fast path), and the alpha dropped.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from ..errors import ModelError

__all__ = ["OffscreenRenderer"]


class OffscreenRenderer:
    """Renders RGB or metric z-depth from a named camera of one model into (h, w) buffers."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int, option: mujoco.MjvOption) -> None:
        self._ctx = None  # close() is safe whatever __init__ reached
        self._model, self._option = model, option
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        # PyOpenGL (MuJoCo's own GL binding) once a context exists: its backend has chosen the
        # platform, and a machine without OpenGL can still import this module
        from OpenGL import GL

        self._color_mask = GL.glColorMask
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._scene = mujoco.MjvScene(model=model, maxgeom=10000)
        # colour: the scene's default flags; depth: segmentation colours, as mujoco.Renderer
        # does (no lighting, shadows or reflections to draw, the same depth buffer)
        self._rgb_flags = self._scene.flags.copy()
        self._depth_flags = self._rgb_flags.copy()
        self._depth_flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        self._depth_flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        self._cameras: dict[str, mujoco.MjvCamera] = {}
        self._ctx.readPixelFormat = GL.GL_RGBA
        self._rgba_gl = np.empty((height, width, 4), np.uint8)  # bottom row first, as GL reads
        self._rgb_gl = np.empty((height, width, 3), np.uint8)
        self._depth_gl = np.empty((height, width), np.float32)
        self._depth_64 = np.empty((height, width), np.float64)
        # OpenGL's perspective coefficients in float32, as glFrustum computes them, turned for
        # MuJoCo's reversed z (mujoco.Renderer's linearisation)
        extent = model.stat.extent
        znear, zfar = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
        c = -(zfar + znear) / (zfar - znear)
        d = -(np.float32(2) * zfar * znear) / (zfar - znear)
        self._c64 = np.float64(np.float32(-0.5) * c - np.float32(0.5))
        self._d64 = np.float64(np.float32(-0.5) * d)

    def _camera(self, name: str) -> mujoco.MjvCamera:
        cam = self._cameras.get(name)
        if cam is None:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = self._model.camera(name).id
            if self._model.cam_projection[cam.fixedcamid] != mujoco.mjtProjection.mjPROJ_PERSPECTIVE:
                raise ModelError(f"camera {name!r} is not a perspective camera: the Kinect model needs one")
            self._cameras[name] = cam
        return cam

    def _render(self, data: mujoco.MjData, camera: str, flags: np.ndarray, colour: bool = True) -> None:
        mujoco.mjv_updateScene(self._model, data, self._option, None, self._camera(camera),
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        np.copyto(self._scene.flags, flags)
        self._gl.make_current()
        if colour:
            mujoco.mjr_render(self._rect, self._scene, self._ctx)
            return
        # mjr_render's segmentation pass leaves the colour mask alone: masked, the software
        # rasteriser skips the colour writes; depth testing and writes are unchanged
        self._color_mask(False, False, False, False)
        try:
            mujoco.mjr_render(self._rect, self._scene, self._ctx)
        finally:
            self._color_mask(True, True, True, True)

    def rgb_gl(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """The colour image bottom row first (OpenGL's order), in a buffer the next call reuses."""
        self._render(data, camera, self._rgb_flags)
        mujoco.mjr_readPixels(self._rgba_gl, None, self._rect, self._ctx)
        return cv2.cvtColor(self._rgba_gl, cv2.COLOR_RGBA2RGB, dst=self._rgb_gl)

    def depth_gl(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """The depth buffer as OpenGL reads it (bottom row first, MuJoCo's reversed z), in a
        buffer the next call reuses: linear_depth_m turns it into metres."""
        self._render(data, camera, self._depth_flags, colour=False)
        mujoco.mjr_readPixels(None, self._depth_gl, self._rect, self._ctx)
        return self._depth_gl

    def linear_depth_m(self, depth_gl: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Metric z-depth [m], top row first, of a depth_gl buffer: mujoco.Renderer's float64
        linearisation, once."""
        z64 = self._depth_64
        np.add(depth_gl[::-1], self._c64, out=z64)  # (flipped here: the division then runs contiguous)
        out = np.empty(depth_gl.shape, np.float32) if out is None else out
        return np.divide(self._d64, z64, out=out, casting="same_kind")

    def depth_m(self, data: mujoco.MjData, camera: str, out: np.ndarray | None = None) -> np.ndarray:
        """Metric z-depth [m], top row first (depth_gl, then linear_depth_m)."""
        return self.linear_depth_m(self.depth_gl(data, camera), out)

    def close(self) -> None:
        """Free the GL resources (with the context current, as MuJoCo needs). Safe twice."""
        if self._ctx is not None:
            with self._gl.as_current():
                self._ctx.free()
            self._gl.free()
            self._ctx = None

    def __del__(self) -> None:  # cameras left open (tests, one-off renders) still free their context
        self.close()
