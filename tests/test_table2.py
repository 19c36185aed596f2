"""Identification from the seed's Table II: the fitted plant file reproduces the real arm's
per-pose z sag within +-2 mm in the bench experiment (the nominal one does not), and the fit
(mujoco.sysid) recovers a known plant from the sag that plant makes."""

from __future__ import annotations

import numpy as np

from rexarm_sim.diagnostics import table2
from rexarm_sim.plant import NOMINAL_PLANT_TOML, Plant, load_plant
from rexarm_sim.sysid.table2 import fit, rollout_sag_mm, seed_sag_mm

FITTED = NOMINAL_PLANT_TOML.parent / "plant_table2.toml"


def _sag_error_mm(plant: Plant) -> np.ndarray:
    rows = table2(plant=plant)
    return np.array([r["designated_mm"][2] - r["twin_mm"][2] for r in rows]) - seed_sag_mm()


def test_the_fitted_plant_file_reproduces_the_seeds_per_pose_sag_within_2_mm():
    plant = load_plant(FITTED)
    assert plant.differences(), "the fitted plant is not nominal"
    err = _sag_error_mm(plant)
    assert np.all(np.abs(err) <= 2.0), err.round(2)
    assert np.abs(_sag_error_mm(Plant.nominal())).max() > 2.0  # what the fit corrects


def test_the_fit_recovers_a_known_plant_from_the_sag_it_makes():
    known = Plant.nominal().with_values({"joints": {"shoulder": {"offset_deg": 0.6},
                                                    "elbow": {"stiffness_scale": 0.7}}})
    target = rollout_sag_mm(known)
    assert np.abs(target - rollout_sag_mm(Plant.nominal())).max() > 1.0  # far enough from the start
    f = fit(keys={"elbow.stiffness_scale": (0.2, 5.0), "shoulder.offset_deg": (-5.0, 5.0)},
            target_sag_mm=target, max_iters=8)
    assert abs(f.values["elbow.stiffness_scale"] - 0.7) < 0.01, f.values
    assert abs(f.values["shoulder.offset_deg"] - 0.6) < 0.01, f.values
    assert np.abs(f.sag_fitted_mm - target).max() < 0.05
    assert f.plant.joints["elbow"].stiffness_scale == f.values["elbow.stiffness_scale"]
