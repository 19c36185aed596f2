"""Randomised plants: the default ranges, draws as a pure function of (ranges, seed), SPEC
overrides and their errors, the draw reproducing a run through --plant, and the speed setting."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import tomli_w

from rexarm_sim.cli import main
from rexarm_sim.errors import FileFormatError
from rexarm_sim.plant import Plant
from rexarm_sim.randomize import DEFAULT_RANDOMIZE_TOML, load_randomization, parse_spec, plant_key_value
from rexarm_sim.robot import JOINTS

#: The issue's minimum: each key the default must draw.
REQUIRED = ["blocks.friction", "board.friction", "blocks.mass_scale", "blocks.size_delta_mm", "blocks.tint_rgb",
            "bus.latency_ms", "camera.offset_mm", "camera.tilt_deg", "camera.depth_noise_scale", "lighting.scale",
            *(f"joints.{j}.{k}" for j in JOINTS for k in ("stiffness_scale", "damping_scale", "offset_deg")),
            *(f"joints.{j}.backlash_deg" for j in JOINTS if j != "gripper")]

QUIT = '''
def quit_early(arm, camera, task):
    arm.wait(0.1)
    camera.grab()
    raise RuntimeError(f"gave up at speed {task.speed_scale:g}")
'''


def test_the_default_draws_every_required_key_with_a_reason_around_its_nominal_value():
    r = load_randomization(DEFAULT_RANDOMIZE_TOML)
    assert r.name == "default" and sorted(set(REQUIRED) - set(r.ranges)) == []
    for key, rng in r.ranges.items():
        nominal = np.atleast_1d(plant_key_value(key))
        assert len(rng.reason) > 20, key
        assert (rng.low <= nominal).all() and (nominal <= rng.high).all() and rng.low < rng.high, key


def test_a_draw_is_a_pure_function_of_ranges_and_seed_and_stays_in_its_ranges():
    r = parse_spec("default")
    a, b, c = r.draw(3), parse_spec("default").draw(3), r.draw(4)
    assert a == b and a != c
    for seed in range(20):
        for key, v in r.values(seed).items():
            assert (r.ranges[key].low <= np.array(v)).all() and (np.array(v) <= r.ranges[key].high).all()
    assert a.joints["gripper"].backlash_deg == 0.0  # joints.all skips the key the gripper does not model


def test_overriding_one_range_leaves_every_other_key_drawn_as_before():
    base, over = parse_spec("default").values(7), parse_spec("default,blocks.friction=0.3:0.35").values(7)
    assert 0.3 <= over.pop("blocks.friction") <= 0.35 and base.pop("blocks.friction") >= 0.48
    assert over == base
    fixed = parse_spec("none,joints.all.offset_deg=0.5,camera.offset_mm=1").draw(0, base=Plant.nominal())
    assert [fixed.joints[j].offset_deg for j in JOINTS] == [0.5] * len(JOINTS)
    assert fixed.camera.offset_mm == (1.0, 1.0, 1.0) and fixed.blocks == Plant.nominal().blocks


@pytest.mark.parametrize(
    "spec, message",
    [
        ("blocks.frction=0.4:0.7", ("--randomize item 'blocks.frction=0.4:0.7': unknown plant key 'blocks.frction': "
                                    "no 'frction' (accepted: friction, mass_scale, size_delta_mm, tint_rgb)")),
        ("joints.knee.offset_deg=1", "no 'knee' (accepted: base, shoulder, elbow, wrist1, wrist2, wrist3, gripper, all)"),
        ("blocks.friction=0:0.5", "range of blocks.friction must be > 0 and <= 5, got 0"),
        ("blocks.friction=0.7:0.4", "blocks.friction low 0.7 is above high 0.4 (accepted: low <= high)"),
        ("blocks.friction=a:b", "'a' is not a number (accepted: KEY=LO:HI or KEY=VALUE"),
        ("default,none", "--randomize item 'none': expected KEY=LO:HI or KEY=VALUE"),
        ("nowhere.toml", "--randomize 'nowhere.toml': no such randomization file"),
        ("joints.gripper.backlash_deg=0:1", "joints.gripper.backlash_deg is not modelled"),
        ("blocks=1", "'blocks' is a table of the plant, not a key"),
        ("default,,", "an empty item"),
    ],
)
def test_a_bad_spec_is_one_line_naming_what_was_wrong(spec, message):
    with pytest.raises(FileFormatError) as e:
        parse_spec(spec)
    assert message in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[blocks.friction]\nlow = 0.5\nhigh = 0.7\n", "r.toml:1: [blocks.friction] lacks 'reason'"),
        ("[blocks.friction]\nlow = 0.5\nhigh = 0.7\nreason = ' '\n", "[blocks.friction] reason must say why"),
        ("[blocks]\nfriction = 0.5\n", "r.toml:2: blocks.friction must be a table of low, high and reason"),
        ("[blocks.friction]\nlow = 0.5\nhigh = 0.7\nreason = 'x'\nmode = 'normal'\n", "has unknown key 'mode'"),
    ],
)
def test_a_bad_randomization_file_is_one_line_with_its_line(tmp_path, text, message):
    (tmp_path / "r.toml").write_text(text)
    with pytest.raises(FileFormatError) as e:
        load_randomization(tmp_path / "r.toml")
    assert message in str(e.value) and "\n" not in str(e.value)


def test_a_randomized_runs_plant_rerun_with_plant_gives_the_same_score_and_sim_time(tmp_path):
    drawn, again, plant = tmp_path / "drawn.json", tmp_path / "again.json", tmp_path / "plant.toml"
    task = "tasks/pick_n_stack.toml"
    assert main(["rehearse", task, "--seed", "2", "--randomize", "--json", str(drawn)]) == 0
    run = json.loads(drawn.read_text())["runs"][0]
    assert run["plant"] == parse_spec("default").draw(2).to_dict()
    plant.write_text(tomli_w.dumps(run["plant"]))
    assert main(["rehearse", task, "--seed", "2", "--plant", str(plant), "--json", str(again)]) == 0
    rerun = json.loads(again.read_text())["runs"][0]
    assert (rerun["score"], rerun["sim_time_s"], rerun["breakdown"]) == (run["score"], run["sim_time_s"], run["breakdown"])


def test_a_failed_randomized_run_names_its_draw_and_the_controller_gets_the_speed(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "quit.py").write_text(QUIT)
    task = str(__import__("pathlib").Path(__file__).resolve().parents[1] / "tasks" / "pick_n_stack.toml")
    argv = ["rehearse", task, "--randomize", "default,bus.latency_ms=5", "--controller", "quit.py:quit_early"]
    assert main(argv + ["--speed", "1.5"]) == 1
    out = capsys.readouterr().out
    assert "gave up at speed 1.5" in out and "[plant default,bus.latency_ms=5 seed 0: joints stiffness_scale=" in out
    assert "; bus latency_ms=5;" in out
    assert main(argv + ["--speed", "0"]) == 2
    assert "--speed must be 0.1-3" in capsys.readouterr().err


def test_the_speed_setting_scales_the_built_in_moves():
    from rexarm_sim.arm.sim import SimArm
    from rexarm_sim.control.pace import speed
    from rexarm_sim.control.skills import go_home
    from rexarm_sim.planning.pick_place import HOME_Q
    from rexarm_sim.twin import Twin

    def time_home(scale: float) -> float:
        with SimArm(Twin()) as arm:
            q = HOME_Q + np.radians([60, 30, -40, 20, 30, 0])
            arm.twin.set_joint_positions(np.r_[q, 0.0])
            t0 = arm.now()
            with speed(scale):
                go_home(arm, q)
            return arm.now() - t0

    one, two = time_home(1.0), time_home(2.0)
    assert two == pytest.approx(one / 2, rel=0.1) and not math.isclose(one, two)
