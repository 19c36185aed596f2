"""The faces' colour samples and RGB outlines found in one pass: each face's small image (its
window cut to what the steps reach) stacked in the rows of one canvas, eroded, dilated, opened
and edged there at once instead of by one OpenCV call per face per step. A face keeping the
near dilation's reach and 2 px more off its image's edges gives the same samples, candidate
pixels, opening, edge pixels and point sums in the canvas as alone: no step reaches further.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["CROSS_KERNEL", "OPEN_KERNEL", "FaceTiles", "pack_rgb", "unpack_rgb"]

OPEN_KERNEL = np.ones((3, 3), np.uint8)  # the outline's opening (stray pixels)
CROSS_KERNEL = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))  # its edge: what the erosion takes off


class FaceTiles:
    """Faces (0/1 images, each with its RGB image of the same shape) stacked in the rows of one
    canvas, with the detector's kernels for them: the colour sample's erosion (``min_core``
    pixels left at least, else the whole face) and the near dilation."""

    def __init__(self, faces: list[np.ndarray], rgbs: list[np.ndarray], erode: np.ndarray, min_core: int,
                 near: np.ndarray) -> None:
        self.erode, self.min_core, self.near = erode, min_core, near
        self.hs = np.array([f.shape[0] for f in faces])
        self.ws = np.array([f.shape[1] for f in faces])
        self.off = np.concatenate(([0], np.cumsum(self.hs)))  # each face's first canvas row
        self.shape = (int(self.off[-1]), int(self.ws.max()))
        self.faces = np.zeros(self.shape, np.uint8)
        self.rgb = np.zeros((*self.shape, 3), np.uint8)
        for o, f, c in zip(self.off.tolist(), faces, rgbs):
            self.faces[o : o + f.shape[0], : f.shape[1]] = f
            self.rgb[o : o + f.shape[0], : f.shape[1]] = c

    def samples(self) -> list[tuple[float, float, float]]:
        """Each face's mean RGB off its edges (the whole face's where too little is left): the
        erosion on the canvas, the means (cv2.mean) face by face."""
        core = cv2.erode(self.faces, self.erode)
        enough = (self._per_face(self._row_counts(core)) >= self.min_core).tolist()
        off = self.off.tolist()
        return [cv2.mean(self.rgb[a:b], (core if ok else self.faces)[a:b])[:3]
                for a, b, ok in zip(off, off[1:], enough)]

    def outline_candidates(self, live: list[bool]) -> None:
        """The candidate pixels of the ``live`` faces' outlines: the face dilated (none for the
        others). ``cand``, ``px`` and ``counts``: their flat canvas indices and RGB
        values (packed), face by face and row by row in each, and how many each face has."""
        near = cv2.dilate(self.faces, self.near)
        for i in np.flatnonzero(~np.asarray(live)).tolist():
            near[self.off[i] : self.off[i + 1]] = 0
        self.cand = np.flatnonzero(near.view(bool))  # (0/1: as bool, no comparison pass)
        self.px = pack_rgb(self.rgb).take(self.cand)
        self.counts = self._per_face(self._row_counts(near))

    @staticmethod
    def _row_counts(img: np.ndarray) -> np.ndarray:
        return cv2.reduce(img, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()  # (0/1 images: counts)

    def _per_face(self, rows: np.ndarray) -> np.ndarray:
        return np.add.reduceat(rows, self.off[:-1])

    def trace(self, lit: np.ndarray, n_faces: list[int]) -> list[tuple[bool, np.ndarray, tuple[int, int, int]]]:
        """Per face (after outline_candidates): (outlined, edge pixels (K, 2) as (u, v) row by
        row, (count, sum of u, sum of v) of its points), as the detector finds them on each face
        alone: the RGB outline is the candidates that are ``lit``, opened by 3 x 3; it is kept
        when it covers more than half the depth face (``n_faces`` pixels), else the depth face
        stands for it (a face with no candidates: not live, its results are not to be used)."""
        off, hs = self.off, self.hs
        canvas = np.zeros(self.shape, np.uint8)
        canvas.ravel()[self.cand] = lit
        pts = cv2.morphologyEx(canvas, cv2.MORPH_OPEN, OPEN_KERNEL)  # stray pixels
        row_n = self._row_counts(pts)
        outlined = self._per_face(row_n) > 0.5 * np.asarray(n_faces)
        if not outlined.all():
            for i in np.flatnonzero(~outlined).tolist():
                pts[off[i] : off[i + 1]] = self.faces[off[i] : off[i + 1]]
            row_n = self._row_counts(pts)
        # the outline's rectangle from its edge pixels: the inner ones lie inside their hull
        edge = cv2.findNonZero(cv2.subtract(pts, cv2.erode(pts, CROSS_KERNEL, borderType=cv2.BORDER_CONSTANT,
                                                           borderValue=0)))  # (u, v), row by row
        edge = np.zeros((0, 2), np.int32) if edge is None else edge.reshape(-1, 2)
        ends = np.searchsorted(edge[:, 1], off[1:]).tolist()  # (rows ascending: a face's points are a run)
        starts = [0] + ends[:-1]
        edge[:, 1] -= np.repeat(off[:-1], np.subtract(ends, starts)).astype(np.int32)
        # each face's point count and coordinate sums, from the rows' (integers, exact in float32 too)
        row_u = (pts.astype(np.float32) @ np.arange(self.shape[1], dtype=np.float32)).astype(np.int64)
        row_v = row_n * (np.arange(len(row_n)) - np.repeat(off[:-1], hs))
        n, su, sv = (self._per_face(a).tolist() for a in (row_n, row_u, row_v))
        return [(bool(o), edge[a:b], (c, d, e))
                for o, a, b, c, d, e in zip(outlined.tolist(), starts, ends, n, su, sv)]


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """uint8 RGB values (..., 3) as uint32 (the bytes R, G, B, 255), flat: gathered by index at a
    fraction of the cost of (N, 3) rows."""
    return cv2.cvtColor(np.reshape(rgb, (1, -1, 3)), cv2.COLOR_RGB2RGBA).view(np.uint32).ravel()


def unpack_rgb(px: np.ndarray) -> np.ndarray:
    """The (N, 3) uint8 RGB values (a view) of pack_rgb's (N,) uint32."""
    return px.view(np.uint8).reshape(-1, 4)[:, :3]
