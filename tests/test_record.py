"""The rerun recorder: a recording of a short twin run opens with rerun's own reader (the CLI
shipped in rerun-sdk) and holds every entity on the sim_time timeline; a failed run leaves no
file; the Pinhole's RUB convention matches the MuJoCo camera the frames come from."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.record import TIMELINE, Recorder, camera_pose
from rexarm_sim.rehearsal.fixtures import build_twin
from rexarm_sim.rehearsal.scoring import score_ground_truth
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.rehearsal.types import BlockPose, RunLog
from rexarm_sim.robot import JOINTS
from rexarm_sim.workcell import BLOCK_COLOURS

ROOT = Path(__file__).resolve().parents[1]
RERUN = Path(sys.executable).parent / "rerun"


def _rerun(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(RERUN), *args], capture_output=True, text=True, timeout=60)


@pytest.fixture(scope="module")
def scene():
    spec = load_task(ROOT / "tasks" / "wacky_pick_n_place.toml")
    start = spec.start(0)
    twin = build_twin(start)
    cam = SimKinect(twin, noise=False, distortion=False, shadows=False)
    yield spec, start, twin, cam
    cam.close()


def _record(path: Path, spec, start, twin, cam, steps: int = 3) -> None:
    with Recorder(path) as rec:
        for k in range(steps):
            twin.step(20)
            rec.set_time(twin.time_s)
            frame = cam.grab()
            rec.log_frame(frame, cam.K_rgb, camera_pose(twin), depth_m_rgb=cam.render_depth_m() if k == 0 else None)
            rec.log_detections([BlockPose(b.colour, b.top_centre_m, b.yaw_rad, b.level) for b in start.layout.blocks])
            rec.log_arm(twin)
            rec.log_joints(np.zeros(len(JOINTS)), twin.joint_positions())
            rec.log_state("idle" if k == 0 else "detect", "detect" if k == 0 else "plan", f"step {k}")
        rec.log_score(score_ground_truth(spec, start, twin, RunLog(sim_time_s=twin.time_s)), "ground_truth")


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed with rerun-sdk")
def test_recording_opens_with_rerun_and_holds_every_entity(tmp_path, scene):
    path = tmp_path / "out" / "run.rrd"
    _record(path, *scene)
    assert path.is_file() and path.stat().st_size > 0
    assert [p.name for p in path.parent.iterdir()] == ["run.rrd"], "no temporary file left behind"
    v = _rerun("rrd", "verify", str(path))
    assert v.returncode == 0, v.stderr
    stats = _rerun("rrd", "stats", str(path))
    assert stats.returncode == 0, stats.stderr
    entities = {line.split(":")[0].strip() for line in stats.stdout.splitlines() if line.startswith("/")}
    expected = {
        "/world/kinect", "/world/kinect/rgb", "/world/kinect/rgb/image", "/world/kinect/rgb/depth", "/kinect/ir_depth",
        "/world/detections", "/world/arm/turntable", "/world/arm/hand", "/world/arm/skeleton", "/world/arm/boxes",
        "/state", "/score", "/score/ground_truth",
    } | {f"/joints/{j}/{k}" for j in JOINTS for k in ("planned", "measured")}
    assert expected <= entities, sorted(expected - entities)
    indexes = stats.stdout.split("Num chunks per index")[1].split("Num chunks per component")[0]
    assert f"{TIMELINE}:" in indexes
    components = stats.stdout.split("Num chunks per component")[1]
    for c in ("Pinhole:image_from_camera", "Pinhole:camera_xyz", "DepthImage:buffer", "Boxes3D:centers", "TextLog:text", "Scalars:scalars"):
        assert c in components, c
    # The joint scalars carry sim_time values: the data itself, printed by rerun's reader.
    dump = _rerun("rrd", "print", "-vvv", str(path))
    assert dump.returncode == 0 and "index_name: sim_time" in dump.stdout


def test_failed_run_leaves_no_file(tmp_path, scene):
    spec, start, twin, cam = scene
    path = tmp_path / "run.rrd"
    path.write_bytes(b"previous recording")
    with pytest.raises(RuntimeError):
        with Recorder(path) as rec:
            rec.set_time(0.0)
            rec.log_state("idle", "detect", "")
            raise RuntimeError("controller crashed")
    assert path.read_bytes() == b"previous recording", "a failed run must not replace the old recording"
    assert [p.name for p in tmp_path.iterdir()] == ["run.rrd"]


def test_disabled_recorder_is_a_no_op(tmp_path, scene, monkeypatch):
    spec, start, twin, cam = scene
    monkeypatch.chdir(tmp_path)
    rec = Recorder()
    assert not rec.enabled
    rec.set_time(1.0)
    rec.log_frame(cam.grab(), cam.K_rgb, camera_pose(twin))
    rec.log_detections([])
    rec.log_arm(twin)
    rec.log_joints([0.0] * 7, None)
    rec.log_state("a", "b", "c")
    rec.close()
    rec.close()
    assert list(tmp_path.iterdir()) == []


def test_pinhole_rub_convention_matches_the_rendered_image(scene):
    """Project each block's top centre as the viewer does for a Pinhole with camera_xyz RUB
    (RUB -> RDF flips y and z, then K) from the MuJoCo camera pose: it lands on that block's
    colour in the rendered image. A wrong convention lands on the board or another block."""
    _, start, twin, cam = scene
    rgb = cam.render_rgb()
    T = camera_pose(twin)
    for b in start.layout.blocks:
        p_cam = T[:3, :3].T @ (b.top_centre_m - T[:3, 3])
        rdf = p_cam * [1.0, -1.0, -1.0]
        u, v, w = cam.K_rgb @ rdf
        px = rgb[int(round(v / w)), int(round(u / w))].astype(float)
        want = np.array(BLOCK_COLOURS[b.colour], dtype=float)
        nearest = min(BLOCK_COLOURS, key=lambda c: np.linalg.norm(px - BLOCK_COLOURS[c]))
        assert nearest == b.colour and np.linalg.norm(px - want) < 40, (b.colour, px)
    assert math.isclose(np.linalg.det(T[:3, :3]), 1.0, rel_tol=1e-9)
