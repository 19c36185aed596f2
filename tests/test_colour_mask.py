"""ColourClassifier.mask: one pass over pixels of several colours gives each pixel what the
plain rule gives it (within PIXEL_DISTANCE_LAB of its colour's reference, and no nearer any
reference within twice that distance of it), value for value."""

import cv2
import numpy as np
import pytest

from rexarm_sim.perception.colour import PIXEL_DISTANCE_LAB, ColourClassifier
from rexarm_sim.workcell import BLOCK_COLOURS


def _plain_mask(classifier: ColourClassifier, rgb: np.ndarray, colour: str) -> np.ndarray:
    """The rule written out on a whole image: Lab by cvtColor, squared distances summed in
    channel order."""
    lab = cv2.cvtColor(rgb.astype(np.float32) / np.float32(255.0), cv2.COLOR_RGB2Lab)
    k = classifier.names.index(colour)

    def dist2(ref):
        d = np.square(lab - ref)
        return d[..., 0] + d[..., 1] + d[..., 2]

    own = dist2(classifier._lab[k])
    out = own < PIXEL_DISTANCE_LAB**2
    for j, ref in enumerate(classifier._lab):
        if j != k and float(np.linalg.norm(ref - classifier._lab[k])) < 2 * PIXEL_DISTANCE_LAB:
            out &= own <= dist2(ref)
    return out


@pytest.mark.parametrize("exposure", [1.0, 0.8])
def test_per_pixel_colours_in_one_pass_match_the_plain_rule(exposure):
    classifier = ColourClassifier(BLOCK_COLOURS).at_exposure(exposure)
    rng = np.random.default_rng(3)
    # pixels near every reference (and between them), plus uniform ones
    refs = np.array(list(BLOCK_COLOURS.values()), float) * exposure
    near = refs[rng.integers(0, len(refs), 3000)] + rng.normal(0, 25, (3000, 3))
    rgb = np.clip(np.rint(np.concatenate([near, rng.uniform(0, 255, (1000, 3))])), 0, 255).astype(np.uint8)
    image = rgb.reshape(40, 100, 3)
    which = rng.integers(0, len(classifier.names), rgb.shape[0])
    together = classifier.mask(rgb, which)
    for k, name in enumerate(classifier.names):
        plain = _plain_mask(classifier, image, name).ravel()
        np.testing.assert_array_equal(classifier.mask(image, name).ravel(), plain)
        np.testing.assert_array_equal(together[which == k], plain[which == k])
    assert together.any() and not together.all()
