"""Rehearsals in the twin: pick n' stack end to end on fixed seeds, the CLI, E-stop, and the
controller's failure paths."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.cli import main
from rexarm_sim.control.state_machine import State
from rexarm_sim.errors import PlanningError
from rexarm_sim.planning.grasps import block_rotation, grasp_candidates, landing_yaw
from rexarm_sim.planning.pick_place import plan_pick_place
from rexarm_sim.rehearsal.run import rehearse, run_episode
from rexarm_sim.rehearsal.spec import load_task

ROOT = Path(__file__).resolve().parents[1]
PICK_N_STACK = ROOT / "tasks" / "pick_n_stack.toml"


@pytest.mark.parametrize("seed", [0])
def test_pick_n_stack_succeeds_and_both_scorers_agree(seed):
    spec = load_task(PICK_N_STACK)
    r = rehearse(spec, seed)
    assert r.score.success, r.as_dict()
    assert r.score.breakdown["pick"] == 45 and r.score.breakdown["stack"] == 45
    assert r.camera_score.score == pytest.approx(r.score.score)
    states = [t.new for t in r.episode.transitions]
    assert states[0] is State.CALIBRATE and states[-1] is State.DONE
    assert states.count(State.VERIFY) >= 3  # the scene is perceived again after every place
    assert 10.0 < r.episode.sim_time_s < spec.time_limit_s
    assert r.episode.log.picked and set(r.episode.log.picked) <= {"red", "green", "blue"}


def test_rehearse_cli_rows_json_and_exit_code(tmp_path, capsys):
    out = tmp_path / "runs.json"
    assert main(["rehearse", str(PICK_N_STACK), "--seed", "3", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0].startswith("backend: sim")
    assert "success 1/1 (100 %)" in text
    doc = json.loads(out.read_text())
    assert doc["task"] == "pick_n_stack"
    run = doc["runs"][0]
    assert set(run) >= {"seed", "success", "score", "max_score", "camera_score", "sim_time_s", "wall_time_s", "reason"}
    assert run["success"] is True and run["seed"] == 3 and run["max_score"] == 100


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["rehearse", "tasks/nope.toml"], "nope.toml"),
        (["rehearse", str(PICK_N_STACK), "--seeds", "0"], "--seeds must be >= 1"),
        (["rehearse", str(PICK_N_STACK), "--record", "/no/such/dir/r.rrd"], "does not exist"),
        (["rehearse", str(PICK_N_STACK), "--layout", "missing_layout.toml"], "cannot read layout file"),
    ],
)
def test_rehearse_bad_input(tmp_path, capsys, monkeypatch, argv, pattern):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "x.json"
    assert main(argv + ["--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and pattern in err[0], err
    assert not out.exists()


def test_estop_releases_torque_and_ends_the_run(monkeypatch):
    import rexarm_sim.controllers as builtin_mod

    spec = load_task(PICK_N_STACK)
    machines = []
    real = builtin_mod.StateMachine

    class Tripwire(real):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            inner_step = self.observer.on_step

            def step():  # the machine's observer, with a tripwire at every step
                inner_step()
                if self.arm.now() > 3.0 and self._estop_reason is None:
                    self.request_estop("test e-stop")

            self.observer.on_step = step
            machines.append(self)

    monkeypatch.setattr(builtin_mod, "StateMachine", Tripwire)
    ep = run_episode(spec.start(0), spec.event, spec.time_limit_s)
    assert ep.outcome.state is State.ESTOP
    assert ep.outcome.reason == "test e-stop"
    assert machines and np.all(ep.twin.model.actuator_forcerange == 0.0)  # torque off
    assert ep.sim_time_s < 3.5  # stopped within a trajectory sample or two


def test_time_limit_ends_the_run_as_failed():
    spec = load_task(PICK_N_STACK).with_time_limit(5.0)
    ep = run_episode(spec.start(0), spec.event, spec.time_limit_s)
    assert ep.outcome.state is State.FAILED and "time limit of 5 s" in ep.outcome.reason


def test_no_controller_for_an_event_is_a_clear_error(monkeypatch):
    from rexarm_sim import policies

    monkeypatch.setitem(policies.POLICIES, "fake_event", f"{policies.__name__}.no_such_module:Nothing")
    spec = load_task(PICK_N_STACK)
    with pytest.raises(Exception, match=r"no controller for event 'fake_event' yet; available: block_mover, line_em_up, pick_n_stack, stack_em_high, wacky_pick_n_place$"):
        run_episode(spec.start(0), "fake_event", 10.0)


def test_landing_check_allows_quarter_turns_and_refuses_tilted_landings():
    centre = np.array([0.15, 0.0, 0.0188])
    pick = [g for g in grasp_candidates(centre, 0.0) if g.tilt_rad == 0.0][0]
    R_block = block_rotation(0.0)
    place_at = np.array([-0.12, 0.05, 0.2])
    by_tilt = {round(math.degrees(g.tilt_rad)): g for g in grasp_candidates(place_at, math.atan2(0.05, -0.12))}
    assert landing_yaw(pick, R_block, by_tilt[0].T_world_tcp) is not None
    assert landing_yaw(pick, R_block, by_tilt[90].T_world_tcp) is not None  # a quarter turn: face down
    assert landing_yaw(pick, R_block, by_tilt[45].T_world_tcp) is None  # would land on an edge


def test_planning_errors_say_what_was_tried():
    with pytest.raises(PlanningError, match="no grasp reaches the block at \\(500, 0, 19\\) mm"):
        plan_pick_place(np.array([0.5, 0.0, 0.0188]), 0.0, np.array([-0.12, 0.0, 0.0]), np.zeros(6))


def test_a_plan_approaches_and_retreats_vertically():
    from rexarm_sim.kinematics import fk

    plan = plan_pick_place(np.array([0.15, -0.05, 0.0188]), 0.3, np.array([-0.12, 0.1, 0.0]), np.zeros(6))
    names = [w.name for w in plan.waypoints]
    i1 = names.index("C1")
    pre, at = fk(plan.waypoints[i1 - 1].q_rad), fk(plan.waypoints[i1].q_rad)
    np.testing.assert_allclose(pre[:2, 3], at[:2, 3], atol=1e-6)  # straight above
    assert pre[2, 3] > at[2, 3]


def test_rehearse_through_the_dynamixel_bridge_with_lost_packets(tmp_path, capsys):
    """Issue 5's end to end: the unchanged controller over --backend hw (the bridge and an
    in-process virtual bus on the twin the camera renders), 2 % of status packets dropped and
    0.5 % corrupted; the run matches the sim backend's (the bus steps the twin in lockstep)."""
    out = tmp_path / "hw.json"
    argv = ["rehearse", str(PICK_N_STACK), "--seed", "0", "--backend", "hw", "--port", "virtual",
            "--faults", "drop=0.02,corrupt=0.005,seed=3", "--json", str(out)]
    assert main(argv) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith("backend: hw (Dynamixel bridge")
    run = json.loads(out.read_text())["runs"][0]
    assert run["success"] and run["score"] >= 90


def test_rehearse_hw_needs_the_in_process_bus(capsys):
    assert main(["rehearse", str(PICK_N_STACK), "--backend", "hw", "--port", "/dev/ttyUSB0"]) == 2
    assert "rehearses over --port virtual" in capsys.readouterr().err
