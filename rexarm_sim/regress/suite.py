"""Suite files -> RunSpecs, validated once, before any run.

Format (TOML; paths relative to the suite file)::

    [[run]]
    task = "tasks/pick_n_stack.toml"
    seeds = [0, 1, 2, 3]              # or: count = 20 (seeds 0 .. 19)
    controller = "my_controller.py:control"   # optional; default the built-in
    backend = "sim"                   # optional; sim | hw (the bridge on a virtual bus)
    randomize = "default"             # optional; each seed draws its plant (a --randomize SPEC)
    speed = 1.0                       # optional; the controller's speed setting (--speed)

A run is a pure function of its RunSpec: that is what makes worker processes, Ray and a
baseline agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..arm import backend_names
from ..errors import ControllerError, FileFormatError
from ..files import read_toml
from ..rehearsal import tomlcheck as tc
from ..rehearsal.controller import BUILTIN, check_event, load_controller
from ..rehearsal.spec import TaskSpec, load_task

__all__ = ["RunSpec", "Suite", "load_suite", "RUN_KEYS"]

RUN_KEYS = {"task", "seeds", "count", "controller", "backend", "randomize", "speed"}
#: Most seeds one [[run]] table may ask for with count.
MAX_COUNT = 10_000


@dataclass(frozen=True)
class RunSpec:
    """One run: a task file, a seed, a controller reference, a backend, a randomisation SPEC
    ("": the nominal plant) and a speed setting. Paths are relative to ``root`` (the suite's
    folder; "." on a Ray cluster, where it is the working directory)."""

    task: str
    seed: int
    controller: str = BUILTIN
    backend: str = "sim"
    root: str = "."
    randomize: str = ""
    speed: float = 1.0

    def task_path(self) -> Path:
        return Path(self.root) / self.task

    def key(self) -> tuple[str, str, str, str, float]:
        """What a summary row and a baseline are per."""
        return (self.task, self.controller, self.backend, self.randomize, self.speed)


@dataclass(frozen=True)
class Suite:
    path: Path
    runs: tuple[RunSpec, ...]
    tasks: dict[str, TaskSpec]  # by RunSpec.task


def _seeds(t: dict, where: tc.Where, i: int) -> list[int]:
    at = lambda key: where("run", key, i)  # noqa: E731
    if ("seeds" in t) == ("count" in t):
        raise FileFormatError(
            f"{where('run', None, i)}: run {i + 1}: give seeds = [...] or count = N (exactly one)"
        )
    if "count" in t:
        n = t["count"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_COUNT:
            raise FileFormatError(
                f"{at('count')}: run {i + 1}: count must be an integer 1-{MAX_COUNT}, got {n!r}"
            )
        return list(range(n))
    s = t["seeds"]
    if (
        not isinstance(s, list)
        or not s
        or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in s)
    ):
        raise FileFormatError(
            f"{at('seeds')}: run {i + 1}: seeds must be a non-empty list of integers >= 0, got {s!r}"
        )
    if len(set(s)) != len(s):
        raise FileFormatError(
            f"{at('seeds')}: run {i + 1}: seed {next(x for x in s if s.count(x) > 1)} is listed twice"
        )
    return list(s)


def _randomize(t: dict, where: tc.Where, i: int, root: Path) -> str:
    """The run's randomisation SPEC, checked here (a file in it relative to the suite)."""
    spec = t.get("randomize", "")
    if spec == "":
        return ""
    if not isinstance(spec, str):
        raise FileFormatError(f'{where("run", "randomize", i)}: run {i + 1}: randomize must be a string '
                              f'("default", a randomization file or a --randomize SPEC), got {spec!r}')
    from ..randomize import parse_spec

    try:
        parse_spec(spec, root)
    except FileFormatError as e:
        raise FileFormatError(f"{where('run', 'randomize', i)}: run {i + 1}: {e}") from e
    return spec


def _speed(t: dict, where: tc.Where, i: int) -> float:
    from ..control.pace import MAX_SCALE, MIN_SCALE

    v = t.get("speed", 1.0)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not MIN_SCALE <= v <= MAX_SCALE:
        raise FileFormatError(f"{where('run', 'speed', i)}: run {i + 1}: speed must be a number {MIN_SCALE:g}-"
                              f"{MAX_SCALE:g} (a multiple of the controller's designed speeds), got {v!r}")
    return float(v)


def load_suite(path: str | Path) -> Suite:
    """Read a suite; every task file and controller is loaded and checked here, so that a bad
    one stops the batch before its first run (FileFormatError / ControllerError, one line)."""
    path, text, doc = read_toml(path, "suite")
    where = tc.Where(path, text)
    tc.keys(doc, {"run"}, {"run"}, "", where)
    tables = doc["run"]
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise FileFormatError(f"{where('run')}: run must be [[run]] tables (at least one)")
    root = path.resolve().parent
    runs: list[RunSpec] = []
    tasks: dict[str, TaskSpec] = {}
    checked: set[tuple[str, str]] = set()
    for i, t in enumerate(tables):
        unknown = sorted(set(t) - RUN_KEYS)
        if unknown:
            raise FileFormatError(
                f"{where('run', unknown[0], i)}: run {i + 1}: unknown key {unknown[0]!r} "
                f"(accepted: {', '.join(sorted(RUN_KEYS))})"
            )
        if "task" not in t or not isinstance(t["task"], str):
            raise FileFormatError(f'{where("run", None, i)}: run {i + 1}: task = "FILE.toml" is required')
        randomize, speed = _randomize(t, where, i, root), _speed(t, where, i)
        seeds = _seeds(t, where, i)
        backend = t.get("backend", "sim")
        if backend not in backend_names():
            raise FileFormatError(
                f"{where('run', 'backend', i)}: run {i + 1}: unknown backend {backend!r} (accepted: {', '.join(backend_names())})"
            )
        controller = t.get("controller", BUILTIN)
        if not isinstance(controller, str):
            raise FileFormatError(
                f"{where('run', 'controller', i)}: run {i + 1}: controller must be a string FILE.py:NAME or module:NAME"
            )
        task = t["task"]
        if task not in tasks:
            try:
                tasks[task] = load_task(root / task)
            except FileFormatError as e:
                raise FileFormatError(f"{where('run', 'task', i)}: run {i + 1}: {e}") from e
        if (controller, tasks[task].event) not in checked:
            try:
                check_event(load_controller(controller, root), tasks[task].event)
            except ControllerError as e:
                raise ControllerError(
                    f"{where('run', 'controller' if 'controller' in t else 'task', i)}: run {i + 1}: {e}"
                ) from e
            checked.add((controller, tasks[task].event))
        runs.extend(RunSpec(task, s, controller, backend, str(root), randomize, speed) for s in seeds)
    return Suite(path, tuple(runs), tasks)
