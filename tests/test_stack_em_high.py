"""Stack 'em high end to end on a fixed seed: uncover buried blocks, build all eight in order."""

from pathlib import Path

import pytest

from rexarm_sim.rehearsal.run import rehearse
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.workcell import COLOUR_NAMES

TASK = Path(__file__).resolve().parents[1] / "tasks" / "stack_em_high.toml"


@pytest.mark.parametrize("seed", [2])
def test_stack_em_high_builds_the_full_stack_in_order(seed):
    r = rehearse(load_task(TASK), seed)
    assert r.score.success, r.as_dict()
    assert r.score.breakdown["order"] == 20 * len(COLOUR_NAMES)
    assert r.camera_score.score == pytest.approx(r.score.score)
    # The start has stacks: something was set aside before the stack could grow.
    assert any("aside" in t.reason for t in r.episode.transitions)
