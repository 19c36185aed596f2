"""The identification model: the twin's arm with its servos tracking a given setpoint, and the
parameters mujoco.sysid fits on it (modifiers that write plant values into the MjSpec).

The twin's intvelocity actuators integrate their setpoint inside the physics; here the
setpoint comes from the log (rexarm_sim.sysid.setpoints), so each actuator becomes a position
servo with the same kp on the same joint: the same force law, with the setpoint as control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import sysid

from ..plant import Plant
from ..robot import JOINTS
from ..workcell import SCENE_XML

__all__ = [
    "IdModel",
    "JOINT_SENSORS",
    "FORCE_SENSORS",
    "scale_parameter",
    "offset_parameter",
    "latency_parameter",
]

#: Measured joint positions, then the servos' torques (their load readings), as sensors of the
#: identification model, JOINTS order each.
JOINT_SENSORS = tuple(f"{j}_pos" for j in JOINTS)
FORCE_SENSORS = tuple(f"{j}_force" for j in JOINTS)


@dataclass(frozen=True)
class _Nominal:
    """The MJCF's own values, which every modifier scales (plant scales are relative to them)."""

    kp: dict[str, float]
    damping: dict[str, float]
    body_quat: dict[str, np.ndarray]
    joint_body: dict[str, str]


class IdModel:
    """Builds identification specs from a base plant (the one the fit starts from)."""

    def __init__(self, base: Plant, torque_limit: np.ndarray) -> None:
        self.base = base
        raw = mujoco.MjSpec.from_file(str(SCENE_XML))
        m = raw.compile()
        self.nominal = _Nominal(
            kp={j: float(raw.actuator(j).gainprm[0]) for j in JOINTS},
            damping={j: float(raw.joint(j).damping[0]) for j in JOINTS},
            body_quat={
                raw.joint(j).parent.name: m.body_quat[m.body(raw.joint(j).parent.name).id].copy()
                for j in JOINTS
            },
            joint_body={j: raw.joint(j).parent.name for j in JOINTS},
        )
        self.torque_limit = np.asarray(torque_limit, dtype=float)

    def spec(self, sites: dict[str, tuple[str, np.ndarray]] | None = None) -> mujoco.MjSpec:
        """A spec of the arm (no blocks) with the base plant, position servos and joint sensors;
        ``sites`` (name: (body, local position [m])) become framepos sensors instead."""
        spec = mujoco.MjSpec.from_file(str(SCENE_XML))
        base = self.base
        if any(p.backlash_deg for p in base.joints.values()):
            base = base.with_values({"joints": {j: {"backlash_deg": 0.0} for j in JOINTS}})
        base.apply(spec)
        spec.option.disableflags |= (
            mujoco.mjtDisableBit.mjDSBL_CONTACT
        )  # the excitation keeps clear of the board
        for s in list(spec.sensors):
            spec.delete(s)
        for i, j in enumerate(JOINTS):
            a = spec.actuator(j)
            a.dyntype = mujoco.mjtDyn.mjDYN_NONE
            lo, hi = (math.radians(v) for v in spec.joint(j).range)
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.ctrlrange = [lo, hi]
            a.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
            a.forcerange = np.asarray(a.forcerange) * self.torque_limit[i]
        if sites:
            for name, (body, pos) in sites.items():
                spec.body(body).add_site(name=name, pos=list(pos))
                spec.add_sensor(
                    name=name,
                    type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                    objtype=mujoco.mjtObj.mjOBJ_SITE,
                    objname=name,
                )
        else:
            kinds = ((JOINT_SENSORS, mujoco.mjtSensor.mjSENS_JOINTPOS, mujoco.mjtObj.mjOBJ_JOINT),
                     (FORCE_SENSORS, mujoco.mjtSensor.mjSENS_ACTUATORFRC, mujoco.mjtObj.mjOBJ_ACTUATOR))
            for names, kind, obj in kinds:  # joints and actuators share the JOINTS names
                for j, name in zip(JOINTS, names):
                    spec.add_sensor(name=name, type=kind, objtype=obj, objname=j)
        return spec

    def initial_state(self, model: mujoco.MjModel, q_rad: np.ndarray, qd_rad_s: np.ndarray) -> np.ndarray:
        """The full physics state with the arm at q, qd (the slider boards follow the gripper)."""
        qpos = model.qpos0.copy()
        qvel = np.zeros(model.nv)
        for j, q, v in zip(JOINTS, q_rad, qd_rad_s):
            jid = model.joint(j).id
            qpos[model.jnt_qposadr[jid]] = q
            qvel[model.jnt_dofadr[jid]] = v
        for board in ("board_left", "board_right"):
            jid = model.joint(board).id
            qpos[model.jnt_qposadr[jid]] = 0.012 / math.pi * q_rad[6]
        return sysid.create_initial_state(model, qpos, qvel)


def scale_parameter(idm: IdModel, joint: str, kind: str, lo: float, hi: float) -> sysid.Parameter:
    """``joints.<joint>.stiffness_scale`` or ``damping_scale``, starting at the base plant's value."""
    nominal = getattr(idm.base.joints[joint], kind)
    if kind == "stiffness_scale":
        kp0 = idm.nominal.kp[joint]

        def modify(spec: mujoco.MjSpec, p: sysid.Parameter) -> None:
            a = spec.actuator(joint)
            a.gainprm[0] = kp0 * float(p.value[0])
            a.biasprm[1] = -kp0 * float(p.value[0])
    else:
        d0 = idm.nominal.damping[joint]

        def modify(spec: mujoco.MjSpec, p: sysid.Parameter) -> None:
            spec.joint(joint).damping[0] = d0 * float(p.value[0])

    return sysid.Parameter(f"joints.{joint}.{kind}", nominal, lo, hi, modifier=modify)


def offset_parameter(idm: IdModel, joint: str, limit_deg: float) -> sysid.Parameter:
    """``joints.<joint>.offset_deg``: turns the joint's body about its axis (see plant.py)."""
    body = idm.nominal.joint_body[joint]
    q0 = idm.nominal.body_quat[body]

    def modify(spec: mujoco.MjSpec, p: sysid.Parameter) -> None:
        a = math.radians(float(p.value[0]))
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, q0, np.array([math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]))
        b = spec.body(body)
        b.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        b.quat = out

    return sysid.Parameter(
        f"joints.{joint}.offset_deg",
        idm.base.joints[joint].offset_deg,
        -limit_deg,
        limit_deg,
        modifier=modify,
    )


def latency_parameter(idm: IdModel, hi_ms: float) -> sysid.Parameter:
    """``bus.latency_ms``: no modifier; the rollout delays the setpoints by it."""
    return sysid.Parameter("bus.latency_ms", idm.base.bus.latency_ms, 0.0, hi_ms)
