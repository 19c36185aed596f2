"""Running RunSpecs: in this process, in N worker processes (each with its own twin and
renderer), or as Ray tasks. Every way gives the same results, in the suite's order."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path

from ..errors import BackendError
from ..rehearsal.controller import Controller, load_controller
from ..rehearsal.spec import TaskSpec, load_task
from .suite import RunSpec

__all__ = ["execute", "run_local", "run_ray", "default_jobs", "WORKER_ENV"]

#: Set in every worker before it renders: one render thread each (Mesa's llvmpipe otherwise
#: starts one per core in every worker, and N workers on N cores fight over them).
WORKER_ENV = {
    "LP_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}

Progress = Callable[[RunSpec, dict], None]


def default_jobs() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@lru_cache(maxsize=None)
def _task(path: str) -> TaskSpec:
    return load_task(path)


@lru_cache(maxsize=None)
def _controller(ref: str, root: str) -> Controller:
    return load_controller(ref, Path(root))


def execute(run: RunSpec) -> dict:
    """One run, scored: the rehearse JSON row plus task, task file, controller and backend
    (and the randomisation and speed setting, when not the defaults)."""
    from ..rehearsal.run import rehearse

    spec = _task(str(run.task_path()))
    rec = rehearse(spec, run.seed, backend=run.backend, controller=_controller(run.controller, run.root),
                   randomize=_randomization(run.randomize, run.root) if run.randomize else None,
                   speed_scale=run.speed)
    return {
        "task": spec.name,
        "task_file": run.task,
        "controller": run.controller,
        "backend": run.backend,
        **({"randomize": run.randomize} if run.randomize else {}),
        **({"speed": run.speed} if run.speed != 1.0 else {}),
        **rec.as_dict(),
    }


@lru_cache(maxsize=None)
def _randomization(spec: str, root: str):  # noqa: ANN202  (Randomization)
    from ..randomize import parse_spec

    return parse_spec(spec, Path(root))


def _init_worker(env: dict[str, str]) -> None:
    os.environ.update(env)


class _Shared:
    """The runs handed out one at a time to this process and its workers, and what came back."""

    def __init__(self, runs: Sequence[RunSpec], progress: Progress | None) -> None:
        self.runs, self.progress = runs, progress
        self.out: list[dict | None] = [None] * len(runs)
        self.done = 0
        self.error: BaseException | None = None
        self.cond = threading.Condition()
        self._next = 0

    def take(self) -> int | None:
        with self.cond:
            if self.error is not None or self._next >= len(self.runs):
                return None
            self._next += 1
            return self._next - 1

    def finish(self, i: int, row: dict | None, error: BaseException | None = None) -> None:
        with self.cond:
            if error is not None:
                self.error = self.error or error
            else:
                self.out[i] = row
                if self.progress is not None:
                    self.progress(self.runs[i], row)
            self.done += 1
            self.cond.notify_all()


def run_local(runs: Sequence[RunSpec], jobs: int, progress: Progress | None = None) -> list[dict]:
    """Run in this process (jobs 1), or in it and ``jobs - 1`` spawned worker processes, each
    taking the next run when it is free: this process has the twin loaded already, so it
    works too rather than wait."""
    if jobs < 1:
        raise BackendError(f"--jobs must be >= 1, got {jobs}")
    if jobs == 1 or len(runs) == 1:
        out = []
        for r in runs:
            out.append(execute(r))
            if progress is not None:
                progress(r, out[-1])
        return out
    os.environ.setdefault("LP_NUM_THREADS", WORKER_ENV["LP_NUM_THREADS"])  # before this process renders
    env = {**WORKER_ENV, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    shared = _Shared(runs, progress)
    # spawn, not fork: a forked child would share the parent's GL and thread state
    with ProcessPoolExecutor(
        max_workers=min(jobs, len(runs)) - 1,
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(env,),
    ) as pool:

        def feed() -> None:
            i = shared.take()
            if i is not None:
                pool.submit(execute, runs[i]).add_done_callback(lambda f, i=i: returned(i, f))

        def returned(i: int, f: Future) -> None:
            if f.cancelled():
                return
            shared.finish(i, None if f.exception() else f.result(), f.exception())
            feed()

        for _ in range(min(jobs, len(runs)) - 1):
            feed()
        try:
            while (i := shared.take()) is not None:
                shared.finish(i, execute(runs[i]))
        except BaseException as e:
            shared.finish(-1, None, e)
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        with shared.cond:
            shared.cond.wait_for(lambda: shared.done == len(runs) or shared.error is not None)
        if shared.error is not None:
            pool.shutdown(wait=False, cancel_futures=True)
            raise shared.error
    return shared.out  # type: ignore[return-value]


RAY_MISSING = "--ray needs Ray: pip install 'rexarm_sim[cluster]' (or pip install 'ray[default]>=2.40,<3')"


def _import_ray():  # noqa: ANN202
    try:
        import ray
    except ImportError as e:
        raise BackendError(RAY_MISSING) from e
    return ray


def run_ray(runs: Sequence[RunSpec], address: str | None, progress: Progress | None = None) -> list[dict]:
    """Each run as a Ray task (one CPU each): no address starts Ray on this machine; an
    address joins that cluster, whose workers get the working directory uploaded as theirs
    (every task and controller file must be inside it; the twin installed on every node)."""
    ray = _import_ray()
    env = {**WORKER_ENV, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    sent = list(runs)
    if address:
        here = Path.cwd()
        outside = [p for r in runs for p in _files(r) if not _abs(p).is_relative_to(here)]
        if outside:
            raise BackendError(
                f"with --ray ADDRESS every task and controller file must be inside the working directory "
                f"{here} (uploaded to the cluster's workers); {outside[0]} is not"
            )
        runtime_env = {"working_dir": str(here), "excludes": _UPLOAD_EXCLUDES, "env_vars": env}
        sent = [_rooted(r, here) for r in runs]
    else:  # this machine: the workers see the same files and environment
        runtime_env = {"env_vars": env}
    ray.init(
        address=address or None,
        runtime_env=runtime_env,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
    )
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(execute)
        refs = {remote.remote(r): i for i, r in enumerate(sent)}
        out: list[dict | None] = [None] * len(runs)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            i = refs[done[0]]
            row = ray.get(done[0])
            out[i] = {**row, "task_file": runs[i].task, "controller": runs[i].controller}  # as written
            if progress is not None:
                progress(runs[i], out[i])
        return out  # type: ignore[return-value]
    finally:
        ray.shutdown()


#: Not uploaded to a cluster with the working directory.
_UPLOAD_EXCLUDES = [".git", ".venv", "venv", "__pycache__", "*.rrd"]


def _abs(p: Path) -> Path:
    """Absolute, without following links (a checkout linked into the folder is inside it)."""
    return Path(os.path.normpath(Path.cwd() / p))


def _rooted(r: RunSpec, here: Path) -> RunSpec:
    """The run with its paths relative to ``here``, which becomes the workers' "."."""
    task = str(_abs(Path(r.root) / r.task).relative_to(here))
    module, sep, name = r.controller.rpartition(":")
    controller = r.controller
    if module.endswith(".py") or "/" in module:
        controller = f"{_abs(Path(r.root) / module).relative_to(here)}{sep}{name}"
    return RunSpec(task, r.seed, controller, r.backend, ".")


def _files(r: RunSpec) -> list[Path]:
    files = [r.task_path()]
    module = r.controller.rpartition(":")[0]
    if module.endswith(".py") or "/" in module:
        files.append(Path(r.root) / module)
    return files
