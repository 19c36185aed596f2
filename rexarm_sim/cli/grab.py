"""``rexarm grab --pixel U V`` and ``rexarm place --pixel U V``: click-to-grab and click-to-place.

The pixel (of the RGB image, as `rexarm perceive --save-frames` or the viewer shows it) and the
registered depth there give a world point through the calibration; ``grab`` picks the detected
block nearest it and carries it home, ``place`` puts it down at the clicked point (or on the
block whose top was clicked). Both print the world coordinates they used.

The world persists in a session file (default under the user's cache folder, ``--session``):
``grab --layout FILE`` starts a fresh scene, every successful command saves the twin's state.
In the twin only: ``--backend sim``, or ``--backend hw --port virtual`` (the Dynamixel bridge on
a virtual bus of the same twin). A real arm would have to stay powered between the two
commands, which every command's exit forbids (torque is released), so a real port is refused.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..camera.sim import SimKinect
from ..errors import BackendError, FileFormatError
from ..layout import load_layout
from ..operator import (
    check_pixel, click_point, default_session_path, fresh_twin, grab_at, load_session, look, place_at,
    restore_twin, save_state,
)
from ..perception import BlockDetector, load_calibration
from ..planning.pick_place import HOME_Q
from ..workcell import TWIN_CALIBRATION
from .common import EStopKey, add_backend_option, open_arm, write_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    for name, what in (("grab", "pick the block at a clicked pixel (twin)"), ("place", "put the held block down at a clicked pixel (twin)")):
        p = sub.add_parser(name, help=what)
        p.add_argument("--pixel", nargs=2, type=float, metavar=("U", "V"), required=True, help="RGB pixel: column U, row V")
        if name == "grab":
            p.add_argument("--layout", help="start a fresh scene from this layout TOML (replaces the session)")
        p.add_argument("--session", help=f"session file carrying the world between commands (default {default_session_path()})")
        p.add_argument("--calibration", help=f"calibration TOML (default {TWIN_CALIBRATION.name})")
        add_backend_option(p)
        p.set_defaults(run=run, **({} if name == "grab" else {"layout": None}))


def _world(args: argparse.Namespace):  # noqa: ANN202  (blocks, twin, q_cmd, held, session path)
    if args.backend == "hw" and args.port != "virtual":
        raise BackendError(
            f"{args.command} on --backend hw needs --port virtual (the twin): a real arm would have to keep "
            f"holding between `grab` and `place`, and every command releases torque when it exits (got --port {args.port!r})"
        )
    path = Path(args.session) if args.session else default_session_path()
    if args.layout:
        blocks = tuple(load_layout(args.layout).twin_blocks())
        return blocks, fresh_twin(blocks), HOME_Q.copy(), None, path
    s = load_session(path)
    return s.blocks, restore_twin(s, str(path)), s.q_cmd_rad, s.held, path


def run(args: argparse.Namespace) -> int:
    u, v = args.pixel
    check_pixel(u, v)
    blocks, twin, q_cmd, held, path = _world(args)
    if args.command == "grab" and held is not None:
        raise FileFormatError(f"already holding the {held.colour} block (session {path}): `rexarm place --pixel U V` it first")
    if args.command == "place" and held is None:
        raise FileFormatError(f"nothing held (session {path}): `rexarm grab --pixel U V` a block first")
    cal_path = Path(args.calibration) if args.calibration else TWIN_CALIBRATION
    detector = BlockDetector(load_calibration(cal_path))
    with open_arm(args, twin=twin) as arm, SimKinect(twin) as cam:
        print(f"camera: {cam.describe()}; calibration: {cal_path}; session: {path}", flush=True)
        if held is not None:
            arm.close_gripper()  # a servo restored with torque on holds where it is: squeeze again
        with EStopKey(arm):
            frames = look(arm, cam)
            click = click_point(detector, frames, u, v)
            print(f"clicked {click.describe()}", flush=True)
            if args.command == "grab":
                held, det, q_cmd = grab_at(arm, detector, frames, click, q_cmd)
                x, y, z = det.xyz_m * 1e3
                print(f"grabbed the {det.colour} block: top-face centre ({x:.1f}, {y:.1f}, {z:.1f}) mm, "
                      f"yaw {math.degrees(det.yaw_rad):.1f} deg; holding it at home")
            else:
                bottom, on, q_cmd = place_at(arm, detector, frames, click, held, q_cmd)
                x, y, z = bottom * 1e3
                where = f"on the {on.colour} block" if on is not None else "on the board"
                print(f"placed the {held.colour} block {where}: bottom-face centre ({x:.1f}, {y:.1f}, {z:.1f}) mm")
                held = None
        session = save_state(twin, blocks, q_cmd, held)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, session.as_dict())
    print(f"session saved: {path}")
    return 0
