"""The simulated Kinect: frame format, the depth model, shadows, intrinsics, registration
offset, noise, colours; replay; the optional kinect backend; the camera registry."""

import ctypes.util

import numpy as np
import pytest

from rexarm_sim.camera import DEPTH_INVALID, Frame, camera_names, make_camera
from rexarm_sim.camera.kinect import (
    NEAR_M,
    PROJECTOR_X_FROM_IR_M,
    camera_matrix,
    depth_to_raw,
    m_to_raw,
    projector_shadow,
    raw_to_m,
    sigma_z_m,
)
from rexarm_sim.camera.replay import FrameWriter, ReplayCamera
from rexarm_sim.camera.sim import RGB_NOISE_SIGMA, SimKinect
from rexarm_sim.errors import BackendError, FileFormatError, HardwareError, PerceptionError
from rexarm_sim.perception.calibration import detect_tags
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_COLOURS, BLOCK_SIZE_M, BOARD_TAGS


def _project(cam: SimKinect, xyz: np.ndarray, camera: str = "kinect_rgb") -> np.ndarray:
    """Ideal pinhole pixel of a world point (MuJoCo camera frame looks along -z, image up +y)."""
    m, d = cam.twin.model, cam.twin.data
    cid = m.camera(camera).id
    pc = d.cam_xmat[cid].reshape(3, 3).T @ (np.asarray(xyz) - d.cam_xpos[cid])
    K = cam.K_rgb if camera == "kinect_rgb" else cam.K_ir
    return np.array([K[0, 2] + K[0, 0] * pc[0] / -pc[2], K[1, 2] - K[1, 1] * pc[1] / -pc[2]])


@pytest.fixture(scope="module")
def scene():
    blocks = [Block(f"b{i}", (0.2 * np.cos(a), 0.2 * np.sin(a), 0.0), colour=c)
              for i, (a, c) in enumerate(zip(np.linspace(0, 2 * np.pi, 9)[:-1], BLOCK_COLOURS))]
    twin = Twin(blocks=blocks)
    return twin, blocks


def test_frames_are_validated():
    rgb = np.zeros((480, 640, 3), np.uint8)
    depth = np.full((480, 640), 700, np.uint16)
    Frame(rgb, depth, 0.0)
    with pytest.raises(PerceptionError, match=r"RGB frame must be \(480, 640, 3\) uint8"):
        Frame(rgb[:, :, 0], depth, 0.0)
    with pytest.raises(PerceptionError, match="depth frame must be"):
        Frame(rgb, depth.astype(np.float32), 0.0)
    with pytest.raises(PerceptionError, match="above 2047"):
        Frame(rgb, np.full((480, 640), 4000, np.uint16), 0.0)


def test_raw_depth_is_the_exact_inverse_of_seed_eq16():
    z = np.linspace(0.5, 3.0, 1000)
    assert np.max(np.abs(raw_to_m(m_to_raw(z)) - z)) < 1e-5  # float32 round trip
    assert int(depth_to_raw(np.array([0.93]))[0]) in (716, 717, 718)  # the seed's board reading
    step = raw_to_m(np.array([718])) - raw_to_m(np.array([717]))
    assert 0.0022 < float(step[0]) < 0.0027  # ~2.4 mm per raw unit near the board
    raw = depth_to_raw(np.array([0.3, np.nan, 5.0, 0.93]), invalid=np.array([False, False, False, True]))
    assert raw.tolist() == [DEPTH_INVALID] * 4
    assert sigma_z_m(1.0) == pytest.approx(1.425e-3)


def test_projector_shadow_band_has_the_predicted_width_and_side():
    z = np.full((10, 200), 0.93, np.float32)
    z[:, 80:120] = 0.93 - BLOCK_SIZE_M  # a raised block
    f = 571.0
    sh = projector_shadow(z, f, PROJECTOR_X_FROM_IR_M)
    width = f * abs(PROJECTOR_X_FROM_IR_M) * (1 / (0.93 - BLOCK_SIZE_M) - 1 / 0.93)
    cols = np.nonzero(sh[0])[0]
    assert cols.min() >= 120  # projector on -u: the shadow falls past the block's +u edge
    assert len(cols) == pytest.approx(width, abs=1.5)
    assert not sh[:, :120].any()
    sh2 = projector_shadow(z, f, -PROJECTOR_X_FROM_IR_M)  # mirrored projector
    assert np.nonzero(sh2[0])[0].max() < 80


def test_cameras_have_the_seed_intrinsics_and_an_offset_ir_camera(scene):
    twin, blocks = scene
    K = camera_matrix(twin.model, "kinect_rgb")
    np.testing.assert_allclose(K, [[526, 0, 300], [0, 527, 274], [0, 0, 1]], atol=1e-6)
    K_ir = camera_matrix(twin.model, "kinect_ir")
    assert K_ir[0, 0] == pytest.approx(571.0)
    cam = SimKinect(twin, noise=False, distortion=False)
    rgb = cam.render_rgb()
    top = np.array([*blocks[0].xyz_m[:2], BLOCK_SIZE_M])
    u, v = _project(cam, top)
    assert np.all(np.abs(rgb[int(round(v)), int(round(u))].astype(int) - BLOCK_COLOURS[blocks[0].colour]) <= 3)
    # the same point lands elsewhere in the IR image: depth must be registered to RGB
    u_ir, v_ir = _project(cam, top, "kinect_ir")
    assert np.hypot(u_ir - u, v_ir - v) > 10
    cam.close()


def test_rendered_colours_match_the_real_blocks(scene):
    twin, blocks = scene
    cam = SimKinect(twin, noise=False, distortion=False)
    rgb = cam.render_rgb()
    for b in blocks:
        u, v = _project(cam, np.array([*b.xyz_m[:2], BLOCK_SIZE_M])).round().astype(int)
        median = np.median(rgb[v - 4 : v + 5, u - 4 : u + 5].reshape(-1, 3), axis=0)
        assert np.all(np.abs(median - BLOCK_COLOURS[b.colour]) <= 3), (b.colour, median)
    cam.close()


def test_depth_noise_grows_like_z_squared_and_can_be_switched_off(scene):
    twin, _ = scene
    quiet = SimKinect(twin, noise=False)
    a, b = quiet.grab(), quiet.grab()
    assert np.array_equal(a.depth_raw, b.depth_raw) and np.array_equal(a.rgb, b.rgb)
    noisy = SimKinect(twin, noise=True, seed=3)
    stack = np.stack([noisy.grab().depth_raw[200:280, 150:250].astype(float) for _ in range(8)])
    z = 0.93
    expected_raw_sigma = sigma_z_m(z) / (float(raw_to_m(np.array([718]))[0] - raw_to_m(np.array([717]))[0]))
    measured = stack.std(axis=0).mean()
    assert 0.5 * expected_raw_sigma < measured < 1.6 * expected_raw_sigma
    quiet.close()
    noisy.close()


def test_raised_edges_cast_invalid_bands_and_the_arm_top_is_too_near(scene):
    twin, _ = scene
    cam = SimKinect(twin, noise=False)
    f = cam.grab()
    assert 0.90 < f.valid_depth_fraction < 0.999
    z_arm_top = 0.93 - 0.447
    assert z_arm_top < NEAR_M  # the arm at home reads "no data" at its top, like the real one
    cam.close()


def test_board_tags_are_where_the_workcell_says():
    twin = Twin()
    cam = SimKinect(twin)
    tags = detect_tags(cam.grab().rgb)
    assert sorted(tags) == sorted(BOARD_TAGS)
    for tag_id, (x, y) in BOARD_TAGS.items():
        centre = tags[tag_id].mean(axis=0)
        expected = _project(cam, np.array([x, y, 0.0]))
        assert np.hypot(*(centre - expected)) < 6.0  # px (lens distortion included)
    cam.close()


def test_replay_round_trip_and_errors(tmp_path, scene):
    twin, _ = scene
    cam = SimKinect(twin)
    frames = [cam.grab() for _ in range(3)]
    cam.close()
    w = FrameWriter(tmp_path / "rec")
    for f in frames:
        w.write(f)
    rep = make_camera("replay", directory=tmp_path / "rec")
    for f in frames:
        g = rep.grab()
        assert np.array_equal(f.rgb, g.rgb) and np.array_equal(f.depth_raw, g.depth_raw) and f.t_s == g.t_s
    with pytest.raises(PerceptionError, match="all 3 frames"):
        rep.grab()
    with pytest.raises(FileFormatError, match="not a directory"):
        ReplayCamera(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileFormatError, match="no frame_"):
        ReplayCamera(tmp_path / "empty")


def test_registry_and_the_optional_kinect():
    assert {"sim", "replay", "kinect"} <= set(camera_names())
    with pytest.raises(BackendError, match="unknown camera backend 'webcam'; available: kinect, replay, sim"):
        make_camera("webcam")
    if ctypes.util.find_library("freenect_sync") is None:
        with pytest.raises(HardwareError, match="libfreenect_sync not found"):
            make_camera("kinect")


# --- the sensor model against its plain definitions ------------------------------------------
def _plain_raw(z: np.ndarray) -> np.ndarray:
    """depth_to_raw as defined: rint of seed eq. (16)'s inverse, 2047 outside the range."""
    z = np.asarray(z, np.float32)
    bad = ~((z >= NEAR_M) & (z <= 4.0))
    raw = np.clip(np.rint(m_to_raw(np.where(bad, np.float32(1.0), z))), 0, DEPTH_INVALID - 1).astype(np.uint16)
    raw[bad] = DEPTH_INVALID
    return raw


def _plain_shadow(z: np.ndarray, fx: float, b: float) -> np.ndarray:
    """projector_shadow as defined: a running max (min) of projector columns from the row's start."""
    with np.errstate(divide="ignore", invalid="ignore"):
        u_p = np.arange(z.shape[1], dtype=np.float32)[None, :] - np.float32(fx * b) / z
    u_p = np.where(np.isfinite(u_p), u_p, np.float32(-np.inf if b < 0 else np.inf))
    shadow = np.zeros(z.shape, bool)
    if b < 0:
        shadow[:, 1:] = u_p[:, 1:] <= np.maximum.accumulate(u_p, axis=1)[:, :-1]
    else:
        shadow[:, :-1] = u_p[:, :-1] >= np.minimum.accumulate(u_p[:, ::-1], axis=1)[:, ::-1][:, 1:]
    return shadow


def test_quantisation_gives_the_formulas_raw_values_exactly():
    rng = np.random.default_rng(0)
    steps = m_to_raw(np.array([0.45, 4.1])).round().astype(int)
    edges = (0.1236 * np.tan((np.arange(*steps) + 0.5) / 2842.5 + 1.1863)).astype(np.float32)
    z = np.concatenate([
        rng.uniform(0.3, 4.5, 200_000).astype(np.float32),
        edges, np.nextafter(edges, np.float32(9)), np.nextafter(edges, np.float32(0)),
        np.array([NEAR_M, 4.0, np.nan, np.inf, -np.inf, 0.0, -1.0, 1e12], np.float32),
        np.nextafter(np.array([NEAR_M, 4.0], np.float32), np.array([0, 9], np.float32)),
    ])
    assert np.array_equal(depth_to_raw(z), _plain_raw(z))
    invalid = rng.random(z.shape) < 0.2
    expected = _plain_raw(z)
    expected[invalid] = DEPTH_INVALID
    assert np.array_equal(depth_to_raw(z, invalid), expected)


def test_shadow_masks_equal_the_running_max_definition(scene):
    twin, _ = scene
    cam = SimKinect(twin, noise=False)
    rendered = cam.render_depth_m()
    cam.close()
    rng = np.random.default_rng(1)
    synthetic = rng.uniform(0.85, 0.93, (60, 640)).astype(np.float32)
    for _ in range(30):  # raised boxes, some nearer than the arm's top
        r, c = rng.integers(0, 55), rng.integers(0, 600)
        synthetic[r : r + 5, c : c + rng.integers(3, 40)] = rng.uniform(0.3, 0.9)
    synthetic[3, 50], synthetic[4, 60], synthetic[5, 70] = np.nan, 0.0, np.inf
    near = synthetic.copy()
    near[10, 20] = 0.01  # a window wider than the image: the row-wide fallback
    for z in (rendered, synthetic, near):
        for b in (PROJECTOR_X_FROM_IR_M, -PROJECTOR_X_FROM_IR_M):
            assert np.array_equal(projector_shadow(z, 571.0, b), _plain_shadow(z, 571.0, b))


def test_depth_noise_statistics_match_independent_draws_of_sigma_z(scene, monkeypatch):
    """Per-pixel noise from the bank, quantised, against fresh N(0, sigma_z(Z)) draws quantised:
    the same variance at every depth, growing like Z^2, and frames independent (the variance of
    a two-frame mean is half)."""
    twin, _ = scene
    depths = np.array([0.6, 0.93, 1.5, 2.5], np.float32)
    z = np.repeat(np.repeat(depths, 160)[None, :], 480, axis=0)  # four bands of columns
    cam = SimKinect(twin, noise=True, shadows=False, seed=5)
    monkeypatch.setattr(cam._renderer, "linear_depth_m", lambda depth_gl, out=None: z.copy())  # the ideal depth grab models
    n = 12
    bank = np.stack([raw_to_m(cam.grab().depth_raw) for _ in range(n)])
    cam.close()
    rng = np.random.default_rng(7)
    fresh = np.stack([raw_to_m(depth_to_raw(z + rng.standard_normal(z.shape, dtype=np.float32) * sigma_z_m(z)))
                      for _ in range(n)])
    for k, zk in enumerate(depths):
        cols = slice(160 * k, 160 * (k + 1))
        var_bank = bank[:, :, cols].var(axis=0).mean()
        var_fresh = fresh[:, :, cols].var(axis=0).mean()
        assert var_bank == pytest.approx(var_fresh, rel=0.05), zk
        assert var_bank > sigma_z_m(float(zk)) ** 2  # the noise itself, plus quantisation
        pairs = 0.5 * (bank[0::2, :, cols] + bank[1::2, :, cols])
        fresh_pairs = 0.5 * (fresh[0::2, :, cols] + fresh[1::2, :, cols])
        assert pairs.var(axis=0).mean() == pytest.approx(fresh_pairs.var(axis=0).mean(), rel=0.08), zk


def test_rgb_noise_has_its_sigma_and_frames_are_independent(scene):
    twin, _ = scene
    quiet = SimKinect(twin, noise=False).render_rgb().astype(float)
    noisy = SimKinect(twin, noise=True, seed=2)
    noise = np.stack([noisy.render_rgb().astype(float) - quiet for _ in range(4)])
    noisy.close()
    mid = (quiet > 20) & (quiet < 235)  # no saturation
    per_frame = noise[:, mid]
    assert np.sqrt(1 / 12 + RGB_NOISE_SIGMA**2) == pytest.approx(per_frame.std(), rel=0.03)  # rounded N(0, sigma)
    assert abs(np.corrcoef(per_frame[0], per_frame[1])[0, 1]) < 0.01
    assert abs(np.corrcoef(per_frame[0][:-1], per_frame[0][1:])[0, 1]) < 0.01  # neighbours


def test_offscreen_renderer_gives_mujoco_renderers_images(scene):
    """SimKinect's renderer reads what mujoco.Renderer reads: the same RGB and the same metric
    depth, value for value (the sensor model's input is unchanged)."""
    import mujoco

    twin, _ = scene
    from rexarm_sim.camera.sim import _render_option

    cam = SimKinect(twin, noise=False, distortion=False)
    ref = mujoco.Renderer(twin.model, 480, 640)
    opt = _render_option()
    ref.update_scene(twin.data, camera="kinect_rgb", scene_option=opt)
    rgb = ref.render()
    ref.enable_depth_rendering()
    ref.update_scene(twin.data, camera="kinect_ir", scene_option=opt)
    depth = ref.render()
    ref.close()
    assert np.array_equal(cam.render_rgb(), rgb)
    assert np.array_equal(cam.render_depth_m(), depth)
    cam.close()


def test_grab_gives_the_rgb_and_depth_models_applied_one_after_the_other(scene):
    """grab overlaps the two sensor models with the renders on two threads; its frames are the
    plain path's (render_rgb, then the depth model on render_depth_m) value for value, for the
    same seed and draws, with and without distortion."""
    twin, _ = scene
    for kw in ({"seed": 11}, {"seed": 12, "distortion": False}):
        threaded, plain = SimKinect(twin, **kw), SimKinect(twin, **kw)
        for _ in range(2):
            f = threaded.grab()
            rgb = plain.render_rgb()
            raw = plain._sensor_depth(plain.render_depth_m())
            assert np.array_equal(f.rgb, rgb) and np.array_equal(f.depth_raw, raw), kw
        threaded.close()
        plain.close()
