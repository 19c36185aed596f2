"""Plug-in controllers: NAME(arm, camera, task) from a file or a module, run and scored like the
built-in; what happens when one raises, overruns or cannot be loaded; the worked example."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.cli import main
from rexarm_sim.control.state_machine import State
from rexarm_sim.errors import ControllerError
from rexarm_sim.rehearsal.controller import BUILTIN, load_controller
from rexarm_sim.rehearsal.run import rehearse, run_episode
from rexarm_sim.rehearsal.spec import load_task

ROOT = Path(__file__).resolve().parents[1]
PICK_N_STACK = ROOT / "tasks" / "pick_n_stack.toml"
EXAMPLE = f"{ROOT / 'examples' / 'controller' / 'pick_n_stack.py'}:control"

PLUGINS = '''
import numpy as np

seen = {}

def wave(arm, camera, task):
    """Moves the base, looks once, returns: the run ends where it stands."""
    seen["arm"], seen["camera"], seen["task"] = arm, camera, task
    arm.set_positions([0.3, 0, 0, 0, 0, 0])
    arm.wait(1.0)
    camera.grab()

def crash(arm, camera, task):
    arm.wait(0.2)
    helper()

def helper():
    raise ValueError("gripper plan went wrong")

def stubborn(arm, camera, task):
    while True:
        try:
            arm.set_positions([0.2, 0, 0, 0, 0, 0])
            arm.wait(1.0)
        except Exception:
            pass

not_callable = 42

def two_args(arm, camera):
    pass
'''


@pytest.fixture
def plugins(tmp_path):
    path = tmp_path / "plugins.py"
    path.write_text(PLUGINS)
    return path


def test_a_controller_from_a_file_gets_the_arm_camera_and_briefing_but_not_the_twin(plugins):
    ctrl = load_controller(f"{plugins}:wave")
    spec = load_task(PICK_N_STACK)
    r = rehearse(spec, 0, controller=ctrl)
    assert r.episode.outcome.state is State.DONE and r.episode.outcome.reason == "returned"
    assert not r.score.success and r.score.breakdown["pick"] == 0  # nothing moved: scored as it stands
    seen = sys.modules[ctrl.fn.__module__].seen
    arm, camera, task = seen["arm"], seen["camera"], seen["task"]
    assert not hasattr(arm, "twin") and not hasattr(camera, "twin")
    assert task.event == "pick_n_stack" and task.time_limit_s == spec.time_limit_s and task.name == spec.name
    assert task.calibration.K.shape == (3, 3)
    assert np.isclose(arm.feedback().positions_rad[0], 0.3, atol=0.01)  # it did move
    # the camera scorer saw the controller's look and the referee's last one
    assert len(r.episode.log.observations) == 2 and len(r.episode.log.observations[0].blocks) == 3


def test_a_controller_that_raises_fails_the_run_with_its_message_and_line(plugins):
    r = rehearse(load_task(PICK_N_STACK), 0, controller=f"{plugins}:crash")
    assert r.episode.outcome.state is State.FAILED
    line = PLUGINS.splitlines().index('    raise ValueError("gripper plan went wrong")') + 1
    assert r.episode.log.failure == f"ValueError: gripper plan went wrong ({plugins}:{line})"
    assert np.all(r.episode.twin.model.actuator_forcerange == 0.0)  # torque released


def test_past_the_time_limit_the_next_arm_call_stops_the_controller_even_inside_except_exception(plugins):
    spec = load_task(PICK_N_STACK).with_time_limit(3.5)
    ep = run_episode(spec.start(0), spec.event, spec.time_limit_s, controller=f"{plugins}:stubborn")
    assert ep.outcome.state is State.FAILED and ep.outcome.reason == "time limit of 3.5 s reached"
    assert ep.sim_time_s - 0.3 == pytest.approx(3.5, abs=ep.twin.timestep_s)  # the wait is cut at the limit
    assert np.all(ep.twin.model.actuator_forcerange == 0.0)


def test_the_built_in_for_another_event_is_refused_in_one_line(capsys):
    task = ROOT / "tasks" / "line_em_up.toml"
    assert main(["rehearse", str(task), "--controller", "rexarm_sim.controllers:pick_n_stack"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "rexarm rehearse: error: controller 'rexarm_sim.controllers:pick_n_stack' plays pick_n_stack, not line_em_up"
    ]


@pytest.mark.parametrize(
    "ref, pattern",
    [
        ("missing.py:control", "no such file"),
        (
            "{plugins}:nope",
            r"has no 'nope' \(its functions and classes: crash, helper, stubborn, two_args, wave\)$",
        ),
        ("{plugins}:not_callable", "not_callable is a int, not callable"),
        ("{plugins}:two_args", r"two_args\(arm, camera\) cannot be called as two_args\(arm, camera, task\)$"),
        (
            "{broken}:control",
            r"importing .* raised NameError: name 'undefined_thing' is not defined \(.*broken.py:2\)$",
        ),
        ("{syntax}:control", r"raised SyntaxError: .*syntax.py:1\)$"),
        ("no_such_package.mod:control", "no module named 'no_such_package.mod'"),
        ("rexarm_sim.controllers", "expected MODULE:NAME"),
    ],
)
def test_a_bad_plug_in_is_one_line_and_exit_2(tmp_path, plugins, capsys, ref, pattern):
    import re

    (tmp_path / "broken.py").write_text("import math\nx = undefined_thing\n")
    (tmp_path / "syntax.py").write_text("def control(arm camera task):\n    pass\n")
    ref = ref.format(plugins=plugins, broken=tmp_path / "broken.py", syntax=tmp_path / "syntax.py")
    out = tmp_path / "runs.json"
    assert main(["rehearse", str(PICK_N_STACK), "--controller", ref, "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(pattern, err[0]), err
    assert not out.exists()


def test_load_controller_names_the_builtin_in_its_hint():
    with pytest.raises(ControllerError, match=f"e.g. {BUILTIN}"):
        load_controller("nothing")


def test_the_example_controller_stacks_pick_n_stack_from_frames_alone(tmp_path):
    out = tmp_path / "runs.json"
    assert (
        main(["rehearse", str(PICK_N_STACK), "--seed", "7", "--controller", EXAMPLE, "--json", str(out)]) == 0
    )
    doc = json.loads(out.read_text())
    run = doc["runs"][0]
    assert doc["controller"] == EXAMPLE
    assert run["breakdown"]["pick"] == 45 and run["breakdown"]["stack"] == 45 and run["end_state"] == "done"
    assert run["camera_score"] == run["score"]


def test_the_example_uses_only_rexarm_sims_public_names():
    """It imports names a module exports (__all__), never a private one or the twin."""
    import ast
    import importlib

    tree = ast.parse((ROOT / "examples" / "controller" / "pick_n_stack.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rexarm_sim"):
            mod = importlib.import_module(node.module)
            for alias in node.names:
                assert not alias.name.startswith("_") and alias.name in mod.__all__, (node.module, alias.name)
                assert alias.name not in ("Twin", "SimArm", "SimKinect"), alias.name
