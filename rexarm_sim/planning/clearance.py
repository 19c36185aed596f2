"""Clearance of the arm from blocks, stacks and the board, asked of the MJCF geoms themselves.

One private copy of the scene (models/rexarm/scene.xml: the arm and the board) is compiled per
process, with a pool of obstacle bodies whose size and pose are set per query. The arm is its
collision geoms (group 3, the ones the twin's contacts use), in three parts: ``links`` (the
turntable, upper arm and forearm, with their visual servo and bracket boxes too: the forearm's
capsule stops short of the wrist servos), ``hand`` (the hand's box) and ``boards`` (the
gripper boards).
Distances come from ``mujoco.mj_geomDistance``: signed, negative when geoms overlap.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from ..robot import ARM_JOINTS
from ..workcell import BLOCK_SIZE_M, SCENE_XML

__all__ = ["Column", "Clearance", "PARTS", "clearance"]

#: The arm's parts a query may ask about.
PARTS = ("links", "hand", "boards")
#: Distances at or beyond this are reported as this [m]: nothing on the board is further.
FAR_M = 1.0
_COLLISION_GROUP, _VISUAL_GROUP = 3, 2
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


def _arm_geoms(m: mujoco.MjModel) -> dict[str, list[int]]:
    """The arm's geoms by part, from the model's tree: boards are the collision geoms of bodies
    moved by a slide joint, the hand the collision geoms of the rest of the subtree holding the
    tcp site, links the collision and visual geoms of the rest of the arm."""
    hand_body = int(m.site_bodyid[m.site("tcp").id])
    arm_root = int(m.body("turntable").id)

    def ancestors(b: int) -> set[int]:
        out = {b}
        while b:
            b = int(m.body_parentid[b])
            out.add(b)
        return out

    parts: dict[str, list[int]] = {p: [] for p in PARTS}
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        up = ancestors(b)
        if arm_root not in up or m.geom_group[g] not in (_COLLISION_GROUP, _VISUAL_GROUP):
            continue
        slide = any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
                    for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))
        part = "boards" if slide else "hand" if hand_body in up else "links"
        if m.geom_group[g] == _COLLISION_GROUP or part == "links":
            parts[part].append(g)
    return parts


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
        self.parts = _arm_geoms(m)
        self._base_geoms = {g for g in self.parts["links"] if int(m.geom_bodyid[g]) == int(m.body("turntable").id)}
        self.board_geom = int(m.geom("work_board").id)
        self._board_top_m = float(m.geom_pos[self.board_geom][2] + m.geom_size[self.board_geom][2])
        self._mocap = [int(m.body_mocapid[m.body(f"clearance_column{i}").id]) for i in range(pool)]
        self._column_geoms = [(int(m.body_geomadr[m.body(f"clearance_column{i}").id]),
                               int(m.body_geomadr[m.body(f"clearance_column{i}").id]) + 1) for i in range(pool)]
        self._held_geom = int(m.body_geomadr[m.body("clearance_held").id])
        self._held_mocap = int(m.body_mocapid[m.body("clearance_held").id])
        self._tcp_site = int(m.site("tcp").id)
        self._tcp_geoms_cache: dict[bool, tuple[list[int], np.ndarray]] = {}
        self._rbound = m.geom_rbound.tolist()
        self._grip_travel_m = 0.0
        self._grip_travel_m = self._grip_travel()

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
        """Size and pose the pool's geoms as these columns; their geom ids."""
        if len(columns) > len(self._mocap):
            raise ValueError(f"at most {len(self._mocap)} columns per clearance query, got {len(columns)}")
        m, d = self.model, self.data
        ids = []
        for c, mocap, (box, cyl) in zip(columns, self._mocap, self._column_geoms):
            half_h = max(0.5 * (c.top_m - c.bottom_m), 1e-4)
            d.mocap_pos[mocap] = (c.x_m, c.y_m, c.bottom_m + half_h)
            d.mocap_quat[mocap] = _yaw_quat(c.yaw_rad or 0.0)
            g = box if c.yaw_rad is not None else cyl
            m.geom_size[g] = (c.half_m, c.half_m, half_h) if g == box else (c.half_m * math.sqrt(2), half_h, 0.0)
            m.geom_rbound[g] = float(np.linalg.norm([c.half_m * math.sqrt(2), half_h]))
            ids.append(g)
        return ids

    def _arm(self, parts: Iterable[str], held: bool) -> list[int]:
        geoms = [g for p in parts for g in self.parts[p]]
        return geoms + [self._held_geom] if held else geoms

    def _set_held(self, T_tcp_block: np.ndarray) -> None:
        """Put the held block's geom at the tcp's pose times T_tcp_block (after kinematics)."""
        d = self.data
        T = np.eye(4)
        T[:3, :3] = d.site_xmat[self._tcp_site].reshape(3, 3)
        T[:3, 3] = d.site_xpos[self._tcp_site]
        T = T @ T_tcp_block
        d.geom_xpos[self._held_geom] = T[:3, 3]
        d.geom_xmat[self._held_geom] = T[:3, :3].ravel()

    def _min_distance(self, arm: list[int], others: list[int], distmax: float) -> float:
        """Least distance between any arm geom and any other geom, up to distmax [m] (pairs whose
        bounding spheres are that far apart are not asked)."""
        if not arm or not others:
            return distmax
        m, d = self.model, self.data
        xpos, rbound = d.geom_xpos.tolist(), self._rbound
        for g in others:
            rbound[g] = float(m.geom_rbound[g])  # columns are resized per query
        best = distmax
        for a in arm:
            for b in others:
                if b == self.board_geom:
                    if a in self._base_geoms or xpos[a][2] - rbound[a] - self._board_top_m >= best:
                        continue  # the turntable stands on the board; a geom high above it is clear
                elif math.dist(xpos[a], xpos[b]) - rbound[a] - rbound[b] >= best:
                    continue
                best = min(best, mujoco.mj_geomDistance(m, d, a, b, best, None))
        return float(best)

    # --- queries by configuration ---------------------------------------------------------------
    def distance(self, q_rad: np.ndarray, columns: Sequence[Column] = (), *, parts: Sequence[str] = PARTS,
                 board: bool = False, held: np.ndarray | None = None, closed: bool = False,
                 distmax: float = FAR_M) -> float:
        """Signed least distance [m] from these parts of the arm at q (and the block held at
        T_tcp_block ``held``) to the columns (and the board); distmax when nothing is nearer."""
        others = self._place(columns) + ([self.board_geom] if board else [])
        self._pose(np.asarray(q_rad, float), self._closed_m(closed or held is not None))
        if held is not None:
            self._set_held(held)
        return self._min_distance(self._arm(parts, held is not None), others, distmax)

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
        ids = self._place(columns)
        arm = self._arm(parts, held is not None)
        closed_m = self._closed_m(closed or held is not None)
        least = margin_m
        for s in np.linspace(0.0, 1.0, n)[1:]:
            self._pose(q0 + s * (q1 - q0), closed_m)
            if board_margin_m is not None and \
                    self._min_distance(self._arm(board_parts, False), [self.board_geom], board_margin_m) < board_margin_m:
                return False, least
            if held is not None:
                self._set_held(held)
            least = min(least, self._min_distance(arm, ids, margin_m))
            if least < margin_m:
                return False, least
        return True, least

    # --- queries by tcp pose (the hand and the boards only) ---------------------------------------
    def _tcp_geoms(self, closed: bool) -> tuple[list[int], np.ndarray]:
        """The hand's and the boards' geoms and their poses in the tcp frame, (G, 4, 4)."""
        if closed not in self._tcp_geoms_cache:
            self._pose(np.zeros(len(self._qadr)), self._closed_m(closed))
            d = self.data
            T_w_tcp = np.eye(4)
            T_w_tcp[:3, :3] = d.site_xmat[self._tcp_site].reshape(3, 3)
            T_w_tcp[:3, 3] = d.site_xpos[self._tcp_site]
            geoms = self.parts["hand"] + self.parts["boards"]
            T = np.repeat(np.eye(4)[None], len(geoms), axis=0)
            T[:, :3, :3] = d.geom_xmat[geoms].reshape(-1, 3, 3)
            T[:, :3, 3] = d.geom_xpos[geoms]
            self._tcp_geoms_cache[closed] = (geoms, np.linalg.inv(T_w_tcp) @ T)
        return self._tcp_geoms_cache[closed]

    def distance_at_tcp(self, T_world_tcp: np.ndarray, columns: Sequence[Column] = (), *,
                        parts: Sequence[str] = ("hand",), board: bool = False, closed: bool = False,
                        distmax: float = FAR_M) -> np.ndarray | float:
        """Signed least distance [m] from the hand (and/or boards) with the tcp at T_world_tcp to
        the columns (and the board), up to distmax; one per pose for a stack of poses (N, 4, 4)."""
        T_in = np.asarray(T_world_tcp, float)
        Ts = T_in.reshape(-1, 4, 4)
        geoms, T_tcp_g = self._tcp_geoms(closed)
        keep = [i for i, g in enumerate(geoms) if any(g in self.parts[p] for p in parts)]
        geoms, T_tcp_g = [geoms[i] for i in keep], T_tcp_g[keep]
        others = self._place(columns) + ([self.board_geom] if board else [])
        mujoco.mj_kinematics(self.model, self.data)  # the columns' poses
        m, d = self.model, self.data
        T_g = Ts[:, None] @ T_tcp_g[None]  # (N, G, 4, 4)
        xb, rb = d.geom_xpos[others], m.geom_rbound[others]
        ra = m.geom_rbound[geoms]
        bound = np.linalg.norm(T_g[:, :, None, :3, 3] - xb[None, None], axis=3) - ra[None, :, None] - rb[None, None]
        out = np.full(len(Ts), float(distmax))
        for k, i, j in zip(*np.nonzero(bound < distmax)):
            g = geoms[i]
            d.geom_xpos[g] = T_g[k, i, :3, 3]
            d.geom_xmat[g] = T_g[k, i, :3, :3].ravel()
            out[k] = min(out[k], mujoco.mj_geomDistance(m, d, g, others[j], out[k], None))
        return out if T_in.ndim == 3 else float(out[0])

    def clear_at_tcp(self, T_world_tcp: np.ndarray, columns: Sequence[Column], margin_m: float, **kw) -> bool:
        """Is the hand (see distance_at_tcp) with the tcp at T_world_tcp, or at every one of a
        stack of poses, at least margin_m from the columns?"""
        return bool(np.all(np.asarray(self.distance_at_tcp(T_world_tcp, columns, distmax=margin_m, **kw)) >= margin_m))


@functools.cache
def clearance() -> Clearance:
    """The process's Clearance (its model compiled once)."""
    return Clearance()
