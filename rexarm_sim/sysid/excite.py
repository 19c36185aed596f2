"""The identification excitation: a fixed, safe program of holds, speed sweeps and gripper
cycles run through the bridge, with camera looks of the hand.

- Holds under gravity in several poses, hand pointing down: the sag against the goal gives
  each servo's stiffness; a camera look at each hold sees where the hand truly is, which the
  servos' own encoders cannot (horn offsets).
- Speed sweeps per joint, at several moving speeds and with reversals: the lag behind the
  setpoint ramp gives the damping, the delay before a joint starts gives the bus latency.
- Gripper cycles.
Every pose is checked before the arm moves: inside the joint limits, the tool and wrist
clear of the board (forward kinematics of the nominal model).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import kinematics
from ..arm.base import Arm
from ..camera.base import Camera
from ..errors import PlanningError, UnreachableError
from ..robot import GRIPPER_CLOSED_RAD, GRIPPER_OPEN_RAD, LOWER_RAD, UPPER_RAD
from .log import BridgeLog

__all__ = ["ExciteParams", "Step", "excitation_plan", "run_excitation", "plan_duration_s"]


@dataclass(frozen=True)
class ExciteParams:
    """Tunables of the excitation (units in the names)."""

    #: Hold poses: tool centre (radius, bearing, height) [m, deg, m], hand pointing down. They
    #: span the hand-down reach (the wrist centre within 214 mm of the shoulder axis) and
    #: heights, so shoulder and elbow carry different loads in each.
    holds_r_bearing_z: tuple[tuple[float, float, float], ...] = (
        (0.12, -40.0, 0.10),
        (0.18, -10.0, 0.07),
        (0.17, 25.0, 0.09),
        (0.12, 55.0, 0.16),
        (0.08, 10.0, 0.14),
        (0.15, -45.0, 0.12),
    )
    hold_s: float = 1.6  # settling time before the look [s] (servo and sag settle in ~0.5 s)
    look_s: float = 0.5  # held further after the look [s]
    #: The sweep pose [rad] (arm forward, forearm raised, hand down) and amplitude per joint.
    sweep_pose_rad: tuple[float, ...] = (0.0, math.radians(25), math.radians(45), 0.0, math.radians(70), 0.0)
    sweep_amplitude_rad: tuple[float, ...] = (0.6, 0.35, 0.45, 0.6, 0.5, 0.0)
    sweep_speeds_rad_s: tuple[float, ...] = (0.4, 1.0, 2.2)  # the sweeps' moving speeds [rad/s]
    sweep_pause_s: float = 0.25  # held at each reversal [s]
    transit_speed_rad_s: float = 1.2  # fastest joint between poses [rad/s]
    transit_settle_s: float = 0.3
    gripper_cycles: int = 2
    torque_limit: float = 0.5  # fraction of stall torque, as the course code starts the servos
    clearance_m: float = 0.06  # least height of the tool and wrist centre above the board [m]


@dataclass(frozen=True)
class Step:
    """One move of the program: every joint to ``q_rad`` at per-joint speeds, then hold."""

    what: str
    q_rad: np.ndarray  # 7 values, gripper last
    speed_rad_s: np.ndarray  # 7 values
    hold_s: float
    look: bool = False


def _down_pose(r_m: float, bearing_deg: float, z_m: float, q_ref: np.ndarray) -> np.ndarray:
    """The arm reaching forward along the bearing with the hand pointing down (of the tool's two
    yaws and IK's branches, the one whose base turns towards the bearing)."""
    b = math.radians(bearing_deg)
    best = None
    for yaw in (b, b + math.pi):
        T = np.eye(4)
        T[:3, :3] = np.array(
            [[math.cos(yaw), math.sin(yaw), 0], [math.sin(yaw), -math.cos(yaw), 0], [0, 0, -1]]
        )
        T[:3, 3] = [r_m * math.cos(b), r_m * math.sin(b), z_m]
        try:
            solutions = kinematics.ik(T, q_ref)
        except UnreachableError:
            continue
        for q in solutions:
            cost = abs(kinematics.wrap_angle(q[0] - b)) + 0.1 * float(np.abs(q - q_ref).sum())
            if best is None or cost < best[0]:
                best = (cost, q)
    if best is None:
        raise PlanningError(
            f"no hand-down pose reaches r {r_m * 1e3:.0f} mm, bearing {bearing_deg:g} deg, z {z_m * 1e3:.0f} mm"
        )
    return best[1]


def _check(q: np.ndarray, what: str, clearance_m: float) -> None:
    if np.any(q < LOWER_RAD - 1e-9) or np.any(q > UPPER_RAD + 1e-9):
        raise PlanningError(f"excitation step {what!r} is outside the joint limits")
    frames = kinematics.fk_frames(q[:6])
    low = min(frames[-1][2, 3], frames[4][2, 3])
    if low < clearance_m:
        raise PlanningError(
            f"excitation step {what!r} comes within {low * 1e3:.0f} mm of the board "
            f"(at least {clearance_m * 1e3:.0f} mm)"
        )


def _transit(q_from: np.ndarray, q_to: np.ndarray, p: ExciteParams) -> np.ndarray:
    """Per-joint speeds that bring every joint in together, the fastest at the transit speed."""
    d = np.abs(q_to - q_from)
    t = max(float(d.max()) / p.transit_speed_rad_s, 0.2)
    return np.maximum(d / t, 0.05)


def excitation_plan(p: ExciteParams = ExciteParams(), *, short: bool = False) -> list[Step]:
    """The program; ``short`` keeps 3 holds, 2 sweep speeds and the three MX-28 joints (for tests)."""
    holds = p.holds_r_bearing_z[:3] if short else p.holds_r_bearing_z
    speeds = p.sweep_speeds_rad_s[1:] if short else p.sweep_speeds_rad_s
    swept = range(3) if short else range(5)
    steps: list[Step] = []
    q = np.zeros(7)

    def go(
        what: str, target: np.ndarray, hold_s: float, speed: np.ndarray | None = None, look: bool = False
    ) -> None:
        nonlocal q
        _check(target, what, p.clearance_m)
        steps.append(
            Step(what, target.copy(), _transit(q, target, p) if speed is None else speed, hold_s, look)
        )
        q = target.copy()

    for i, (r, bearing, z) in enumerate(holds, 1):
        target = np.r_[_down_pose(r, bearing, z, q[:6]), GRIPPER_OPEN_RAD]
        go(
            f"hold {i}/{len(holds)} at r {r * 1e3:.0f} mm, bearing {bearing:+.0f} deg, z {z * 1e3:.0f} mm",
            target,
            p.hold_s,
            look=True,
        )
        steps.append(Step(f"hold {i} (after the look)", target.copy(), np.full(7, 0.05), p.look_s))
    centre = np.r_[np.array(p.sweep_pose_rad), GRIPPER_OPEN_RAD]
    go("sweep pose", centre, p.transit_settle_s)
    for j in swept:
        a = p.sweep_amplitude_rad[j]
        for v in speeds:
            for sign in (1.0, -1.0, 0.0):
                target = centre.copy()
                target[j] += sign * a
                speed = _transit(q, target, p)
                speed[j] = v
                go(f"sweep joint {j + 1} at {v:g} rad/s", target, p.sweep_pause_s, speed)
    for k in range(p.gripper_cycles):
        for angle in (GRIPPER_CLOSED_RAD * 0.9, GRIPPER_OPEN_RAD):
            target = q.copy()
            target[6] = angle
            go(f"gripper cycle {k + 1}", target, 0.4, np.r_[np.full(6, 0.05), 3.0])
    return steps


def plan_duration_s(steps: list[Step], q0: np.ndarray | None = None) -> float:
    """The program's arm time [s]: each move at its slowest joint, plus the holds."""
    q = np.zeros(7) if q0 is None else q0
    total = 0.0
    for s in steps:
        total += float(np.max(np.abs(s.q_rad - q) / s.speed_rad_s)) + s.hold_s
        q = s.q_rad
    return total


def run_excitation(
    arm: Arm,
    camera: Camera | None,
    log: BridgeLog,
    steps: list[Step],
    *,
    torque_limit: float = ExciteParams.torque_limit,
    say: Callable[[str], None] = print,
) -> int:
    """Run the program on the arm, logging (the arm's log must be ``log``); returns the looks taken."""
    arm.set_torque_limits(np.full(7, torque_limit))
    looks = 0
    for step in steps:
        say(f"  {arm.now():6.2f} s  {step.what}")
        arm.set_speeds(step.speed_rad_s)
        arm.set_positions(step.q_rad)
        fb = arm.feedback()
        travel = float(np.max(np.abs(step.q_rad - fb.positions_rad) / step.speed_rad_s))
        arm.wait(travel + step.hold_s)
        if step.look and camera is not None:
            frame = camera.grab()
            log.look(arm.now(), arm.feedback().positions_rad, frame.rgb, frame.depth_raw)
            looks += 1
    return looks
