"""The rexarm's fixed facts: joint names, DH table, joint limits, servo datasheets.

Each number is defined once, here, with its source. The MJCF (models/rexarm/rexarm.xml) and
the URDF repeat the geometric ones because they are data files; tests/test_model.py checks
that all three agree.

Sources: "seed" = the Group 11 ROB 550 F19 report (Table I, section II); "datasheet" = the
ROBOTIS e-manual pages of MX-28, AX-12A and XL-320; "measured" = the course's measured limits
(shared/REFERENCE.md section 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ARM_JOINTS",
    "JOINTS",
    "DH",
    "L0_M",
    "L1_M",
    "L2_M",
    "L3_M",
    "ServoModel",
    "SERVO_MODELS",
    "JOINT_SERVO",
    "STALL_TORQUE_NM",
    "LOWER_RAD",
    "UPPER_RAD",
    "GRIPPER_OPEN_RAD",
    "GRIPPER_CLOSED_RAD",
]

#: The six arm joints, base to tip. This order is used by every array in the package.
ARM_JOINTS: tuple[str, ...] = ("base", "shoulder", "elbow", "wrist1", "wrist2", "wrist3")
#: All servo-driven joints: the arm, then the gripper.
JOINTS: tuple[str, ...] = ARM_JOINTS + ("gripper",)

# Link lengths [m], seed section IV-A (measured +-0.01 mm).
L0_M = 0.11369  # board surface to shoulder axis
L1_M = 0.1014  # shoulder axis to elbow axis
L2_M = 0.11285  # elbow to wrist centre
L3_M = 0.11917  # wrist centre to gripper centre point (tcp)

#: Standard DH rows (theta_offset [rad], d [m], a [m], alpha [rad]); theta_i = q_i + offset.
#: Seed Table I. Frame 0 is the world frame (base axis on the board surface, z up).
DH: tuple[tuple[float, float, float, float], ...] = (
    (0.0, L0_M, 0.0, -math.pi / 2),
    (-math.pi / 2, 0.0, L1_M, 0.0),
    (math.pi / 2, 0.0, 0.0, math.pi / 2),
    (0.0, L2_M, 0.0, -math.pi / 2),
    (0.0, 0.0, 0.0, math.pi / 2),
    (0.0, L3_M, 0.0, 0.0),
)


@dataclass(frozen=True)
class ServoModel:
    """Datasheet figures of one Dynamixel model (at its recommended voltage)."""

    name: str
    model_number: int
    protocol: float
    stall_torque_nm: float  # datasheet
    no_load_speed_rad_s: float  # datasheet, rpm * 2 pi / 60
    mass_kg: float  # datasheet
    ticks: int  # encoder resolution over the range below
    range_rad: float  # angle covered by 0..ticks-1
    speed_unit_rad_s: float  # moving-speed register unit (rpm/unit * 2 pi / 60)

    @property
    def max_speed_register(self) -> int:
        return 1023


def _rpm(v: float) -> float:
    return v * 2.0 * math.pi / 60.0


SERVO_MODELS: dict[str, ServoModel] = {
    # MX-28T, 12 V: 2.5 N*m stall, 55 rpm, 72 g, 4096 ticks / 360 deg, 0.114 rpm/unit.
    "MX-28": ServoModel("MX-28", 29, 1.0, 2.5, _rpm(55.0), 0.072, 4096, 2 * math.pi, _rpm(0.114)),
    # AX-12A, 12 V: 1.5 N*m stall, 59 rpm, 54.6 g, 1024 ticks / 300 deg, 0.111 rpm/unit.
    "AX-12A": ServoModel("AX-12A", 12, 1.0, 1.5, _rpm(59.0), 0.0546, 1024, math.radians(300), _rpm(0.111)),
    # XL-320, 7.4 V: 0.39 N*m stall, 114 rpm, 16.7 g, 1024 ticks / 300 deg, 0.111 rpm/unit.
    "XL-320": ServoModel("XL-320", 350, 2.0, 0.39, _rpm(114.0), 0.0167, 1024, math.radians(300), _rpm(0.111)),
}

#: Which servo model drives each joint (course handout; REFERENCE.md section 1).
JOINT_SERVO: dict[str, str] = {
    "base": "MX-28",
    "shoulder": "MX-28",
    "elbow": "MX-28",
    "wrist1": "AX-12A",
    "wrist2": "AX-12A",
    "wrist3": "XL-320",
    "gripper": "XL-320",
}

#: Each joint's servo stall torque [N m] (datasheet), JOINTS order.
STALL_TORQUE_NM = np.array([SERVO_MODELS[JOINT_SERVO[j]].stall_torque_nm for j in JOINTS])
STALL_TORQUE_NM.setflags(write=False)

# Joint limits [deg], measured on the course arms (REFERENCE.md section 1); gripper: seed II-C.
_LIMITS_DEG: dict[str, tuple[float, float]] = {
    "base": (-180.0, 180.0),
    "shoulder": (-120.0, 125.0),
    "elbow": (-116.0, 107.0),
    "wrist1": (-150.0, 150.0),
    "wrist2": (-130.0, 130.0),
    "wrist3": (-149.0, 149.0),
    "gripper": (0.0, 150.0),
}

#: Lower / upper joint limits [rad], in JOINTS order (7 entries: arm then gripper).
LOWER_RAD = np.radians([_LIMITS_DEG[j][0] for j in JOINTS])
UPPER_RAD = np.radians([_LIMITS_DEG[j][1] for j in JOINTS])
LOWER_RAD.setflags(write=False)
UPPER_RAD.setflags(write=False)

#: Gripper servo angle when open (60 mm minus the pad) and fully closed [rad], seed II.
GRIPPER_OPEN_RAD = 0.0
GRIPPER_CLOSED_RAD = math.radians(150.0)
