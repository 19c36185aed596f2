"""The faces' RGB outlines traced in one pass: each face's small image stacked in the rows of one
canvas, opened and edged there at once instead of one OpenCV call per face per step. A face's
image whose pixels keep 2 px off its edges (its outline box) gives the same 3 x 3 opening, edge
pixels and point sums in the canvas as alone: the morphology reaches no further than that.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["OutlineTiles"]

_OPEN_KERNEL = np.ones((3, 3), np.uint8)
_CROSS_KERNEL = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


class OutlineTiles:
    """Faces' outline boxes stacked in the rows of one canvas: their near faces (0/1 images, the
    candidate pixels) and RGB boxes. ``cand``, ``px`` and ``counts``: the candidates' flat canvas
    indices and RGB values, face by face and row by row in each, and how many each face has."""

    def __init__(self, near_boxes: list[np.ndarray], rgb_boxes: list[np.ndarray]) -> None:
        self.hs = np.array([b.shape[0] for b in near_boxes])
        self.ws = np.array([b.shape[1] for b in near_boxes])
        self.off = np.concatenate(([0], np.cumsum(self.hs)))  # each face's first canvas row
        self.shape = (int(self.off[-1]), int(self.ws.max()))
        near = np.zeros(self.shape, np.uint8)
        rgb = np.zeros((*self.shape, 3), np.uint8)
        for o, n, c in zip(self.off.tolist(), near_boxes, rgb_boxes):
            near[o : o + n.shape[0], : n.shape[1]] = n
            rgb[o : o + n.shape[0], : n.shape[1]] = c
        self.cand = np.flatnonzero(near)
        self.px = rgb.reshape(-1, 3).take(self.cand, axis=0)
        self.counts = self._per_face(cv2.reduce(near, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel())

    def _per_face(self, rows: np.ndarray) -> np.ndarray:
        return np.add.reduceat(rows, self.off[:-1])

    def trace(self, lit: np.ndarray, faces: list[np.ndarray],
              n_faces: list[int]) -> list[tuple[bool, np.ndarray, tuple[int, int, int]]]:
        """Per face: (outlined, edge pixels (K, 2) as (u, v) row by row, (count, sum of u, sum of
        v) of its points), as the detector finds them on each box alone: the RGB outline is the
        candidates that are ``lit``, opened by 3 x 3; it is kept when it covers more than half
        the depth face (``n_faces`` pixels), else the depth face (``faces``: 0/1 images of the
        boxes' shapes) stands for it."""
        off, hs, ws = self.off, self.hs, self.ws
        canvas = np.zeros(self.shape, np.uint8)
        canvas.ravel()[self.cand] = lit
        pts = cv2.morphologyEx(canvas, cv2.MORPH_OPEN, _OPEN_KERNEL)  # stray pixels
        row_n = cv2.reduce(pts, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()  # (0/1 images: the counts)
        outlined = self._per_face(row_n) > 0.5 * np.asarray(n_faces)
        if not outlined.all():
            for i in np.flatnonzero(~outlined).tolist():
                pts[off[i] : off[i + 1], : ws[i]] = faces[i]
            row_n = cv2.reduce(pts, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()
        # the outline's rectangle from its edge pixels: the inner ones lie inside their hull
        edge = cv2.findNonZero(cv2.subtract(pts, cv2.erode(pts, _CROSS_KERNEL, borderType=cv2.BORDER_CONSTANT,
                                                           borderValue=0))).reshape(-1, 2)  # (u, v), row by row
        ends = np.searchsorted(edge[:, 1], off[1:]).tolist()  # (rows ascending: each face's points are one run)
        starts = [0] + ends[:-1]
        edge[:, 1] -= np.repeat(off[:-1], np.subtract(ends, starts)).astype(np.int32)
        # each face's point count and coordinate sums, from the rows' (integers, exact in float32 too)
        row_u = (pts.astype(np.float32) @ np.arange(self.shape[1], dtype=np.float32)).astype(np.int64)
        row_v = row_n * (np.arange(len(row_n)) - np.repeat(off[:-1], hs))
        n, su, sv = (self._per_face(a).tolist() for a in (row_n, row_u, row_v))
        return [(bool(o), edge[a:b], (c, d, e)) for o, a, b, c, d, e in zip(outlined.tolist(), starts, ends, n, su, sv)]
