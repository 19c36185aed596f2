"""The calibration's TOML file: written atomically, and parsed and checked into a Calibration
with a one-line FileFormatError naming what is missing or wrong (hw/ keeps the real robot's)."""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from ..files import read_toml
from ..workcell import BLOCK_COLOURS
from .calibration import METHODS, Calibration

__all__ = ["load_calibration", "save_calibration"]


def _rows(a: np.ndarray) -> str:
    a = np.atleast_2d(a)
    return "[" + ", ".join("[" + ", ".join(f"{v:.10g}" for v in row) + "]" for row in a) + "]"


def _vec(a: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.10g}" for v in np.ravel(a)) + "]"


def save_calibration(path: str | Path, cal: Calibration, comment: str = "") -> None:
    """Write the calibration TOML atomically (nothing half-written on failure)."""
    lines = [f"# rexarm_sim camera calibration. {comment}".rstrip(), f'method = "{cal.method}"', ""]
    lines += ["[depth]  # Z [m] = a_m * tan(raw / b + c), seed eq. (16)"]
    lines += [f"a_m = {cal.depth_coeffs[0]:.10g}", f"b = {cal.depth_coeffs[1]:.10g}", f"c = {cal.depth_coeffs[2]:.10g}", ""]
    lines += ["[registration]  # rgb_px = affine @ [depth_u, depth_v, 1], seed eq. (17)", f"affine = {_rows(cal.depth_to_rgb)}", ""]
    lines += ["[intrinsics]  # RGB camera", f"K = {_rows(cal.K)}", f"dist = {_vec(cal.dist)}  # k1 k2 p1 p2 k3", ""]
    lines += ["[extrinsics]  # P_cam = R @ P_world + t (OpenCV camera axes), metres"]
    lines += [f"R = {_rows(cal.R_cam_world)}", f"t = {_vec(cal.t_cam_world)}", ""]
    if cal.corner_affine is not None and cal.corner_plane is not None:
        lines += ["[corners]  # seed 4-corner method: world xy = affine @ [X, Y, 1]; board Z = plane . [X, Y, 1]"]
        lines += [f"affine = {_rows(cal.corner_affine)}", f"plane = {_vec(cal.corner_plane)}", ""]
    lines += ["[colours]  # reference RGB of each block colour"]
    lines += [f"{k} = {_vec(v)}" for k, v in cal.colours.items()]
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(lines) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


#: The calibration file's tables and their keys; [corners] is needed only by method "corners".
_TABLES = {"depth": ("a_m", "b", "c"), "registration": ("affine",), "intrinsics": ("K", "dist"),
           "extrinsics": ("R", "t"), "corners": ("affine", "plane"), "colours": tuple(BLOCK_COLOURS)}
_OPTIONAL = {"corners"}


def _numbers(v: object, where: str) -> np.ndarray:
    """A number or (nested) list of numbers as a float array; FileFormatError otherwise."""
    def ok(x: object) -> bool:
        if isinstance(x, list):
            return all(ok(y) for y in x)
        return isinstance(x, (int, float)) and not isinstance(x, bool)
    if not ok(v):
        raise FileFormatError(f"{where} must be numbers, got {v!r}")
    try:
        return np.array(v, float)
    except ValueError as e:  # ragged nesting
        raise FileFormatError(f"{where} must be a rectangular array of numbers, got {v!r}") from e


def load_calibration(path: str | Path) -> Calibration:
    """Parse and validate a calibration TOML; FileFormatError names what is missing or wrong:
    every table and key is checked, and [colours] must give every block colour's reference."""
    path, _, doc = read_toml(path, "calibration")
    needed = [t for t in _TABLES if t not in _OPTIONAL]
    for table in needed:
        if not isinstance(doc.get(table), dict):
            raise FileFormatError(f"{path}: missing [{table}] table (needed: {', '.join(needed)})")
    unknown = sorted(set(doc) - set(_TABLES) - {"method"})
    if unknown:
        raise FileFormatError(f"{path}: unknown key {unknown[0]!r} (accepted: method, {', '.join(f'[{t}]' for t in _TABLES)})")
    method = doc.get("method", "pnp")
    if method not in METHODS:
        raise FileFormatError(f"{path}: unknown method {method!r} (accepted: {', '.join(METHODS)})")
    if "corners" in doc and not isinstance(doc["corners"], dict):
        raise FileFormatError(f"{path}: corners must be a table ([corners] with {', '.join(_TABLES['corners'])})")
    if method == "corners" and "corners" not in doc:
        raise FileFormatError(f"{path}: method 'corners' needs a [corners] table ({', '.join(_TABLES['corners'])})")
    for table, keys in _TABLES.items():
        t = doc.get(table)
        if t is None:
            continue
        if table == "colours":  # named before what is missing: a misspelt colour explains both
            bad = sorted(set(t) - set(keys))
            if bad:
                raise FileFormatError(f"{path}: [colours] unknown colour {bad[0]!r} (accepted: {', '.join(keys)})")
        for k in keys:
            if k not in t:
                what = "a reference RGB for every block colour" if table == "colours" else ", ".join(keys)
                raise FileFormatError(f"{path}: [{table}] lacks {k} (needed: {what})")
        extra = sorted(set(t) - set(keys))
        if extra:
            raise FileFormatError(f"{path}: [{table}] unknown key {extra[0]!r} (accepted: {', '.join(keys)})")
    colours: dict[str, tuple[int, int, int]] = {}
    for k, v in doc["colours"].items():
        ok = isinstance(v, list) and len(v) == 3 and all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 255 for x in v)
        if not ok:
            raise FileFormatError(f"{path}: [colours] {k} must be [r, g, b] with integers 0..255, got {v!r}")
        colours[k] = (v[0], v[1], v[2])
    d, corners = doc["depth"], doc.get("corners", {})

    def arr(table: str, key: str) -> np.ndarray:
        return _numbers(doc[table][key], f"{path}: [{table}] {key}")

    raw = [d[k] for k in ("a_m", "b", "c")]
    ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in raw)
    if not ok or 0 in raw[:2]:
        raise FileFormatError(f"{path}: [depth] a_m, b and c must be finite numbers, a_m and b non-zero, got {raw}")
    coeffs = (float(raw[0]), float(raw[1]), float(raw[2]))
    try:
        cal = Calibration(
            depth_coeffs=coeffs,
            depth_to_rgb=arr("registration", "affine"),
            method=method,
            K=arr("intrinsics", "K"),
            dist=arr("intrinsics", "dist"),
            R_cam_world=arr("extrinsics", "R"),
            t_cam_world=arr("extrinsics", "t"),
            corner_affine=arr("corners", "affine") if corners else None,
            corner_plane=arr("corners", "plane") if corners else None,
            colours=colours,
            source=str(path),
        )
    except (TypeError, ValueError) as e:
        raise FileFormatError(f"{path}: malformed value ({e})") from e
    return cal
