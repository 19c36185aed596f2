"""Waypoint files: joint-space waypoints in degrees, parsed once into typed data.

Format (TOML)::

    [settings]                  # optional
    speed_deg_s = 60            # v_max of the trajectory planner (fastest joint's peak speed)
    profile = "cubic"           # or "quintic"
    pause_s = 0.5               # dwell at each waypoint

    [[waypoint]]                # one table per waypoint, joints by name ...
    name = "reach"              # optional label
    base = 0.0
    shoulder = 45.8
    elbow = 57.3
    wrist1 = 28.6
    wrist2 = 57.3
    wrist3 = 0.0
    gripper = "open"            # optional: "open", "closed" or an angle in degrees

    [[waypoint]]                # ... or as one list in ARM_JOINTS order
    q_deg = [0, 0, 0, 0, 0, 0]

Every problem is reported as ``FILE:LINE: what is wrong (what is accepted)``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FileFormatError
from .files import read_toml
from .robot import ARM_JOINTS, GRIPPER_CLOSED_RAD, GRIPPER_OPEN_RAD, JOINT_SERVO, LOWER_RAD, SERVO_MODELS, UPPER_RAD
from .trajectory import ALPHA

__all__ = ["Waypoint", "WaypointFile", "load_waypoints", "cap_speed", "MAX_SPEED_RAD_S"]

#: The fastest peak speed a waypoint file may ask for [rad/s]: the slowest arm servo's no-load
#: speed, since the fastest joint of a segment can be any of them.
_SLOWEST = min((SERVO_MODELS[JOINT_SERVO[j]] for j in ARM_JOINTS), key=lambda m: m.no_load_speed_rad_s)
MAX_SPEED_RAD_S = _SLOWEST.no_load_speed_rad_s

_SETTINGS_KEYS = {"speed_deg_s", "profile", "pause_s"}
_WAYPOINT_KEYS = set(ARM_JOINTS) | {"q_deg", "gripper", "name"}


@dataclass(frozen=True)
class Waypoint:
    q_rad: np.ndarray  # six arm joints
    gripper_rad: float | None  # None: leave the gripper as it is
    name: str
    line: int


@dataclass(frozen=True)
class WaypointFile:
    path: Path
    waypoints: tuple[Waypoint, ...]
    speed_rad_s: float = math.radians(60.0)
    profile: str = "cubic"
    pause_s: float = 0.5
    note: str = ""  # what was changed on reading (a speed clipped), for the CLI to print


def cap_speed(speed_deg_s: float, where: str) -> tuple[float, str]:
    """speed_deg_s clipped to MAX_SPEED_RAD_S, in [rad/s], and a note naming the servo when it
    was clipped ("" otherwise). Used for the file's speed_deg_s and for --speed-deg-s alike."""
    cap_deg = math.degrees(MAX_SPEED_RAD_S)
    if speed_deg_s <= cap_deg:
        return math.radians(speed_deg_s), ""
    joints = ", ".join(j for j in ARM_JOINTS if JOINT_SERVO[j] == _SLOWEST.name)
    return MAX_SPEED_RAD_S, (
        f"{where}: speed_deg_s {speed_deg_s:g} is beyond the {_SLOWEST.name}'s no-load speed "
        f"({cap_deg:.0f} deg/s; {joints}); clipped to {cap_deg:.0f} deg/s"
    )


def _key_lines(text: str) -> tuple[dict[str, int], list[tuple[int, dict[str, int]]]]:
    """Line numbers of top-level/settings keys and of each [[waypoint]] table and its keys."""
    settings: dict[str, int] = {}
    blocks: list[tuple[int, dict[str, int]]] = []
    current: dict[str, int] | None = None
    for n, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if re.match(r"^\[\[\s*waypoint\s*\]\]", s):
            current = {}
            blocks.append((n, current))
        elif re.match(r"^\[", s):
            current = settings
            settings.setdefault("[" + s.strip("[] ") + "]", n)
        elif m := re.match(r"^([A-Za-z0-9_\-\"']+)\s*=", s):
            (current if current is not None else settings).setdefault(m.group(1).strip("\"'"), n)
    return settings, blocks


def _number(value: object, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise FileFormatError(f"{where}: {what} must be a finite number, got {value!r}")
    return float(value)


def load_waypoints(path: str | Path) -> WaypointFile:
    """Parse and validate a waypoint file; raises FileFormatError naming the line."""
    path, text, doc = read_toml(path, "waypoint")
    key_lines, blocks = _key_lines(text)

    unknown = set(doc) - {"settings", "waypoint"}
    if unknown:
        k = sorted(unknown)[0]
        raise FileFormatError(
            f"{path}:{key_lines.get(k, key_lines.get('[' + k + ']', 1))}: unknown key {k!r} "
            "(accepted: [settings], [[waypoint]])"
        )
    settings = doc.get("settings", {})
    if not isinstance(settings, dict):
        raise FileFormatError(f"{path}:{key_lines.get('settings', 1)}: 'settings' must be a table")
    for k in settings:
        if k not in _SETTINGS_KEYS:
            raise FileFormatError(
                f"{path}:{key_lines.get(k, 1)}: unknown setting {k!r} (accepted: {', '.join(sorted(_SETTINGS_KEYS))})"
            )
    speed = _number(settings.get("speed_deg_s", 60.0), f"{path}:{key_lines.get('speed_deg_s', 1)}", "speed_deg_s")
    if speed <= 0:
        raise FileFormatError(f"{path}:{key_lines['speed_deg_s']}: speed_deg_s must be > 0, got {speed:g}")
    pause = _number(settings.get("pause_s", 0.5), f"{path}:{key_lines.get('pause_s', 1)}", "pause_s")
    if pause < 0:
        raise FileFormatError(f"{path}:{key_lines['pause_s']}: pause_s must be >= 0, got {pause:g}")
    profile = settings.get("profile", "cubic")
    if not isinstance(profile, str) or profile not in ALPHA:
        raise FileFormatError(
            f"{path}:{key_lines.get('profile', 1)}: unknown profile {profile!r} (accepted: {', '.join(ALPHA)})"
        )

    raw = doc.get("waypoint", [])
    if not isinstance(raw, list) or not raw:
        raise FileFormatError(f"{path}:1: no [[waypoint]] tables (at least one is needed)")
    waypoints = [_parse_waypoint(path, i, wp, blocks[i] if i < len(blocks) else (1, {})) for i, wp in enumerate(raw)]
    speed_rad_s, note = cap_speed(speed, f"{path}:{key_lines.get('speed_deg_s', 1)}")
    return WaypointFile(path, tuple(waypoints), speed_rad_s, profile, pause, note)


def _parse_waypoint(path: Path, i: int, wp: dict, block: tuple[int, dict[str, int]]) -> Waypoint:
    header, lines = block
    if not isinstance(wp, dict):
        raise FileFormatError(f"{path}:{header}: waypoint {i + 1} must be a table ([[waypoint]]), got {wp!r}")

    def at(key: str | None = None) -> str:
        return f"{path}:{lines.get(key, header) if key else header}: waypoint {i + 1}"

    for k in wp:
        if k not in _WAYPOINT_KEYS:
            raise FileFormatError(
                f"{at(k)}: unknown key {k!r} (accepted: {', '.join(ARM_JOINTS)}, q_deg, gripper, name)"
            )
    named = [j for j in ARM_JOINTS if j in wp]
    if "q_deg" in wp:
        if named:
            raise FileFormatError(f"{at('q_deg')}: give either q_deg or the joints by name, not both")
        q = wp["q_deg"]
        if not isinstance(q, list) or len(q) != len(ARM_JOINTS):
            n = len(q) if isinstance(q, list) else "not a list"
            raise FileFormatError(
                f"{at('q_deg')}: q_deg needs {len(ARM_JOINTS)} angles ({', '.join(ARM_JOINTS)}), got {n}"
            )
        q_deg = [_number(v, at("q_deg"), f"q_deg[{k}] ({ARM_JOINTS[k]})") for k, v in enumerate(q)]
        key_of = {j: "q_deg" for j in ARM_JOINTS}
    else:
        missing = [j for j in ARM_JOINTS if j not in wp]
        if missing:
            raise FileFormatError(
                f"{at()}: missing joint {', '.join(missing)} (each waypoint needs {', '.join(ARM_JOINTS)} or q_deg)"
            )
        q_deg = [_number(wp[j], at(j), j) for j in ARM_JOINTS]
        key_of = {j: j for j in ARM_JOINTS}
    for k, j in enumerate(ARM_JOINTS):
        lo, hi = math.degrees(LOWER_RAD[k]), math.degrees(UPPER_RAD[k])
        if not lo - 1e-9 <= q_deg[k] <= hi + 1e-9:
            raise FileFormatError(f"{at(key_of[j])}: {j} = {q_deg[k]:g} deg is outside its limits [{lo:g}, {hi:g}]")

    gripper = wp.get("gripper")
    g_rad: float | None
    if gripper is None:
        g_rad = None
    elif gripper == "open":
        g_rad = GRIPPER_OPEN_RAD
    elif gripper == "closed":
        g_rad = GRIPPER_CLOSED_RAD
    elif isinstance(gripper, str):
        raise FileFormatError(f"{at('gripper')}: gripper = {gripper!r} (accepted: \"open\", \"closed\", degrees)")
    else:
        g = _number(gripper, at("gripper"), "gripper")
        lo, hi = math.degrees(LOWER_RAD[6]), math.degrees(UPPER_RAD[6])
        if not lo <= g <= hi:
            raise FileFormatError(f"{at('gripper')}: gripper = {g:g} deg is outside its limits [{lo:g}, {hi:g}]")
        g_rad = math.radians(g)
    name = wp.get("name", f"waypoint {i + 1}")
    if not isinstance(name, str):
        raise FileFormatError(f"{at('name')}: name must be a string, got {name!r}")
    return Waypoint(np.radians(q_deg), g_rad, name, lines.get("name", header))
