"""Where a rehearsal's wall time goes, per event: a table of shares by layer. Prints; asserts
nothing.

Layers, each timed exclusively (a layer's time excludes the layers it calls):
  render     scene updates, renders and read-backs (RGB and depth; SimKinect's OffscreenRenderer
             and mujoco.Renderer), the depth's linearisation included
  sensor     SimKinect around the renders: distortion, noise, shadows, quantisation
  detect     BlockDetector: registration, height map, blobs, faces, colour, fusion
  plan       planning: IK, grasp search, clearance and sweep checks, trajectories, strokes
  physics    Twin.step (mj_step in blocks)
  record     the rerun recorder (only with --record)
  other      the rest: state machine, trajectory following, policies, scoring hooks
Set-up (twin compile, renderer and detector construction) is timed apart: the rehearsal's own
speed figure (sim s / wall s) starts after it. sim/cpu divides by the process's CPU time over
the run instead (all threads, the renderer's included): what one core would need, and less
at the mercy of other load on the machine than wall time. plan cpu s: the planning layer's own
CPU time (its thread's), the least disturbed by other load.

    python bench/profile_rehearse.py [--seeds 0,1] [--only pick_n_stack,line_em_up] [--record]
"""

from __future__ import annotations

import argparse
import functools
import inspect
import sys
import tempfile
import time
from pathlib import Path

import mujoco

from rexarm_sim import kinematics, trajectory
from rexarm_sim.camera.render import OffscreenRenderer
from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.control import slide
from rexarm_sim.control.slide import geometry as slide_geometry, strokes as slide_strokes
from rexarm_sim.control.state_machine import StateMachine
from rexarm_sim.perception import detect, registration
from rexarm_sim.planning import grasps, pick_place
from rexarm_sim.policies import available, line_up, stacking, wacky
from rexarm_sim.rehearsal.run import rehearse
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.twin import Twin

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("render", "sensor", "detect", "plan", "physics", "record", "other")


class LayerClock:
    """Exclusive wall time per layer, from wrappers that push and pop a stack of layers."""

    def __init__(self) -> None:
        self.total = dict.fromkeys(LAYERS + ("setup",), 0.0)
        self.calls = dict.fromkeys(LAYERS + ("setup",), 0)
        self.cpu = dict.fromkeys(LAYERS + ("setup",), 0.0)  # the calling thread's CPU time, exclusive
        self._stack: list[list] = []  # [layer, time spent in nested layers, CPU time in them]

    def wrap(self, layer: str, fn):
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            if self._stack and self._stack[-1][0] == layer:  # same layer nested: no bookkeeping
                return fn(*args, **kwargs)
            entry = [layer, 0.0, 0.0]
            self._stack.append(entry)
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                dt, dc = time.perf_counter() - t0, time.thread_time() - c0
                self._stack.pop()
                self.total[layer] += dt - entry[1]
                self.cpu[layer] += dc - entry[2]
                self.calls[layer] += 1
                if self._stack:
                    self._stack[-1][1] += dt
                    self._stack[-1][2] += dc

        return timed

    def reset(self) -> None:
        for k in self.total:
            self.total[k], self.calls[k], self.cpu[k] = 0.0, 0, 0.0


def _patch_function(clock: LayerClock, layer: str, module, name: str) -> None:
    """Wrap module.name and every rexarm_sim module's binding of the same function."""
    orig = getattr(module, name)
    timed = clock.wrap(layer, orig)
    for mod in list(sys.modules.values()):
        if getattr(mod, "__name__", "").startswith("rexarm_sim") and getattr(mod, name, None) is orig:
            setattr(mod, name, timed)


def _patch_module(clock: LayerClock, layer: str, module) -> None:
    for name, obj in list(vars(module).items()):
        if inspect.isfunction(obj) and obj.__module__ == module.__name__:
            _patch_function(clock, layer, module, name)


def _patch_method(clock: LayerClock, layer: str, cls, name: str) -> None:
    raw = vars(cls).get(name)
    if isinstance(raw, staticmethod):
        setattr(cls, name, staticmethod(clock.wrap(layer, raw.__func__)))
    else:
        setattr(cls, name, clock.wrap(layer, getattr(cls, name)))


def instrument(clock: LayerClock) -> None:
    for name in ("update_scene", "render"):
        _patch_method(clock, "render", mujoco.Renderer, name)
    for name in ("rgb_gl", "depth_gl", "linear_depth_m"):  # SimKinect's own renderer
        _patch_method(clock, "render", OffscreenRenderer, name)
    for name in ("grab", "render_rgb", "render_depth_m"):
        _patch_method(clock, "sensor", SimKinect, name)
    _patch_method(clock, "setup", SimKinect, "__init__")
    _patch_method(clock, "setup", Twin, "__init__")
    _patch_method(clock, "setup", detect.BlockDetector, "__init__")
    for name in ("detect", "detect_fused"):
        _patch_method(clock, "detect", detect.BlockDetector, name)
    _patch_function(clock, "detect", registration, "fuse_frames")
    for module in (kinematics, trajectory, grasps, pick_place):
        _patch_module(clock, "plan", module)
    for name in ("plan_stroke", "transit", "transit_clear", "walk", "_entries", "_could_push", "_reach", "solve"):
        _patch_function(clock, "plan", slide_strokes, name)
    _patch_function(clock, "plan", slide_geometry, "hand_clear")
    _patch_method(clock, "plan", slide.Slider, "_plan_line")
    for module in (stacking, wacky, line_up):
        for name in ("free_spots", "_plans_direct"):
            if hasattr(module, name):
                _patch_function(clock, "plan", module, name)
    _patch_method(clock, "physics", Twin, "step")
    try:
        from rexarm_sim import record
    except ImportError:
        return
    for name, obj in list(vars(record.Recorder).items()):
        if inspect.isfunction(obj) and name.startswith("log_"):
            _patch_method(clock, "record", record.Recorder, name)


def _cpu_clock(cpu: list[float]):
    """Wrap StateMachine.run to add its process CPU time [s] to cpu[0]."""
    run = StateMachine.run

    @functools.wraps(run)
    def timed(self):
        t0 = time.process_time()
        try:
            return run(self)
        finally:
            cpu[0] += time.process_time() - t0

    StateMachine.run = timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    ap.add_argument("--only", default="", help="comma-separated task file stems")
    ap.add_argument("--record", action="store_true", help="record each run to a temporary .rrd")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    only = {s for s in args.only.split(",") if s}
    clock = LayerClock()
    instrument(clock)
    cpu = [0.0]
    _cpu_clock(cpu)
    head = f"{'task':<22}{'sim/wall':>9}{'sim/cpu':>8}{'wall s':>8}{'setup s':>8}"
    head += "".join(f"{k:>8}" for k in LAYERS) + f"{'plan cpu s':>11}"
    print("wall time of each rehearsal by layer, % of the run after set-up "
          f"(seeds {','.join(map(str, seeds))}; one process, the layers timed exclusively)")
    print(head)
    for path in sorted((ROOT / "tasks").glob("*.toml")):
        if only and path.stem not in only:
            continue
        spec = load_task(path)
        if spec.event not in available():
            continue
        sim = wall = setup = plan_cpu = 0.0
        cpu[0] = 0.0
        shares = dict.fromkeys(LAYERS, 0.0)
        outcomes = []
        for seed in seeds:
            recorder = None
            if args.record:
                from rexarm_sim.record import Recorder

                recorder = Recorder(Path(tempfile.mkdtemp()) / "run.rrd")
            clock.reset()
            rec = rehearse(spec, seed, recorder=recorder)
            if recorder is not None:
                recorder.close()
            ep = rec.episode
            sim += ep.sim_time_s
            wall += ep.wall_time_s
            setup += clock.total["setup"]
            plan_cpu += clock.cpu["plan"]
            # the layers' times inside the run (set-up and scoring fall outside ep.wall_time_s)
            inside = {k: clock.total[k] for k in LAYERS if k != "other"}
            inside["other"] = max(0.0, ep.wall_time_s - sum(inside.values()))
            for k in LAYERS:
                shares[k] += inside[k]
            outcomes.append(f"{seed}:{rec.score.score:g}/{ep.sim_time_s:.3f}s")
        row = f"{spec.name:<22}{sim / wall:9.1f}{sim / cpu[0]:8.1f}{wall:8.2f}{setup:8.2f}"
        row += "".join(f"{100 * shares[k] / wall:7.0f}%" for k in LAYERS) + f"{plan_cpu:11.2f}"
        print(row + "   " + " ".join(outcomes))


if __name__ == "__main__":
    main()
