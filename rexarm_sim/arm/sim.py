"""The sim backend: the Dynamixel servos of the twin, on the twin's simulated clock.

Register semantics reproduced per servo (MJCF ``intvelocity`` actuators, no Python in the
physics loop):
- moving speed: the servo's internal setpoint (the actuator's activation) walks towards the
  goal at the commanded speed and stops there (activation range clamped to [setpoint, goal]);
  a position loop (kp) pulls the joint after it. The motor cannot beat its no-load speed: the
  back-EMF joint damping limits it, as on the real servo.
- torque limit: the actuator's force range is +-stall torque * limit; torque off = range 0.
- torque enable: on enable the servo holds where it is (goal := present position).
- bus latency (the plant's): goal and speed writes reach the servo that much later.
"""

from __future__ import annotations

import numpy as np

from ..robot import JOINTS
from ..twin import Twin
from .base import Arm, Feedback, MAX_SPEED_RAD_S, register_backend

__all__ = ["SimArm", "DEFAULT_TORQUE_LIMIT", "DEFAULT_SPEED_FRACTION"]

#: The course code started every servo at these fractions of the register maximum.
DEFAULT_TORQUE_LIMIT = 0.5
DEFAULT_SPEED_FRACTION = 0.25


@register_backend("sim")
class SimArm(Arm):
    """Drives the twin's actuators like the real servos' registers would."""

    backend = "sim"

    def __init__(self, twin: Twin | None = None, *, torque_enabled: bool = True) -> None:
        self.twin = twin if twin is not None else Twin()
        m = self.twin.model
        self._act = self.twin.actuator_ids
        self._act_adr = m.actuator_actadr[self._act]
        self._joint_lo = m.jnt_range[self.twin.joint_ids, 0].copy()
        self._joint_hi = m.jnt_range[self.twin.joint_ids, 1].copy()
        n = len(JOINTS)
        self._goal = self.twin.joint_positions()
        self._speed = np.full(n, 0.0)
        self._limit = np.full(n, DEFAULT_TORQUE_LIMIT)
        self._enabled = False
        self._sync_setpoint_to_present()
        self.set_torque_limits(np.full(n, DEFAULT_TORQUE_LIMIT))
        self.set_speeds(DEFAULT_SPEED_FRACTION * MAX_SPEED_RAD_S)
        if torque_enabled:
            self.enable_torque()
        else:
            self._apply_force_range()

    def describe(self) -> str:
        return f"sim (MuJoCo twin {self.twin.scene_path.name}, dt {self.twin.timestep_s * 1e3:g} ms)"

    # --- register writes ------------------------------------------------------------------
    def _write_goals(self, idx: np.ndarray, q_rad: np.ndarray) -> None:
        idx, q_rad = np.array(idx), np.array(q_rad, dtype=float)

        def write() -> None:
            self._goal[idx] = q_rad
            self._arm_ramps(idx)

        self.twin.after_latency(write)

    def _write_speeds(self, idx: np.ndarray, speed_rad_s: np.ndarray) -> None:
        idx, speed_rad_s = np.array(idx), np.array(speed_rad_s, dtype=float)

        def write() -> None:
            self._speed[idx] = speed_rad_s
            self._arm_ramps(idx)

        self.twin.after_latency(write)

    def _write_torque_limits(self, idx: np.ndarray, fraction: np.ndarray) -> None:
        self._limit[idx] = fraction
        self._apply_force_range()

    def _write_torque_enable(self, enabled: bool) -> None:
        if enabled and not self._enabled:
            self._sync_setpoint_to_present()
            self._goal[:] = self.twin.joint_positions().clip(self._joint_lo, self._joint_hi)
            self._enabled = True
            self._arm_ramps(np.arange(len(JOINTS)))
        elif not enabled:
            self._enabled = False
        self._apply_force_range()

    # --- reads and the clock --------------------------------------------------------------
    def feedback(self) -> Feedback:
        d = self.twin.data
        return Feedback(
            t_s=self.twin.time_s,
            positions_rad=d.qpos[self.twin.qpos_adr].copy(),
            speeds_rad_s=d.qvel[self.twin.dof_adr].copy(),
            loads=d.actuator_force[self._act] / self.twin.stall_torque_nm,
        )

    def now(self) -> float:
        return self.twin.time_s

    def _wait(self, duration_s: float) -> None:
        if duration_s <= 0:
            return
        if not self._enabled:
            self._sync_setpoint_to_present()
        self.twin.step(max(1, int(round(duration_s / self.twin.timestep_s))))

    def goals(self) -> np.ndarray:
        """The goal-position registers [rad]."""
        return self._goal.copy()

    # --- internals ------------------------------------------------------------------------
    def _sync_setpoint_to_present(self) -> None:
        q = self.twin.joint_positions().clip(self._joint_lo, self._joint_hi)
        self.twin.data.act[self._act_adr] = q

    def _arm_ramps(self, idx: np.ndarray) -> None:
        """Point each servo's setpoint ramp at its goal: ctrl = signed speed, clamp at goal."""
        m, d = self.twin.model, self.twin.data
        a = self._act[idx]
        setpoint = d.act[self._act_adr[idx]]
        goal = self._goal[idx]
        m.actuator_actrange[a, 0] = np.minimum(setpoint, goal)
        m.actuator_actrange[a, 1] = np.maximum(setpoint, goal)
        d.ctrl[a] = np.sign(goal - setpoint) * self._speed[idx]

    def _apply_force_range(self) -> None:
        cap = self.twin.stall_torque_nm * self._limit * (1.0 if self._enabled else 0.0)
        m = self.twin.model
        m.actuator_forcerange[self._act, 0] = -cap
        m.actuator_forcerange[self._act, 1] = cap
