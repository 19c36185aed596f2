"""The MuJoCo twin: one MjModel + MjData + simulated clock that every sim backend looks at.

The sim arm steps it; later the sim camera renders it and the scorer reads ground truth from
it. Blocks are added with MjSpec before compiling, so a layout costs one compile.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .errors import FileFormatError, ModelError
from .plant import Plant
from .robot import JOINTS, STALL_TORQUE_NM
from .workcell import BLOCK_COLOURS, BLOCK_MASS_KG, BLOCK_SIZE_M, SCENE_XML

__all__ = ["Block", "Pillar", "Twin", "top_face_light_gain"]


@dataclass(frozen=True)
class Block:
    """A cube to place in the twin: centre of its bottom face on (x, y, z) [m], yaw [rad].

    ``colour`` names one of workcell.BLOCK_COLOURS; the block is then tinted so its top face
    renders at the real blocks' median RGB under the scene's lights.
    """

    name: str
    xyz_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    colour: str = "red"
    size_m: float = BLOCK_SIZE_M
    mass_kg: float = BLOCK_MASS_KG

    def __post_init__(self) -> None:
        if self.colour not in BLOCK_COLOURS:
            raise FileFormatError(f"unknown block colour {self.colour!r}; available: {', '.join(BLOCK_COLOURS)}")


@dataclass(frozen=True)
class Pillar:
    """A static square column with a yellow top, standing on the board: a calibration target
    whose top-face centre is at (x, y, height) [m] (the seed's Table III measured such points)."""

    x_m: float
    y_m: float
    height_m: float
    side_m: float = BLOCK_SIZE_M


def top_face_light_gain(model: mujoco.MjModel) -> float:
    """How much the scene's lights scale a matte, upward-facing surface's colour: headlight
    ambient + diffuse (it shines along the view, ~straight down) plus every directional light's
    ambient + diffuse * cos(incidence). Rendered colour = material rgba * gain (OpenGL lighting)."""
    gain = float(model.vis.headlight.ambient[0] + model.vis.headlight.diffuse[0])
    for i in range(model.nlight):
        d = model.light_dir[i] / np.linalg.norm(model.light_dir[i])
        gain += float(model.light_ambient[i, 0] + model.light_diffuse[i, 0] * max(0.0, -d[2]))
    return gain


class Twin:
    """A compiled scene, its state and its clock [s]. Joint order is ``robot.JOINTS``."""

    def __init__(
        self,
        scene: str | Path = SCENE_XML,
        blocks: Sequence[Block] = (),
        *,
        pillars: Sequence[Pillar] = (),
        chessboard: bool = False,
        extras: Sequence[Callable[[mujoco.MjSpec], None]] = (),
        plant: Plant | None = None,
    ) -> None:
        """Compile ``scene`` with the given blocks and props. ``extras`` are callables that add
        more to the spec before compiling (e.g. a task's fixtures). ``plant`` sets the physics
        (default: the nominal plant, which leaves the MJCF's values as they are)."""
        scene = Path(scene)
        if not scene.is_file():
            raise ModelError(f"scene file not found: {scene}")
        self.plant = plant if plant is not None else Plant.nominal()
        try:
            spec = mujoco.MjSpec.from_file(str(scene))
            self.plant.apply(spec)
            # tinted for the nominal lights: a lighting scale brightens or darkens them
            gain = top_face_light_gain(spec.compile()) / self.plant.lighting.scale if blocks or pillars else 1.0
            colours = {b.colour for b in blocks} | ({"yellow"} if pillars else set())
            tint = np.asarray(self.plant.blocks.tint_rgb)
            for colour in sorted(colours):
                rgb = np.clip(np.array(BLOCK_COLOURS[colour]) + tint, 0.0, 255.0) / 255.0 / gain
                spec.add_material(name=f"block_{colour}", rgba=[*rgb, 1.0], specular=0.0, shininess=0.0, reflectance=0.0)
            for b in blocks:
                self._add_block(spec, b, self.plant)
            for i, p in enumerate(pillars):
                h = p.height_m / 2
                spec.worldbody.add_geom(
                    name=f"pillar{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[p.x_m, p.y_m, h],
                    size=[p.side_m / 2, p.side_m / 2, h], material="block_yellow", contype=0, conaffinity=0,
                )
            if chessboard:
                self._add_chessboard(spec, scene.parent)
            for add in extras:
                add(spec)
            self.model = spec.compile()
        except ValueError as e:  # MuJoCo reports XML and compile errors as ValueError
            raise ModelError(f"cannot load {scene}: {e}") from e
        self.scene_path = scene
        self.data = mujoco.MjData(self.model)
        self.block_names = tuple(b.name for b in blocks)
        m = self.model
        try:
            self.joint_ids = np.array([m.joint(j).id for j in JOINTS])
            self.actuator_ids = np.array([m.actuator(j).id for j in JOINTS])
            self.tcp_site = m.site("tcp").id
        except KeyError as e:
            raise ModelError(f"{scene} lacks an element the arm needs: {e}") from e
        self.qpos_adr = m.jnt_qposadr[self.joint_ids]
        self.dof_adr = m.jnt_dofadr[self.joint_ids]
        #: Each servo's stall torque [N m] in this plant, JOINTS order (force range at limit 1).
        self.stall_torque_nm = STALL_TORQUE_NM * self.plant.stall_torque_scale()
        #: How long a register write takes to reach the servo [s] (the plant's bus latency).
        self.latency_s = self.plant.latency_s
        self._pending: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()
        self.reset()

    @staticmethod
    def _add_block(spec: mujoco.MjSpec, b: Block, plant: Plant) -> None:
        size, z = b.size_m, b.xyz_m[2]
        if plant.blocks.size_delta_mm:
            size += plant.blocks.size_delta_mm * 1e-3
            z *= size / b.size_m  # a block standing on others rises with their size
        h = size / 2
        body = spec.worldbody.add_body(name=b.name, pos=[b.xyz_m[0], b.xyz_m[1], z + h])
        body.quat = [np.cos(b.yaw_rad / 2), 0.0, 0.0, np.sin(b.yaw_rad / 2)]
        body.add_freejoint(name=b.name)
        body.add_geom(
            name=b.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[h, h, h],
            mass=b.mass_kg * plant.blocks.mass_scale,
            material=f"block_{b.colour}",
            friction=[plant.blocks.friction, 0.005, 0.0001],
            condim=4,
            contype=1,
            conaffinity=3,
            # Stiff contacts, as on the gripper boards: MuJoCo mixes both geoms' solimp, and a
            # soft cube lets a gripped block creep along the boards during fast moves.
            solref=[0.002, 1.0],
            solimp=[0.99, 0.999, 0.001, 0.5, 2.0],
        )

    @staticmethod
    def _add_chessboard(spec: mujoco.MjSpec, model_dir: Path) -> None:
        """A mocap chessboard (assets/chessboard.png) for intrinsic calibration; no collisions."""
        from .workcell import CHESSBOARD_SQUARE_M, CHESSBOARD_SQUARES

        spec.add_texture(name="chessboard", type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(model_dir / "assets" / "chessboard.png"))
        spec.add_material(name="chessboard", textures=["", "chessboard"], specular=0.0, shininess=0.0)
        nx, ny = CHESSBOARD_SQUARES
        half = [(nx + 1) * CHESSBOARD_SQUARE_M / 2, (ny + 1) * CHESSBOARD_SQUARE_M / 2, 0.002]
        body = spec.worldbody.add_body(name="chessboard", mocap=True, pos=[0.0, 0.0, 0.5])
        body.add_geom(name="chessboard", type=mujoco.mjtGeom.mjGEOM_BOX, size=half, material="chessboard", contype=0, conaffinity=0)

    # --- state -------------------------------------------------------------------------
    def reset(self, keyframe: str = "home") -> None:
        """Reset to a keyframe of the model. The compiler fills a keyframe's entries for joints
        it does not name (the blocks' free joints) with their initial poses: the layout's."""
        try:
            key = self.model.key(keyframe).id
        except KeyError as e:
            raise ModelError(f"the model has no keyframe {keyframe!r}") from e
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        mujoco.mj_forward(self.model, self.data)
        self._pending.clear()

    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def timestep_s(self) -> float:
        return float(self.model.opt.timestep)

    def step(self, n: int = 1) -> None:
        """Advance the physics by n steps, carrying out delayed writes when they fall due."""
        n, dt = int(n), self.model.opt.timestep
        while self._pending and n > 0:
            while self._pending and self._pending[0][0] <= self.data.time + 1e-9 * dt:  # due now
                heapq.heappop(self._pending)[2]()
            if not self._pending:
                break
            k = min(n, math.ceil((self._pending[0][0] - self.data.time) / dt - 1e-9))  # >= 1: not due yet
            mujoco.mj_step(self.model, self.data, nstep=k)
            n -= k
        while self._pending and self._pending[0][0] <= self.data.time + 1e-9 * dt:
            heapq.heappop(self._pending)[2]()
        if n > 0:
            mujoco.mj_step(self.model, self.data, nstep=n)

    def after_latency(self, write: Callable[[], None]) -> None:
        """Carry out a servo register write once the bus latency has passed (now when it is 0)."""
        if self.latency_s <= 0:
            write()
        else:
            heapq.heappush(self._pending, (self.data.time + self.latency_s, next(self._order), write))

    def joint_positions(self) -> np.ndarray:
        """Joint angles [rad], JOINTS order."""
        return self.data.qpos[self.qpos_adr].copy()

    def set_joint_positions(self, q_rad: Sequence[float]) -> None:
        """Teleport the joints (and the servos' setpoints) to q; for tests and set-up."""
        q = np.asarray(q_rad, dtype=float)
        self.data.qpos[self.qpos_adr[: q.size]] = q
        self.data.qvel[self.dof_adr] = 0.0
        self.data.act[self.model.actuator_actadr[self.actuator_ids[: q.size]]] = q
        mujoco.mj_forward(self.model, self.data)

    def tcp_pose(self) -> np.ndarray:
        """T_world_tcp (4x4) of the simulated arm."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self.tcp_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.tcp_site]
        return T

    def body_pose(self, name: str) -> np.ndarray:
        """T_world_body (4x4) of a named body, e.g. a block."""
        try:
            bid = self.model.body(name).id
        except KeyError as e:
            raise ModelError(f"no body named {name!r}; blocks: {list(self.block_names)}") from e
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        T[:3, 3] = self.data.xpos[bid]
        return T

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty when the simulation is healthy)."""
        return {
            mujoco.mjtWarning(i).name: int(w.number)
            for i, w in enumerate(self.data.warning)
            if w.number
        }
