"""One face's colour samples and RGB outline found on its own window: the path of the faces that
FaceTiles does not take (a face the arm cuts, a tall stack's top, one at the window's edge).
The steps are FaceTiles' (the same erosion, dilation, opening and edge), with what only these
faces need: a tall top's samples clear of the parallax, the colour where only the arm's depth
covers the face, and the test for an outline that reaches the arm.
"""

from __future__ import annotations

import cv2
import numpy as np

from .tiles import CROSS_KERNEL, OPEN_KERNEL

__all__ = ["LoneFace"]


class LoneFace:
    """A face (0/1 image) and its RGB image of the same shape, with the detector's colour
    sample erosion (``min_core`` pixels left at least, else the whole face)."""

    def __init__(self, face_u8: np.ndarray, rgb: np.ndarray, erode: np.ndarray, min_core: int) -> None:
        self.face_u8, self.rgb, self.erode, self.min_core = face_u8, rgb, erode, min_core

    def _mean(self, kernel: np.ndarray) -> tuple[float, float, float]:
        core = cv2.erode(self.face_u8, kernel)
        return cv2.mean(self.rgb, core if cv2.countNonZero(core) >= self.min_core else self.face_u8)[:3]

    def samples(self, trim: np.ndarray, stack_top: bool) -> tuple[tuple, tuple]:
        """(the colour sample, the sample the light level takes): the mean RGB off the face's
        edges; for a ``trim`` erosion other than the plain one (a tall top's), the colour from
        the mean off that, and for a ``stack_top`` the light level too: its plain sample, on the
        depth face the parallax puts partly off its RGB face, takes in the bright board beside
        it and would raise the look's exposure. Other faces trimmed (the arm's, high up) keep
        the plain sample for the light."""
        if trim is self.erode:
            sample = self._mean(self.erode)
            return sample, sample
        top_sample = self._mean(trim)
        return top_sample, top_sample if stack_top else self._mean(self.erode)

    def outline_candidates(self, near: np.ndarray, also: np.ndarray | None = None) -> None:
        """The candidate pixels of the face's outline: the face dilated by ``near``, and the
        pixels of ``also`` (bool, the face's shape) too. ``cand``, ``shape``, ``corner``, ``px``:
        their flat indices in the bounding box of them (2 px more keep the opening exact), its
        shape, its corner (row, column) in the face's image, and their RGB values (N, 3)."""
        near_face = cv2.dilate(self.face_u8, near)
        if also is not None:
            near_face = (near_face.astype(bool) | also).astype(np.uint8)
        bx, by, bw, bh = cv2.boundingRect(near_face)
        ya, xa = max(0, by - 2), max(0, bx - 2)
        box = slice(ya, by + bh + 2), slice(xa, bx + bw + 2)
        near_box = near_face[box]
        self.cand = np.flatnonzero(near_box)
        self.shape, self.corner = near_box.shape, (ya, xa)
        self.px = self.rgb[box].reshape(-1, 3).take(self.cand, axis=0)

    def trace(self, lit: np.ndarray, n_face: int, arm: np.ndarray | None = None, arm_reach: np.ndarray | None = None
              ) -> tuple[bool, tuple[int, int], np.ndarray, tuple[int, int, int]]:
        """(occluded, (du, dv), edge pixels (K, 2) as (u, v) row by row, (count, sum of u, sum of
        v) of its points), after outline_candidates: the RGB outline is the candidates that are
        ``lit``, opened by 3 x 3, kept when it covers more than half the depth face (``n_face``
        pixels), else the depth face stands for it; its points are offset by (du, dv) in the
        face's image. With ``arm`` (bool, the face's shape: the arm's RGB silhouette) the face is
        occluded where the outline dilated by ``arm_reach`` meets it (the arm's shadow darkens the pixels
        next to it), or little of the outline shows."""
        rgb_face = np.zeros(self.shape, np.uint8)
        rgb_face.ravel()[self.cand] = lit
        rgb_face = cv2.morphologyEx(rgb_face, cv2.MORPH_OPEN, OPEN_KERNEL)  # stray pixels
        outlined = cv2.countNonZero(rgb_face) > 0.5 * n_face
        pts, dv, du = (rgb_face, *self.corner) if outlined else (self.face_u8, 0, 0)
        occluded = False
        if arm is not None:
            use = np.zeros(self.face_u8.shape, np.uint8)
            use[dv : dv + pts.shape[0], du : du + pts.shape[1]] = pts
            occluded = not outlined or bool((cv2.dilate(use, arm_reach).astype(bool) & arm).any())
        # the outline's rectangle from its edge pixels: the inner ones lie inside their hull
        edge = cv2.findNonZero(cv2.subtract(pts, cv2.erode(pts, CROSS_KERNEL, borderType=cv2.BORDER_CONSTANT,
                                                           borderValue=0))).reshape(-1, 2)  # (u, v), row by row
        every = cv2.findNonZero(pts).reshape(-1, 2)
        s_u, s_v = every.sum(axis=0, dtype=np.int64).tolist()
        return occluded, (du, dv), edge, (len(every), s_u, s_v)
