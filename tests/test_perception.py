"""Calibration (fits, file, twin procedure, Table III accuracy) and detection (seed Table V
set-up, stacks, yaw) against the twin's ground truth."""

import numpy as np
import pytest

from rexarm_sim.camera import Frame
from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.errors import FileFormatError, PerceptionError
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import BlockDetector, load_calibration, save_calibration
from rexarm_sim.perception.calibration import fit_affine
from rexarm_sim.perception.evaluate import Comparison, compare
from rexarm_sim.perception.twin_calibration import SEED_TABLE_III, calibrate_in_twin, evaluate
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import COLOUR_NAMES, TWIN_CALIBRATION

ROOT = TWIN_CALIBRATION.parents[2]


@pytest.fixture(scope="module")
def cal():
    return load_calibration(TWIN_CALIBRATION)


def test_fit_affine_recovers_a_known_map_and_rejects_bad_input():
    rng = np.random.default_rng(0)
    M = np.array([[0.93, 0.01, 20.0], [-0.01, 0.92, 40.0]])
    src = rng.uniform(0, 640, (6, 2))
    np.testing.assert_allclose(fit_affine(src, src @ M[:, :2].T + M[:, 2]), M, atol=1e-9)
    with pytest.raises(PerceptionError, match="at least 3"):
        fit_affine(src[:2], src[:2])
    line = np.c_[np.arange(4.0), np.arange(4.0)]
    with pytest.raises(PerceptionError, match="collinear"):
        fit_affine(line, line)


def test_calibration_file_round_trip_and_malformed_files(tmp_path, cal):
    p = tmp_path / "cal.toml"
    save_calibration(p, cal)
    back = load_calibration(p)
    for k in ("depth_to_rgb", "K", "dist", "R_cam_world", "t_cam_world", "corner_affine", "corner_plane"):
        np.testing.assert_allclose(getattr(back, k), getattr(cal, k), rtol=1e-8, atol=1e-12)
    text = p.read_text()
    cases = {
        "missing table": (text.replace("[extrinsics]", "[extrinsix]"), "missing \\[extrinsics\\] table"),
        "bad shape": (text.replace("dist = [", "dist = [1, "), "dist must be a finite 5 array"),
        "bad method": (text.replace('method = "pnp"', 'method = "magic"'), "unknown method 'magic'"),
        "not toml": (text + "\n= =\n", "not valid TOML"),
        "bad colour": (text.replace("pink =", "teal ="), "unknown colour 'teal'"),
    }
    for name, (bad, pattern) in cases.items():
        q = tmp_path / f"{name.replace(' ', '_')}.toml"
        q.write_text(bad)
        with pytest.raises(FileFormatError, match=pattern):
            load_calibration(q)
    with pytest.raises(FileFormatError, match="cannot read calibration file"):
        load_calibration(tmp_path / "missing.toml")


def test_committed_twin_calibration_is_what_the_procedure_finds(cal):
    fresh, report = calibrate_in_twin()
    assert report["tags_seen"] == [0, 1, 2, 3]
    assert report["intrinsics_rms_px"] < 0.5
    assert report["registration_max_residual_px"] < 2.0
    np.testing.assert_allclose(fresh.K, cal.K, atol=0.5)
    np.testing.assert_allclose(fresh.t_cam_world, cal.t_cam_world, atol=2e-3)
    corners = np.array([[0, 0, 1], [639, 0, 1], [0, 479, 1], [639, 479, 1]], float)
    np.testing.assert_allclose(corners @ fresh.depth_to_rgb.T, corners @ cal.depth_to_rgb.T, atol=1.0)
    # ...and both models match the camera the twin really has
    np.testing.assert_allclose(cal.K, [[526, 0, 300], [0, 527, 274], [0, 0, 1]], atol=1.5)


def test_pnp_calibration_beats_the_seed_corner_method_on_table_iii_points(cal):
    pts = SEED_TABLE_III[::3]  # six of the eighteen: every (x, y), heights 43 to 237 mm
    res = evaluate({"pnp": cal, "corners": cal.with_method("corners")}, pts)
    pnp = np.array([r["err_mm"] for r in res["pnp"]])
    corners = np.array([r["err_mm"] for r in res["corners"]])
    assert len(pnp) == len(pts)
    assert pnp.max() <= 5.0
    assert corners.mean() > 2 * pnp.mean()


def _table_v_frames(n: int, seed: int):
    layout = load_layout(ROOT / "examples" / "table_v_layout.toml")
    twin = Twin(blocks=layout.twin_blocks())
    twin.step(300)
    cam = SimKinect(twin, seed=seed)
    frames = [cam.grab() for _ in range(n)]
    cam.close()
    return layout, frames


def test_seed_table_v_setup_ten_frames_every_colour_right(cal):
    layout, frames = _table_v_frames(10, seed=11)
    det = BlockDetector(cal)
    total = Comparison()
    for f in frames:
        total.add(compare(det.detect(f), layout))
    for c in COLOUR_NAMES:
        assert total.per_colour[c]["visible"] == 20
        assert total.accuracy(c) == 1.0, (c, total.per_colour[c])
    assert total.false_positives == 0
    assert np.mean(total.xy_err_mm) <= 3.0
    assert np.max(total.xy_err_mm) <= 6.0
    assert np.max(total.yaw_err_deg) <= 5.0
    assert total.level_errors == 0


def test_stacks_report_their_top_block_and_level(cal):
    layout = load_layout(ROOT / "examples" / "stacks_layout.toml")
    twin = Twin(blocks=layout.twin_blocks())
    twin.step(300)
    cam = SimKinect(twin, seed=5)
    dets = BlockDetector(cal).detect([cam.grab() for _ in range(3)])
    cam.close()
    by_colour = {d.colour: d for d in dets}
    assert set(by_colour) == {"orange", "green", "blue", "violet", "pink"}  # tops only
    assert by_colour["orange"].level == 2 and by_colour["green"].level == 1 and by_colour["blue"].level == 0
    c = compare(dets, layout)
    assert c.false_positives == 0 and max(c.xy_err_mm) < 6.0


def test_unusable_frames_are_refused(cal):
    det = BlockDetector(cal)
    rgb = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(PerceptionError, match="invalid everywhere"):
        det.detect(Frame(rgb, np.full((480, 640), 2047, np.uint16), 0.0))
    with pytest.raises(PerceptionError, match="all 2 depth frames are invalid"):
        det.detect([Frame(rgb, np.full((480, 640), 2047, np.uint16), 0.0)] * 2)


def test_a_black_blocks_dark_sides_do_not_pull_its_centre_towards_the_camera(cal):
    """Under the overhead light a block's sides are about a third as bright as its top: a black
    block's still pass its colour test, and its centre was read 2-3 mm towards the camera. The
    outline keeps only top-lit pixels: black is now located as well as the bright colours."""
    spots = [(0.15, 0.0), (0.0, -0.22), (-0.19, 0.19), (0.2, 0.16)]
    blocks = [Block(f"k{i}", (x, y, 0.0), 0.3 * i, colour="black") for i, (x, y) in enumerate(spots)]
    blocks += [Block(f"y{i}", (-x, -y, 0.0), 0.3 * i, colour="yellow") for i, (x, y) in enumerate(spots)]
    twin = Twin(blocks=blocks)
    twin.step(300)
    cam = SimKinect(twin, seed=3)
    dets = BlockDetector(cal).detect([cam.grab() for _ in range(3)])
    cam.close()
    radial = {"black": [], "yellow": []}
    for b in blocks:
        p = twin.body_pose(b.name)[:3, 3]
        (d,) = [d for d in dets if d.colour == b.colour and np.hypot(*(d.xyz_m[:2] - p[:2])) < 0.02]
        radial[b.colour].append(float((d.xyz_m[:2] - p[:2]) @ p[:2]) / float(np.hypot(*p[:2])))
    for colour, errs in radial.items():
        assert abs(np.mean(errs)) < 0.001 and max(map(abs, errs)) < 0.0015, (colour, np.round(np.array(errs) * 1e3, 2))


def test_window_gather_and_batch_colours_equal_their_plain_forms(cal):
    """The detector's fast paths: the board window's registered depth gathered through the
    cached index map equals the full nearest warp's window, and colours classified in one batch
    equal one at a time."""
    det = BlockDetector(cal)
    raw = np.random.default_rng(0).integers(400, 2048, (480, 640)).astype(np.uint16)
    full = det.mapper.registered_raw(raw)
    assert np.array_equal(det.mapper.registered_raw_window(raw, det.rows, det.cols), full[det.rows, det.cols])
    wide = (slice(0, 480), slice(0, 640))  # a window reaching past the IR image: 2047 there
    assert np.array_equal(det.mapper.registered_raw_window(raw, *wide), full)
    samples = np.random.default_rng(1).uniform(0, 255, (40, 3))
    assert det.classifier.classify_all(samples) == [det.classifier.classify(s) for s in samples]
