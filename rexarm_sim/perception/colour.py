"""Block colour: nearest reference colour in CIE Lab, after the look's exposure is found.

The seed classified with fixed HSV boxes (Table IV) and confused black and orange 30 % of the
time (Table V). Nearest-centroid in Lab, with the references stored in the calibration (the
real blocks' median RGB by default), separates all eight by a wide margin: the closest pair,
red and pink, are ~27 Lab units apart. A lab's light is not the calibration's, though: a
quarter less light makes a pink top read as red. Each look's exposure is found from the blocks
themselves (the palette is known): the one scale of the references under which the seen tops
sit closest to their nearest references, held near 1 by a prior when few tops are seen.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

__all__ = ["ColourClassifier", "MAX_DISTANCE_LAB", "EXPOSURE_RANGE", "estimate_exposure", "lab_distance"]

#: Farther than this from every reference: not a block (an arm part, the board, a shadow).
MAX_DISTANCE_LAB = 35.0
#: A pixel shows a given block colour when it is within this of the reference.
PIXEL_DISTANCE_LAB = 25.0


#: Exposures searched, relative to the calibration's light: the lab's light within +-35 %.
EXPOSURE_RANGE = (0.65, 1.4)
_EXPOSURE_STEP = 0.01
#: Spread of the prior on the exposure (log scale), and of a top's Lab distance to its
#: reference at the right exposure (camera noise, paint batches): one clear top moves it.
_EXPOSURE_PRIOR_SIGMA = 0.25
_TOP_SIGMA_LAB = 6.0
#: The calibration's exposure is kept unless another explains the tops better by this much
#: (a log-likelihood ratio), or names a top another colour: noise alone moves the best grid
#: point by a percent or two, and names nothing differently.
_EXPOSURE_EVIDENCE = 2.0
#: A top renamed so lies this near its new name's reference [Lab]: a block's top, within two of
#: its spreads; the arm's grey faces, between black and green, are farther from either.
_RENAMED_LAB = 2 * _TOP_SIGMA_LAB


#: uint8 -> float32 / 255, the value float32 division gives (mask()'s input to cvtColor).
_UNIT_RGB = np.arange(256, dtype=np.float32) / np.float32(255.0)


def _lab(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, np.float32).reshape(-1, 1, 3) / 255.0
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab).reshape(-1, 3)


def lab_distance(a_rgb: np.ndarray, b_rgb: np.ndarray) -> float:
    """The CIE Lab distance between two RGB values (0-255)."""
    a, b = _lab(np.array([a_rgb, b_rgb], np.float32))
    return float(np.linalg.norm(a - b))


class ColourClassifier:
    def __init__(self, references: dict[str, tuple[int, int, int]], exposure: float = 1.0) -> None:
        self.names = list(references)
        self.references = {n: tuple(references[n]) for n in self.names}
        self.exposure = float(exposure)
        # Under more or less light the camera sees every reference scaled, and clipped at 255.
        rgb = np.clip(np.array([references[n] for n in self.names], float) * exposure, 0.0, 255.0)
        self._lab = _lab(rgb)

    def at_exposure(self, exposure: float) -> ColourClassifier:
        """The same references as seen under ``exposure`` times the calibration's light."""
        if exposure == self.exposure:
            return self
        seen = self.__dict__.setdefault("_at_exposure", {})  # (exposures come from a fixed grid)
        if exposure not in seen:
            seen[exposure] = ColourClassifier(self.references, exposure)
        return seen[exposure]

    def mask(self, rgb: np.ndarray, colour: str | np.ndarray) -> np.ndarray:
        """Which RGB values (uint8, any shape (..., 3): an image or a list of pixels) show
        ``colour`` (a name, or each value's reference index: an int array of shape (...)):
        within PIXEL_DISTANCE_LAB of its reference and nearer it than any other. Blue and violet
        (red and pink) are nearer each other than twice that distance: without the second test
        a block's outline takes in the face of such a neighbour next to it and its centre is
        pulled towards it."""
        shape = rgb.shape[:-1]
        k = np.full(shape, self.names.index(colour)) if isinstance(colour, str) else np.asarray(colour)
        k = k.ravel()
        if k.size == 0:
            return np.zeros(shape, bool)
        lab = cv2.cvtColor(cv2.LUT(np.reshape(rgb, (1, -1, 3)), _UNIT_RGB), cv2.COLOR_RGB2Lab)
        # squared distances to every reference, (R, N): L, a, b planes in turn, summed in channel
        # order as np.sum of the squared differences does (in two buffers: no temporaries per plane)
        d2 = np.empty((len(self._lab), k.size), np.float32)
        sq = np.empty_like(d2)
        for c, plane in enumerate(cv2.split(lab)):
            dst = sq if c else d2
            np.square(np.subtract(plane, self._lab[:, c, None], out=dst), out=dst)
            if c:
                d2 += sq
        own = d2.ravel().take(k * d2.shape[1] + np.arange(d2.shape[1]))
        out = own < PIXEL_DISTANCE_LAB**2
        # only the references near its own can claim a pixel within reach of it: the references
        # nearer than its own as bits (reference j: bit j), against the bits of its rivals
        rival_bits, shifts = self._rival_bits()
        nearer = np.left_shift(np.less(d2, own).view(np.uint8), shifts, dtype=shifts.dtype)
        out &= (np.bitwise_or.reduce(nearer, axis=0) & rival_bits.take(k)) == 0
        return out.reshape(shape)

    def _rival_bits(self) -> tuple[np.ndarray, np.ndarray]:
        """(R,) each reference's rivals (those within twice PIXEL_DISTANCE_LAB of it) as bits,
        reference j bit j, and (R, 1) each reference's bit position, in an unsigned type that
        holds R bits."""
        cached = self.__dict__.get("_rival_bit_cache")
        if cached is None:
            n = len(self._lab)
            dtype = next(t for t in (np.uint8, np.uint16, np.uint32, np.uint64) if np.iinfo(t).bits >= n)
            bits = np.zeros(n, dtype)
            for k in range(n):
                for j in range(n):
                    if j != k and float(np.linalg.norm(self._lab[j] - self._lab[k])) < 2 * PIXEL_DISTANCE_LAB:
                        bits[k] |= dtype(1) << dtype(j)
            cached = self._rival_bit_cache = (bits, np.arange(n, dtype=dtype)[:, None])
        return cached

    def classify(self, rgb: np.ndarray) -> tuple[str | None, float, float]:
        """(colour or None, Lab distance to it, confidence in [0, 1]) for one RGB value.

        Confidence is the margin to the runner-up: (d2 - d1) / (d2 + d1)."""
        return self.classify_all(np.reshape(rgb, (1, 3)))[0]

    def classify_all(self, rgb: np.ndarray) -> list[tuple[str | None, float, float]]:
        """classify() of each row of an (N, 3) array of RGB values."""
        d = np.linalg.norm(self._lab[None, :, :] - _lab(rgb)[:, None, :], axis=2)
        order = np.argsort(d, axis=1)
        out: list[tuple[str | None, float, float]] = []
        for dk, ok in zip(d.tolist(), order[:, :2].tolist()):
            d1, d2 = dk[ok[0]], dk[ok[1]]
            out.append((None, d1, 0.0) if d1 > MAX_DISTANCE_LAB else (self.names[ok[0]], d1, (d2 - d1) / (d2 + d1 + 1e-9)))
        return out


@functools.lru_cache(maxsize=8)
def _reference_grid(references: tuple[tuple[int, int, int], ...]) -> tuple[np.ndarray, np.ndarray]:
    """The exposures searched and the references' Lab under each, (K,) and (K, R, 3)."""
    k = np.arange(EXPOSURE_RANGE[0], EXPOSURE_RANGE[1] + 1e-9, _EXPOSURE_STEP)
    refs = np.array(references, float)
    lab = _lab(np.clip(refs[None, :, :] * k[:, None, None], 0.0, 255.0)).reshape(len(k), len(refs), 3)
    return k, lab.astype(float)


def estimate_exposure(references: dict[str, tuple[int, int, int]], samples: np.ndarray) -> float:
    """The light of a look relative to the calibration's, from the mean RGB of its blocks' top
    faces (N, 3): the scale of the references that minimises the tops' squared Lab distances
    to their nearest references (each capped at MAX_DISTANCE_LAB: a face that matches nothing
    does not pull), plus a log-normal prior centred on 1; exactly 1 unless the best explains
    them clearly better, or names one of them another colour, which it matches as a block's top
    does (within _RENAMED_LAB): a lone top's choice between a dim pink and a red is one of
    colours, not of noise, and the better explanation takes it."""
    samples = np.asarray(samples, float).reshape(-1, 3)
    if len(samples) == 0:
        return 1.0
    k, flat, flat_sq, prior, one = _grid_terms(tuple(tuple(int(c) for c in v) for v in references.values()))
    seen = _lab(samples).astype(float)
    # |r - s|^2 = |r|^2 + |s|^2 - 2 r.s, as one matrix product
    d2 = (flat_sq[:, None] + np.sum(seen**2, axis=1)[None, :] - 2.0 * flat @ seen.T)
    d2 = d2.reshape(len(k), -1, len(seen))
    nearest, d2 = d2.argmin(axis=1), d2.min(axis=1)  # (K, N) each
    cost = np.minimum(d2, MAX_DISTANCE_LAB**2).sum(axis=1) / (2.0 * _TOP_SIGMA_LAB**2)
    cost += prior
    best = int(np.argmin(cost))
    renamed = bool(((nearest[best] != nearest[one]) & (d2[best] <= _RENAMED_LAB**2)).any())
    return float(k[best]) if renamed or cost[one] - cost[best] > _EXPOSURE_EVIDENCE else 1.0


@functools.lru_cache(maxsize=8)
def _grid_terms(references: tuple[tuple[int, int, int], ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """What estimate_exposure needs of the grid, once per palette: the exposures (K,), the
    references' Lab (K * R, 3) and its squared norms, the prior's cost (K,), and the index of
    exposure 1."""
    k, ref_lab = _reference_grid(references)
    flat = ref_lab.reshape(-1, 3)
    return k, flat, np.sum(flat**2, axis=1), (np.log(k) / _EXPOSURE_PRIOR_SIGMA) ** 2 / 2.0, int(np.argmin(np.abs(k - 1.0)))
