"""`rexarm regress`: suites, worker processes and Ray giving the same results, the reports
(JSON, JUnit, markdown), the baseline comparison, and bad input stopping before any run."""

import json
import re
import sys
from pathlib import Path

import pytest

from rexarm_sim.cli import main
from rexarm_sim.regress.baseline import regressions
from rexarm_sim.regress.report import summarize

ROOT = Path(__file__).resolve().parents[1]
PICK_N_STACK = ROOT / "tasks" / "pick_n_stack.toml"
WALL = ("wall_time_s",)  # the only fields that may differ between two ways of running

QUICK = '''
def quit_early(arm, camera, task):
    """Looks once and gives up: a cheap failed run."""
    arm.wait(0.1)
    camera.grab()
    raise RuntimeError("nothing to do here")
'''


@pytest.fixture
def suite(tmp_path):
    """Two built-in runs and a quick failure, in a folder of their own."""
    (tmp_path / "quick.py").write_text(QUICK)
    path = tmp_path / "suite.toml"
    path.write_text(f'''
[[run]]
task = "{PICK_N_STACK}"
seeds = [0, 5]

[[run]]
task = "{PICK_N_STACK}"
count = 1
controller = "quick.py:quit_early"
''')
    return path


def _runs(path: Path) -> list[dict]:
    return json.loads(path.read_text())["runs"]


def _without_wall(runs: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in WALL} for r in runs]


def test_jobs_2_gives_the_runs_of_jobs_1_field_for_field_and_the_reports(suite, tmp_path, capsys):
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    junit, md = tmp_path / "runs.xml", tmp_path / "summary.md"
    argv = ["regress", str(suite), "--no-progress"]
    assert (
        main(argv + ["--jobs", "1", "--json", str(one), "--junit", str(junit), "--markdown", str(md)]) == 1
    )  # 1 failed
    text = capsys.readouterr().out
    assert main(argv + ["--jobs", "2", "--json", str(two)]) == 1
    a, b = _runs(one), _runs(two)
    assert len(a) == 3 and _without_wall(a) == _without_wall(b)
    assert [(r["seed"], r["controller"]) for r in a] == [
        (0, "rexarm_sim.controllers:builtin"),
        (5, "rexarm_sim.controllers:builtin"),
        (0, "quick.py:quit_early"),
    ]
    assert all(r["success"] for r in a[:2]) and a[0]["task"] == "pick_n_stack" and a[0]["backend"] == "sim"
    assert re.search(r"RuntimeError: nothing to do here \(.*quick.py:6\)", a[2]["reason"]), a[2]["reason"]
    # the table: a row per (task, controller)
    assert re.search(r"pick_n_stack\s+built-in\s+sim\s+2/2 \(100 %\)", text), text
    assert re.search(r"pick_n_stack\s+quick.py:quit_early\s+sim\s+0/1 \(0 %\)\s+0.0 / 100", text), text
    # JUnit: one testcase per run, the failures with their reasons
    from junitparser import Failure, JUnitXml

    cases = [c for s in JUnitXml.fromfile(str(junit)) for c in s]
    assert len(cases) == 3 and [c.name for c in cases] == ["seed 0", "seed 5", "seed 0"]
    failures = [r for c in cases for r in c.result if isinstance(r, Failure)]
    assert len(failures) == 1 and "nothing to do here" in failures[0].message
    # markdown: the table for a pull request
    rows = [line for line in md.read_text().splitlines() if line.startswith("| pick_n_stack")]
    sim = [f"{sum(r['sim_time_s'] for r in rs) / len(rs):.1f}" for rs in (a[:2], a[2:])]
    assert rows == [
        f"| pick_n_stack | built-in | sim | 2/2 (100 %) | 92.5 / 100 | 92.5 | {sim[0]} |",
        f"| pick_n_stack | quick.py:quit_early | sim | 0/1 (0 %) | 0.0 / 100 | 0.0 | {sim[1]} |",
    ]


def test_a_baseline_fails_the_regression_only_beyond_its_tolerances(suite, tmp_path, capsys):
    quick = tmp_path / "quick_suite.toml"
    quick.write_text(f'[[run]]\ntask = "{PICK_N_STACK}"\nseeds = [0]\ncontroller = "quick.py:quit_early"\n')
    better = tmp_path / "better.json"  # an earlier --json in which the run succeeded with 90 points
    better.write_text(
        json.dumps(
            {
                "runs": [
                    {
                        "task": "pick_n_stack",
                        "task_file": str(PICK_N_STACK),
                        "controller": "quick.py:quit_early",
                        "backend": "sim",
                        "seed": 0,
                        "success": True,
                        "score": 90.0,
                        "max_score": 100.0,
                        "camera_score": 90.0,
                        "sim_time_s": 30.0,
                    }
                ]
            }
        )
    )
    md, now = tmp_path / "pr.md", tmp_path / "now.json"
    argv = ["regress", str(quick), "--no-progress", "--jobs", "1", "--baseline", str(better)]
    assert main(argv + ["--markdown", str(md), "--json", str(now)]) == 1
    out = capsys.readouterr().out
    assert (
        "regression: pick_n_stack (quick.py:quit_early, sim): success rate 0 % (baseline 100 %, tolerance 5 points)"
        in out
    )
    assert (
        "regression: pick_n_stack (quick.py:quit_early, sim): mean score 0.0 (baseline 90.0, tolerance 2)"
        in out
    )
    assert "2 regression(s) against the baseline" in md.read_text()
    assert main(argv + ["--success-tolerance", "1", "--score-tolerance", "90"]) == 0  # within both tolerances
    assert "no regression" in capsys.readouterr().out
    assert regressions(summarize(_runs(now)), summarize(_runs(now))) == []  # a run against itself


def test_regressions_compare_per_task_controller_and_backend():
    def row(seed, ok, score, controller="c.py:x"):
        return {
            "task": "t",
            "task_file": "t.toml",
            "controller": controller,
            "backend": "sim",
            "seed": seed,
            "success": ok,
            "score": score,
            "max_score": 100.0,
            "camera_score": score,
            "sim_time_s": 1.0,
        }

    before = summarize([row(s, True, 90.0) for s in range(20)])
    assert (
        regressions(summarize([row(s, s != 0, 90.0) for s in range(20)]), before) == []
    )  # 95 %: within 5 points
    assert len(regressions(summarize([row(s, s > 1, 90.0) for s in range(20)]), before)) == 1  # 90 %
    assert regressions(summarize([row(s, True, 88.5) for s in range(20)]), before) == []
    assert regressions(summarize([row(0, False, 0.0, "other.py:y")]), before) == []  # new: nothing to compare


@pytest.mark.parametrize(
    "body, pattern",
    [
        (
            '[[run]]\ntask = "{task}"\nseeds = [0]\ncount = 3\n',
            r"suite.toml:1: run 1: give seeds = \[...\] or count = N \(exactly one\)",
        ),
        (
            '[[run]]\ntask = "{task}"\ncount = 0\n',
            r"suite.toml:3: run 1: count must be an integer 1-10000, got 0",
        ),
        ('[[run]]\ntask = "{task}"\nseeds = [1, 1]\n', r"suite.toml:3: run 1: seed 1 is listed twice"),
        (
            '[[run]]\ntask = "{task}"\ncount = 1\nbackend = "gpu"\n',
            r"suite.toml:4: run 1: unknown backend 'gpu' \(accepted: hw, sim\)",
        ),
        (
            '[[run]]\ntask = "{task}"\ncount = 1\nrandomize = "blocks.frction=0.4:0.7"\n',
            r"suite.toml:4: run 1: --randomize item 'blocks.frction=0.4:0.7': unknown plant key 'blocks.frction'",
        ),
        (
            '[[run]]\ntask = "{task}"\ncount = 1\nspeed = 0\n',
            r"suite.toml:4: run 1: speed must be a number 0.1-3",
        ),
        (
            '[[run]]\ntask = "{task}"\ncount = 1\nplant = "x.toml"\n',
            r"suite.toml:4: run 1: unknown key 'plant' \(accepted: backend, ",
        ),
        (
            '[[run]]\ntask = "nope.toml"\ncount = 1\n',
            r"suite.toml:2: run 1: .*nope.toml: cannot read task file",
        ),
        (
            '[[run]]\ntask = "{task}"\ncount = 1\n\n[[run]]\ntask = "{task}"\ncount = 1\ncontroller = "gone.py:control"\n',
            r"suite.toml:8: run 2: controller 'gone.py:control': no such file",
        ),
        (
            '[[run]]\ntask = "{task}"\ncount = 1\ncontroller = "rexarm_sim.controllers:block_mover"\n',
            r"suite.toml:4: run 1: controller 'rexarm_sim.controllers:block_mover' plays block_mover, not pick_n_stack",
        ),
        ("run = 3\n", r"suite.toml: run must be \[\[run\]\] tables \(at least one\)"),
    ],
)
def test_a_bad_suite_stops_before_the_first_run_in_one_line(tmp_path, capsys, body, pattern):
    path = tmp_path / "suite.toml"
    path.write_text(body.format(task=PICK_N_STACK))
    out = tmp_path / "runs.json"
    assert main(["regress", str(path), "--json", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and re.search(pattern, err[0]), err
    assert captured.out == "" and not out.exists()  # no run started


@pytest.mark.parametrize(
    "extra, pattern",
    [
        (["--jobs", "0"], "--jobs must be >= 1, got 0"),
        (["--jobs", "2", "--ray"], "--jobs and --ray exclude each other"),
        (["--json", "/no/such/dir/x.json"], "--json /no/such/dir/x.json: folder /no/such/dir does not exist"),
        (["--success-tolerance", "5"], "--success-tolerance is a fraction 0-1, got 5"),
        (["--baseline", "{suite}"], "not valid JSON"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(suite, capsys, extra, pattern):
    extra = [x.format(suite=suite) for x in extra]
    assert main(["regress", str(suite), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and pattern in err[0], err


def test_ray_without_ray_installed_says_how_to_install_it(suite, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert main(["regress", str(suite), "--ray"]) == 2
    assert "pip install 'rexarm_sim[cluster]'" in capsys.readouterr().err


def test_local_ray_gives_the_runs_of_jobs_1(suite, tmp_path):
    pytest.importorskip("ray")
    one, ray_out = tmp_path / "one.json", tmp_path / "ray.json"
    small = tmp_path / "small.toml"
    small.write_text(f'[[run]]\ntask = "{PICK_N_STACK}"\nseeds = [5]\n')
    assert main(["regress", str(small), "--no-progress", "--jobs", "1", "--json", str(one)]) == 0
    assert main(["regress", str(small), "--no-progress", "--ray", "--json", str(ray_out)]) == 0
    assert _without_wall(_runs(one)) == _without_wall(_runs(ray_out))


def test_a_randomized_suite_run_draws_each_seeds_plant_and_is_summarized_apart(tmp_path, capsys):
    (tmp_path / "quick.py").write_text(QUICK)
    path, out = tmp_path / "suite.toml", tmp_path / "runs.json"
    body = f'[[run]]\ntask = "{PICK_N_STACK}"\ncontroller = "quick.py:quit_early"\n'
    path.write_text(body + 'seeds = [0, 1]\nrandomize = "default,bus.latency_ms=3"\n\n' + body + "seeds = [0]\nspeed = 1.5\n")
    junit = tmp_path / "runs.xml"
    assert main(["regress", str(path), "--no-progress", "--jobs", "1", "--json", str(out), "--junit", str(junit)]) == 1
    from junitparser import JUnitXml

    from rexarm_sim.randomize import parse_spec

    assert [s.name for s in JUnitXml.fromfile(str(junit))] == [
        "pick_n_stack [quick.py:quit_early, sim, randomize default,bus.latency_ms=3]",
        "pick_n_stack [quick.py:quit_early, sim, speed 1.5]",
    ]

    runs = _runs(out)
    drawn = parse_spec("default,bus.latency_ms=3")
    assert [r["plant"] for r in runs[:2]] == [drawn.draw(0).to_dict(), drawn.draw(1).to_dict()]
    assert runs[0]["plant"]["bus"]["latency_ms"] == 3.0 and runs[0]["plant"] != runs[1]["plant"]
    assert "plant" not in runs[2] and runs[2]["speed"] == 1.5
    text = capsys.readouterr().out
    assert re.search(r"quick.py:quit_early\s+sim \(randomize default,bus.latency_ms=3\)\s+0/2", text), text
    assert re.search(r"quick.py:quit_early\s+sim \(speed 1.5\)\s+0/1", text), text


@pytest.mark.parametrize("path", sorted((ROOT / "suites").glob("*.toml")), ids=lambda p: p.name)
def test_every_suite_in_suites_loads(path):
    from rexarm_sim.regress.suite import load_suite

    assert load_suite(path).runs
