"""`rexarm sysid shadow`: a twin driven alongside the arm (the virtual bus on a stand-in twin)
agrees with it when its model is the stand-in's plant, diverges when it is not, and the alarm
stops the arm with torque off on a stalled or blocked joint."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from rexarm_sim.arm import make_arm
from rexarm_sim.arm.base import RESOLUTION_RAD, Arm
from rexarm_sim.arm.sim import SimArm
from rexarm_sim.cli import main
from rexarm_sim.control import execute_waypoints
from rexarm_sim.kinematics import fk
from rexarm_sim.plant import Plant
from rexarm_sim.robot import ARM_JOINTS, JOINTS
from rexarm_sim.sysid.shadow import TCP_FK, TCP_TRUTH, ShadowAlarm, ShadowedArm
from rexarm_sim.twin import Twin
from rexarm_sim.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[1]
RERUN = Path(sys.executable).parent / "rerun"

#: Out and back with shoulder, elbow and wrist2 under gravity load: 4.5 s of simulated time.
WAYPOINTS = """[settings]
speed_deg_s = 90
pause_s = 0

[[waypoint]]
q_deg = [40, 45, 50, 10, 60, 20]

[[waypoint]]
q_deg = [0, 0, 0, 0, 0, 0]
"""
#: A stand-in unlike the nominal model: softer shoulder servo, stickier elbow, heavier links.
DIFFERENT = """[joints.shoulder]
stiffness_scale = 0.6
[joints.elbow]
friction_nm = 0.1
[links]
mass_scale = 1.3
"""


@pytest.fixture()
def files(tmp_path):
    wp, plant = tmp_path / "wp.toml", tmp_path / "plant.toml"
    wp.write_text(WAYPOINTS)
    plant.write_text(DIFFERENT)
    return wp, plant


def _shadow(tmp_path, *args: str) -> dict:
    out = tmp_path / "shadow.json"
    assert main(["sysid", "shadow", "--port", "virtual", "--json", str(out), *args]) == 0
    return json.loads(out.read_text())


def test_a_model_equal_to_the_stand_in_diverges_only_by_encoder_rounding(tmp_path, files, capsys):
    wp, plant = files
    doc = _shadow(tmp_path, str(wp), "--plant", str(plant), "--model", str(plant))
    text = capsys.readouterr().out
    assert text.splitlines()[1].startswith("backend: hw (dynamixel-sdk")
    assert f"tcp: {TCP_TRUTH}" in text and doc["tcp_source"] == TCP_TRUTH
    assert doc["cycles"] > 100  # a comparison every 20 ms cycle
    for j, res in zip(JOINTS, np.degrees(RESOLUTION_RAD)):
        assert doc["joints"][j]["max_deg"] <= 0.5 * res + 1e-6, j  # half an encoder tick
    assert doc["tcp_max_mm"] < 1e-6


def test_a_model_unlike_the_stand_in_diverges_clearly_and_records_both(tmp_path, files):
    wp, plant = files
    rrd = tmp_path / "shadow.rrd"
    doc = _shadow(tmp_path, str(wp), "--plant", str(plant), "--record", str(rrd))
    assert doc["model"] == "nominal"
    assert doc["tcp_rms_mm"] > 2.0 and doc["tcp_max_mm"] > 4.0
    assert doc["joints"]["shoulder"]["rms_deg"] > 0.5
    if RERUN.exists():
        dump = subprocess.run([str(RERUN), "rrd", "print", "-vv", str(rrd)], capture_output=True, text=True,
                              timeout=60, check=True)
        for entity in ("/world/arm/hand", "/world/shadow/hand", "/joints/shoulder/shadow", "/shadow/tcp"):
            assert f" - {entity} " in dump.stdout, entity


def test_alarm_on_a_stalled_servo_is_one_line_naming_the_joint(tmp_path, files, capsys):
    wp, plant = files
    plant.write_text("[joints.shoulder]\ntorque_scale = 0.15\n")  # cannot lift the arm
    out = tmp_path / "r.json"
    assert main(["sysid", "shadow", str(wp), "--port", "virtual", "--plant", str(plant),
                 "--alarm-deg", "4", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert re.fullmatch(r"rexarm sysid: error: shadow alarm: shoulder diverged (\d+\.\d+) deg from its twin "
                        r"\(limit 4 deg\) at t = \d+\.\d+ s; torque off", err[0]), err[0]
    assert float(re.search(r"diverged (\S+)", err[0]).group(1)) > 4
    assert not out.exists()


def _block_elbow(spec: mujoco.MjSpec) -> None:
    """A stand-in whose elbow is jammed at 0 (a joint equality holding it there)."""
    spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="elbow", data=np.zeros(12))


def test_alarm_releases_every_servo_on_a_blocked_joint(files):
    wp, _ = files
    arm = make_arm("hw", port="virtual", twin=Twin(extras=[_block_elbow]))
    shadowed = ShadowedArm(arm, alarm_deg=5.0)
    try:
        with pytest.raises(ShadowAlarm) as e:
            execute_waypoints(shadowed, load_waypoints(wp))
        assert e.value.joint == "elbow" and e.value.divergence_deg > 5.0
        assert not arm.bus.motors.enabled.any()  # released by the alarm itself, before close
        assert shadowed.divergence.t_s[-1] == e.value.t_s  # no cycle ran past the alarm
    finally:
        shadowed.close()


class _NoTwin(Arm):
    """An arm with nothing behind it to read the tcp from, as on a real bus (a SimArm inside)."""

    backend = "test"

    def __init__(self, inner: SimArm) -> None:
        self._inner = inner

    def _write_goals(self, idx, q_rad):
        self._inner._write_goals(idx, q_rad)

    def _write_speeds(self, idx, speed_rad_s):
        self._inner._write_speeds(idx, speed_rad_s)

    def _write_torque_limits(self, idx, fraction):
        self._inner._write_torque_limits(idx, fraction)

    def _write_torque_enable(self, enabled):
        self._inner._write_torque_enable(enabled)

    def feedback(self):
        return self._inner.feedback()

    def now(self) -> float:
        return self._inner.now()

    def _wait(self, duration_s: float) -> None:
        self._inner.wait(duration_s)


def test_without_a_twin_behind_the_arm_the_tcp_is_the_models_fk_of_the_readings(files):
    wp, _ = files
    stand_in = Plant.nominal().with_values({"joints": {"shoulder": {"stiffness_scale": 0.6}}})
    with ShadowedArm(_NoTwin(SimArm(Twin(plant=stand_in)))) as shadowed:
        assert shadowed.tcp_source == TCP_FK
        execute_waypoints(shadowed, load_waypoints(wp))
    dv = shadowed.divergence
    for k in range(0, len(dv.t_s), 25):  # the nominal model's kinematics are the DH table's
        assert np.allclose(dv.arm_tcp_m[k], fk(dv.arm_rad[k][: len(ARM_JOINTS)])[:3, 3], atol=1e-6)
        assert np.allclose(dv.shadow_tcp_m[k], fk(dv.shadow_rad[k][: len(ARM_JOINTS)])[:3, 3], atol=1e-6)
    assert dv.as_dict()["tcp_max_mm"] > 1.0


BAD = {
    "alarm not positive": (["--alarm-deg", "-1"], r"--alarm-deg must be a number > 0, got -1"),
    "bad model file": (["--model", "MODEL"], r"MODEL.*unknown table 'joint'"),
    "plant on a real port": (["--plant", "MODEL", "--port", "/dev/ttyUSB9"],
                             r"--plant sets the simulated world's physics"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_exit_2(tmp_path, files, capsys, case):
    wp, _ = files
    model = tmp_path / "model.toml"
    model.write_text("[joint.elbow]\nstiffness_scale = 2\n" if case == "bad model file" else "")
    extra, pattern = BAD[case]
    extra = [str(model) if a == "MODEL" else a for a in extra]
    port = [] if "--port" in extra else ["--port", "virtual"]
    assert main(["sysid", "shadow", str(wp), *port, *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert re.search(pattern.replace("MODEL", re.escape(str(model))), err[0]), err[0]
