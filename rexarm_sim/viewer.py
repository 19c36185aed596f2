"""Where a run is shown: whether a viewer (rerun's or MuJoCo's) can start on this machine, and
the rerun layout every recording opens with (record.Recorder logs into it)."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from .errors import BackendError

__all__ = ["ViewerUnavailable", "default_blueprint", "require_display", "rerun_viewer"]


class ViewerUnavailable(BackendError):
    """A viewer (rerun's or MuJoCo's) cannot start here: no display, or no viewer executable."""


def require_display(what: str, instead: str) -> None:
    """Raise ViewerUnavailable unless a desktop session is there to show a window (Linux: DISPLAY
    or WAYLAND_DISPLAY; other systems always have one). ``instead`` says what works headless."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerUnavailable(f"{what} needs a desktop: neither DISPLAY nor WAYLAND_DISPLAY is set (headless machine); {instead}")


def rerun_viewer() -> str:
    """Path of the rerun viewer executable (shipped with rerun-sdk); ViewerUnavailable if none
    is found next to this Python or on PATH, or no display is there to show it."""
    require_display("the rerun viewer (--view)", "use --record FILE.rrd and open it later with `rerun FILE.rrd`")
    beside = Path(sys.executable).parent / "rerun"
    exe = str(beside) if beside.is_file() else shutil.which("rerun")
    if exe is None:
        raise ViewerUnavailable(f"the rerun viewer executable was not found (looked in {beside.parent} and on PATH)")
    return exe


def default_blueprint():
    """3D work cell | camera image (RGB with registered depth over it, raw IR depth tabs) over
    the joint plots | state log, fault log and score (rerun.blueprint.Blueprint). rerun is
    imported here, not with the module: record.py sets its log level before rerun starts."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="work cell"),
            rrb.Vertical(
                rrb.Tabs(
                    rrb.Spatial2DView(origin="world/kinect/rgb", name="Kinect RGB + registered depth"),
                    rrb.Spatial2DView(origin="kinect/ir_depth", name="Kinect IR depth [m]"),
                ),
                rrb.TimeSeriesView(origin="joints", name="joints [rad]: planned / measured"),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.TextLogView(origin="state", name="state machine"),
                rrb.TextLogView(origin="faults", name="faults"),
                rrb.TextLogView(origin="score", name="score"),
            ),
            column_shares=[3, 3, 2],
        ),
        collapse_panels=True,
    )
