"""Seeing: ``rexarm view`` (MuJoCo's interactive viewer on the twin, for desktop users) and the
``--view`` / ``--record`` options that rehearse, perceive and execute share.

Both viewers need a desktop; on a headless machine they stop before any work with one line
(ViewerUnavailable, exit 2) and point at ``--record FILE.rrd``, which works anywhere.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..errors import FileFormatError
from ..record import Recorder, ViewerUnavailable, require_display, rerun_viewer

__all__ = ["add_parser", "run", "add_seeing_options", "check_seeing_options", "recorder_for"]


def add_seeing_options(p: argparse.ArgumentParser, record_help: str = "rerun recording of the run") -> None:
    p.add_argument("--view", action="store_true", help="stream the run to a live rerun viewer (needs a desktop)")
    p.add_argument("--record", metavar="FILE.rrd", help=f"{record_help} (headless; open with `rerun FILE.rrd`)")


def check_seeing_options(args: argparse.Namespace) -> None:
    """Before any work: the --record folder exists, and with --view a rerun viewer can start."""
    if args.record and not Path(args.record).parent.resolve().is_dir():
        raise FileFormatError(f"--record: folder {Path(args.record).parent} does not exist")
    if args.view:
        rerun_viewer()


def recorder_for(args: argparse.Namespace, path: Path | str | None = None) -> Recorder:
    """The Recorder the options ask for (a no-op without --view and --record); ``path``
    overrides --record (one file per seed)."""
    target = path if path is not None else args.record
    return Recorder(target, spawn=args.view)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="open MuJoCo's interactive viewer on the twin (desktop)")
    p.add_argument("--scene", help="MJCF scene to open (default: the work cell, models/rexarm/scene.xml)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--layout", metavar="FILE", help="place this layout's blocks in the twin")
    g.add_argument("--task", metavar="TASK.toml", help="the start of this task (blocks and fixtures), seed --seed")
    p.add_argument("--seed", type=int, default=0, help="with --task: which seeded start (default 0)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..layout import load_layout
    from ..rehearsal.fixtures import build_twin
    from ..rehearsal.spec import load_task
    from ..rehearsal.types import StartState
    from ..twin import Twin
    from ..workcell import SCENE_XML

    scene = Path(args.scene) if args.scene else SCENE_XML
    if args.task:
        start = load_task(args.task).start(args.seed)
    elif args.layout:
        start = StartState(load_layout(args.layout))
    else:
        start = None
    twin = build_twin(start, scene=scene) if start is not None else Twin(scene)  # file errors first
    require_display("rexarm view (MuJoCo's interactive viewer)", "`rexarm perceive --layout FILE --record FILE.rrd` records the twin headless")
    _probe_window()
    import mujoco.viewer

    print(f"backend: sim (MuJoCo twin {scene.name}); close the window to quit", flush=True)
    mujoco.viewer.launch(twin.model, twin.data)
    return 0


def _probe_window() -> None:
    """A display variable can name a display that is not there: ask GLFW (what mujoco.viewer
    opens its window with) first, so that this fails as one line instead of the viewer's exit."""
    import warnings

    try:
        import glfw
    except ImportError as e:  # the GLFW library itself is missing
        raise ViewerUnavailable(f"cannot open a window: GLFW is not usable here ({e})") from e
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = glfw.init()
    if not ok:
        where = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
        raise ViewerUnavailable(f"cannot open a window on display {where!r} (GLFW failed to initialise)")
    glfw.terminate()
