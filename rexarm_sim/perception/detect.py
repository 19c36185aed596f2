"""Block detection on calibrated depth, after the seed (section V-B): Laplacian-of-Gaussian
blobs matched to the cube's size (r = sqrt(2) sigma) on the height map, plus what the seed
lacked: the top face segmented around each blob gives the centre, the yaw (modulo 90 deg) and
the stack level (from height); colour from the top face; several frames fused before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from ..camera.base import DEPTH_INVALID, FRAME_SHAPE, Frame
from ..errors import PerceptionError
from ..layout import BASE_CLEARANCE_M
from ..workcell import BLOCK_SIZE_M, BOARD_SIZE_M
from .arm_mask import Hidden, kinect_baseline_m
from .calibration import Calibration
from .colour import ColourClassifier, estimate_exposure
from .lone_face import LoneFace
from .registration import WorldMapper, fuse_frames
from .tall_tops import TallTops
from .tiles import OPEN_KERNEL, FaceTiles, pack_rgb, unpack_rgb

__all__ = ["MAX_LEVELS", "BlockDetector", "BoardPatch", "Detection", "yaw_apart_rad"]

#: Tallest stack the detector looks for (the competition stacks eight).
MAX_LEVELS = 8
_TOP_TOL_M = 0.010  # a pixel belongs to a top face within this of its height
_MIN_HEIGHT_M = 0.5 * BLOCK_SIZE_M
_ERODE_KERNEL = np.ones((5, 5), np.uint8)  # colour samples keep 2 px off the face's edges
_ERODE_PX = 2  # (that kernel's reach)
_MIN_CORE_PX = 9  # fewer left by the erosion: the sample is the whole face's
_NEAR_KERNEL = np.ones((7, 7), np.uint8)  # the RGB outline may reach 3 px past the depth face
#: A face the arm cuts is still reported (as occluded) down to this fraction of a whole one.
_MIN_OCCLUDED_AREA = 0.08
#: The RGB outline keeps only pixels at least this bright (max channel) relative to the top
#: face's sample: under the overhead light a side face is about a third as bright as the top
#: (twin: 9 vs 31 for black, 43 vs 148 for blue). A dark block's sides otherwise pass its
#: colour test and pull its centre ~2.6 mm towards the camera (the other colours' sides fail it).
_SIDE_SHADE = 0.6


def yaw_apart_rad(a: float, b: float) -> float:
    """|a - b| modulo 90 deg (a cube looks the same turned a quarter), in [0, pi/4] [rad]."""
    d = (a - b) % (math.pi / 2)
    return min(d, math.pi / 2 - d)


@dataclass(frozen=True)
class Detection:
    colour: str
    xyz_m: np.ndarray  # centre of the top face, world frame
    yaw_rad: float  # [0, pi/2)
    level: int  # 0 = on the board
    confidence: float  # [0, 1]
    pixel: tuple[float, float]  # RGB pixel of the top-face centre
    area_ratio: float  # top-face pixels / a block side squared, at the board's image scale
    occluded: bool = False  # the face touches what the arm hides: its centre is not to be trusted

    def as_dict(self) -> dict:
        return {
            "color": self.colour,
            "x_mm": round(float(self.xyz_m[0]) * 1e3, 2),
            "y_mm": round(float(self.xyz_m[1]) * 1e3, 2),
            "z_mm": round(float(self.xyz_m[2]) * 1e3, 2),
            "yaw_deg": round(math.degrees(self.yaw_rad), 2),
            "level": self.level,
            "confidence": round(self.confidence, 3),
            "occluded": self.occluded,
        }


class BoardPatch(NamedTuple):
    """Board the camera cannot see (where blocks may stand: on the board, off the turntable)."""

    area_m2: float
    could_hide_block: bool  # a whole block's top face fits inside it: a block there goes unseen
    xy_m: np.ndarray | None  # a point of where a block could hide (else of the patch), nearest its mean [m]

    def describe(self) -> str:
        x, y = self.xy_m * 1e3
        return f"{self.area_m2 * 1e4:.1f} cm2 of the board near ({x:.0f}, {y:.0f}) mm"


class BlockDetector:
    """Detects blocks in frames under one calibration. Construction precomputes the rays."""

    def __init__(self, cal: Calibration) -> None:
        # OpenCV runs on one thread from here on, process-wide: the detector's many small-window
        # calls cost more in thread-pool dispatch than they compute (detection 11.8 -> 7.8 ms per
        # frame on 2 cores; the simulated camera's full-frame remap loses ~7 %). Switching per
        # call does not help: OpenCV rebuilds its pool each time the count goes up again.
        cv2.setNumThreads(1)
        self.cal = cal
        self.mapper = WorldMapper(cal)
        self.classifier = ColourClassifier(cal.colours)
        self.rows, self.cols, self.px_per_m = self._board_roi()
        r_px = 0.5 * BLOCK_SIZE_M * self.px_per_m  # blob radius: half the cube's side
        # The registration is one affine map, right near the board: the depth of a face nearer
        # the camera lands off its RGB face along image rows by the IR-RGB parallax.
        g, off = self.mapper._gain, self.mapper._offset
        cv, cu = FRAME_SHAPE[0] // 2, FRAME_SHAPE[1] // 2
        self.tops = TallTops(float(-off[2] / g[2, cv, cu]), float(cal.K[0, 0]) * kinect_baseline_m()[0],
                             _ERODE_KERNEL, _ERODE_PX, _NEAR_KERNEL)
        self.sigma_px = r_px / math.sqrt(2.0)  # seed: r = sqrt(2) sigma

    def _board_roi(self) -> tuple[slice, slice, float]:
        """Image window holding the board, the image scale at the board [px/m], and (stored)
        the static mask of usable pixels: on the board, off the arm's turntable."""
        g, off = self.mapper._gain, self.mapper._offset
        with np.errstate(divide="ignore", invalid="ignore"):
            z0 = -off[2] / g[2]  # depth at which each pixel's ray meets the board plane
        x, y = g[0] * z0 + off[0], g[1] * z0 + off[1]
        half = BOARD_SIZE_M / 2
        on = (np.abs(x) < half) & (np.abs(y) < half) & (z0 > 0)
        if not on.any():
            raise PerceptionError(f"{self.cal.source}: the board is not in the camera's view under this calibration")
        rr, cc = np.nonzero(on)
        rows, cols = slice(rr.min(), rr.max() + 1), slice(cc.min(), cc.max() + 1)
        self._static_ok = (on & (np.hypot(x, y) > BASE_CLEARANCE_M + 0.01))[rows, cols]
        self._board_xy = np.stack([x[rows, cols], y[rows, cols]], axis=-1)  # each pixel's ray on the board [m]
        self._on_board = on[rows, cols]
        self._may_stand = (np.hypot(x, y) >= BASE_CLEARANCE_M + BLOCK_SIZE_M / 2)[rows, cols]  # a block centre, by the layout rule
        return rows, cols, float((cc.max() + 1 - cc.min()) / BOARD_SIZE_M)

    def hidden_board(self, hidden_rgb: np.ndarray) -> BoardPatch:
        """The usable board that ``hidden_rgb`` covers (a (480, 640) bool image: Hidden.rgb, or
        several looks' and-ed), and whether a block's top face could lie there unseen: a spot
        where a block may stand whose disc of half the block's side is all out of sight (under
        the arm, or on the turntable's ring, which the detector leaves out)."""
        hidden = np.asarray(hidden_rgb, bool)[self.rows, self.cols] & self._on_board
        m = hidden & self._static_ok
        area = float(np.count_nonzero(m)) / self.px_per_m**2
        if not m.any():
            return BoardPatch(0.0, False, None)
        unseen = hidden | (self._on_board & ~self._static_ok)
        r = max(1, int(round(0.5 * BLOCK_SIZE_M * self.px_per_m)))
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        fits = cv2.erode(unseen.astype(np.uint8), disc, borderValue=0).astype(bool) & m & self._may_stand
        xy = self._board_xy[fits if fits.any() else m]
        centre = xy[np.argmin(np.linalg.norm(xy - xy.mean(axis=0), axis=1))]  # a point of it (a ring's mean is not)
        return BoardPatch(area, bool(fits.any()), centre)

    def detect(self, frames: list[Frame] | Frame, hidden: Hidden | None = None,
               stack_tops: bool = True) -> list[Detection]:
        """Blocks seen in one frame, or in several frames of a still scene fused first.
        ``hidden``: what the arm may cover (ArmSilhouette.mask): left out of the height map; a
        block's outline may use the colour where only the arm's depth covers it; a block whose
        outline reaches the arm in the RGB image is reported occluded. ``stack_tops``: False
        where the arm stands in the picture unmasked: a face at a whole number of blocks may be
        the arm's, and is judged at the board's image scale, not as a tall stack's top."""
        frames = [frames] if isinstance(frames, Frame) else list(frames)
        if len(frames) == 1:  # warp the raw values, convert only the board's window
            if frames[0].depth_raw.min() == DEPTH_INVALID:
                raise PerceptionError("the depth frame is invalid everywhere (2047): is the sensor covered?")
            z_window = self.cal.raw_to_m(self.mapper.registered_raw_window(frames[0].depth_raw, self.rows, self.cols))
            return self._detect(frames[0].rgb, z_window, hidden, stack_tops)
        rgb, z_ir = fuse_frames(frames, self.cal)
        return self.detect_fused(rgb, z_ir, hidden, stack_tops)

    def detect_fused(self, rgb: np.ndarray, z_ir_m: np.ndarray, hidden: Hidden | None = None,
                     stack_tops: bool = True) -> list[Detection]:
        """Blocks in an RGB image and a depth image [m] of the IR grid (e.g. fused frames)."""
        return self._detect(rgb, self.mapper.registered_depth_m(z_ir_m)[self.rows, self.cols], hidden, stack_tops)

    def _detect(self, rgb: np.ndarray, z_window_m: np.ndarray, hidden: Hidden | None = None,
                stack_tops: bool = True) -> list[Detection]:
        """Blocks in an RGB image and the registered depth [m] of the board's window."""
        self.tops.allowed = stack_tops  # for tops.stack_top, during this detection
        rows, cols = self.rows, self.cols
        h = self.mapper.height_map_window(z_window_m, rows, cols)
        usable = self._static_ok & (h < (MAX_LEVELS + 0.5) * BLOCK_SIZE_M)  # NaN compares False
        hid_rgb = hid_depth_only = None
        if hidden is not None:
            hid_rgb = hidden.rgb[rows, cols]
            usable &= ~hidden.depth[rows, cols]
            hid_depth_only = (hidden.depth[rows, cols] & ~hid_rgb).astype(np.uint8)
            hid_core = hidden.core[rows, cols]
        # (OpenCV's max: numpy's where usable, NaN-free there, at a fraction of the cost; the rest is zeroed)
        height = cv2.max(h, 0.0, dst=h).astype(np.float32, copy=False)
        np.copyto(height, np.float32(0.0), where=~usable)

        # Scale-normalised LoG; a cube's top face is a bright blob of radius ~ sqrt(2) sigma.
        # At half resolution (sigma ~ 4 px there): the peaks only seed the full-resolution faces.
        small = cv2.resize(height, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        s = self.sigma_px / 2
        log = -cv2.Laplacian(cv2.GaussianBlur(small, (0, 0), s), cv2.CV_32F, ksize=3) * (s * s)
        peak_win = max(3, int(round(1.2 * s)) | 1)
        is_peak = (log >= cv2.dilate(log, np.ones((peak_win, peak_win), np.uint8))) & (log > 0.15 * BLOCK_SIZE_M)
        peaks = np.flatnonzero(is_peak)  # (few: np.nonzero of the 2-D image costs more than all that follows)
        vs, us = np.divmod(peaks[small.ravel().take(peaks) > _MIN_HEIGHT_M], small.shape[1])
        order = np.argsort(-log[vs, us])
        vs, us = np.minimum(2 * vs, height.shape[0] - 1), np.minimum(2 * us, height.shape[1] - 1)

        side_px = BLOCK_SIZE_M * self.px_per_m
        expected_area = side_px**2
        win = int(round(1.2 * side_px))
        rgb_roi = rgb[rows, cols]
        taken = np.zeros(height.shape, bool)
        faces = []  # the top faces found in depth, with their mean RGB, before any colour
        tiled = []  # those whose later steps run on one canvas (FaceTiles): their indices in faces
        for v0, u0 in zip(vs[order].tolist(), us[order].tolist()):
            if taken[v0, u0]:
                continue
            h_top = _mean32(height[max(0, v0 - 2) : v0 + 3, max(0, u0 - 2) : u0 + 3])
            low = self.tops.low(h_top)
            half = win if low else self.tops.window_px(h_top, win)
            va, vb = max(0, v0 - half), min(height.shape[0], v0 + half + 1)
            ua, ub = max(0, u0 - half), min(height.shape[1], u0 + half + 1)
            hw = height[va:vb, ua:ub]
            pv, pu = v0 - va, u0 - ua
            filled = self._face(hw, h_top, pv, pu)
            if filled is None:
                continue
            face_u8, n_face, (fx, fy, fw, fh) = filled  # (OpenCV's 0/1 mask)
            face = face_u8.view(bool)  # the same pixels
            # a tall top looks bigger: it is nearer
            side_here_px = side_px if low else side_px * self.tops.face_scale(h_top)
            if n_face > 1.3 * side_here_px**2:  # touching a neighbour of the same height
                yy, xx = np.ogrid[: hw.shape[0], : hw.shape[1]]
                face &= (yy - pv) ** 2 + (xx - pu) ** 2 <= (0.72 * side_here_px) ** 2
                n_face = cv2.countNonZero(face_u8)
            h_top = cv2.mean(hw, face_u8)[0]
            area_ratio = n_face / expected_area
            # Hidden pixels are out of `height`, so a face the arm cuts ends next to them.
            cut = hid_depth_only is not None and bool(
                (cv2.dilate(face_u8, OPEN_KERNEL) & (hid_depth_only[va:vb, ua:ub] | hid_rgb[va:vb, ua:ub])).any())
            low = self.tops.low(h_top)
            kernel = _ERODE_KERNEL if low else self.tops.sample_kernel(h_top)
            scale = 1.0 if low else self.tops.face_scale(h_top)
            # (small faces judged at the board's scale, as the hidden-area handling expects;
            # too large ones at a tall top's own, which is twice as large for an eight-stack)
            if not (_MIN_OCCLUDED_AREA if cut else 0.35) < area_ratio < 2.2 * scale**2:
                continue
            near_kernel = _NEAR_KERNEL if low else self.tops.near_kernel(h_top)
            org = (ua, va)  # the window's corner: positions are reckoned from it
            tile = False
            if not cut:  # the rest needs only the face's box and what the near dilation and 2 px reach
                ry, rx = near_kernel.shape[0] // 2 + 2, near_kernel.shape[1] // 2 + 2
                ca, cc = max(0, fy - ry), max(0, fx - rx)
                cb, cd = min(vb - va, fy + fh + ry), min(ub - ua, fx + fw + rx)
                face, face_u8 = face[ca:cb, cc:cd], face_u8[ca:cb, cc:cd]
                # (a low top all of whose reach is in the window: its image keeps 5 px round it)
                tile = low and (ca, cc, cb, cd) == (fy - ry, fx - rx, fy + fh + ry, fx + fw + rx)
                va, vb, ua, ub = va + ca, va + cb, ua + cc, ua + cd
            taken[va:vb, ua:ub] |= face
            win_rgb = rgb_roi[va:vb, ua:ub]
            if tile:  # its samples come from the canvas
                tiled.append(len(faces))
                faces.append((va, vb, ua, ub, face, face_u8, n_face, h_top, area_ratio, cut, win_rgb, None, None,
                              org, scale, near_kernel))
                continue
            # (a tall top: its colour from a sample clear of the parallax)
            top_sample, sample = LoneFace(face_u8, win_rgb, _ERODE_KERNEL, _MIN_CORE_PX).samples(
                kernel, kernel is not _ERODE_KERNEL and self.tops.stack_top(h_top))
            faces.append((va, vb, ua, ub, face, face_u8, n_face, h_top, area_ratio, cut, win_rgb, top_sample, sample,
                          org, scale, near_kernel))

        tiles = FaceTiles([faces[i][5] for i in tiled], [faces[i][10] for i in tiled], _ERODE_KERNEL,
                          _MIN_CORE_PX, _NEAR_KERNEL) if tiled else None
        for i, sample in zip(tiled, tiles.samples() if tiled else []):
            faces[i] = faces[i][:11] + (sample, sample) + faces[i][13:]
        # The light level from the plain samples, a tall stack top's clear of the parallax: the
        # arm's faces (high up, where the parallax trim would reach) take part in it with their
        # plain ones, and it must not move for the blocks below.
        exposure = estimate_exposure(self.classifier.references, np.array([f[12] for f in faces])) if faces else 1.0
        samples = np.array([f[11] for f in faces])
        classifier = self.classifier.at_exposure(exposure)
        classes = classifier.classify_all(samples) if faces else []
        # The faces' outlines from RGB (sharp, no registration offset): pixels of the face's
        # colour near the depth face, lit as a top face is. Only the dilated face's bounding box
        # can hold them (2 px more keep the opening exact): the tiled faces' images, the others'
        # found one by one. The pixels of all faces are classified in one pass.
        live_index = [i for i, c in enumerate(classes) if c[0] is not None]  # (in faces)
        live = [(faces[i], classes[i]) for i in live_index]
        if not live:
            return []
        is_tiled = set(tiled)
        alone = []  # the live faces not tiled, their outlines' candidates found one by one
        for i, ((va, vb, ua, ub, face, face_u8, n_face, h_top, area_ratio, cut, win_rgb, sample, *_, near_kernel),
                _) in enumerate(live):
            if live_index[i] in is_tiled:
                continue
            also = None
            if cut:  # where only the arm's depth covers it, the colour still shows the block
                reach = cv2.dilate(face_u8, np.ones((win, win), np.uint8)).astype(bool)
                also = reach & hid_depth_only[va:vb, ua:ub].astype(bool)
            lone = LoneFace(face_u8, win_rgb, _ERODE_KERNEL, _MIN_CORE_PX)
            lone.outline_candidates(near_kernel, also)
            alone.append((i, lone))
        # the tiles' live faces by index in live (-1: not live)
        at_live = {f: i for i, f in enumerate(live_index)}
        tile_live = [at_live.get(f, -1) for f in tiled]
        if tiled:
            tiles.outline_candidates([i >= 0 for i in tile_live])
        # lit: the max channel (uint8) at least the threshold (_SIDE_SHADE of the sample's), i.e.
        # at least its ceiling
        who = [max(i, 0) for i in tile_live] + [o[0] for o in alone]  # (a face not live has no pixels)
        counts = (tiles.counts.tolist() if tiled else []) + [len(o[1].cand) for o in alone]
        px = np.concatenate(([tiles.px] if tiled else []) + [pack_rgb(o[1].px) for o in alone])
        rgb_px = unpack_rgb(px)
        brightest = cv2.max(cv2.max(rgb_px[:, 0], rgb_px[:, 1]), rgb_px[:, 2]).ravel()
        ceiling = np.ceil([_SIDE_SHADE * max(live[i][0][11]) for i in who]).astype(np.uint8)
        lit = brightest >= np.repeat(ceiling, counts)
        at = np.flatnonzero(lit)
        ref = np.repeat([classifier.names.index(live[i][1][0]) for i in who], counts)
        lit[at] = classifier.mask(unpack_rgb(px.take(at)), ref.take(at))
        n_tiled = len(tiles.cand) if tiled else 0
        traced = {i: t for i, t in zip(tile_live, tiles.trace(lit[:n_tiled], [faces[f][6] for f in tiled]))
                  if i >= 0} if tiled else {}
        ends = np.cumsum(counts[len(tiled):]) + n_tiled
        one_by_one = {i: (lone, lit[e - len(lone.cand) : e]) for (i, lone), e in zip(alone, ends.tolist())}
        found = []  # per face: what the detection needs, and its outline's edge and point sums
        for i, ((va, vb, ua, ub, face, face_u8, n_face, h_top, area_ratio, cut, win_rgb, _, _, org, scale, _),
                (colour, _, margin)) in enumerate(live):
            if i in traced:  # (the face's image is its outline's box)
                outlined, edge, sums = traced[i]
                found.append((colour, margin, h_top, area_ratio, False, (ua - org[0], va - org[1]), org, edge, sums,
                              scale))
                continue
            lone, lit_here = one_by_one[i]
            # occluded: the outline comes within 3 px of the arm's RGB silhouette, or little of it shows
            occluded, (du, dv), edge, sums = lone.trace(lit_here, n_face, hid_core[va:vb, ua:ub] if cut else None,
                                                        _NEAR_KERNEL)
            # (offsets from the window's corner: the same integers, so the same positions, as on the window)
            found.append((colour, margin, h_top, area_ratio, occluded, (du + ua - org[0], dv + va - org[1]), org,
                          edge, sums, scale))
        if not found:
            return []
        # every face's edge on the plane of its top, in one pass
        n_edge = [len(f[7]) for f in found]
        corner = np.repeat(np.array([f[5] for f in found]) + np.array([f[6] for f in found]) + (cols.start, rows.start),
                           n_edge, axis=0)
        edges = np.concatenate([f[7] for f in found]) + corner
        tops = np.repeat(np.array([f[2] for f in found], np.float32), n_edge)
        xy_mm = (self.mapper.xy_on_plane(edges[:, 1], edges[:, 0], tops) * 1e3).astype(np.float32)
        out: list[Detection] = []  # (each outline's mean pixel from integer sums)
        for (colour, margin, h_top, area_ratio, occluded, (du, dv), (ua, va), _, (n, s_u, s_v), scale), e0, e1 in zip(
                found, np.cumsum([0] + n_edge[:-1]), np.cumsum(n_edge)):
            (cx, cy), _, angle = cv2.minAreaRect(xy_mm[e0:e1])
            whole = area_ratio / scale**2  # against a whole face (a tall top's: its own)
            conf = margin * min(1.0, whole / 0.8) * min(1.0, 1.6 / max(whole, 1e-9))
            out.append(
                Detection(
                    colour=colour,
                    xyz_m=np.array([cx / 1e3, cy / 1e3, h_top]),
                    yaw_rad=math.radians(angle) % (math.pi / 2),
                    level=max(0, int(round(h_top / BLOCK_SIZE_M)) - 1),
                    confidence=min(max(float(conf), 0.0), 1.0),
                    pixel=(float((s_u + n * du) / n + ua + cols.start), float((s_v + n * dv) / n + va + rows.start)),
                    area_ratio=area_ratio,
                    occluded=occluded,
                )
            )
        return _merge_duplicates(out)

    def parallax_px(self, height_m: float) -> float:
        """How far along image rows the registered depth of a face at this height lands from
        its RGB face, at most (the registration is fitted near the board) [px]."""
        return self.tops.parallax_px(height_m)

    @staticmethod
    def _face(hw: np.ndarray, h_top: float, pv: int, pu: int) -> tuple[np.ndarray, int, tuple] | None:
        """The top face: pixels connected to the peak and within tolerance of its height, as
        (a 0/1 image of them, their count, their bounding box (x, y, w, h))."""
        # |hw - h_top| < tol in float32, as numpy computes it (255 where true)
        near = cv2.compare(cv2.absdiff(hw, h_top), _TOP_TOL_M, cv2.CMP_LT)
        if not near[pv, pu]:
            return None
        mask = np.zeros((near.shape[0] + 2, near.shape[1] + 2), np.uint8)  # (floodFill's has a 1 px border)
        n, _, _, rect = cv2.floodFill(near, mask, (pu, pv), 1, flags=4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
        return mask[1:-1, 1:-1], n, rect  # the peak's 4-connected component


def _mean32(a: np.ndarray) -> float:
    """float(a.mean()) of a float32 array, without np.mean's Python-level overhead: the same
    float32 sum, divided in float64 and rounded to float32 as np.mean does."""
    return float(np.float32(float(np.add.reduce(a, axis=None)) / a.size))


def _merge_duplicates(dets: list[Detection]) -> list[Detection]:
    """One detection per block: two of one colour whose centres are within a third of a block
    and whose tops are level (a tall stack's top can give two LoG peaks) become the one with
    the fuller face."""
    keep: list[Detection] = []
    kept: dict[str, list[Detection]] = {}  # the kept ones by colour: only those can merge
    for d in sorted(dets, key=lambda d: -d.area_ratio):
        same = kept.setdefault(d.colour, [])
        if not any(
            float(np.hypot(*(o.xyz_m[:2] - d.xyz_m[:2]))) < BLOCK_SIZE_M / 3
            and abs(float(o.xyz_m[2] - d.xyz_m[2])) < _TOP_TOL_M
            for o in same
        ):
            keep.append(d)
            same.append(d)
    return keep
