"""The arm's silhouette in the RGB image, from joint feedback and the model: which pixels the
arm may hide, so the detector neither takes the arm for a block nor a partly hidden block's
visible rest for the whole block.

Each geom of rexarm.xml (at the measured joint angles, by MuJoCo's kinematics) is projected
through the calibration (K, distortion, extrinsics) as the convex hull of its bounding box's
corners, widened along image rows by the depth-to-RGB parallax at its depth (the registration
is fitted at the board, so the registered depth of something nearer the camera lands off its
RGB outline, towards -u: the IR camera sits 25 mm along +x),
then dilated by MARGIN_PX for the calibration's error. The projector (75 mm beyond the IR
camera) casts the arm's shadow on the board: a band along +u where the depth has no data; a
block standing there is not seen in depth at all (``Hidden.shadow``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import cv2
import mujoco
import numpy as np

from ..camera.base import FRAME_SHAPE
from ..camera.kinect import PROJECTOR_X_FROM_IR_M
from ..robot import JOINTS
from ..workcell import ROBOT_XML, SCENE_XML
from .calibration import Calibration

__all__ = ["MARGIN_PX", "ArmSilhouette", "Hidden", "kinect_baseline_m"]


class Hidden(NamedTuple):
    """(480, 640) bool images of what the arm may hide: in the RGB image, and in the depth
    registered to it (the same outline widened by the parallax)."""

    rgb: np.ndarray
    depth: np.ndarray
    core: np.ndarray  # the RGB outline itself, without the margin: what surely hides
    shadow: np.ndarray  # the board the arm may shade from the projector: no depth there

#: Dilation of the projected silhouette [px] (estimated: calibration and sag error of a few mm
#: at the hand, where a pixel is ~0.7 mm).
MARGIN_PX = 4


@functools.cache
def kinect_baseline_m() -> tuple[float, float]:
    """(IR-to-RGB baseline [m], depth of the board plane from the camera [m]) from scene.xml."""
    m = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rgb, ir = m.camera("kinect_rgb").id, m.camera("kinect_ir").id
    return float(np.linalg.norm(d.cam_xpos[ir] - d.cam_xpos[rgb])), float(d.cam_xpos[rgb][2])


class ArmSilhouette:
    """Projects the arm model under one calibration; ``mask(q_rad)`` is the hidden-pixel image."""

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        self.model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
        self.data = mujoco.MjData(self.model)
        self._qadr = [self.model.joint(j).qposadr[0] for j in JOINTS]
        self._rvec = cv2.Rodrigues(np.asarray(cal.R_cam_world, float))[0]
        self._signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        self._baseline_m, self._board_depth_m = kinect_baseline_m()

    def mask(self, q_rad: np.ndarray) -> Hidden:
        """What the arm may hide at the 7 joint angles [rad] (JOINTS order)."""
        m, d = self.model, self.data
        for adr, q in zip(self._qadr, np.asarray(q_rad, float).reshape(-1)[: len(JOINTS)]):
            d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        out = np.zeros(FRAME_SHAPE, np.uint8)
        out_rgb = np.zeros(FRAME_SHAPE, np.uint8)
        out_shadow = np.zeros(FRAME_SHAPE, np.uint8)
        f = float(self.cal.K[0, 0])
        R, t = np.asarray(self.cal.R_cam_world), np.asarray(self.cal.t_cam_world)
        for g in range(m.ngeom):
            aabb = m.geom_aabb[g]
            local = aabb[:3] + self._signs * aabb[3:]
            world = d.geom_xpos[g] + local @ d.geom_xmat[g].reshape(3, 3).T
            z_cam = world @ R[2] + t[2]
            if np.any(z_cam <= 0.05):  # at or behind the lens: nothing sensible to draw
                continue
            px, _ = cv2.projectPoints(world, self._rvec, t, self.cal.K, self.cal.dist)
            px = px.reshape(-1, 2)
            nearer = max(0.0, 1.0 / float(z_cam.min()) - 1.0 / self._board_depth_m)
            shift = f * self._baseline_m * nearer
            pts = np.concatenate([px, px - (shift, 0.0)])  # registered depth lands towards -u
            # The board the geom shades from the projector: a band from its registered depth on,
            # away from the projector's side (along -PROJECTOR_X_FROM_IR_M).
            band = -np.sign(PROJECTOR_X_FROM_IR_M) * f * abs(PROJECTOR_X_FROM_IR_M) * nearer
            shade = np.concatenate([px - (shift, 0.0), px + (band - shift, 0.0)])
            if not np.all(np.isfinite(shade)) or np.abs(shade).max() > 1e5:
                continue
            cv2.fillConvexPoly(out, cv2.convexHull(np.round(pts).astype(np.int32)), 1)
            cv2.fillConvexPoly(out_shadow, cv2.convexHull(np.round(shade).astype(np.int32)), 1)
            cv2.fillConvexPoly(out_rgb, cv2.convexHull(np.round(px).astype(np.int32)), 1)
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * MARGIN_PX + 1, 2 * MARGIN_PX + 1))
        rgb = cv2.dilate(out_rgb, disc).astype(bool)
        return Hidden(rgb, cv2.dilate(out, disc).astype(bool) | rgb, out_rgb.astype(bool),
                      cv2.dilate(out_shadow, disc).astype(bool))
