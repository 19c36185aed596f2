"""Task files: every file in tasks/ loads, starts and steps cleanly in the twin; the seeded
generators obey the events' rules (REFERENCE.md section 6) over many seeds; every malformed
task file is one FileFormatError naming the file, the line and what is accepted."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from rexarm_sim.errors import FileFormatError
from rexarm_sim.layout import PlacedBlock, load_layout
from rexarm_sim.rehearsal.fixtures import build_twin
from rexarm_sim.workcell import POCKET_OUTER_HALF_M
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.rehearsal.types import EVENTS
from rexarm_sim.workcell import BLOCK_SIZE_M, BOARD_SIZE_M, COLOUR_NAMES, REACH_MAX_M, REACH_MIN_M

ROOT = Path(__file__).resolve().parents[1]
TASKS = sorted((ROOT / "tasks").glob("*.toml"))
SEEDS = range(60)


def _task(name: str):
    return load_task(ROOT / "tasks" / f"{name}.toml")


def test_every_event_has_a_task_file():
    assert {load_task(p).event for p in TASKS} == set(EVENTS)


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.name)
def test_task_loads_starts_and_steps_without_warnings(path):
    spec = load_task(path)
    assert spec.event in EVENTS and spec.time_limit_s > 0 and spec.max_score > 0
    for seed in (0, 1):
        start = spec.start(seed)
        twin = build_twin(start)
        before = np.array([twin.body_pose(f"block{i}")[:3, 3] for i in range(len(start.layout.blocks))])
        twin.step(int(round(0.5 / twin.timestep_s)))
        after = np.array([twin.body_pose(f"block{i}")[:3, 3] for i in range(len(start.layout.blocks))])
        assert twin.warnings() == {}
        assert np.abs(after - before).max() < 1e-3, "a start block moved by itself: overlap or a bad pocket"
        for f in start.fixtures:
            assert np.allclose(twin.body_pose(f"fixture_{f.name}")[:2, 3], [f.x_m, f.y_m])


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.name)
def test_start_is_deterministic_per_seed(path):
    spec = load_task(path)
    assert spec.start(7) == spec.start(7)
    assert spec.start(7).layout.blocks == load_task(path).start(7).layout.blocks


def _in_reach(b: PlacedBlock) -> bool:
    return REACH_MIN_M <= math.hypot(b.x_m, b.y_m) <= REACH_MAX_M


def _square_gap_m(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two disjoint convex polygons (vertex to edge, both ways)."""
    def pt_seg(p, s0, s1):
        t = np.clip((p - s0) @ (s1 - s0) / ((s1 - s0) @ (s1 - s0)), 0, 1)
        return float(np.linalg.norm(p - s0 - t * (s1 - s0)))

    return min(
        pt_seg(p, q[i], q[(i + 1) % 4]) for poly, q in ((a, b), (b, a)) for p in poly for i in range(4)
    )


def test_pick_n_stack_starts_obey_the_rules():
    spec = _task("pick_n_stack")
    seen = set()
    for seed in SEEDS:
        blocks = spec.start(seed).layout.blocks
        seen.add(blocks)
        assert sorted(b.colour for b in blocks) == ["blue", "green", "red"]
        for b in blocks:
            assert b.level == 0 and _in_reach(b)
            assert b.corners_m()[:, 0].min() > 0, "a footprint crosses to the left half"
            assert 0.100 - 1e-9 <= math.hypot(b.x_m, b.y_m) <= 0.230 + 1e-9
        for a, b in itertools.combinations(blocks, 2):
            assert _square_gap_m(a.corners_m(), b.corners_m()) > 0.025
    assert len(seen) == len(SEEDS), "seeds should give different starts"


@pytest.mark.parametrize("name", ["line_em_up", "stack_em_high"])
def test_eight_block_starts_obey_the_rules(name):
    spec = _task(name)
    tallest = []
    for seed in SEEDS:
        blocks = spec.start(seed).layout.blocks
        assert sorted(b.colour for b in blocks) == sorted(COLOUR_NAMES)
        assert all(_in_reach(b) for b in blocks)
        levels = [b.level for b in blocks]
        assert max(levels) <= 2, "stacked more than 3 high"
        assert max(levels) >= 1, "nothing stacked"
        tallest.append(max(levels))
        for b in blocks:  # each stacked block sits on the one below, same spot
            if b.level:
                assert any(o.level == b.level - 1 and math.hypot(o.x_m - b.x_m, o.y_m - b.y_m) < 1e-9 for o in blocks)
    assert set(tallest) == {1, 2}, "both 2- and 3-high stacks occur over the seeds"


def test_wacky_starts_obey_the_rules():
    spec = _task("wacky_pick_n_place")
    for seed in SEEDS:
        start = spec.start(seed)
        src = sorted((f for f in start.fixtures if f.role == "source"), key=lambda f: f.pair)
        tgt = sorted((f for f in start.fixtures if f.role == "target"), key=lambda f: f.pair)
        assert [f.pair for f in src] == [f.pair for f in tgt] == [0, 1, 2]
        assert len(start.layout.blocks) == 3
        for s, t in zip(src, tgt):
            blk = [b for b in start.layout.blocks if math.hypot(b.x_m - s.x_m, b.y_m - s.y_m) < 1e-9]
            assert len(blk) == 1 and abs(blk[0].yaw_rad - s.yaw_rad) < 1e-9, "a block sits in each source at its yaw"
            d = (t.yaw_rad - s.yaw_rad) % (math.pi / 2)
            assert min(d, math.pi / 2 - d) >= math.radians(20) - 1e-9, "target at a different orientation"
        for f in start.fixtures:
            assert REACH_MIN_M <= math.hypot(f.x_m, f.y_m) <= REACH_MAX_M
        for a, b in itertools.combinations(start.fixtures, 2):
            assert math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) > 2 * POCKET_OUTER_HALF_M * math.sqrt(2), "pockets overlap"


@pytest.mark.parametrize("name,height", [("block_mover", 1), ("block_mover_stack", 3)])
def test_block_mover_start(name, height):
    start = _task(name).start(0)
    assert start.path_m == ((-0.2, 0.2), (0.2, 0.2), (0.2, -0.2), (-0.2, -0.2))
    assert [b.level for b in start.layout.blocks] == list(range(height))
    assert all((b.x_m, b.y_m) == (-0.2, 0.2) for b in start.layout.blocks)


def test_pocket_holds_a_block_with_clearance():
    """The block in a source pocket touches no wall; pushed 5 mm sideways, a wall stops it."""
    start = _task("wacky_pick_n_place").start(0)
    twin = build_twin(start)
    import mujoco

    mujoco.mj_forward(twin.model, twin.data)
    walls = {twin.model.geom(f"fixture_{f.name}_wall{i}").id for f in start.fixtures for i in range(4)}
    blocks = {twin.model.geom(f"block{i}").id for i in range(3)}
    touching = [c for c in twin.data.contact[: twin.data.ncon] if {c.geom1, c.geom2} & walls and {c.geom1, c.geom2} & blocks]
    assert not touching
    # Move block0 5 mm along its pocket's x axis: it must end inside the wall, i.e. in contact.
    f = next(f for f in start.fixtures if f.name == "source0")
    adr = twin.model.jnt_qposadr[twin.model.joint("block0").id]
    twin.data.qpos[adr : adr + 2] += 0.005 * np.array([math.cos(f.yaw_rad), math.sin(f.yaw_rad)])
    mujoco.mj_forward(twin.model, twin.data)
    assert any({c.geom1, c.geom2} & walls and {c.geom1, c.geom2} & blocks for c in twin.data.contact[: twin.data.ncon])


# --- bad task files -------------------------------------------------------------------------
BASE = """\
event = "pick_n_stack"
time_limit_s = 180
max_score = 100

[start]
generator = "scattered"
colors = ["red", "green", "blue"]
radius_mm = [100, 230]
min_gap_mm = 25
half = "right"

[scoring]
scorer = "pick_n_stack"
pick_points = 15
stack_points = 15

[scoring.time_bonus]
points = 2.5
step_s = 10
under_s = 40
max_points = 10

[success]
full_points = ["pick", "stack"]
"""

FIXED_START = """[start]
[[start.block]]
color = "red"
x_mm = 150
y_mm = 0
[[start.block]]
color = "green"
x_mm = {x}
y_mm = {y}
[[start.block]]
color = "blue"
x_mm = 150
y_mm = -120
"""


def _fixed(x: float, y: float) -> str:
    head, _, tail = BASE.partition("[start]")
    return head + FIXED_START.format(x=x, y=y) + tail[tail.index("[scoring]"):]


BAD = {
    "unknown top key": ('colour = "red"\n' + BASE, r":1: unknown key 'colour' in \[top level\] \(accepted: description, event"),
    "unknown event": (BASE.replace('"pick_n_stack"\ntime', '"pick_n_place"\ntime', 1), r":1: unknown event 'pick_n_place' \(accepted: one of pick_n_stack, wacky_pick_n_place"),
    "missing time limit": (BASE.replace("time_limit_s = 180\n", ""), r"missing 'time_limit_s' in \[top level\]"),
    "negative time limit": (BASE.replace("time_limit_s = 180", "time_limit_s = -5"), r":2: time_limit_s must be > 0"),
    "unknown generator": (BASE.replace('"scattered"', '"random"'), r":6: unknown generator 'random' \(accepted: one of scattered, stacks, fixtures, block_mover\)"),
    "unknown start key": (BASE.replace("radius_mm", "radius"), r":8: unknown key 'radius' in \[start\] \(accepted: colors, generator, half, min_gap_mm, radius_mm\)"),
    "unknown colour": (BASE.replace('"green"', '"teal"'), r":7: unknown color 'teal' in colors \(accepted: black, red"),
    "repeated colour": (BASE.replace('"green"', '"red"'), r":7: colors names a colour twice"),
    "radius outside the course rule": (BASE.replace("[100, 230]", "[50, 230]"), r":8: radius_mm must be \[min, max\] with 60 <= min < max <= 300"),
    "unknown half": (BASE.replace('"right"', '"top"'), r":10: unknown half 'top' \(accepted: one of right, left, any\)"),
    "impossible generator": (BASE.replace("min_gap_mm = 25", "min_gap_mm = 250"), r"cannot place 3 blocks 250 mm apart"),
    "unknown scorer": (BASE.replace('scorer = "pick_n_stack"', 'scorer = "stacker"'), r":13: unknown scorer 'stacker' \(accepted: one of pick_n_stack, wacky, line_up, stack_high, block_mover\)"),
    "missing points": (BASE.replace("stack_points = 15\n", ""), r":12: missing 'stack_points' in \[scoring\]"),
    "unknown scoring key": (BASE.replace("stack_points = 15", "stack_points = 15\nbonus = 3"), r":16: unknown key 'bonus' in \[scoring\] \(accepted: pick_points, scorer, stack_points, time_bonus\)"),
    "non-numeric points": (BASE.replace("pick_points = 15", 'pick_points = "15"'), r":14: pick_points must be a finite number"),
    "zero bonus step": (BASE.replace("step_s = 10", "step_s = 0"), r":19: step_s must be > 0"),
    "unknown bonus key": (BASE.replace("under_s", "below_s"), r"unknown key 'below_s' in \[scoring.time_bonus\] \(accepted: max_points, points, step_s, under_s\)"),
    "unknown success component": (BASE.replace('["pick", "stack"]', '["pick", "speed"]'), r":24: unknown component 'speed' of scorer pick_n_stack \(accepted: pick, stack\)"),
    "max score mismatch": (BASE.replace("max_score = 100", "max_score = 90"), r":3: max_score = 90 but the scoring rules give at most 100"),
    "missing start": (BASE.replace("[start]", "[begin]"), r"unknown key 'begin'"),
    "layout overlap": (_fixed(160, 10), r":11: block 2: .*|blocks 1 and 2 overlap at level 0"),
    "layout off the board": (_fixed(290, 0), r":10: block 2: green block at \(290, 0\) mm is off the board"),
    "layout out of reach": (_fixed(215, 215), r":10: block 2 \(green\) at \(215, 215\) mm is 304 mm from the base, out of reach \(blocks start 60-300 mm"),
    "layout on the base": (_fixed(20, 20), r"overlaps the arm's base"),
    "layout file missing": (BASE.replace('generator = "scattered"\ncolors = ["red", "green", "blue"]\nradius_mm = [100, 230]\nmin_gap_mm = 25\nhalf = "right"', 'layout = "nowhere.toml"'), r"nowhere.toml: cannot read layout file"),
    "block and layout": (_fixed(150, 120).replace("[start]\n", '[start]\nlayout = "x.toml"\n'), r"exactly one"),
    "scorer of another event": (
        BASE.replace('event = "pick_n_stack"', 'event = "line_em_up"'),
        r':13: event line_em_up is scored by scorer = "line_up", not \'pick_n_stack\'',
    ),
    "wacky without fixtures": (
        BASE.replace('event = "pick_n_stack"', 'event = "wacky_pick_n_place"').replace('scorer = "pick_n_stack"\npick_points = 15\nstack_points = 15', 'scorer = "wacky"\npick_points = 25\nplace_points = 25\nplace_tol_mm = 5\nyaw_tol_deg = 5')
        .replace('[scoring.time_bonus]\npoints = 2.5\nstep_s = 10\nunder_s = 40\nmax_points = 10\n', "")
        .replace('["pick", "stack"]', '["pick", "place"]'),
        r"scorer wacky needs fixtures",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_task_files(tmp_path, case):
    text, pattern = BAD[case]
    f = tmp_path / "task.toml"
    f.write_text(text)
    with pytest.raises(FileFormatError, match=pattern) as e:
        load_task(f)
    assert str(e.value).startswith(str(f)), "every message starts with the file's name"
    assert "\n" not in str(e.value)


def test_base_task_text_is_valid(tmp_path):
    (tmp_path / "t.toml").write_text(BASE)
    (tmp_path / "f.toml").write_text(_fixed(150, 120))
    assert load_task(tmp_path / "t.toml").max_score == 100
    fixed = load_task(tmp_path / "f.toml")
    assert fixed.start(0) == fixed.start(5), "a fixed layout is the same for every seed"


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(FileFormatError, match="cannot read task file"):
        load_task(tmp_path / "absent.toml")
    (tmp_path / "bad.toml").write_text("event = \n")
    with pytest.raises(FileFormatError, match="not valid TOML"):
        load_task(tmp_path / "bad.toml")


WACKY_FIXED = """\
event = "wacky_pick_n_place"
time_limit_s = 300
max_score = 50
[start]
generator = "fixtures"
colors = ["red"]
radius_mm = [110, 220]
min_gap_mm = 25
min_yaw_change_deg = 20
pairs = 1
[[start.fixture]]
role = "source"
pair = 0
x_mm = 150
y_mm = 0
yaw_deg = 10
[[start.fixture]]
role = "{role}"
pair = 0
x_mm = -150
y_mm = {y}
yaw_deg = 50
[scoring]
scorer = "wacky"
pick_points = 25
place_points = 25
place_tol_mm = 5
yaw_tol_deg = 5
[success]
full_points = ["place"]
"""


def test_fixed_fixtures(tmp_path):
    f = tmp_path / "w.toml"
    f.write_text(WACKY_FIXED.format(role="target", y=0))
    start = load_task(f).start(3)
    assert [(x.name, round(x.x_m, 3)) for x in start.fixtures] == [("source0", 0.15), ("target0", -0.15)]
    assert start.layout.blocks[0].colour == "red" and math.isclose(start.layout.blocks[0].yaw_rad, math.radians(10))
    f.write_text(WACKY_FIXED.format(role="sink", y=0))
    with pytest.raises(FileFormatError, match=r":18: fixture 2: unknown role 'sink' \(accepted: source, target\)"):
        load_task(f)
    f.write_text(WACKY_FIXED.format(role="target", y=290))
    with pytest.raises(FileFormatError, match=r"fixture 2 at \(-150, 290\) mm is 326 mm from the base, out of reach"):
        load_task(f)
    f.write_text(WACKY_FIXED.format(role="source", y=0))
    with pytest.raises(FileFormatError, match="two fixtures are source0"):
        load_task(f)


def test_board_and_reach_constants_are_consistent():
    # The out-of-reach case above relies on (215, 215) being on the board but beyond 300 mm.
    assert 0.215 + BLOCK_SIZE_M / 2 < BOARD_SIZE_M / 2 and math.hypot(0.215, 0.215) > REACH_MAX_M


def test_layout_file_start(tmp_path):
    """layout = "FILE" (relative to the task file) gives a fixed start; line 'em up rules."""
    text = (ROOT / "tasks" / "line_em_up.toml").read_text()
    head, _, tail = text.partition("[start]")
    layout = ROOT / "examples" / "stacks_layout.toml"
    (tmp_path / "layouts").mkdir()
    (tmp_path / "layouts" / "s.toml").write_text(layout.read_text())
    f = tmp_path / "t.toml"
    f.write_text(head + '[start]\nlayout = "layouts/s.toml"\n\n' + tail[tail.index("[scoring]"):])
    spec = load_task(f)
    assert spec.start(0) == spec.start(9)
    assert [b.colour for b in spec.start(0).layout.blocks] == [b.colour for b in load_layout(layout).blocks]
    (tmp_path / "layouts" / "s.toml").write_text('[[block]]\ncolor = "red"\nx_mm = 215\ny_mm = 215\n')
    with pytest.raises(FileFormatError, match=r"t.toml:\d+: layout 'layouts/s.toml': .*s.toml:1: block 1 \(red\) .* out of reach"):
        load_task(f)


def test_time_limit_override():
    spec = _task("pick_n_stack")
    assert spec.with_time_limit(2.5).time_limit_s == 2.5 and spec.time_limit_s == 180
    with pytest.raises(FileFormatError, match="positive number of seconds"):
        spec.with_time_limit(0.0)
