"""Every event rehearsed on randomised plants (the default randomisation, seeds drawn in a
row, not picked): the built-in controller's success rate over them, and on every run that
succeeds the camera scorer agrees with ground truth. The 20-seed figures are bench work (`rexarm regress
suites/randomized.toml`); this is the regression guard, run in two worker processes."""

from pathlib import Path

import pytest

from rexarm_sim.regress.suite import RunSpec
from rexarm_sim.regress.workers import run_local

ROOT = Path(__file__).resolve().parents[1]
SEEDS = range(2)  # the first seeds of the 20-seed measurement
#: Event -> task file, and how many of the seeds must succeed.
EVENTS = {
    "pick_n_stack": ("pick_n_stack.toml", 2),
    "wacky_pick_n_place": ("wacky_pick_n_place.toml", 2),
    "line_em_up": ("line_em_up.toml", 2),
    "stack_em_high": ("stack_em_high.toml", 2),
    "block_mover": ("block_mover.toml", 2),
    "block_mover_stack": ("block_mover_stack.toml", 1),  # its 40-seed rate is below the target (see the closing notes)
}


@pytest.fixture(scope="module")
def rows():
    runs = [RunSpec(f"tasks/{task}", seed, root=str(ROOT), randomize="default")
            for task, _ in EVENTS.values() for seed in SEEDS]
    out = run_local(runs, jobs=2)
    by_event: dict[str, list[dict]] = {}
    for run, row in zip(runs, out):
        event = next(e for e, (task, _) in EVENTS.items() if run.task.endswith(task))
        by_event.setdefault(event, []).append(row)
    return by_event


@pytest.mark.parametrize("event", list(EVENTS))
def test_each_event_succeeds_on_randomised_plants_and_the_camera_agrees(rows, event):
    runs = rows[event]
    assert len(runs) == len(SEEDS)
    assert all("plant" in r for r in runs)  # every run carries its draw
    ok = sum(r["success"] for r in runs)
    need = EVENTS[event][1]
    assert ok >= need, [(r["seed"], r["reason"][:160]) for r in runs if not r["success"]]
    agree = [abs(r["camera_score"] - r["score"]) < 1e-6 for r in runs if r["success"]]
    assert all(agree), [(r["seed"], r["score"], r["camera_score"]) for r in runs]
