"""Running RunSpecs: in this process, in N worker processes (each with its own twin and
renderer), or as Ray tasks. Every way gives the same results, in the suite's order."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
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


def run_local(runs: Sequence[RunSpec], jobs: int, progress: Progress | None = None) -> list[dict]:
    """Run in this process (jobs 1) or in ``jobs`` spawned worker processes."""
    if jobs < 1:
        raise BackendError(f"--jobs must be >= 1, got {jobs}")
    out: list[dict | None] = [None] * len(runs)
    if jobs == 1 or len(runs) == 1:
        for i, r in enumerate(runs):
            out[i] = execute(r)
            if progress is not None:
                progress(r, out[i])
        return out  # type: ignore[return-value]
    env = {**WORKER_ENV, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    # spawn, not fork: a forked child would share the parent's GL and thread state
    with ProcessPoolExecutor(
        max_workers=min(jobs, len(runs)),
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(env,),
    ) as pool:
        futures = {pool.submit(execute, r): i for i, r in enumerate(runs)}
        try:
            for f in as_completed(futures):
                i = futures[f]
                out[i] = f.result()
                if progress is not None:
                    progress(runs[i], out[i])
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return out  # type: ignore[return-value]


RAY_MISSING = "--ray needs Ray: pip install 'rexarm_sim[cluster]' (or pip install 'ray[default]>=2.40,<3')"


def _import_ray():  # noqa: ANN202
    try:
        import ray
    except ImportError as e:
        raise BackendError(RAY_MISSING) from e
    return ray


def run_ray(
    runs: Sequence[RunSpec], address: str | None, root: Path, progress: Progress | None = None
) -> list[dict]:
    """Each run as a Ray task (one CPU each): no address starts Ray on this machine; an
    address joins that cluster, whose workers get the suite's folder as working directory."""
    ray = _import_ray()
    env = {**WORKER_ENV, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    if address:
        outside = [r for r in runs for p in _files(r) if not p.resolve().is_relative_to(root)]
        if outside:
            raise BackendError(
                f"with --ray ADDRESS every task and controller file must be inside the suite's folder "
                f"{root} (uploaded as the workers' working directory); {_files(outside[0])[0]} is not"
            )
        runtime_env = {"working_dir": str(root), "excludes": [".git", ".venv", "*.rrd"], "env_vars": env}
        runs = [replace(r, root=".") for r in runs]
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
        refs = {remote.remote(r): i for i, r in enumerate(runs)}
        out: list[dict | None] = [None] * len(runs)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            i = refs[done[0]]
            out[i] = ray.get(done[0])
            if progress is not None:
                progress(runs[i], out[i])
        return out  # type: ignore[return-value]
    finally:
        ray.shutdown()


def _files(r: RunSpec) -> list[Path]:
    files = [r.task_path()]
    module = r.controller.rpartition(":")[0]
    if module.endswith(".py") or "/" in module:
        files.append(Path(r.root) / module)
    return files
