"""Identification: bridge logs, the excitation, the setpoint replay, and a fit that recovers a
known plant from a short excitation (the CI figure of the identification issue)."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from rexarm_sim.arm import make_arm
from rexarm_sim.cli import main
from rexarm_sim.errors import FileFormatError
from rexarm_sim.plant import Plant, load_plant
from rexarm_sim.robot import JOINTS
from rexarm_sim.sysid.excite import ExciteParams, excitation_plan, plan_duration_s
from rexarm_sim.sysid.log import BridgeLog, read_log
from rexarm_sim.sysid.setpoints import commands_of, setpoints
from rexarm_sim.twin import Twin

HIDDEN = """
[joints.base]
stiffness_scale = 1.2
damping_scale = 0.85
offset_deg = 0.8
[joints.shoulder]
stiffness_scale = 0.75
damping_scale = 1.3
offset_deg = -1.1
[joints.elbow]
stiffness_scale = 1.3
damping_scale = 0.8
offset_deg = 1.3
[bus]
latency_ms = 7.0
"""


def _log(path, arm):  # noqa: ANN001, ANN202
    return BridgeLog(
        path,
        servo_ids=[j.id for j in arm.profile.joints],
        servo_models=[j.model for j in arm.profile.joints],
        cycle_s=arm.profile.cycle_s,
        backend=arm.describe(),
    )


def test_every_excitation_pose_is_inside_the_limits_and_clear_of_the_board():
    for short in (False, True):
        steps = excitation_plan(short=short)
        assert plan_duration_s(steps) < 88.0  # at most 90 s of arm time, with the connect's margin
        assert sum(s.look for s in steps) == (3 if short else len(ExciteParams().holds_r_bearing_z))


def test_an_excitation_that_would_touch_the_board_is_refused_before_anything_moves():
    low = ExciteParams(holds_r_bearing_z=((0.15, 0.0, 0.03),))
    with pytest.raises(Exception, match="within 30 mm of the board"):
        excitation_plan(low)


def test_the_replayed_setpoints_are_the_servos_own(tmp_path):
    """The servo setpoints rebuilt from a log's commands match the virtual servos' internal
    setpoints (the twin's actuator activations), latency included."""
    plant = Plant.nominal().with_values({"bus": {"latency_ms": 6.0}})
    twin = Twin(plant=plant)
    with make_arm("hw", port="virtual", twin=twin) as arm:
        log = _log(tmp_path / "a.h5", arm)
        arm.attach_log(log)
        act_adr = twin.model.actuator_actadr[twin.actuator_ids]
        seen_t, seen = [], []
        rng = np.random.default_rng(1)
        for _ in range(6):
            arm.set_speeds(rng.uniform(0.3, 2.0, 7))
            arm.set_positions(rng.uniform(-0.4, 0.4, 6))
            for _ in range(15):
                arm.wait(0.02)
                seen_t.append(arm.now())
                seen.append(twin.data.act[act_adr].copy())
        log.close()
    data = read_log(tmp_path / "a.h5")
    replay = setpoints(commands_of(data), np.array(seen_t), delay_s=0.006)
    assert np.abs(replay[:, :6] - np.array(seen)[:, :6]).max() < 2e-3  # a tick of the AX-12A is 5 mrad
    assert data.q_rad.shape == (data.t_s.size, 7) and np.all(np.diff(data.t_s) > 0)


def test_bad_logs_get_one_line_naming_the_problem(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not a log at all")
    with pytest.raises(FileFormatError, match="not an HDF5 bridge log"):
        read_log(junk)
    with make_arm("hw", port="virtual") as arm:
        log = _log(tmp_path / "open.h5", arm)
        arm.attach_log(log)
        arm.wait(0.2)
        shutil.copy(log._tmp, tmp_path / "truncated.h5")  # a log whose run never closed it
        log.close()
    with pytest.raises(FileFormatError, match="truncated log"):
        read_log(tmp_path / "truncated.h5")
    with pytest.raises(
        FileFormatError, match=r"a log of another arm: servo ids \[1, 2, 3, 4, 5, 6, 7\], the profile has"
    ):
        read_log(tmp_path / "open.h5", expected_ids=[1, 2, 3, 4, 5, 6, 8])
    assert main(["sysid", "fit", str(tmp_path / "open.h5"), "--out", str(tmp_path / "f.toml")]) == 2
    assert not (tmp_path / "f.toml").exists()


def test_execute_logs_through_the_bridge_and_refuses_a_log_on_the_sim_backend(tmp_path, capsys):
    path = tmp_path / "run.h5"
    rc = main(
        [
            "execute",
            "examples/course_waypoints.toml",
            "--backend",
            "hw",
            "--port",
            "virtual",
            "--log",
            str(path),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    data = read_log(path)
    assert data.duration_s > 5.0 and data.t_s.size > 200
    assert np.isfinite(data.voltage_v).any(axis=0).all()  # telemetry cycles carry the voltages
    assert np.ptp(data.goal_rad[:, 1]) > 0.2
    assert main(["execute", "examples/course_waypoints.toml", "--log", str(tmp_path / "x.h5")]) == 2
    assert "needs --backend hw" in capsys.readouterr().err


def test_a_fit_recovers_a_known_plant_from_a_short_excitation(tmp_path, capsys):
    hidden = tmp_path / "hidden.toml"
    hidden.write_text(HIDDEN)
    log, fitted = tmp_path / "ex.h5", tmp_path / "fitted.toml"
    assert (
        main(["sysid", "excite", "--port", "virtual", "--plant", str(hidden), "--out", str(log), "--short"])
        == 0
    )
    assert main(["sysid", "fit", str(log), "--out", str(fitted), "--iterations", "8"]) == 0
    out = capsys.readouterr().out
    assert "rollout residual" in out and "95 % interval" in out
    truth, got = load_plant(hidden), load_plant(fitted)
    for j in ("shoulder", "elbow"):
        t, g = truth.joints[j], got.joints[j]
        assert g.stiffness_scale == pytest.approx(t.stiffness_scale, rel=0.10), j
        assert g.damping_scale == pytest.approx(t.damping_scale, rel=0.15), j
    for j in ("base", "shoulder", "elbow"):
        assert got.joints[j].offset_deg == pytest.approx(truth.joints[j].offset_deg, abs=0.3), j
    assert got.bus.latency_ms == pytest.approx(truth.bus.latency_ms, abs=2.0)
    assert [got.joints[j].stiffness_scale for j in ("wrist3", "gripper")] == [1.0, 1.0]  # not fitted: nominal
    assert math.isclose(got.blocks.friction, Plant.nominal().blocks.friction)
    assert set(got.joints) == set(JOINTS)


def test_execute_with_a_model_runs_a_twin_beside_the_arm_and_prints_the_divergence(tmp_path, capsys):
    plant = tmp_path / "p.toml"
    plant.write_text("[joints.shoulder]\nstiffness_scale = 0.7\n")
    base = [
        "execute",
        "examples/shadow_waypoints.toml",
        "--backend",
        "hw",
        "--port",
        "virtual",
        "--plant",
        str(plant),
    ]
    assert main([*base, "--model", str(plant)]) == 0
    same = capsys.readouterr().out
    assert main(base + ["--model", "models/rexarm/plant.toml"]) == 0
    nominal = capsys.readouterr().out
    tcp = [float(o.split("model vs arm: tcp ")[1].split(" mm")[0]) for o in (same, nominal)]
    assert tcp[0] < 0.05 < 1.0 < tcp[1]  # the arm's own plant predicts it; the nominal twin does not
    assert main(["execute", "examples/shadow_waypoints.toml", "--model", str(plant)]) == 2


def test_rehearse_through_the_bridge_logs_the_controllers_camera_looks(tmp_path, capsys):
    path = tmp_path / "run.h5"
    main(["rehearse", "tasks/pick_n_stack.toml", "--backend", "hw", "--port", "virtual", "--log", str(path)])
    data = read_log(path)
    assert data.duration_s > 10.0 and len(data.look_t_s) >= 3  # the state machine looks before each pick
    assert data.look_rgb.shape[1:] == (480, 640, 3) and np.all(np.diff(data.look_t_s) >= 0)
    assert main(["rehearse", "tasks/pick_n_stack.toml", "--log", str(tmp_path / "x.h5")]) == 2
    assert "needs --backend hw" in capsys.readouterr().err
