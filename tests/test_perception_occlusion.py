"""Blocks near the parked arm: its silhouette (from the joints and the model) is masked, a
block it partly hides is reported occluded instead of with a wrong centre, and a block beside
it but in full view is still measured."""

import json
from pathlib import Path

import numpy as np

from rexarm_sim.cli import main
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import load_calibration
from rexarm_sim.perception.arm_mask import ArmSilhouette
from rexarm_sim.workcell import MODELS_DIR

ROOT = Path(__file__).resolve().parents[1]
NEAR = ROOT / "examples" / "near_arm_layout.toml"


def test_blocks_the_parked_arm_partly_hides_are_occluded_not_misplaced(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["perceive", "--layout", str(NEAR), "--frames", "3", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    truth = {b.colour: b.top_centre_m[:2] * 1e3 for b in load_layout(NEAR).blocks}
    for b in doc["blocks"]:  # whatever is reported with a centre is where it is
        assert np.hypot(b["x_mm"] - truth[b["color"]][0], b["y_mm"] - truth[b["color"]][1]) < 2.0, b
        assert not b["occluded"]
    reported = {b["color"] for b in doc["blocks"]}
    assert "orange" in reported  # 5 px from the hand's outline in the image, in full view
    assert "green" in doc["occluded"]  # a third under the hand: was 7 mm off at confidence 0.77
    assert "occluded: partly hidden by the arm" in capsys.readouterr().out


def test_the_silhouette_follows_the_joints():
    s = ArmSilhouette(load_calibration(MODELS_DIR / "rexarm" / "twin_calibration.toml"))
    home = s.mask(np.zeros(7))
    leaning = s.mask(np.radians([90, 60, 30, 0, 0, 0, 0]))
    assert home.rgb.sum() > 1000 and (home.depth >= home.rgb).all() and (home.rgb >= home.core).all()
    assert (leaning.rgb & ~home.rgb).sum() > 1000  # somewhere else in the image
