"""Where a face high above the board shows in the images: nearer the camera, its image is
larger, and the registration (one affine map, fitted near the board) puts its depth off its RGB
face along image rows by the IR-RGB parallax. The detector's window, kernels and image scale for
a face at a given height follow from these two.
"""

from __future__ import annotations

import numpy as np

from ..workcell import BLOCK_SIZE_M

__all__ = ["TallTops"]

#: A stack's top stands within this of a whole number of blocks [m]: the cubes' spread (+-0.3 mm
#: each, eight high) and depth noise on a face's mean; the arm's faces stand anywhere.
LEVEL_TOL_M = 0.008


class TallTops:
    """A face's handling by its height, for a camera whose registered depth meets the board at
    ``board_depth_m`` along the optical axis, with focal length times IR-RGB baseline
    ``parallax_fb`` [px m], and the detector's plain kernels: the colour sample's erosion (its
    reach ``erode_px``) and the near dilation that takes in a face's RGB outline."""

    def __init__(self, board_depth_m: float, parallax_fb: float, erode: np.ndarray, erode_px: int,
                 near: np.ndarray) -> None:
        self.board_depth_m, self.parallax_fb = board_depth_m, parallax_fb
        self.erode, self.erode_px, self.near = erode, erode_px, near
        self.allowed = True  # whether the detection under way may take a face for a tall top

    def scale_at(self, height_m: float) -> float:
        """How much larger the image of a length at this height is than on the board."""
        return self.board_depth_m / max(self.board_depth_m - float(height_m), 1e-3)

    def stack_top(self, h_top: float) -> bool:
        """Is a face at this height the top of a stack tall enough for the parallax to matter:
        one whose colour sample needs the parallax trim, within LEVEL_TOL_M of a whole number of
        blocks, in a detection that allows for stack tops? (The arm's faces, at other heights or
        in a look with the arm in the picture, keep the handling the slides were tuned on.)"""
        if not self.allowed:
            return False
        off = abs(h_top / BLOCK_SIZE_M - round(h_top / BLOCK_SIZE_M)) * BLOCK_SIZE_M
        return off < LEVEL_TOL_M and self.sample_kernel(h_top) is not self.erode

    def face_scale(self, h_top: float) -> float:
        """The image scale a face is judged at: a tall stack's top's own, else the board's (a low
        top is within the thresholds' allowance)."""
        return self.scale_at(h_top) if self.stack_top(h_top) else 1.0

    def parallax_px(self, height_m: float) -> float:
        """How far along image rows the registered depth of a face at this height lands from
        its RGB face, at most (the registration is fitted near the board) [px]."""
        z = self.board_depth_m - float(height_m)
        return self.parallax_fb * max(0.0, 1.0 / max(z, 1e-3) - 1.0 / self.board_depth_m)

    def low(self, h_top: float) -> bool:
        """Whether a top is low: its parallax needs no trim (its kernels and scale are the board's)."""
        return round(self.parallax_px(h_top)) <= self.erode_px  # (sample_kernel's and near_kernel's test)

    def sample_kernel(self, h_top: float) -> np.ndarray:
        """The erosion that keeps a face's colour sample erode_px off its edges and, along image
        rows, off where the parallax of a tall stack's top could put the board or the face below."""
        extra = max(0, int(round(self.parallax_px(h_top))) - self.erode_px)
        rows, cols = self.erode.shape
        return self.erode if extra == 0 else np.ones((rows, cols + 2 * extra), np.uint8)

    def window_px(self, h_top: float, win: int) -> int:
        """Half the window a face is sought in round its peak [px]: ``win`` (1.2 block sides at
        the board's scale), or for a tall stack's top 1.2 sides at its own, nearer scale plus its
        parallax: a whole top and its RGB face."""
        if not self.stack_top(h_top):
            return win
        return max(win, round(win * self.face_scale(h_top) + self.parallax_px(h_top)))

    def near_kernel(self, h_top: float) -> np.ndarray:
        """The dilation of a depth face that takes in its RGB face: the near kernel's reach, and
        along image rows as far as the parallax of a tall stack's top can put the RGB face."""
        if not self.stack_top(h_top):
            return self.near
        rows, cols = self.near.shape
        extra = max(0, round(self.parallax_px(h_top)) - cols // 2)
        return self.near if extra == 0 else np.ones((rows, cols + 2 * extra), np.uint8)
