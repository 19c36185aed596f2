"""The plant model: the physical parameters the twin is built from, typed and validated.

A plant file (TOML) gives any subset of the keys of ``models/rexarm/plant.toml`` (the nominal
set, with the source of every value); the rest stays nominal. ``Plant.apply`` writes a plant
into the scene's MjSpec before it compiles, so every twin (rehearsal, execute, perceive, the
virtual bus) is built through here. The controller's own model (kinematics, calibration) never
sees the plant: a twin built from a non-nominal plant stands for an arm that differs from what
the code believes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from .errors import FileFormatError
from .files import read_toml
from .rehearsal.tomlcheck import Where
from .robot import JOINTS

__all__ = [
    "JointParams", "LinkParams", "BlockParams", "BoardParams", "BusParams", "CameraParams",
    "LightingParams", "Plant", "NOMINAL_PLANT_TOML", "load_plant", "parse_plant", "ARM_BODIES", "UNMODELLED",
]

NOMINAL_PLANT_TOML = Path(__file__).resolve().parent.parent / "models" / "rexarm" / "plant.toml"

#: Bodies whose masses [links].mass_scale scales: the arm from turntable to gripper boards.
ARM_BODIES = (
    "turntable",
    "upper_arm",
    "elbow_link",
    "forearm",
    "wrist_link",
    "hand",
    "gripper_horn",
    "board_left",
    "board_right",
)
#: The backlash joint's own damping [N m s/rad] and armature [kg m^2]: small against every
#: servo's (0.03-0.43 / 0.0006-0.004), so the link flops freely within the play, but enough
#: to keep the light wrist links stable at the 1 ms step.
PLAY_DAMPING = 0.002
PLAY_ARMATURE = 2e-5
#: The play's end stops: stiff (gear teeth meeting), as the gripper boards' contacts.
PLAY_SOLREF = (0.002, 1.0)
PLAY_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
#: (joint, key) pairs the twin does not model: they must stay 0. The gripper's slider linkage
#: follows its servo, so it has no backlash joint.
UNMODELLED = frozenset({("gripper", "backlash_deg")})
#: The work board's geom and the Kinect's mount body in scene.xml.
BOARD_GEOM = "work_board"
CAMERA_BODY = "kinect"


@dataclass(frozen=True)
class JointParams:
    """One joint's servo and drive train."""

    stiffness_scale: float = 1.0  # position-loop kp, relative to nominal
    damping_scale: float = 1.0  # joint damping (back-EMF), relative to nominal
    friction_nm: float = 0.0  # Coulomb friction loss [N m]
    armature_scale: float = 1.0  # reflected rotor inertia, relative to nominal
    backlash_deg: float = 0.0  # gear play, total [deg]
    offset_deg: float = 0.0  # horn offset: true link angle = reported angle + offset [deg]
    torque_scale: float = 1.0  # stall torque, relative to the datasheet


@dataclass(frozen=True)
class LinkParams:
    mass_scale: float = 1.0  # every arm body's mass and inertia


@dataclass(frozen=True)
class BlockParams:
    friction: float = 0.6  # sliding friction coefficient
    mass_scale: float = 1.0
    size_delta_mm: float = 0.0  # every cube's side vs the layout's [mm]
    tint_rgb: tuple[float, float, float] = (0.0, 0.0, 0.0)  # added to every colour's rendered RGB [0-255 levels]


@dataclass(frozen=True)
class BoardParams:
    friction: float = 0.5  # the work board's sliding friction coefficient


@dataclass(frozen=True)
class BusParams:
    latency_ms: float = 0.0  # extra delay of every goal and speed write reaching the servo [ms]


@dataclass(frozen=True)
class CameraParams:
    offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # true mount vs nominal, world axes
    tilt_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # about the mount's x, y, z axes
    depth_noise_scale: float = 1.0  # the depth sensor's axial noise, relative to the sensor model


@dataclass(frozen=True)
class LightingParams:
    scale: float = 1.0  # every light's (and the headlight's) ambient and diffuse intensity


# (accepted range, open at the low end, unit note) per key; scales are relative to nominal.
_SCALE = (0.0, 10.0, True)
_JOINT_RANGES: dict[str, tuple[float, float, bool]] = {
    "stiffness_scale": _SCALE,
    "damping_scale": _SCALE,
    "armature_scale": _SCALE,
    "torque_scale": _SCALE,
    "friction_nm": (0.0, 5.0, False),
    "backlash_deg": (0.0, 10.0, False),
    "offset_deg": (-20.0, 20.0, False),
}
_TABLES: dict[str, tuple[type, dict[str, tuple[float, float, bool]]]] = {
    "links": (LinkParams, {"mass_scale": _SCALE}),
    "blocks": (BlockParams, {"friction": (0.0, 5.0, True), "mass_scale": _SCALE,
                             "size_delta_mm": (-5.0, 5.0, False), "tint_rgb": (-100.0, 100.0, False)}),
    "board": (BoardParams, {"friction": (0.0, 5.0, True)}),
    "bus": (BusParams, {"latency_ms": (0.0, 1000.0, False)}),
    "camera": (CameraParams, {"offset_mm": (-200.0, 200.0, False), "tilt_deg": (-20.0, 20.0, False),
                              "depth_noise_scale": (0.0, 20.0, False)}),
    "lighting": (LightingParams, {"scale": (0.0, 5.0, True)}),
}


@dataclass(frozen=True)
class Plant:
    """Every physical parameter of the simulated world. ``joints`` holds all of JOINTS."""

    joints: Mapping[str, JointParams] = field(default_factory=lambda: {j: JointParams() for j in JOINTS})
    links: LinkParams = LinkParams()
    blocks: BlockParams = BlockParams()
    board: BoardParams = BoardParams()
    bus: BusParams = BusParams()
    camera: CameraParams = CameraParams()
    lighting: LightingParams = LightingParams()
    source: str = field(default="nominal", compare=False)  # where it came from; not a parameter

    @classmethod
    def nominal(cls) -> Plant:
        """The nominal plant of models/rexarm/plant.toml."""
        return _nominal()

    def with_values(self, doc: Mapping[str, Any], source: str = "") -> Plant:
        """This plant with a plant document's values over it (the tables of a plant file)."""
        return parse_plant(
            doc, base=self, where=Where(Path(source or "plant"), ""), source=source or self.source
        )

    def to_dict(self) -> dict[str, Any]:
        """The plant file's tables (what `--plant` reads back to the same plant)."""
        out: dict[str, Any] = {"joints": {j: asdict(p) for j, p in self.joints.items()}}
        for name in _TABLES:
            t = asdict(getattr(self, name))
            out[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in t.items()}
        return out

    def differences(self, other: Plant | None = None) -> dict[str, Any]:
        """The keys where this plant differs from ``other`` (default nominal), as plant tables."""
        a, b = self.to_dict(), (other or Plant.nominal()).to_dict()
        out: dict[str, Any] = {}
        for name, t in a.items():
            if name == "joints":
                joints = {j: {k: v for k, v in p.items() if v != b["joints"][j][k]} for j, p in t.items()}
                joints = {j: p for j, p in joints.items() if p}
                if joints:
                    out["joints"] = joints
            else:
                diff = {k: v for k, v in t.items() if v != b[name][k]}
                if diff:
                    out[name] = diff
        return out

    def dumps(self, header: str = "") -> str:
        """The plant as a TOML plant file (every key, so it reads back exactly)."""
        import tomli_w

        lines = "".join(f"# {line}\n" for line in header.splitlines())
        return lines + tomli_w.dumps(self.to_dict())

    # --- building the twin -------------------------------------------------------------
    @property
    def latency_s(self) -> float:
        return self.bus.latency_ms * 1e-3

    def stall_torque_scale(self) -> np.ndarray:
        """Per joint (JOINTS order), the stall torque relative to the datasheet."""
        return np.array([self.joints[j].torque_scale for j in JOINTS])

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Write this plant into a scene spec (the rexarm model included). Blocks added later
        take their friction, mass, size and tint from ``self.blocks`` (Twin does this); the
        camera's depth noise is the sensor model's (SimKinect reads it from the twin's plant)."""
        resolved: mujoco.MjModel | None = None

        def compiled() -> mujoco.MjModel:  # body orientations resolved from euler attributes
            nonlocal resolved
            if resolved is None:
                resolved = spec.compile()
            return resolved

        nominal_key_adr = None
        play: list[str] = []
        for name in JOINTS:
            p = self.joints[name]
            joint, act = spec.joint(name), spec.actuator(name)
            joint.damping[0] *= p.damping_scale
            joint.armature *= p.armature_scale
            joint.frictionloss = p.friction_nm
            act.gainprm[0] *= p.stiffness_scale
            act.biasprm[1] *= p.stiffness_scale
            act.forcerange = np.asarray(act.forcerange) * p.torque_scale
            if p.offset_deg:
                if name == "gripper":  # the slider boards follow the true horn angle
                    for eq in ("slider_left", "slider_right"):
                        e = spec.equality(eq)
                        e.data[0] = e.data[1] * math.radians(p.offset_deg)
                else:
                    _turn_body(spec, compiled(), joint.parent, math.radians(p.offset_deg))
            if p.backlash_deg:
                if nominal_key_adr is None:
                    nominal_key_adr = {j: int(compiled().jnt_qposadr[compiled().joint(j).id]) for j in JOINTS}
                half = math.radians(p.backlash_deg) / 2
                joint.parent.add_joint(
                    name=f"{name}_play",
                    type=mujoco.mjtJoint.mjJNT_HINGE,
                    axis=[0, 0, 1],
                    range=[-math.degrees(half), math.degrees(half)],
                    limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                    damping=[PLAY_DAMPING, 0, 0],
                    armature=PLAY_ARMATURE,
                    solref_limit=list(PLAY_SOLREF),
                    solimp_limit=list(PLAY_SOLIMP),
                )
                play.append(name)
        if play:
            _insert_key_entries(spec, [nominal_key_adr[j] for j in play])
        if self.links.mass_scale != 1.0:
            for b in ARM_BODIES:
                body = spec.body(b)
                body.mass *= self.links.mass_scale
                body.inertia = np.asarray(body.inertia) * self.links.mass_scale
        spec.geom(BOARD_GEOM).friction[0] = self.board.friction
        if self.lighting.scale != 1.0:
            s = self.lighting.scale
            head = spec.visual.headlight
            head.ambient, head.diffuse = np.asarray(head.ambient) * s, np.asarray(head.diffuse) * s
            for light in spec.lights:
                light.ambient, light.diffuse = np.asarray(light.ambient) * s, np.asarray(light.diffuse) * s
        if any(self.camera.offset_mm) or any(self.camera.tilt_deg):
            cam = spec.body(CAMERA_BODY)
            q = compiled().body_quat[compiled().body(CAMERA_BODY).id].copy()
            tilt = np.zeros(4)
            mujoco.mju_euler2Quat(tilt, np.radians(self.camera.tilt_deg), "xyz")
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, q, tilt)
            cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
            cam.quat = out
            cam.pos = np.asarray(cam.pos) + np.asarray(self.camera.offset_mm) * 1e-3


def _turn_body(spec: mujoco.MjSpec, model: mujoco.MjModel, body: mujoco.MjsBody, angle_rad: float) -> None:
    """Turn a body's frame about its own z axis (every arm joint's axis, at the frame's origin),
    so the link sits ``angle_rad`` further round than the joint's reading."""
    q = model.body_quat[model.body(body.name).id].copy()
    turn = np.array([math.cos(angle_rad / 2), 0.0, 0.0, math.sin(angle_rad / 2)])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, q, turn)
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    body.quat = out


def _insert_key_entries(spec: mujoco.MjSpec, after_adr: list[int]) -> None:
    """Every keyframe gets a 0 entry for each new play joint, just after its servo joint's."""
    for key in spec.keys:
        qpos = list(key.qpos)
        if not qpos:
            continue
        for adr in sorted(after_adr, reverse=True):
            qpos.insert(adr + 1, 0.0)
        key.qpos = qpos


def _check_number(v: object, name: str, rng: tuple[float, float, bool], loc: str) -> float:
    lo, hi, lo_open = rng
    accepted = f"{'>' if lo_open else '>='} {lo:g} and <= {hi:g}"
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise FileFormatError(f"{loc}: {name} must be a number ({accepted}), got {v!r}")
    if v < lo or v > hi or (lo_open and v == lo):
        raise FileFormatError(f"{loc}: {name} must be {accepted}, got {v!r}")
    return float(v)


def _check_value(v: object, name: str, default: object, rng: tuple[float, float, bool], loc: str) -> object:
    if isinstance(default, tuple):
        if not isinstance(v, list) or len(v) != len(default):
            raise FileFormatError(f"{loc}: {name} must be a list of {len(default)} numbers, got {v!r}")
        return tuple(_check_number(x, name, rng, loc) for x in v)
    return _check_number(v, name, rng, loc)


def _table(doc: Mapping[str, Any], key: str, parent: str, where: Where) -> Mapping[str, Any]:
    v = doc[key]
    name = f"{parent}.{key}" if parent else key
    if not isinstance(v, Mapping):
        raise FileFormatError(f"{where(parent, key)}: {name} must be a table, got {v!r}")
    return v


def _fields(cls: type, t: Mapping[str, Any], base: object, ranges: dict, table: str, where: Where) -> object:
    accepted = [f.name for f in fields(cls)]
    values = {}
    for k, v in t.items():
        if k not in accepted:
            raise FileFormatError(
                f"{where(table, k)}: unknown key {k!r} in [{table}] (accepted: {', '.join(accepted)})"
            )
        default = getattr(base, k)
        values[k] = _check_value(v, f"{table}.{k}", default, ranges[k], where(table, k))
    return replace(base, **values)


def parse_plant(doc: Mapping[str, Any], *, base: Plant | None = None, where: Where, source: str) -> Plant:
    """A plant from a parsed plant document, over ``base`` (default nominal)."""
    base = base if base is not None else Plant.nominal()
    accepted = ["joints", *_TABLES, "description"]
    for k in doc:
        if k not in accepted:
            raise FileFormatError(f"{where('', k)}: unknown table {k!r} (accepted: {', '.join(accepted)})")
    if "description" in doc and not isinstance(doc["description"], str):
        raise FileFormatError(f"{where('', 'description')}: description must be a string")
    joints = dict(base.joints)
    if "joints" in doc:
        jt = _table(doc, "joints", "", where)
        for name in jt:
            if name not in JOINTS:
                raise FileFormatError(
                    f"{where('joints', name)}: unknown joint {name!r} in [joints] (accepted: {', '.join(JOINTS)})"
                )
            t = _table(jt, name, "joints", where)
            p = _fields(JointParams, t, joints[name], _JOINT_RANGES, f"joints.{name}", where)
            for key in (k for j, k in UNMODELLED if j == name and getattr(p, k)):
                raise FileFormatError(f"{where(f'joints.{name}', key)}: joints.{name}.{key} is not "
                                      f"modelled (the slider linkage follows the servo); accepted: 0")
            joints[name] = p
    tables = {}
    for name, (cls, ranges) in _TABLES.items():
        if name in doc:
            tables[name] = _fields(
                cls, _table(doc, name, "", where), getattr(base, name), ranges, name, where
            )
    return replace(base, joints=joints, source=source, **tables)


def load_plant(path: str | Path | None) -> Plant:
    """The plant of a plant file over the nominal one; None gives the nominal plant."""
    if path is None:
        return Plant.nominal()
    path, text, doc = read_toml(path, "plant")
    return parse_plant(doc, where=Where(path, text), source=str(path))


_NOMINAL: Plant | None = None


def _nominal() -> Plant:
    global _NOMINAL
    if _NOMINAL is None:
        path, text, doc = read_toml(NOMINAL_PLANT_TOML, "plant")
        missing = [j for j in JOINTS if j not in doc.get("joints", {})]
        if missing:
            raise FileFormatError(
                f"{path}: the nominal plant lacks [joints.{missing[0]}] (it must give all of {', '.join(JOINTS)})"
            )
        _NOMINAL = parse_plant(doc, base=Plant(), where=Where(path, text), source="nominal")
    return _NOMINAL
