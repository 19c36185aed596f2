"""The blocks under a stack's top, seen from above (perception/column.py): a lower block
standing ahead of the top along a push shows a strip of its top face in the depth map beside
the top's face, and its lead is measured from it; where the top's own far side hides that
strip from the camera the lead is unknown, not 0."""

import numpy as np
import pytest

from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.column import height_window, lower_lead_m
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_SIZE_M, TWIN_CALIBRATION


@pytest.fixture(scope="module")
def detector():
    return BlockDetector(load_calibration(TWIN_CALIBRATION))


def _lead_seen(detector, top_xy_mm, d, lead_m):
    """A 3-stack whose two lower blocks stand lead_m ahead of its top along d: the lead seen."""
    top = np.asarray(top_xy_mm, float) / 1e3
    low = top + lead_m * np.asarray(d, float)
    s = BLOCK_SIZE_M
    twin = Twin(blocks=[Block("b0", (*low, 0.0), colour="red"), Block("b1", (*low, s), colour="green"),
                        Block("b2", (*top, 2 * s), colour="blue")])
    twin.step(20)
    frames = [SimKinect(twin, seed=1).grab() for _ in range(2)]
    seen = next(t for t in detector.detect(frames) if t.colour == "blue")
    return lower_lead_m(detector, height_window(detector, frames), seen, np.asarray(d, float))


@pytest.mark.parametrize("top_mm, d, lead_m", [
    ((-150, 200), (1, 0), 0.0),
    ((-150, 200), (1, 0), 0.008),
    ((200, 100), (0, -1), 0.004),
    ((0, -220), (-1, 0), 0.008),
])
def test_a_lower_blocks_lead_is_seen_beside_the_top(detector, top_mm, d, lead_m):
    seen = _lead_seen(detector, top_mm, d, lead_m)
    assert seen is not None and seen == pytest.approx(lead_m, abs=0.002)


def test_a_strip_the_tops_far_side_hides_is_unknown(detector):
    # beyond the camera's foot along +x the lower blocks' leading faces look away from it
    assert _lead_seen(detector, (150, 200), (1, 0), 0.008) is None
