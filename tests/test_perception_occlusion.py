"""Blocks near the arm: its silhouette (from the joints and the model) is masked, a block it
partly hides is reported occluded instead of with a wrong centre, a block beside it but in full
view is still measured; `perceive` moves the arm home and leans it away for more looks until no
block near it is hidden, and says how much board stayed hidden from every look."""

import json
from pathlib import Path

import numpy as np

from rexarm_sim.arm import make_arm
from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.cli import main
from rexarm_sim.control.look import Looker, LookSettings
from rexarm_sim.control.state_machine import HOME_TOL_RAD, LEAN_SHOULDER_RAD
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.arm_mask import ArmSilhouette
from rexarm_sim.planning.pick_place import HOME_Q
from rexarm_sim.twin import Twin
from rexarm_sim.workcell import BLOCK_SIZE_M, MODELS_DIR, TWIN_CALIBRATION

ROOT = Path(__file__).resolve().parents[1]
NEAR = ROOT / "examples" / "near_arm_layout.toml"


def _near_truth() -> dict:
    return {b.colour: b.top_centre_m[:2] * 1e3 for b in load_layout(NEAR).blocks}


def _assert_where_they_are(blocks: list[dict]) -> None:
    truth = _near_truth()
    for b in blocks:  # whatever is reported with a centre is where it is
        assert np.hypot(b["x_mm"] - truth[b["color"]][0], b["y_mm"] - truth[b["color"]][1]) < 2.0, b
        assert not b["occluded"]


def test_without_parking_blocks_the_arm_partly_hides_are_occluded_not_misplaced(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["perceive", "--layout", str(NEAR), "--frames", "3", "--no-park", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    _assert_where_they_are(doc["blocks"])
    reported = {b["color"] for b in doc["blocks"]}
    assert "orange" in reported  # 5 px from the hand's outline in the image, in full view
    assert "green" in doc["occluded"]  # a third under the hand: was 7 mm off at confidence 0.77
    assert "red" not in reported | set(doc["occluded"])  # wholly under the hand
    assert len(doc["looks"]) == 1
    text = capsys.readouterr().out
    assert "occluded: partly hidden by the arm" in text
    assert doc["hidden_from_every_look"]["could_hide_block"] and "view blocked: the arm hid" in text


def test_perceive_leans_the_arm_away_until_every_block_near_it_is_seen_whole(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["perceive", "--layout", str(NEAR), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    _assert_where_they_are(doc["blocks"])
    assert {b["color"] for b in doc["blocks"]} == set(_near_truth()) and doc["occluded"] == []
    assert 2 <= len(doc["looks"]) <= 1 + LookSettings().max_leans
    assert np.allclose(doc["looks"][0]["q_deg"][:6], 0.0, atol=1.0)  # the first from home
    for look in doc["looks"][1:]:
        assert abs(look["q_deg"][1] - np.degrees(LEAN_SHOULDER_RAD)) < 2.0
    assert not doc["hidden_from_every_look"]["could_hide_block"]
    text = capsys.readouterr().out
    assert "arm at home (the look pose)" in text and "leaning 40 deg at the shoulder" in text


def test_perceive_parks_from_anywhere_through_the_arm_interface_and_releases_torque():
    """From a pose over the board the arm goes home through the Arm interface (limits and the
    board guard live there, for every backend) before the first look, is home at the end, and
    its torque is off once the arm is closed."""
    twin = Twin(blocks=load_layout(NEAR).twin_blocks())
    twin.set_joint_positions(np.radians([30.0, 35.0, 40.0, 20.0, 0.0, 0.0]))
    said: list[str] = []
    det = BlockDetector(load_calibration(TWIN_CALIBRATION))
    with make_arm("sim", twin=twin) as arm, SimKinect(twin) as cam:
        view = Looker(det, cam, say=said.append).view(arm)
        q_end = arm.feedback().positions_rad[:6]
    assert said[0].startswith("moving the arm home (straight up, the look pose) from [30.0, 35.0, 40.0, 20.0")
    assert np.max(np.abs(view.looks[0].q_rad[:6] - HOME_Q)) < HOME_TOL_RAD
    assert np.max(np.abs(q_end - HOME_Q)) < HOME_TOL_RAD
    assert not twin.model.actuator_forcerange[twin.actuator_ids].any()  # released on exit
    assert {d.colour for d in view.blocks} == set(_near_truth())


def test_the_board_hidden_from_every_look_says_whether_a_block_could_lie_there():
    det = BlockDetector(load_calibration(TWIN_CALIBRATION))
    s = ArmSilhouette(det.cal)
    home = det.hidden_board(s.mask(np.zeros(7)).rgb)
    assert home.could_hide_block and home.area_m2 > BLOCK_SIZE_M**2  # the hand, magnified 2x
    thin = np.zeros_like(s.mask(np.zeros(7)).rgb)
    thin[:, 300:305] = True  # a 5 px strip: no block fits under it
    strip = det.hidden_board(thin)
    assert strip.area_m2 > 0 and not strip.could_hide_block
    assert det.hidden_board(np.zeros_like(thin)) == (0.0, False, None)


def test_the_silhouette_follows_the_joints():
    s = ArmSilhouette(load_calibration(MODELS_DIR / "rexarm" / "twin_calibration.toml"))
    home = s.mask(np.zeros(7))
    leaning = s.mask(np.radians([90, 60, 30, 0, 0, 0, 0]))
    assert home.rgb.sum() > 1000 and (home.depth >= home.rgb).all() and (home.rgb >= home.core).all()
    assert (leaning.rgb & ~home.rgb).sum() > 1000  # somewhere else in the image


def test_the_arms_projector_shadow_is_where_the_depth_has_no_data_and_the_referee_counts_it_hidden():
    """At home the upright arm shades a band of the board from the projector (along +u, past its
    registered depth): the depth has no data there, so a block standing in it is not seen. The
    mask's shadow covers those pixels, with little to spare, and the referee's look counts the
    band as hidden."""
    from rexarm_sim.arm import make_twin_arm
    from rexarm_sim.perception.registration import fuse_frames
    from rexarm_sim.rehearsal.fixtures import build_twin
    from rexarm_sim.rehearsal.spec import load_task
    from rexarm_sim.rehearsal.watch import RunWatch

    start = load_task(MODELS_DIR.parent / "tasks" / "wacky_pick_n_place.toml").start(12)
    twin = build_twin(start)
    cal = load_calibration(TWIN_CALIBRATION)
    det = BlockDetector(cal)
    arm, cam = make_twin_arm("sim", twin), SimKinect(twin, seed=0)
    watch = RunWatch(twin, start, det, arm)
    with arm, cam:
        arm.set_positions(HOME_Q)
        arm.wait(1.0)
        frames = [cam.grab() for _ in range(3)]
        for f in frames:
            watch.frame(f)
        watch.end_look()
    hid = ArmSilhouette(cal).mask(np.r_[arm.feedback().positions_rad[:6], 0.0])
    rgb, z_ir = fuse_frames(frames, cal)
    no_data = np.zeros(hid.rgb.shape, bool)
    no_data[det.rows, det.cols] = np.isnan(det.mapper.registered_depth_m(z_ir)[det.rows, det.cols])
    unexplained = no_data & ~hid.depth  # beyond the arm's own (registered) outline
    assert unexplained.sum() > 300  # the band is there
    assert (unexplained & ~hid.shadow).sum() < 0.05 * unexplained.sum()
    assert (hid.shadow & ~hid.depth).sum() < 3 * unexplained.sum()
    import cv2

    off_arm = cv2.distanceTransform((~hid.rgb).astype(np.uint8), cv2.DIST_L2, 5)  # [px] from the RGB outline
    shaded = np.where(unexplained & hid.shadow, off_arm, 0.0)
    v, u = np.unravel_index(np.argmax(shaded), shaded.shape)  # shaded, well clear of the arm in RGB
    assert shaded[v, u] > 10
    xy = det.mapper.xy_on_plane(np.array([v]), np.array([u]), BLOCK_SIZE_M)[0]
    assert watch.log.observations[0].hides(xy, 0, 0.005)
