"""`rexarm robustness`: one-factor sweeps of a plant key or the speed setting, their table,
JSON and plot, and bad --vary input stopping before any run."""

import json
from pathlib import Path

import pytest

from rexarm_sim.cli import main
from rexarm_sim.regress.sweep import parse_vary

PICK_N_STACK = str(Path(__file__).resolve().parents[1] / "tasks" / "pick_n_stack.toml")
QUIT = '''
def quit_early(arm, camera, task):
    arm.wait(0.1)
    raise RuntimeError(f"gave up at speed {task.speed_scale:g}")
'''


@pytest.fixture
def quit_ref(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "quit.py").write_text(QUIT)
    return "quit.py:quit_early"


def test_a_plant_key_sweep_runs_every_value_over_the_same_seeds_and_plots(tmp_path, quit_ref, capsys):
    out, png = tmp_path / "sweep.json", tmp_path / "sweep.png"
    argv = ["robustness", PICK_N_STACK, "--vary", "blocks.friction=0.4:0.8:2", "--seeds", "2", "--randomize",
            "--controller", quit_ref, "--json", str(out), "--png", str(png)]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert [(p["value"], p["runs"], p["successes"]) for p in doc["points"]] == [(0.4, 2, 0), (0.8, 2, 0)]
    runs = doc["runs"]
    assert [r["plant"]["blocks"]["friction"] for r in runs] == [0.4, 0.4, 0.8, 0.8]
    # the other keys are each seed's draw, the same at every value
    assert runs[0]["plant"]["joints"] == runs[2]["plant"]["joints"] != runs[1]["plant"]["joints"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "blocks.friction" in capsys.readouterr().out


def test_a_speed_sweep_hands_each_value_to_the_controller(tmp_path, quit_ref):
    out = tmp_path / "speed.json"
    assert main(["robustness", PICK_N_STACK, "--vary", "speed=0.5:1.5:2", "--seeds", "1", "--controller", quit_ref,
                 "--json", str(out)]) == 0
    runs = json.loads(out.read_text())["runs"]
    assert ["gave up at speed 0.5" in runs[0]["reason"], "gave up at speed 1.5" in runs[1]["reason"]] == [True, True]
    assert "plant" not in runs[0]  # no randomisation: the nominal plant


@pytest.mark.parametrize(
    "vary, message",
    [
        ("blocks.friction=0.4:0.8", "expected KEY=LO:HI:N"),
        ("blocks.friction=0.8:0.4:3", "need finite LO <= HI"),
        ("blocks.friction=0.4:0.8:x", "LO and HI must be numbers and N an integer"),
        ("blocks.friction=0.4:0.8:0", "N must be 1-50"),
        ("blocks.friction=0:0.8:3", ("--vary blocks.friction at 0: --randomize item 'blocks.friction=0.0': range of "
                                     "blocks.friction must be > 0")),
        ("blocks.frict=0.4:0.8:3", "unknown plant key 'blocks.frict'"),
        ("speed=0.5:5:3", "--vary speed: 5 is outside the speed setting's 0.1-3"),
    ],
)
def test_a_bad_vary_is_one_line_and_exit_2_before_any_run(vary, message, capsys):
    assert main(["robustness", PICK_N_STACK, "--vary", vary, "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_values_are_evenly_spaced_from_lo_to_hi():
    assert parse_vary("speed=0.6:1.6:6").values == (0.6, 0.8, 1.0, 1.2, 1.4, 1.6)
    assert parse_vary("bus.latency_ms=4:4:1").values == (4.0,)
