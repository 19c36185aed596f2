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
    v = _rerun("rrd", "verify", "--check-footers=false", str(path))
    assert v.returncode == 0, v.stderr
    # Footerless: rerun keeps a footer's manifest in memory until close, growing with the run.
    assert "Missing RRD footer" in _rerun("rrd", "verify", str(path)).stderr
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


# --- the commands' recordings, read back with rerun's own reader ---------------------------
def _contents(path: Path) -> dict[str, tuple[set[str], set[str]]]:
    """entity -> (archetypes, timelines) of every chunk in the file, from `rerun rrd print -vv`
    (each chunk's header names its entity, its index columns and its components' archetypes)."""
    dump = _rerun("rrd", "print", "-vv", str(path))
    assert dump.returncode == 0, dump.stderr
    out: dict[str, tuple[set[str], set[str]]] = {}
    for block in dump.stdout.split("\nChunk(")[1:]:
        entity = block.split(" - ", 1)[1].split(" ", 1)[0].strip()
        arch, times = out.setdefault(entity, (set(), set()))
        arch.update(a.strip(" │┆") for a in _after(block, "archetype: "))
        times.update(t.strip(" │┆") for t in _after(block, "index_name: "))
    return out


def _after(text: str, key: str) -> list[str]:
    return [piece.split("┆")[0].split("│")[0].split()[0] for piece in text.split(key)[1:]]


#: What every command's recording holds: entity -> archetype, all on the sim_time timeline.
CAMERA = {
    "/world/kinect": "Transform3D", "/world/kinect/rgb": "Pinhole", "/world/kinect/rgb/image": "Image",
    "/world/kinect/rgb/depth": "DepthImage", "/kinect/ir_depth": "DepthImage", "/world/detections": "Boxes3D",
}
ARM = {"/world/arm/turntable": "Transform3D", "/world/arm/hand": "Transform3D", "/world/arm/skeleton": "LineStrips3D",
       "/world/arm/boxes": "Boxes3D", "/world/arm/cylinders": "Cylinders3D"}
JOINT_SERIES = {f"/joints/{j}/{k}": "Scalars" for j in JOINTS for k in ("planned", "measured")}
TEXT = {"/state": "TextLog", "/faults": "TextLog"}


def _check(path: Path, expected: dict[str, str]) -> dict[str, tuple[set[str], set[str]]]:
    assert _rerun("rrd", "verify", "--check-footers=false", str(path)).returncode == 0
    got = _contents(path)
    missing = sorted(set(expected) - set(got))
    assert not missing, missing
    for entity, archetype in expected.items():
        arch, times = got[entity]
        assert archetype in arch, (entity, arch)
        assert TIMELINE in times, (entity, times)
    return got


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed with rerun-sdk")
def test_rehearse_record_holds_every_entity(tmp_path):
    from rexarm_sim.cli import main

    path = tmp_path / "rehearse.rrd"
    assert main(["rehearse", str(ROOT / "tasks" / "pick_n_stack.toml"), "--seed", "3", "--record", str(path)]) == 0
    got = _check(path, CAMERA | ARM | JOINT_SERIES | TEXT | {"/score": "TextLog", "/score/ground_truth": "Scalars"})
    assert "SeriesLines" in got["/joints/base/planned"][0]  # styled: planned and measured differ in colour


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed with rerun-sdk")
def test_perceive_record_holds_camera_detections_and_arm(tmp_path):
    from rexarm_sim.cli import main

    path = tmp_path / "perceive.rrd"
    assert main(["perceive", "--layout", str(ROOT / "examples" / "stacks_layout.toml"), "--frames", "2", "--record", str(path)]) == 0
    _check(path, CAMERA | ARM)


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed with rerun-sdk")
@pytest.mark.parametrize("backend", [["--backend", "sim"], ["--backend", "hw", "--port", "virtual"]])
def test_execute_record_holds_joints_arm_states_and_fault_log(tmp_path, backend):
    from rexarm_sim.cli import main

    wf = tmp_path / "w.toml"
    wf.write_text('[settings]\nspeed_deg_s = 120\n\n[[waypoint]]\nname = "out"\nq_deg = [20, 10, 10, 0, 0, 0]\n\n'
                  '[[waypoint]]\nname = "back"\nq_deg = [0, 0, 0, 0, 0, 0]\n')
    path = tmp_path / "execute.rrd"
    assert main(["execute", str(wf), *backend, "--record", str(path)]) == 0
    _check(path, ARM | JOINT_SERIES | TEXT)
    dump = _rerun("rrd", "print", "-vvv", str(path)).stdout
    assert "out -> back: waypoint 2/2" in dump
    assert "fault log: backend " + backend[1] in dump


def test_fault_log_records_the_bridges_retries(tmp_path):
    """Dropped status packets on a virtual bus: each retry the bridge made is a faults line."""
    from rexarm_sim.arm.dynamixel import VIRTUAL, DynamixelArm
    from rexarm_sim.control.follow import follow
    from rexarm_sim.trajectory import plan_segment

    path = tmp_path / "hw.rrd"
    with DynamixelArm(VIRTUAL, faults="drop=0.1,seed=1") as arm, Recorder(path) as rec:
        rec.watch(arm)
        follow(arm, plan_segment(np.zeros(6), np.full(6, 0.2), 1.0))
        retries = arm.bridge.stats["retries"]
        assert arm.feedback.__name__ == "feedback" and "feedback" in vars(arm)
    assert "feedback" not in vars(arm), "close() puts the arm's own feedback back"
    assert retries > 0
    got = _check(path, JOINT_SERIES | {"/faults": "TextLog", "/world/arm/dh_6": "Transform3D"})
    assert "/world/arm/dh_0" in got
    lines = [ln for ln in _rerun("rrd", "print", "-vvv", str(path)).stdout.splitlines() if "[retry: " in ln]
    assert len(lines) == retries, "every retry is logged once"
    assert all("There is no status packet" in ln for ln in lines)


def test_calibration_camera_pose_is_the_twins_camera(scene):
    """perceive places the camera where the calibration says (OpenCV axes turned into MuJoCo's):
    for the twin's own calibration that is the MJCF camera, to a few mm and under a degree."""
    from rexarm_sim.perception import load_calibration
    from rexarm_sim.record import calibration_camera_pose
    from rexarm_sim.workcell import TWIN_CALIBRATION

    _, _, twin, _ = scene
    T_cal = calibration_camera_pose(load_calibration(TWIN_CALIBRATION))
    T_sim = camera_pose(twin)
    assert np.linalg.norm(T_cal[:3, 3] - T_sim[:3, 3]) < 0.01
    angle = math.degrees(math.acos(np.clip((np.trace(T_cal[:3, :3].T @ T_sim[:3, :3]) - 1) / 2, -1, 1)))
    assert angle < 1.0, angle
