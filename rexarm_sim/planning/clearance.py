"""Clearance of the arm from blocks, stacks and the board, asked of the MJCF geoms themselves.

One private copy of the scene (models/rexarm/scene.xml: the arm and the board) is compiled per
process, with a pool of obstacle bodies whose size and pose are set per query. The arm is its
collision geoms (group 3, the ones the twin's contacts use), in three parts: ``links`` (the
turntable, upper arm and forearm, with their visual servo and bracket boxes too: the forearm's
capsule stops short of the wrist servos, and none of the boxes lies inside a capsule), ``hand``
(the hand's box) and ``boards`` (the gripper boards).
Each arm geom is fixed in one DH frame of kinematics.py (found from the model at start-up), so
a motion's samples are posed all at once by fk_frames_many. Distances come from
``mujoco.mj_geomDistance`` (signed, negative when geoms overlap), asked only of pairs whose
world bounding boxes come nearer than the answer so far; the board's is the height of the
geoms' lowest points over its top.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import ModelError
from ..kinematics import fk_frames, fk_frames_many
from ..robot import ARM_JOINTS
from ..workcell import BLOCK_SIZE_M, SCENE_XML
from .arm_geoms import PARTS, arm_geoms, geom_shapes

__all__ = ["Column", "Clearance", "PARTS", "clearance"]

#: Distances at or beyond this are reported as this [m]: nothing on the board is further.
FAR_M = 1.0
_N_FRAMES = len(ARM_JOINTS) + 1  # DH frames: the base's and one per joint, the last the tcp's
_ANSWERS = 1 << 16  # distance answers (and configurations' frames) remembered
_POOL = 16  # obstacle bodies in the private model: more columns than any event has


@dataclass(frozen=True)
class Column:
    """A block or a stack standing square on the board: centre (x, y) of its footprint [m], the
    height of its top and bottom [m], and its yaw [rad]; with the yaw unknown (None) it is the
    cylinder round its footprint's corners."""

    x_m: float
    y_m: float
    top_m: float
    bottom_m: float = 0.0
    yaw_rad: float | None = None
    half_m: float = BLOCK_SIZE_M / 2


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


class Clearance:
    """Distances from the arm, at a configuration q [rad] (base .. wrist3) or with its hand at a
    tcp pose, to columns (and the board). Holds its own MjModel and MjData; not thread-safe."""

    def __init__(self, pool: int = _POOL) -> None:
        spec = mujoco.MjSpec.from_file(str(SCENE_XML))
        for i in range(pool):
            body = spec.worldbody.add_body(name=f"clearance_column{i}", mocap=True, pos=[0.0, 0.0, -10.0])
            for kind in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER):
                body.add_geom(type=kind, size=[0.01, 0.01, 0.01], contype=0, conaffinity=0, group=5)
        held = spec.worldbody.add_body(name="clearance_held", mocap=True, pos=[0.0, 0.0, -10.0])
        held.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[BLOCK_SIZE_M / 2] * 3, contype=0, conaffinity=0, group=5)
        self.model = m = spec.compile()
        self.data = mujoco.MjData(m)
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS])
        self._board_qadr = [int(m.jnt_qposadr[j]) for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
        self._board_travel_m = float(m.jnt_range[m.jnt_qposadr.tolist().index(self._board_qadr[0])][1]) \
            if self._board_qadr else 0.0
        self.parts = arm_geoms(m)
        self._base_geoms = np.array([g for g in self.parts["links"] if int(m.geom_bodyid[g]) == int(m.body("turntable").id)])
        self.board_geom = int(m.geom("work_board").id)
        self._board_top_m = float(m.geom_pos[self.board_geom][2] + m.geom_size[self.board_geom][2])
        self._board_half_xy = m.geom_size[self.board_geom][:2].copy()  # the board is a box square to the world's axes
        self._lin, self._round, self._disk = geom_shapes(m)
        # world-axis half-extents of the geoms an arm geom is measured to: the board's, and each
        # column's as it is placed
        self._other_ext = np.zeros((m.ngeom, 3))
        self._placed: tuple[tuple[Column, ...], list[int]] = ((), [])
        self._other_ext[self.board_geom] = m.geom_size[self.board_geom]
        self._mocap = [int(m.body_mocapid[m.body(f"clearance_column{i}").id]) for i in range(pool)]
        self._column_geoms = [(int(m.body_geomadr[m.body(f"clearance_column{i}").id]),
                               int(m.body_geomadr[m.body(f"clearance_column{i}").id]) + 1) for i in range(pool)]
        self._held_geom = int(m.body_geomadr[m.body("clearance_held").id])
        self._tcp_site = int(m.site("tcp").id)
        self._tcp_geoms_cache: dict[tuple[bool, tuple[str, ...]], tuple[np.ndarray, np.ndarray]] = {}
        self._grip_travel_m = 0.0
        self._grip_travel_m = self._grip_travel()
        self._frame, self._rel = self._frames()
        self._answers: dict[tuple, float] = {}  # distance's, by query: a plan asks again for the same
        self._frames_at: dict[bytes, np.ndarray] = {}  # DH frames by configuration
        self._groups: dict[tuple, tuple] = {}  # _shape_of's and _board_set's

    def forget(self) -> None:
        """Drop the remembered answers and frames (for timing a cold start)."""
        self._answers.clear()
        self._frames_at.clear()

    def _frames(self) -> tuple[np.ndarray, dict[bool, np.ndarray]]:
        """Which DH frame (kinematics.fk_frames) each arm geom is fixed in, and its pose in that
        frame (G, 4, 4), boards open and closed; found by posing the model at a few
        configurations. The planner's configurations are then posed by fk_frames_many, all
        samples of a motion at once. (The held block's geom: the tcp frame.)"""
        m, d = self.model, self.data
        geoms = [g for p in PARTS for g in self.parts[p]]
        frame, rel = np.full(m.ngeom, _N_FRAMES - 1), {c: np.repeat(np.eye(4)[None], m.ngeom, axis=0) for c in (False, True)}
        qs = np.random.default_rng(0).uniform(-1.5, 1.5, (3, len(self._qadr)))
        for closed in (False, True):
            seen = []
            for q in qs:
                self._pose(q, self._closed_m(closed))
                T = np.repeat(np.eye(4)[None], len(geoms), axis=0)
                T[:, :3, :3], T[:, :3, 3] = d.geom_xmat[geoms].reshape(-1, 3, 3), d.geom_xpos[geoms]
                seen.append(np.linalg.inv(np.array(fk_frames(q)))[None] @ T[:, None])  # (G, frames, 4, 4)
            spread = np.max(np.abs(np.array(seen) - seen[0][None]), axis=(0, 3, 4))  # (G, frames)
            for i, g in enumerate(geoms):
                f = int(np.argmin(spread[i]))
                if spread[i, f] > 1e-9:
                    raise ModelError(f"the arm's geom {m.geom(g).name or g} moves with no DH frame of kinematics.py")
                frame[g], rel[closed][g] = f, seen[0][i, f]
        return frame, rel

    def _frames_of(self, q: np.ndarray) -> np.ndarray:
        """The DH frames at one configuration (7, 4, 4), remembered: it is often asked about
        again, by another part or for other columns."""
        key = q.tobytes()
        if key not in self._frames_at:
            if len(self._frames_at) >= _ANSWERS:
                self._frames_at.clear()
            self._frames_at[key] = np.array(fk_frames(q))
        return self._frames_at[key]

    def _poses(self, Q: np.ndarray, geoms: np.ndarray, closed: bool, held: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the arm geoms at each configuration (N, 6): positions (N, G, 3) and
        rotations (N, G, 9), the held block's geom at the tcp times ``held``."""
        rel = self._rel[closed or held is not None][geoms]
        if held is not None:
            rel = rel.copy()
            rel[geoms == self._held_geom] = held
        F = self._frames_of(Q[0])[None] if len(Q) == 1 else fk_frames_many(Q)
        T = F[:, self._frame[geoms]] @ rel
        return T[..., :3, 3], T[..., :3, :3].reshape(len(Q), len(geoms), 9)

    # --- the model's state -----------------------------------------------------------------------
    def _pose(self, q: np.ndarray, closed_m: float) -> None:
        d = self.data
        d.qpos[:] = 0.0
        d.qpos[self._qadr] = q
        for a in self._board_qadr:
            d.qpos[a] = closed_m
        mujoco.mj_kinematics(self.model, d)

    def _closed_m(self, closed: bool) -> float:
        """Each board's travel [m]: none open; closed on a block, its inner face on the block's side."""
        return self._grip_travel_m if closed else 0.0

    def _grip_travel(self) -> float:
        """How far each board slides in to close on a block, from the open boards' inner faces."""
        _, T = self._tcp_geoms(False)
        geoms = self.parts["hand"] + self.parts["boards"]
        x = {g: float(T[i, 0, 3]) for i, g in enumerate(geoms)}
        half = {g: float(self.model.geom_size[g][0]) for g in self.parts["boards"]}
        plus = min(x[g] - half[g] for g in half if x[g] > 0)
        minus = max(x[g] + half[g] for g in half if x[g] < 0)
        return float(np.clip((plus - minus - BLOCK_SIZE_M) / 2, 0.0, self._board_travel_m))

    def _place(self, columns: Sequence[Column]) -> list[int]:
        """Size and pose the pool's geoms as these columns (their world poses written directly,
        so no kinematics is needed); their geom ids."""
        columns = tuple(columns)
        if columns == self._placed[0]:  # as the last query left them (kinematics keeps the mocap poses)
            return self._placed[1]
        if len(columns) > len(self._mocap):
            raise ValueError(f"at most {len(self._mocap)} columns per clearance query, got {len(columns)}")
        m, d = self.model, self.data
        ids = []
        for c, mocap, (box, cyl) in zip(columns, self._mocap, self._column_geoms):
            half_h = max(0.5 * (c.top_m - c.bottom_m), 1e-4)
            pos = (c.x_m, c.y_m, c.bottom_m + half_h)
            quat = _yaw_quat(c.yaw_rad or 0.0)
            d.mocap_pos[mocap], d.mocap_quat[mocap] = pos, quat
            g = box if c.yaw_rad is not None else cyl
            if g == box:
                m.geom_size[g] = (c.half_m, c.half_m, half_h)
                w = c.half_m * (abs(math.cos(c.yaw_rad)) + abs(math.sin(c.yaw_rad)))
                self._other_ext[g] = (w, w, half_h)
            else:
                m.geom_size[g] = (c.half_m * math.sqrt(2), half_h, 0.0)
                self._other_ext[g] = (c.half_m * math.sqrt(2), c.half_m * math.sqrt(2), half_h)
            m.geom_rbound[g] = math.hypot(c.half_m * math.sqrt(2), half_h)
            d.geom_xpos[g] = pos
            mujoco.mju_quat2Mat(d.geom_xmat[g], quat)
            ids.append(g)
        self._placed = (columns, ids)
        return ids

    def _arm(self, parts: Iterable[str], held: bool) -> list[int]:
        geoms = [g for p in parts for g in self.parts[p]]
        return geoms + [self._held_geom] if held else geoms

    # --- distances ---------------------------------------------------------------------------------
    def _shape_of(self, geoms: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
        """These arm geoms' geom_shapes rows (the disk radii None when there are none), and which
        of them stand off the turntable (remembered: a handful of groups are asked about)."""
        if geoms not in self._groups:
            a = np.array(geoms, int)
            disk = self._disk[a]
            self._groups[geoms] = (self._lin[a], self._round[a][:, None], disk[:, None] if disk.any() else None,
                                   ~np.isin(a, self._base_geoms))
        return self._groups[geoms]

    def _extents(self, geoms: np.ndarray, xmat: np.ndarray) -> np.ndarray:
        """Half-extents of the arm geoms' world-axis bounding boxes, (..., G, 3) for rotations
        (..., G, 9): each geom is a box (_lin) swept by a sphere (_round) and by a disk in its
        local x-y plane (_disk), so boxes, capsules and cylinders are bounded exactly."""
        lin, rnd, disk, _ = self._shape_of(tuple(geoms.tolist()))
        R = np.abs(xmat.reshape(*xmat.shape[:-1], 3, 3))
        ext = (R @ lin[:, :, None])[..., 0] + rnd
        if disk is not None:
            ext += disk * np.sqrt(np.clip(1.0 - R[..., 2] ** 2, 0.0, 1.0))
        return ext

    def _nearest(self, arm: np.ndarray, xpos: np.ndarray, xmat: np.ndarray, ext: np.ndarray,
                 others: np.ndarray, distmax: float, stop_below: float | None = None) -> np.ndarray:
        """Least distance, per sample, between the arm geoms at the sample's poses (N, A, 3),
        (N, A, 9) with bounding boxes ext (N, A, 3) and other geoms (posed in data), up to
        distmax [m]. Only pairs whose bounding boxes come nearer than the sample's best so far
        are asked of mj_geomDistance, nearest first; with stop_below, nothing more is asked
        once a sample is nearer than that."""
        out = np.full(len(xpos), float(distmax))
        if not len(arm) or not len(others):
            return out
        m, d = self.model, self.data
        xo, eo = d.geom_xpos[others], self._other_ext[others]
        gap = np.maximum(np.abs(xpos[:, :, None] - xo) - ext[:, :, None] - eo, 0.0)  # (N, A, B, 3)
        lb = np.sqrt(np.einsum("...k,...k->...", gap, gap))
        ks, ia, ib = np.nonzero(lb < distmax)
        for t in np.lexsort((lb[ks, ia, ib], ks)):
            k, i, j = ks[t], ia[t], ib[t]
            if lb[k, i, j] >= out[k]:
                continue
            g = int(arm[i])
            d.geom_xpos[g], d.geom_xmat[g] = xpos[k, i], xmat[k, i]
            out[k] = min(out[k], mujoco.mj_geomDistance(m, d, g, int(others[j]), out[k], None))
            if stop_below is not None and out[k] < stop_below:
                break
        return out

    def _to_board(self, arm: np.ndarray, xpos: np.ndarray, xmat: np.ndarray, ext: np.ndarray,
                  distmax: float) -> np.ndarray:
        """Least distance per sample (see _nearest) from the arm geoms to the board, up to distmax
        [m]: the height of their lowest points over its top, mj_geomDistance for a geom reaching
        past its edge; the turntable, standing on it, left out."""
        keep = self._shape_of(tuple(arm.tolist()))[3]
        if not keep.all():
            arm, xpos, xmat, ext = arm[keep], xpos[:, keep], xmat[:, keep], ext[:, keep]
        over = np.all(np.abs(xpos[..., :2]) + ext[..., :2] <= self._board_half_xy, axis=-1)
        low = np.where(over, xpos[..., 2] - ext[..., 2] - self._board_top_m, distmax)
        out = np.minimum(low.min(axis=1, initial=distmax), distmax)
        for i in np.flatnonzero(~over.all(axis=0)):
            out = np.minimum(out, self._nearest(arm[i:i + 1], xpos[:, i:i + 1], xmat[:, i:i + 1], ext[:, i:i + 1],
                                                np.array([self.board_geom]), distmax))
        return out

    def _board_set(self, parts: tuple[str, ...], closed: bool) -> tuple:
        """These parts' geoms off the turntable, with their frames, poses in them and shapes."""
        if (parts, closed) not in self._groups:
            a = np.array([g for g in self._arm(parts, False) if g not in self._base_geoms], int)
            disk = self._disk[a] if self._disk[a].any() else None
            self._groups[parts, closed] = (a, self._frame[a], self._rel[closed][a], self._lin[a][:, :, None],
                                           self._round[a], disk)
        return self._groups[parts, closed]

    def _board_gap(self, q: np.ndarray, parts: tuple[str, ...], closed: bool, distmax: float) -> float:
        """distance to the board alone, at one configuration: the lowest point of the parts'
        geoms over the board's top (what _to_board does, in fewer steps: the planner and the
        pusher ask it for every IK solution)."""
        a, frame, rel, lin, rnd, disk = self._board_set(parts, closed)
        if not len(a):
            return distmax
        M = self._frames_of(q)[frame] @ rel
        R = np.abs(M[:, :3, :3])
        ext = (R @ lin)[:, :, 0]
        ext += rnd[:, None]
        if disk is not None:
            ext += disk[:, None] * np.sqrt(np.clip(1.0 - R[:, :, 2] ** 2, 0.0, 1.0))
        if np.all(np.abs(M[:, :2, 3]) + ext[:, :2] <= self._board_half_xy):
            return min(distmax, float(np.min(M[:, 2, 3] - ext[:, 2])) - self._board_top_m)
        xpos, xmat = M[None, :, :3, 3], M[None, :, :3, :3].reshape(1, len(a), 9)
        return float(self._to_board(a, xpos, xmat, ext[None], distmax)[0])

    # --- queries by configuration ---------------------------------------------------------------
    def distance(self, q_rad: np.ndarray, columns: Sequence[Column] = (), *, parts: Sequence[str] = PARTS,
                 board: bool = False, held: np.ndarray | None = None, closed: bool = False,
                 distmax: float = FAR_M) -> float:
        """Signed least distance [m] from these parts of the arm at q (and the block held at
        T_tcp_block ``held``) to the columns (and the board); distmax when nothing is nearer."""
        q = np.asarray(q_rad, float)
        key = (q.tobytes(), tuple(columns), tuple(parts), board, None if held is None else held.tobytes(), closed, distmax)
        if key not in self._answers:
            if len(self._answers) >= _ANSWERS:
                self._answers.clear()
            if board and not columns and held is None:
                self._answers[key] = self._board_gap(q, tuple(parts), closed, distmax)
                return self._answers[key]
            arm = np.asarray(self._arm(parts, held is not None), int)
            xpos, xmat = self._poses(q[None], arm, closed, held)
            ext = self._extents(arm, xmat)
            ids = self._place(columns)
            best = float(self._to_board(arm, xpos, xmat, ext, distmax)[0]) if board else distmax
            self._answers[key] = float(self._nearest(arm, xpos, xmat, ext, np.asarray(ids, int), best)[0])
        return self._answers[key]

    def clear(self, q_rad: np.ndarray, columns: Sequence[Column], margin_m: float, **kw) -> bool:
        """Is the arm at q at least margin_m from every column (see distance for the options)?"""
        return self.distance(q_rad, columns, distmax=margin_m, **kw) >= margin_m

    def swept(self, q0: np.ndarray, q1: np.ndarray, columns: Sequence[Column], margin_m: float, *,
              step_rad: float = math.radians(3.0), min_samples: int = 2, parts: Sequence[str] = PARTS,
              board_margin_m: float | None = None, board_parts: Sequence[str] = ("links",),
              held: np.ndarray | None = None, closed: bool = False) -> tuple[bool, float]:
        """Does the joint-space segment q0 -> q1 (sampled at least every step_rad of its largest
        joint change, min_samples or more, q0 excluded) keep the parts margin_m from the columns,
        and board_parts board_margin_m above the board (when given)? (ok, least distance to the
        columns [m], up to margin_m: it stops at the first sample that fails)."""
        q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
        n = max(min_samples, int(math.ceil(float(np.max(np.abs(q1 - q0))) / step_rad)) + 1)
        arm = np.asarray(self._arm(parts, held is not None))
        on_board = np.asarray(self._arm(board_parts, False)) if board_margin_m is not None else arm[:0]
        every = np.unique(np.concatenate([arm, on_board])).astype(int)
        xpos, xmat = self._poses(q0 + np.linspace(0.0, 1.0, n)[1:, None] * (q1 - q0), every, closed, held)
        ids = self._place(columns)
        ext = self._extents(every, xmat)
        col = np.searchsorted(every, arm)
        brd = np.searchsorted(every, on_board)
        low = np.flatnonzero(self._to_board(on_board, xpos[:, brd], xmat[:, brd], ext[:, brd], board_margin_m)
                             < board_margin_m) if brd.size else []
        upto = int(low[0]) if len(low) else n - 1  # the samples before the first one on the board
        near = self._nearest(arm, xpos[:upto, col], xmat[:upto, col], ext[:upto, col], np.asarray(ids, int),
                             margin_m, stop_below=margin_m)
        least = float(near.min(initial=margin_m))
        return bool(upto == n - 1 and least >= margin_m), least

    # --- queries by tcp pose (the hand and the boards only) ---------------------------------------
    def _tcp_geoms(self, closed: bool, parts: tuple[str, ...] = ("hand", "boards")) -> tuple[np.ndarray, np.ndarray]:
        """These parts' geoms (of the hand and the boards) and their poses in the tcp frame, (G, 4, 4)."""
        if (closed, parts) not in self._tcp_geoms_cache:
            self._pose(np.zeros(len(self._qadr)), self._closed_m(closed))
            d = self.data
            T_w_tcp = np.eye(4)
            T_w_tcp[:3, :3] = d.site_xmat[self._tcp_site].reshape(3, 3)
            T_w_tcp[:3, 3] = d.site_xpos[self._tcp_site]
            geoms = np.array([g for p in parts if p in ("hand", "boards") for g in self.parts[p]], int)
            T = np.repeat(np.eye(4)[None], len(geoms), axis=0)
            T[:, :3, :3] = d.geom_xmat[geoms].reshape(-1, 3, 3)
            T[:, :3, 3] = d.geom_xpos[geoms]
            self._tcp_geoms_cache[closed, parts] = (geoms, np.linalg.inv(T_w_tcp) @ T)
        return self._tcp_geoms_cache[closed, parts]

    def distance_at_tcp(self, T_world_tcp: np.ndarray, columns: Sequence[Column] = (), *,
                        parts: Sequence[str] = ("hand",), board: bool = False, closed: bool = False,
                        distmax: float = FAR_M) -> np.ndarray | float:
        """Signed least distance [m] from the hand (and/or boards) with the tcp at T_world_tcp to
        the columns (and the board), up to distmax; one per pose for a stack of poses (N, 4, 4)."""
        T_in = np.asarray(T_world_tcp, float)
        Ts = T_in.reshape(-1, 4, 4)
        geoms, T_tcp_g = self._tcp_geoms(closed, tuple(parts))
        ids = np.asarray(self._place(columns), int)
        T_g = Ts[:, None] @ T_tcp_g[None]  # (N, G, 4, 4)
        xpos, xmat = T_g[..., :3, 3], T_g[..., :3, :3].reshape(len(Ts), len(geoms), 9)
        ext = self._extents(geoms, xmat)
        best = self._to_board(geoms, xpos, xmat, ext, distmax) if board else np.full(len(Ts), float(distmax))
        out = np.minimum(best, self._nearest(geoms, xpos, xmat, ext, ids, distmax)) if len(ids) else best
        return out if T_in.ndim == 3 else float(out[0])

    def clear_at_tcp(self, T_world_tcp: np.ndarray, columns: Sequence[Column], margin_m: float, **kw) -> bool:
        """Is the hand (see distance_at_tcp) with the tcp at T_world_tcp, or at every one of a
        stack of poses, at least margin_m from the columns?"""
        return bool(np.all(np.asarray(self.distance_at_tcp(T_world_tcp, columns, distmax=margin_m, **kw)) >= margin_m))


@functools.cache
def clearance() -> Clearance:
    """The process's Clearance (its model compiled once)."""
    return Clearance()
