"""Camera calibration: what turns a Kinect frame into world coordinates, and how it is found.

A Calibration holds raw-depth -> metres (seed eq. 16), the depth-to-RGB affine registration
(seed eq. 17) and one of two RGB-to-world models:
- "corners": the seed's method. Pixels -> camera X, Y with the nominal intrinsics and depth,
  then a least-squares affine to world x, y fitted on the board's four corners; height = the
  board plane's depth there minus the measured depth.
- "pnp": intrinsics and lens distortion from chessboard views (cv2.calibrateCamera), extrinsics
  from the board's AprilTag 36h11 fiducials (cv2.solvePnP).
It is stored as one TOML file (parsed once into this dataclass); hw/ keeps the real robot's.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..camera.base import DEPTH_INVALID, FRAME_SHAPE
from ..camera.kinect import DEPTH_A_M, DEPTH_B, DEPTH_C, RGB_DISTORTION
from ..errors import FileFormatError, PerceptionError
from ..workcell import BLOCK_COLOURS, BOARD_TAG_SIZE_M, BOARD_TAGS, CHESSBOARD_SQUARE_M, CHESSBOARD_SQUARES

__all__ = [
    "Calibration",
    "METHODS",
    "SEED_K",
    "fit_affine",
    "apply_affine",
    "detect_tags",
    "tag_world_corners",
    "find_chessboard",
    "calibrate_intrinsics",
    "solve_extrinsics",
    "register_to_board",
    "fit_corner_method",
    "calibrate_from_picks",
]

METHODS = ("pnp", "corners")
#: The seed's RGB intrinsics (eq. 15), the nominal model the corner method uses.
SEED_K = np.array([[526.0, 0.0, 300.0], [0.0, 527.0, 274.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Calibration:
    depth_coeffs: tuple[float, float, float] = (DEPTH_A_M, DEPTH_B, DEPTH_C)
    depth_to_rgb: np.ndarray = field(default_factory=lambda: np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    method: str = "pnp"
    K: np.ndarray = field(default_factory=lambda: SEED_K.copy())
    dist: np.ndarray = field(default_factory=lambda: np.array(RGB_DISTORTION))
    R_cam_world: np.ndarray = field(default_factory=lambda: np.diag([1.0, -1.0, -1.0]))
    t_cam_world: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.93]))
    corner_affine: np.ndarray | None = None  # 2x3: camera (X, Y) [m] -> world (x, y) [m]
    corner_plane: np.ndarray | None = None  # (p0, p1, p2): board depth Z = p0 X + p1 Y + p2
    colours: dict[str, tuple[int, int, int]] = field(default_factory=lambda: dict(BLOCK_COLOURS))
    source: str = "<calibration>"

    def __post_init__(self) -> None:
        def bad(what: str) -> FileFormatError:
            return FileFormatError(f"{self.source}: {what}")

        shapes = {"depth_to_rgb": (2, 3), "K": (3, 3), "R_cam_world": (3, 3), "t_cam_world": (3,), "dist": (5,)}
        for name, shape in shapes.items():
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != shape or not np.all(np.isfinite(v)):
                raise bad(f"{name} must be a finite {'x'.join(map(str, shape))} array, got shape {v.shape}")
            object.__setattr__(self, name, v)
        for name, shape in (("corner_affine", (2, 3)), ("corner_plane", (3,))):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=float)
                if v.shape != shape or not np.all(np.isfinite(v)):
                    raise bad(f"{name} must be a finite {'x'.join(map(str, shape))} array, got shape {v.shape}")
                object.__setattr__(self, name, v)
        if self.method not in METHODS:
            raise bad(f"unknown method {self.method!r} (accepted: {', '.join(METHODS)})")
        if self.method == "corners" and (self.corner_affine is None or self.corner_plane is None):
            raise bad("method 'corners' needs [corners] affine and plane")
        if not np.allclose(self.R_cam_world @ self.R_cam_world.T, np.eye(3), atol=1e-6):
            raise bad("R_cam_world is not a rotation matrix")
        unknown = sorted(set(self.colours) - set(BLOCK_COLOURS))
        if unknown:
            raise bad(f"unknown colour {unknown[0]!r} (accepted: {', '.join(BLOCK_COLOURS)})")
        missing = [c for c in BLOCK_COLOURS if c not in self.colours]
        if missing:  # the detector would give that colour's blocks to the nearest other one
            raise bad(f"no reference RGB for colour {missing[0]!r} (needed: every block colour, {', '.join(BLOCK_COLOURS)})")

    def raw_to_m(self, raw: np.ndarray) -> np.ndarray:
        """Raw 11-bit depth -> metres with this calibration's eq. (16) coefficients; NaN = no data.
        A 2048-entry lookup table: one gather per pixel instead of a tan()."""
        lut = self.__dict__.get("_lut")
        if lut is None:
            a, b, c = self.depth_coeffs
            lut = (a * np.tan(np.arange(DEPTH_INVALID + 1) / b + c)).astype(np.float32)
            lut[DEPTH_INVALID] = np.nan
            object.__setattr__(self, "_lut", lut)
        raw = np.asarray(raw)
        if raw.dtype.kind == "u":  # (no negative values: clipping the index is the minimum with 2047)
            return lut.take(raw, mode="clip")
        return lut.take(np.minimum(raw, DEPTH_INVALID) if raw.max(initial=0) > DEPTH_INVALID else raw)

    def with_method(self, method: str) -> Calibration:
        return replace(self, method=method)


# --- fits ------------------------------------------------------------------------------------
def fit_affine(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares 2-D affine dst ~ A @ [src, 1] from >= 3 correspondences (seed eq. 17)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if src.ndim != 2 or src.shape[1] != 2 or src.shape != dst.shape:
        raise PerceptionError(f"affine fit needs matching (N, 2) point arrays, got {src.shape} and {dst.shape}")
    if len(src) < 3:
        raise PerceptionError(f"affine fit needs at least 3 correspondences, got {len(src)}")
    A = np.c_[src, np.ones(len(src))]
    sol, *_ = np.linalg.lstsq(A, dst, rcond=None)
    if np.linalg.matrix_rank(A) < 3:
        raise PerceptionError("affine fit: the correspondences are collinear")
    return sol.T


def apply_affine(M: np.ndarray, pts: np.ndarray) -> np.ndarray:
    pts = np.asarray(pts, float)
    return pts @ M[:, :2].T + M[:, 2]


def detect_tags(rgb: np.ndarray) -> dict[int, np.ndarray]:
    """AprilTag 36h11 markers of the board: id -> (4, 2) corner pixels (sub-pixel refined)."""
    dic = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(dic, params).detectMarkers(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2).astype(float) for i, c in zip(ids.ravel(), corners) if int(i) in BOARD_TAGS}


def tag_world_corners(tag_id: int) -> np.ndarray:
    """(4, 3) world corners [m] of a board tag, in the detector's order (the marker image's
    top-left, top-right, bottom-right, bottom-left; image up = world +y on the board)."""
    x, y = BOARD_TAGS[tag_id]
    h = BOARD_TAG_SIZE_M / 2
    return np.array([[x - h, y + h, 0.0], [x + h, y + h, 0.0], [x + h, y - h, 0.0], [x - h, y - h, 0.0]])


def find_chessboard(rgb: np.ndarray) -> np.ndarray | None:
    """Sub-pixel inner corners of the calibration chessboard, or None if it is not seen whole."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    pattern = (CHESSBOARD_SQUARES[0] - 1, CHESSBOARD_SQUARES[1] - 1)
    ok, corners = cv2.findChessboardCorners(gray, pattern, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    return cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit).reshape(-1, 2)


def calibrate_intrinsics(views: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, float]:
    """K, distortion (k1 k2 p1 p2 k3) and RMS reprojection error [px] from chessboard corners."""
    if len(views) < 3:
        raise PerceptionError(f"intrinsic calibration needs at least 3 chessboard views, got {len(views)}")
    nx, ny = CHESSBOARD_SQUARES[0] - 1, CHESSBOARD_SQUARES[1] - 1
    grid = np.zeros((nx * ny, 3), np.float32)
    grid[:, :2] = np.mgrid[0:nx, 0:ny].T.reshape(-1, 2) * CHESSBOARD_SQUARE_M
    h, w = FRAME_SHAPE
    rms, K, dist, _, _ = cv2.calibrateCamera(
        [grid] * len(views), [v.astype(np.float32)[:, None, :] for v in views], (w, h), None, None
    )
    return K, dist.ravel()[:5], float(rms)


def solve_extrinsics(tags: dict[int, np.ndarray], K: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """R, t (P_cam = R P_world + t, OpenCV camera axes) and RMS reprojection error [px] from the
    board's tags; needs at least two of them."""
    if len(tags) < 2:
        raise PerceptionError(f"extrinsics need at least 2 of the board's AprilTags in view, found {sorted(tags)}")
    obj = np.concatenate([tag_world_corners(i) for i in sorted(tags)])
    img = np.concatenate([tags[i] for i in sorted(tags)])
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise PerceptionError("solvePnP failed on the board's tags")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    return cv2.Rodrigues(rvec)[0], tvec.ravel(), rms


#: A re-registration is kept only at most this reprojection error [px]: a tag misread (a block
#: or the arm over part of it) shows as several pixels; a clean fit is well under one.
REGISTER_MAX_RMS_PX = 1.5
#: ... and only when it moves the tags' corners in the image by more than this [px] (about
#: 1.7 mm on the board): a still camera's fit differs from the file's by noise alone.
REGISTER_MIN_SHIFT_PX = 1.0


def register_to_board(cal: Calibration, frames: list) -> tuple[Calibration, str]:
    """The calibration with its extrinsics solved again from the board's AprilTags in these
    frames (the intrinsics, depth model and registration kept), as a team does at the start of
    each lab session: a Kinect mount re-clamped by a few mm or a fraction of a degree moves
    every detection by up to ~10 mm. Returns the calibration to use and what was done, in a
    few words; the one given when the tags do not give a clean fit (or for method "corners",
    whose board fit is the seed's own procedure)."""
    if cal.method != "pnp":
        return cal, f"calibration {cal.source} (method {cal.method}: not re-registered)"
    seen = [detect_tags(f.rgb) for f in frames]
    ids = sorted(set.intersection(*(set(s) for s in seen))) if seen else []
    if len(ids) < 2:
        return cal, f"calibration {cal.source} (only {len(ids)} board tag(s) in view: not re-registered)"
    obj = np.concatenate([tag_world_corners(i) for _ in seen for i in ids])
    img = np.concatenate([s[i] for s in seen for i in ids])
    ok, rvec, tvec = cv2.solvePnP(obj, img, cal.K, cal.dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return cal, f"calibration {cal.source} (solvePnP failed on the board tags: not re-registered)"
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, cal.K, cal.dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, cal.K, cal.dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    if rms > REGISTER_MAX_RMS_PX:
        return cal, f"calibration {cal.source} (board tags fit to {rms:.1f} px: not re-registered)"
    file_px, _ = cv2.projectPoints(obj, cv2.Rodrigues(cal.R_cam_world)[0], cal.t_cam_world, cal.K, cal.dist)
    shift = float(np.max(np.linalg.norm(file_px.reshape(-1, 2) - proj.reshape(-1, 2), axis=1)))
    if shift <= REGISTER_MIN_SHIFT_PX:
        return cal, f"calibration {cal.source} (the board tags agree with it within {shift:.2f} px)"
    R, t = cv2.Rodrigues(rvec)[0], tvec.ravel()
    moved_mm = float(np.linalg.norm(R.T @ t - cal.R_cam_world.T @ cal.t_cam_world)) * 1e3
    return replace(cal, R_cam_world=R, t_cam_world=t), (f"calibration {cal.source}, extrinsics from {len(ids)} board tags "
                 f"({rms:.2f} px, camera {moved_mm:.1f} mm from the file's pose)")


def fit_corner_method(rgb_px: np.ndarray, depth_m: np.ndarray, world_xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The seed's 4-corner method: camera X, Y (nominal intrinsics, measured depth) -> world
    x, y affine, and the board plane's depth as a plane in camera X, Y."""
    rgb_px, depth_m, world_xy_m = (np.asarray(a, float) for a in (rgb_px, depth_m, world_xy_m))
    if len(rgb_px) < 3 or not np.all(np.isfinite(depth_m)):
        raise PerceptionError("corner method needs >= 3 corners with valid depth")
    X = (rgb_px[:, 0] - SEED_K[0, 2]) * depth_m / SEED_K[0, 0]
    Y = (rgb_px[:, 1] - SEED_K[1, 2]) * depth_m / SEED_K[1, 1]
    affine = fit_affine(np.c_[X, Y], world_xy_m)
    plane, *_ = np.linalg.lstsq(np.c_[X, Y, np.ones(len(X))], depth_m, rcond=None)
    return affine, plane


# --- the file ---------------------------------------------------------------------------------
def calibrate_from_picks(picks: dict, chessboard_images: list[np.ndarray], frame_rgb: np.ndarray,
                         frame_depth_raw: np.ndarray, source: str = "<picks>") -> tuple[Calibration, dict]:
    """The real robot's calibration from hand-picked pixels (a parsed picks TOML), chessboard
    images (none: the seed's intrinsics and the team's distortion) and one recorded frame.

    picks: {"registration": [{"depth_px": [u, v], "rgb_px": [u, v]}, ...] (>= 3),
            "corner": [{"rgb_px": [u, v], "world_mm": [x, y]}, ...] (optional, >= 3)}
    """
    def pts(rows: list, key: str, where: str) -> np.ndarray:
        try:
            a = np.array([r[key] for r in rows], float)
        except (KeyError, TypeError, ValueError) as e:
            raise FileFormatError(f"{source}: every [[{where}]] needs {key} = [u, v] ({e})") from e
        if a.ndim != 2 or a.shape[1] != 2:
            raise FileFormatError(f"{source}: {where} {key} must be pairs of numbers")
        return a

    reg = picks.get("registration", [])
    if len(reg) < 3:
        raise FileFormatError(f"{source}: needs at least 3 [[registration]] pairs (depth_px, rgb_px), got {len(reg)}")
    A = fit_affine(pts(reg, "depth_px", "registration"), pts(reg, "rgb_px", "registration"))
    report: dict = {"registration_pairs": len(reg)}
    if chessboard_images:
        views = [c for c in (find_chessboard(im) for im in chessboard_images) if c is not None]
        K, dist, rms = calibrate_intrinsics(views)
        report.update(chessboard_views=len(views), intrinsics_rms_px=rms)
    else:
        K, dist = SEED_K.copy(), np.array(RGB_DISTORTION)
        report["intrinsics"] = "seed eq. 15 and the team's distortion (no chessboard images given)"
    tags = detect_tags(frame_rgb)
    R, t, rms_pnp = solve_extrinsics(tags, K, dist)
    report.update(tags_seen=sorted(tags), pnp_rms_px=rms_pnp)
    cal = Calibration(depth_to_rgb=A, K=K, dist=dist, R_cam_world=R, t_cam_world=t, source=source)
    corners = picks.get("corner", [])
    if corners:
        from .registration import WorldMapper

        rgb_px = pts(corners, "rgb_px", "corner")
        world = np.array([c.get("world_mm") for c in corners], float) / 1e3
        z_rgb = WorldMapper(cal).registered_depth_m(cal.raw_to_m(frame_depth_raw))
        depth = [float(np.nanmedian(z_rgb[int(v) - 2 : int(v) + 3, int(u) - 2 : int(u) + 3])) for u, v in rgb_px]
        c_aff, c_plane = fit_corner_method(rgb_px, np.array(depth), world)
        from dataclasses import replace

        cal = replace(cal, corner_affine=c_aff, corner_plane=c_plane)
    return cal, report
