"""The Kinect v1 sensor model: raw 11-bit depth, its noise, range, projector shadows, and the
RGB lens distortion. Pure functions of arrays plus the constants, each with its source.

Used by the simulated camera (to make frames) and by calibration (to read them): raw_to_m is
seed eq. (16), m_to_raw its exact inverse.
"""

from __future__ import annotations

import functools

import cv2
import mujoco
import numpy as np

from ..errors import ModelError
from .base import DEPTH_INVALID

__all__ = [
    "DEPTH_A_M",
    "DEPTH_B",
    "DEPTH_C",
    "NEAR_M",
    "FAR_M",
    "PROJECTOR_X_FROM_IR_M",
    "RGB_DISTORTION",
    "raw_to_m",
    "m_to_raw",
    "depth_to_raw",
    "sigma_z_m",
    "projector_shadow",
    "camera_matrix",
    "distortion_maps",
]

# Seed eq. (16): Z [m] = 0.1236 * tan(d / 2842.5 + 1.1863), d the raw 11-bit value.
DEPTH_A_M = 0.1236
DEPTH_B = 2842.5
DEPTH_C = 1.1863
#: Valid range [m]: eq. (16) reaches 0.30 m at d = 0, but the device reports nothing nearer
#: than ~0.5 m (OpenKinect measurements [infer]); far limit ~4 m, past the work cell anyway.
NEAR_M = 0.5
FAR_M = 4.0
#: The IR projector sits 75 mm from the IR camera along the baseline, on the far side from the
#: RGB camera (REFERENCE.md section 4): -75 mm along the IR camera's image x axis.
PROJECTOR_X_FROM_IR_M = -0.075
#: RGB lens distortion (k1, k2, p1, p2, k3): a course team's estimate for this Kinect model.
RGB_DISTORTION = (0.2271, -0.7300, -0.00118, -0.00175, 0.8073)


def raw_to_m(raw: np.ndarray) -> np.ndarray:
    """Raw 11-bit depth -> metres (seed eq. 16); NaN where raw is 2047 (no data)."""
    raw = np.asarray(raw)
    z = DEPTH_A_M * np.tan(raw.astype(np.float32) / np.float32(DEPTH_B) + np.float32(DEPTH_C))
    return np.where(raw >= DEPTH_INVALID, np.float32(np.nan), z).astype(np.float32)


def m_to_raw(z_m: np.ndarray) -> np.ndarray:
    """Metres -> raw value as a real number: the exact inverse of raw_to_m."""
    return (np.arctan(np.asarray(z_m) / DEPTH_A_M) - DEPTH_C) * DEPTH_B


#: depth_to_raw looks the raw value up in bins of this width in z [m] (a fortieth of the
#: finest raw step); bins that hold a raw step or a range limit are marked, and their pixels go
#: through the formula, so the table gives the formula's values exactly.
_TABLE_BIN_M = 2e-5
_IN_STEP = np.uint16(0xFFFF)  # table entry of a bin that holds a raw step or a range limit


def _formula_raw(z: np.ndarray) -> np.ndarray:
    """Metres (float32) -> raw: rint(m_to_raw(z)) clipped to 11 bits, 2047 outside the range."""
    ok = (z >= NEAR_M) & (z <= FAR_M)
    raw = np.full(z.shape, DEPTH_INVALID, np.uint16)
    raw[ok] = np.clip(np.rint(m_to_raw(z[ok])), 0, DEPTH_INVALID - 1)
    return raw


@functools.lru_cache(maxsize=1)
def _raw_table() -> tuple[np.float32, np.float32, np.ndarray]:
    """(z of the first bin's start, bins per metre, raw value per bin or _IN_STEP)."""
    z0 = NEAR_M - 2 * _TABLE_BIN_M  # two bins either side of the range: 2047 (or a limit)
    n = int(np.ceil((FAR_M - z0) / _TABLE_BIN_M)) + 2
    # each bin's ends, widened by a hundredth of a bin (far more than the float32 rounding of
    # the index), through the formula: equal ends and no range limit between -> one raw value
    start = z0 + np.arange(n) * _TABLE_BIN_M
    lo = (start - 0.01 * _TABLE_BIN_M).astype(np.float32)
    hi = (start + 1.01 * _TABLE_BIN_M).astype(np.float32)
    raw_lo, raw_hi = _formula_raw(lo), _formula_raw(hi)
    one_value = (raw_lo == raw_hi) & ((hi < NEAR_M) | (lo > FAR_M) | ((lo >= NEAR_M) & (hi <= FAR_M)))
    table = np.where(one_value, raw_lo, _IN_STEP).astype(np.uint16)
    return np.float32(z0), np.float32(1.0 / _TABLE_BIN_M), table


def depth_to_raw(z_m: np.ndarray, invalid: np.ndarray | None = None) -> np.ndarray:
    """Metres -> quantised raw uint16; 2047 outside [NEAR_M, FAR_M], where invalid, or NaN."""
    z = np.asarray(z_m, dtype=np.float32)
    z0, scale, table = _raw_table()
    # NaN, infinities and far-off values cast to an index outside the table: clipped to an end
    # bin, 2047
    with np.errstate(invalid="ignore", over="ignore"):
        raw = np.take(table, ((z - z0) * scale).astype(np.int32), mode="clip")
    in_step = np.flatnonzero(raw == _IN_STEP)
    if in_step.size:
        raw.ravel()[in_step] = _formula_raw(z.ravel()[in_step])
    if invalid is not None:  # raw <= 2047 = 0x7ff: or-ing it in sets 2047 (one masked pass, no scatter)
        cv2.bitwise_or(raw, DEPTH_INVALID, dst=raw, mask=np.asarray(invalid, bool).view(np.uint8))
    return raw


def sigma_z_m(z_m: np.ndarray | float, out: np.ndarray | None = None) -> np.ndarray | float:
    """Axial depth noise [m]: 1.425e-3 * Z^2 (Khoshelham & Elberink 2012, Sensors 12(2):1437),
    1.2 mm at the board's 0.93 m, half a raw step there. ``out``: an array to write it in."""
    if out is None:
        return 1.425e-3 * np.square(z_m)
    return np.multiply(np.square(z_m, out=out), 1.425e-3, out=out)


def projector_shadow(z_m: np.ndarray, fx_px: float, projector_x_m: float = PROJECTOR_X_FROM_IR_M) -> np.ndarray:
    """Pixels of an IR depth image (z-depth [m], rectified with the projector) that the
    projector cannot light: the bands every raised edge casts on its far side.

    A surface point at column u is lit at projector column u_p = u - fx * b / z (b the
    projector's offset along image x). Along a row the projector sees points in order of u_p,
    so a point is hidden when a point on its projector side maps to the same or a later
    projector column. Band width: fx * |b| * (1/z_near - 1/z_far) px.
    """
    z = np.asarray(z_m, dtype=np.float32)
    h, w = z.shape
    shift = np.float32(fx_px * projector_x_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = shift / z
        u_p = cv2.subtract(_column_grid(h, w), q)
    # (a float64 sum of float32 values cannot overflow: it is finite exactly when all are)
    all_finite = bool(np.isfinite(cv2.sumElems(q)[0]))
    if not all_finite:
        finite = np.isfinite(u_p)
        np.copyto(u_p, np.float32(-np.inf if projector_x_m < 0 else np.inf), where=~finite)
    # Only a point less than (max - min of q) columns away can hide another: a running max
    # (min) over that window along the row (cv2.dilate / erode) equals the one from the row's
    # start. 2 columns more cover float32 rounding.
    if all_finite:
        q_lo, q_hi = cv2.minMaxLoc(q)[:2]
    else:
        q_lo, q_hi = float(q[finite].min(initial=0)), float(q[finite].max(initial=0))
    width = int(np.ceil(q_hi - q_lo)) + 2
    shadow = np.zeros((h, w), bool)
    if width >= w:  # a near point in view: the whole row
        if projector_x_m < 0:
            shadow[:, 1:] = u_p[:, 1:] <= np.maximum.accumulate(u_p, axis=1)[:, :-1]
        else:
            shadow[:, :-1] = u_p[:, :-1] >= np.minimum.accumulate(u_p[:, ::-1], axis=1)[:, ::-1][:, 1:]
        return shadow
    if projector_x_m < 0:  # projector on the -u side: compare with the max of the columns before
        seen = _running_extreme(u_p, width, cv2.max)
        hidden = shadow.view(np.uint8)  # OpenCV compares the shifted views faster; 255 -> 1
        cv2.compare(u_p[:, 1:], seen[:, :-1], cv2.CMP_LE, dst=hidden[:, 1:])
        cv2.bitwise_and(hidden, 1, dst=hidden)
    else:  # projector on the +u side: the min of the columns after
        seen = _running_extreme(u_p[:, ::-1], width, cv2.min)[:, ::-1]
        np.greater_equal(u_p[:, :-1], seen[:, 1:], out=shadow[:, :-1])
    return shadow


@functools.lru_cache(maxsize=2)
def _column_grid(h: int, w: int) -> np.ndarray:
    """(h, w) float32: each pixel's column index (read-only)."""
    grid = np.broadcast_to(np.arange(w, dtype=np.float32), (h, w)).copy()
    grid.setflags(write=False)
    return grid


def _running_extreme(a: np.ndarray, width: int, op) -> np.ndarray:
    """op (cv2.max or cv2.min) of each row's ``width`` or more columns up to and including each
    column (fewer at the row's start): windows doubled log2(width) times."""
    a = np.ascontiguousarray(a)
    bufs = (np.empty_like(a), np.empty_like(a))
    s = 1
    while s < width:
        b = bufs[s.bit_length() % 2]
        b[:, :s] = a[:, :s]
        op(a[:, s:], a[:, :-s], dst=b[:, s:])
        a, s = b, 2 * s
    return a


def camera_matrix(model: mujoco.MjModel, camera: str) -> np.ndarray:
    """The 3x3 pinhole matrix K [px] of an MJCF camera defined with focalpixel/principalpixel.

    MuJoCo stores focal length and principal offset in length units over sensorsize; its
    principal offset is measured from the image centre towards -u / -v.
    """
    try:
        cid = model.camera(camera).id
    except KeyError as e:
        raise ModelError(f"the scene has no camera {camera!r}") from e
    w, h = model.cam_resolution[cid]
    sx, sy = model.cam_sensorsize[cid]
    if sx <= 0 or sy <= 0:
        raise ModelError(f"camera {camera!r} has no sensorsize: intrinsics are undefined")
    fx_l, fy_l, px_l, py_l = model.cam_intrinsic[cid]
    return np.array(
        [
            [fx_l * w / sx, 0.0, w / 2 - px_l * w / sx],
            [0.0, fy_l * h / sy, h / 2 - py_l * h / sy],
            [0.0, 0.0, 1.0],
        ]
    )


def distortion_maps(K: np.ndarray, dist: tuple[float, ...], shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps that turn an ideal pinhole image into the distorted one: for every output
    (distorted) pixel, the ideal pixel it shows."""
    h, w = shape
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pts = np.stack([uu.ravel(), vv.ravel()], axis=1)[:, None, :]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
    ideal = cv2.undistortPoints(pts, K, np.asarray(dist), R=None, P=K, criteria=crit)[:, 0, :]
    return ideal[:, 0].reshape(h, w).astype(np.float32), ideal[:, 1].reshape(h, w).astype(np.float32)
