"""``rexarm teach OUT.toml``: teach-and-repeat. Record waypoints on a key press into the file
``rexarm execute`` plays back with planned trajectories.

On the real arm (``--backend hw``) the arm joints are limp (torque limit 0) and moved by hand;
the gripper keeps its torque so it can close on a block. In the twin (``--backend sim``) the
joints are typed and the arm is driven there (a planned segment, then the sag taken out), so
what is recorded is where the servos' encoders say the arm is, on either backend.

Commands, one per line, from the terminal or piped on stdin (see HELP). Nothing is written
until "q"; an error, the E-stop, Ctrl-C or the end of stdin without "q" leave OUT untouched.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from ..arm.base import Arm
from ..arm.sim import DEFAULT_TORQUE_LIMIT
from ..control.follow import GRIPPER_MOVE_S, SETTLE_S, follow
from ..control.skills import hold_at
from ..errors import FileFormatError
from ..robot import ARM_JOINTS, GRIPPER_CLOSED_RAD, GRIPPER_OPEN_RAD, LOWER_RAD, UPPER_RAD
from ..trajectory import plan_segment
from ..waypoints import cap_speed
from .common import (EStopKey, EStopped, add_backend_option, add_log_option, add_plant_option, bridge_log, open_arm,
                     write_text)

HELP = """commands, one per line:
  base=30 shoulder=-20   move the named arm joints to these angles [deg] (twin only)
  0 30 45 0 60 0         move all six arm joints [deg] (twin only)
  r [NAME], or Enter     record a waypoint: the measured joints and the gripper state
  g                      toggle the gripper (open <-> closed)
  p                      print the measured joints
  e                      E-stop: torque off, quit without writing
  q                      write OUT and quit (stdin ending without q writes nothing)
  h                      this help"""

_N = len(ARM_JOINTS)
_LO_DEG, _HI_DEG = np.degrees(LOWER_RAD[:_N]), np.degrees(UPPER_RAD[:_N])


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("teach", help="record waypoints by hand (hw: torque off) or typed (twin), for `rexarm execute`")
    p.add_argument("out", metavar="OUT.toml", help="waypoint file to write (on 'q')")
    add_backend_option(p)
    add_plant_option(p)
    add_log_option(p)
    p.add_argument("--speed-deg-s", type=float, default=60.0, help="speed_deg_s written for playback (default 60) and of typed moves")
    p.set_defaults(run=run)


def parse_joints(line: str, q_now_deg: np.ndarray) -> np.ndarray:
    """Arm joints [deg] from a typed line: six numbers, or name=value pairs (the others stay)."""
    words = line.replace(",", " ").split()
    q = np.array(q_now_deg, float)
    if all("=" not in w for w in words):
        try:
            vals = [float(w) for w in words]
        except ValueError:
            raise FileFormatError(f"{line!r}: not a command (h lists them)") from None
        if len(vals) != _N:
            raise FileFormatError(f"{line!r}: {len(vals)} angles, expected {_N} ({' '.join(ARM_JOINTS)}) or name=deg pairs")
        q[:] = vals
    else:
        for w in words:
            name, _, val = w.partition("=")
            if name not in ARM_JOINTS:
                raise FileFormatError(f"{line!r}: unknown joint {name!r} (accepted: {', '.join(ARM_JOINTS)})")
            try:
                q[ARM_JOINTS.index(name)] = float(val)
            except ValueError:
                raise FileFormatError(f"{line!r}: {name} = {val!r} is not a number of degrees") from None
    for j, v, lo, hi in zip(ARM_JOINTS, q, _LO_DEG, _HI_DEG):
        if not (math.isfinite(v) and lo <= v <= hi):
            raise FileFormatError(f"{line!r}: {j} = {v:g} deg is outside its limits [{lo:g}, {hi:g}]")
    return q


def waypoint_text(recorded: list[tuple[str, np.ndarray, str]], speed_deg_s: float, source: str) -> str:
    """The waypoint file (waypoints.py format) of recorded (name, q_deg, gripper) entries."""
    lines = [f"# Taught with `rexarm teach` ({source}); play back with `rexarm execute`.", "",
             "[settings]", f"speed_deg_s = {speed_deg_s:g}", 'profile = "cubic"', "pause_s = 0.5"]
    for name, q_deg, gripper in recorded:
        q = np.clip(np.round(q_deg, 3), _LO_DEG, _HI_DEG)
        lines += ["", "[[waypoint]]", f"name = {json.dumps(name)}",
                  "q_deg = [" + ", ".join(f"{v:.3f}" for v in q) + "]", f'gripper = "{gripper}"']
    return "\n".join(lines) + "\n"


def limp_arm(arm: Arm) -> None:
    """Torque limit 0 on the six arm joints (they hold nothing and follow the hand), the
    gripper's kept (it must close on a block)."""
    arm.set_torque_limits(np.r_[np.zeros(_N), DEFAULT_TORQUE_LIMIT])


class Teacher:
    """The teach session on one arm: moves (twin), the gripper, and what has been recorded."""

    def __init__(self, arm: Arm, speed_rad_s: float, *, typed: bool) -> None:
        self.arm, self.speed_rad_s, self.typed = arm, speed_rad_s, typed
        self.recorded: list[tuple[str, np.ndarray, str]] = []
        g = arm.feedback().positions_rad[_N]
        self.gripper = "closed" if g > 0.5 * (GRIPPER_OPEN_RAD + GRIPPER_CLOSED_RAD) else "open"

    def q_deg(self) -> np.ndarray:
        return np.degrees(self.arm.feedback().positions_rad[:_N])

    def show(self) -> str:
        return " ".join(f"{j} {v:.1f}" for j, v in zip(ARM_JOINTS, self.q_deg())) + f"; gripper {self.gripper}"

    def command(self, line: str) -> bool:
        """Carry out one command line; False on "q". Raises FileFormatError on a bad line."""
        word = line.strip()
        head, _, rest = word.partition(" ")
        if word in ("q", "quit"):
            return False
        if word in ("h", "help", "?"):
            print(HELP)
        elif word == "e":
            print("E-stop ('e'): torque released, nothing written", file=sys.stderr, flush=True)
            raise EStopped("e")
        elif word == "" or head == "r":
            name = rest.strip() or f"taught {len(self.recorded) + 1}"
            self.recorded.append((name, self.q_deg(), self.gripper))
            print(f"recorded {name}: {self.show()}")
        elif word == "g":
            self.gripper = "closed" if self.gripper == "open" else "open"
            with EStopKey(self.arm, announce=False):
                self.arm.set_gripper(GRIPPER_CLOSED_RAD if self.gripper == "closed" else GRIPPER_OPEN_RAD)
                self.arm.wait(GRIPPER_MOVE_S)
            print(f"gripper {self.gripper}")
        elif word == "p":
            print(self.show())
        elif not self.typed:
            raise FileFormatError(f"{word!r}: on the real arm move the joints by hand (typed joints are for the twin)")
        else:
            self.move(np.radians(parse_joints(word, self.q_deg())))
            print(self.show())
        return True

    def move(self, q_rad: np.ndarray) -> None:
        """Drive the arm joints to q_rad on a planned segment, then hold there against the sag."""
        with EStopKey(self.arm, announce=False):
            follow(self.arm, plan_segment(self.arm.feedback().positions_rad[:_N], q_rad, self.speed_rad_s))
            self.arm.wait(SETTLE_S)
            hold_at(self.arm, q_rad)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if not out.parent.resolve().is_dir():
        raise FileFormatError(f"{out}: folder {out.parent} does not exist")
    if not args.speed_deg_s > 0 or not math.isfinite(args.speed_deg_s):
        raise FileFormatError(f"--speed-deg-s must be a finite number > 0, got {args.speed_deg_s:g}")
    speed_rad_s, note = cap_speed(args.speed_deg_s, "--speed-deg-s")
    if note:
        print(f"note: {note}", file=sys.stderr, flush=True)
    interactive = sys.stdin.isatty()
    with open_arm(args) as arm, bridge_log(arm, args.log):
        source = arm.describe()
        typed = args.backend != "hw"
        if not typed:
            limp_arm(arm)
            print("arm joints limp (torque limit 0): move the arm by hand; the gripper keeps its torque")
        teacher = Teacher(arm, speed_rad_s, typed=typed)
        print(f"{teacher.show()}\n'h' lists the commands; 'q' writes {out}", flush=True)
        n = 0
        while True:
            n += 1
            try:
                line = input("teach> " if interactive else "")
            except EOFError:
                raise FileFormatError(f"stdin ended without 'q' after {len(teacher.recorded)} waypoints: nothing written to {out}") from None
            try:
                if not teacher.command(line):
                    break
            except FileFormatError as e:
                if not interactive:
                    raise FileFormatError(f"stdin line {n}: {e}") from e
                print(f"? {e}", file=sys.stderr, flush=True)
    if not teacher.recorded:
        raise FileFormatError(f"no waypoint recorded ('r' or Enter records one): nothing written to {out}")
    write_text(out, waypoint_text(teacher.recorded, math.degrees(speed_rad_s), source))
    print(f"wrote {len(teacher.recorded)} waypoints to {out}")
    return 0
