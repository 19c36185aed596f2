"""The plant model: the nominal set is the MJCF's, every key reaches the compiled twin, and bad
plant files get one-line errors naming the key."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rexarm_sim import kinematics
from rexarm_sim.arm.sim import SimArm
from rexarm_sim.cli import main
from rexarm_sim.errors import FileFormatError
from rexarm_sim.plant import NOMINAL_PLANT_TOML, Plant, load_plant
from rexarm_sim.robot import JOINTS
from rexarm_sim.twin import Block, Twin, top_face_light_gain
from rexarm_sim.workcell import SCENE_XML


def _plant(doc: dict) -> Plant:
    return Plant.nominal().with_values(doc)


def test_the_nominal_plant_compiles_to_exactly_the_mjcf_model():
    raw = mujoco.MjSpec.from_file(str(SCENE_XML)).compile()
    twin = Twin()
    differ = [
        name
        for name in dir(raw)
        if isinstance(getattr(raw, name, None), np.ndarray)
        and not np.array_equal(getattr(raw, name), getattr(twin.model, name), equal_nan=True)
    ]
    assert differ == []


def test_the_nominal_file_gives_every_joint_and_key():
    p = load_plant(NOMINAL_PLANT_TOML)
    assert set(p.joints) == set(JOINTS)
    assert p == Plant.nominal().with_values({}, source="nominal")


def test_a_plant_written_and_read_back_is_the_same(tmp_path):
    p = _plant(
        {
            "joints": {"elbow": {"stiffness_scale": 1.23, "offset_deg": -0.7}},
            "camera": {"tilt_deg": [0.1, 0, 0]},
        }
    )
    path = tmp_path / "p.toml"
    path.write_text(p.dumps("a test plant"))
    q = load_plant(path)
    assert q.to_dict() == p.to_dict()
    assert q.differences() == {
        "joints": {"elbow": {"stiffness_scale": 1.23, "offset_deg": -0.7}},
        "camera": {"tilt_deg": [0.1, 0.0, 0.0]},
    }


def test_servo_scales_reach_the_compiled_actuators_and_joints():
    nominal = Twin().model
    p = _plant(
        {
            "joints": {
                "shoulder": {
                    "stiffness_scale": 1.3,
                    "damping_scale": 0.7,
                    "armature_scale": 2.0,
                    "friction_nm": 0.05,
                    "torque_scale": 0.8,
                }
            }
        }
    )
    twin = Twin(plant=p)
    m, a, j = twin.model, twin.model.actuator("shoulder").id, twin.model.joint("shoulder").id
    assert m.actuator_gainprm[a, 0] == pytest.approx(1.3 * nominal.actuator_gainprm[a, 0])
    assert m.actuator_biasprm[a, 1] == pytest.approx(1.3 * nominal.actuator_biasprm[a, 1])
    dof = m.jnt_dofadr[j]
    assert m.dof_damping[dof] == pytest.approx(0.7 * nominal.dof_damping[dof])
    assert m.dof_armature[dof] == pytest.approx(2.0 * nominal.dof_armature[dof])
    assert m.dof_frictionloss[dof] == pytest.approx(0.05)
    assert twin.stall_torque_nm[1] == pytest.approx(0.8 * 2.5)
    arm = SimArm(twin)  # torque limit 0.5 of a weaker servo
    assert m.actuator_forcerange[a, 1] == pytest.approx(0.5 * 0.8 * 2.5, rel=2e-3)
    arm.close()


def test_horn_offsets_turn_the_true_links_but_not_the_readings():
    offsets = {"shoulder": 1.0, "elbow": -1.5, "wrist2": 0.5}
    twin = Twin(plant=_plant({"joints": {j: {"offset_deg": d} for j, d in offsets.items()}}))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 7)
        twin.set_joint_positions(q)
        assert np.allclose(twin.joint_positions(), q)  # the encoders read what was set
        q_true = q[:6].copy()
        for j, d in offsets.items():
            q_true[JOINTS.index(j)] += math.radians(d)
        assert np.allclose(twin.tcp_pose(), kinematics.fk(q_true), atol=1e-9)
        assert not np.allclose(twin.tcp_pose()[:3, 3], kinematics.fk(q[:6])[:3, 3], atol=1e-4)


def test_a_gripper_offset_moves_the_boards_with_the_true_horn_angle():
    nominal, offset = Twin(), Twin(plant=_plant({"joints": {"gripper": {"offset_deg": 10.0}}}))
    for t in (nominal, offset):
        t.set_joint_positions([0, 0, 0, 0, 0, 0, 1.0])
        t.step(300)
    left = lambda t: t.data.qpos[t.model.jnt_qposadr[t.model.joint("board_left").id]]  # noqa: E731
    assert left(offset) - left(nominal) == pytest.approx(0.012 / math.pi * math.radians(10.0), abs=2e-4)


def test_backlash_lets_a_link_hang_within_its_play_under_gravity():
    play = 2.0
    twin = Twin(plant=_plant({"joints": {"elbow": {"backlash_deg": play}}}))
    assert twin.model.joint("elbow_play").range == pytest.approx(np.radians([-play / 2, play / 2]))
    arm = SimArm(twin)
    arm.set_positions(np.radians([0, 0, 80, 0, 0, 0]))  # forearm out sideways: gravity loads the elbow
    arm.wait(1.5)
    adr = twin.model.jnt_qposadr[twin.model.joint("elbow_play").id]
    hang = math.degrees(twin.data.qpos[adr])
    assert 0.8 * play / 2 < abs(hang) <= play / 2 + 0.05
    assert twin.warnings() == {}
    twin.reset()  # the keyframe got the play joint's entry
    assert twin.data.qpos[adr] == 0.0
    arm.close()


def test_bus_latency_delays_when_a_goal_starts_to_move_the_joint():
    def start_time(latency_ms: float) -> float:
        twin = Twin(plant=_plant({"bus": {"latency_ms": latency_ms}}))
        arm = SimArm(twin)
        arm.set_speeds(np.full(7, 2.0))
        t0 = arm.now()
        arm.set_positions(np.radians([20, 0, 0, 0, 0, 0]))
        for _ in range(100):
            arm.wait(0.001)
            if arm.goals()[0] > 0.1 and abs(twin.joint_positions()[0]) > 1e-4:
                break
        arm.close()
        return arm.now() - t0

    assert start_time(12.0) - start_time(0.0) == pytest.approx(0.012, abs=0.0025)


def test_block_board_link_and_camera_keys_reach_the_model():
    p = _plant(
        {
            "blocks": {"friction": 0.45, "mass_scale": 1.1},
            "board": {"friction": 0.3},
            "links": {"mass_scale": 1.2},
            "camera": {"offset_mm": [3, -2, 1], "tilt_deg": [0.5, 0, 0]},
        }
    )
    nominal = Twin(blocks=[Block("b", (0.15, 0.0, 0.0))])
    twin = Twin(blocks=[Block("b", (0.15, 0.0, 0.0))], plant=p)
    m = twin.model
    g = m.geom("b").id
    assert m.geom_friction[g, 0] == 0.45
    assert m.body_mass[m.body("b").id] == pytest.approx(1.1 * nominal.model.body_mass[m.body("b").id])
    assert m.geom_friction[m.geom("work_board").id, 0] == 0.3
    assert m.body_mass[m.body("upper_arm").id] == pytest.approx(
        1.2 * nominal.model.body_mass[m.body("upper_arm").id]
    )
    cam = m.camera("kinect_rgb").id
    assert twin.data.cam_xpos[cam] - nominal.data.cam_xpos[cam] == pytest.approx(
        [0.003, -0.002, 0.001], abs=1e-9
    )
    axis = twin.data.cam_xmat[cam].reshape(3, 3)[:, 2] @ nominal.data.cam_xmat[cam].reshape(3, 3)[:, 2]
    assert math.degrees(math.acos(min(1.0, axis))) == pytest.approx(0.5, abs=1e-6)


def test_block_size_tint_lighting_and_depth_noise_keys_reach_the_twin_and_its_camera():
    from rexarm_sim.camera.sim import SimKinect
    from rexarm_sim.workcell import BLOCK_SIZE_M

    blocks = [Block("b", (0.15, 0.0, 0.0)), Block("top", (0.15, 0.0, BLOCK_SIZE_M))]
    p = _plant({"blocks": {"size_delta_mm": 0.3, "tint_rgb": [10, -10, 5]}, "lighting": {"scale": 1.2}})
    nominal, twin = Twin(blocks=blocks), Twin(blocks=blocks, plant=p)
    m, n = twin.model, nominal.model
    assert m.geom_size[m.geom("b").id] == pytest.approx([(BLOCK_SIZE_M + 3e-4) / 2] * 3, abs=1e-12)
    assert m.body_pos[m.body("top").id][2] == pytest.approx(1.5 * (BLOCK_SIZE_M + 3e-4), abs=1e-12)
    assert m.light_diffuse == pytest.approx(1.2 * n.light_diffuse)
    assert m.vis.headlight.ambient == pytest.approx(1.2 * n.vis.headlight.ambient)
    # the tint is an RGB offset of the colour the blocks render at under the nominal lights
    gain = top_face_light_gain(n)
    dr = m.mat_rgba[m.material("block_red").id, :3] - n.mat_rgba[n.material("block_red").id, :3]
    assert dr * 255 * gain == pytest.approx([10, -10, 5], abs=1e-4)

    def depth_spread(scale: float) -> float:
        t = Twin(blocks=blocks, plant=_plant({"camera": {"depth_noise_scale": scale}}))
        with SimKinect(t, seed=1) as noisy, SimKinect(t, noise=False) as ideal:
            return float(np.std(noisy.grab().depth_raw.astype(float) - ideal.grab().depth_raw))

    assert depth_spread(0.0) == 0.0
    assert depth_spread(3.0) > 2.0 * depth_spread(1.0)


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "[joints.shoulder]\ndamping_scale = -1\n",
            "plant.toml:2: joints.shoulder.damping_scale must be > 0",
        ),
        (
            "[joints.shoulder]\nstiffness_scale = 0\n",
            "plant.toml:2: joints.shoulder.stiffness_scale must be > 0",
        ),
        ("[joints.elbow]\nfriction_nm = -0.1\n", "plant.toml:2: joints.elbow.friction_nm must be >= 0"),
        (
            "[joints.elbow]\nstifness_scale = 1.1\n",
            "plant.toml:2: unknown key 'stifness_scale' in [joints.elbow] (accepted: ",
        ),
        ("[joints.knee]\noffset_deg = 1\n", "unknown joint 'knee' in [joints] (accepted: base, shoulder"),
        ('[blocks]\nfriction = "high"\n', "plant.toml:2: blocks.friction must be a number"),
        ("[camera]\noffset_mm = [1, 2]\n", "plant.toml:2: camera.offset_mm must be a list of 3 numbers"),
        ("[wheels]\nfriction = 1\n", "unknown table 'wheels' (accepted: joints, links"),
        ("[joints.gripper]\nbacklash_deg = 1\n", "joints.gripper.backlash_deg is not modelled"),
        ("[bus]\nlatency_ms = nan\n", "plant.toml:2: bus.latency_ms must be a number"),
        ("[lighting]\nscale = 0\n", "plant.toml:2: lighting.scale must be > 0"),
        ("[blocks]\ntint_rgb = [1, 2]\n", "plant.toml:2: blocks.tint_rgb must be a list of 3 numbers"),
        ("[joints]\nshoulder = 3\n", "joints.shoulder must be a table"),
        ("[blocks\nfriction = 1\n", "plant.toml: not valid TOML"),
    ],
)
def test_bad_plant_files_get_one_line_naming_the_key(tmp_path, text, message):
    path = tmp_path / "plant.toml"
    path.write_text(text)
    with pytest.raises(FileFormatError) as e:
        load_plant(path)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_the_cli_rejects_a_bad_plant_with_one_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / "plant.toml"
    path.write_text("[links]\nmass_scale = -2\n")
    assert main(["execute", "examples/course_waypoints.toml", "--plant", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "links.mass_scale must be > 0" in err


def test_execute_with_a_plant_runs_on_an_arm_that_differs_from_nominal(tmp_path, capsys):
    path = tmp_path / "plant.toml"
    path.write_text("[joints.shoulder]\nstiffness_scale = 0.7\n[joints.elbow]\nstiffness_scale = 0.7\n")
    out = {}
    for name, extra in (("nominal", []), ("soft", ["--plant", str(path)])):
        assert (
            main(
                [
                    "execute",
                    "examples/course_waypoints.toml",
                    "--json",
                    str(tmp_path / f"{name}.json"),
                    *extra,
                ]
            )
            == 0
        )
        out[name] = capsys.readouterr().out
    assert "plant: " in out["soft"] and "2 parameters off nominal" in out["soft"]
    import json

    soft = json.loads((tmp_path / "soft.json").read_text())
    nominal = json.loads((tmp_path / "nominal.json").read_text())
    key = next(k for k in soft if isinstance(soft[k], dict) and "shoulder" in soft[k])
    assert soft[key]["shoulder"] != nominal[key]["shoulder"]
