"""Block colour: nearest reference colour in CIE Lab.

The seed classified with fixed HSV boxes (Table IV) and confused black and orange 30 % of the
time (Table V). Nearest-centroid in Lab, with the references stored in the calibration (the
real blocks' median RGB by default), separates all eight by a wide margin: the closest pair,
red and pink, are ~27 Lab units apart.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["ColourClassifier", "MAX_DISTANCE_LAB"]

#: Farther than this from every reference: not a block (an arm part, the board, a shadow).
MAX_DISTANCE_LAB = 35.0
#: A pixel shows a given block colour when it is within this of the reference.
PIXEL_DISTANCE_LAB = 25.0


def _lab(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, np.float32).reshape(-1, 1, 3) / 255.0
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab).reshape(-1, 3)


class ColourClassifier:
    def __init__(self, references: dict[str, tuple[int, int, int]]) -> None:
        self.names = list(references)
        self._lab = _lab(np.array([references[n] for n in self.names]))

    def mask(self, rgb_image: np.ndarray, colour: str) -> np.ndarray:
        """Pixels of an RGB image (H, W, 3) that show ``colour``."""
        lab = cv2.cvtColor(rgb_image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
        ref = self._lab[self.names.index(colour)]
        d = [np.square(lab[..., k] - ref[k]) for k in range(3)]  # summed in channel order, as np.sum
        return (d[0] + d[1]) + d[2] < PIXEL_DISTANCE_LAB**2

    def classify(self, rgb: np.ndarray) -> tuple[str | None, float, float]:
        """(colour or None, Lab distance to it, confidence in [0, 1]) for one RGB value.

        Confidence is the margin to the runner-up: (d2 - d1) / (d2 + d1)."""
        d = np.linalg.norm(self._lab - _lab(rgb)[0], axis=1)
        order = np.argsort(d)
        d1, d2 = float(d[order[0]]), float(d[order[1]])
        if d1 > MAX_DISTANCE_LAB:
            return None, d1, 0.0
        return self.names[order[0]], d1, (d2 - d1) / (d2 + d1 + 1e-9)
