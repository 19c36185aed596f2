"""Per-servo Dynamixel register semantics on the twin's actuators (the virtual bus's motors).

The same model as the sim backend (rexarm_sim/arm/sim.py): each MJCF intvelocity actuator's
activation is the servo's internal setpoint, walking to the goal at the moving speed and
clamped there; the force range is stall torque x torque limit, 0 with torque off. Unlike
SimArm, torque enable is per servo here (one servo can latch its torque off on a fault). While
a servo's torque is off its setpoint follows the present position and the goal register keeps
what was written; enabling torque walks from where the joint is to that goal at the moving
speed (the bridge writes goal := present first, so enabling holds the arm where it is). Goal and
speed writes reach the servo after the plant's bus latency.
"""

from __future__ import annotations

import numpy as np

from ..robot import JOINT_SERVO, JOINTS, SERVO_MODELS
from ..twin import Twin

__all__ = ["TwinServos"]

#: Moving-speed register 0 means "no speed control": the register's maximum.
_MAX_SPEED = np.array([SERVO_MODELS[JOINT_SERVO[j]].speed_unit_rad_s * 1023 for j in JOINTS])


class TwinServos:
    """Goal [rad], moving speed [rad/s], torque limit [fraction], torque enable per joint."""

    def __init__(self, twin: Twin) -> None:
        self.twin = twin
        m = twin.model
        self._act = twin.actuator_ids
        self._act_adr = m.actuator_actadr[self._act]
        # Plain-int addresses for one servo's reads (numpy fancy indexing costs more per value).
        self._qadr = [int(a) for a in twin.qpos_adr]
        self._vadr = [int(a) for a in twin.dof_adr]
        self._acti = [int(a) for a in self._act]
        self._lo = m.jnt_range[twin.joint_ids, 0].copy()
        self._hi = m.jnt_range[twin.joint_ids, 1].copy()
        n = len(JOINTS)
        self.goal = self.present().clip(self._lo, self._hi)  # power on: goal = present
        self.speed = _MAX_SPEED.copy()
        self.limit = np.ones(n)
        self.enabled = np.zeros(n, dtype=bool)
        self._follow_present(np.arange(n))
        self._apply_force()

    # --- register effects --------------------------------------------------------------
    def set_goal(self, i: int, q_rad: float) -> None:
        goal = float(min(max(q_rad, self._lo[i]), self._hi[i]))

        def write() -> None:
            self.goal[i] = goal
            self._arm_ramp(i)

        self.twin.after_latency(write)

    def set_speed(self, i: int, speed_rad_s: float) -> None:
        speed = speed_rad_s if speed_rad_s > 0 else _MAX_SPEED[i]

        def write() -> None:
            self.speed[i] = speed
            self._arm_ramp(i)

        self.twin.after_latency(write)

    def set_limit(self, i: int, fraction: float) -> None:
        self.limit[i] = fraction
        self._apply_force()

    def set_enabled(self, i: int, on: bool) -> None:
        if on and not self.enabled[i]:
            self._follow_present(np.array([i]))
            self.enabled[i] = True
            self._arm_ramp(i)
        elif not on:
            self.enabled[i] = False
        self._apply_force()

    # --- physics ------------------------------------------------------------------------
    def step(self, n: int) -> None:
        off = np.flatnonzero(~self.enabled)
        if off.size:
            self._follow_present(off)
        self.twin.step(n)

    def present(self) -> np.ndarray:
        return self.twin.joint_positions()

    def present_at(self, i: int) -> float:
        """present()[i], for one servo."""
        return float(self.twin.data.qpos[self._qadr[i]])

    def velocity_at(self, i: int) -> float:
        """velocities()[i], for one servo."""
        return float(self.twin.data.qvel[self._vadr[i]])

    def load_at(self, i: int) -> float:
        """loads()[i], for one servo."""
        return float(self.twin.data.actuator_force[self._acti[i]] / self.twin.stall_torque_nm[i])

    def velocities(self) -> np.ndarray:
        return self.twin.data.qvel[self.twin.dof_adr].copy()

    def loads(self) -> np.ndarray:
        """Signed actuator torque as a fraction of stall torque (what present load reports)."""
        return self.twin.data.actuator_force[self._act] / self.twin.stall_torque_nm

    def at_torque_limit(self) -> np.ndarray:
        """Servos whose torque is saturated at their (non-zero) torque limit."""
        cap = self.limit * self.enabled
        return (cap > 0) & (np.abs(self.loads()) >= 0.98 * cap)

    def moving(self) -> np.ndarray:
        setpoint = self.twin.data.act[self._act_adr]
        return (np.abs(setpoint - self.goal) > 1e-6) | (np.abs(self.velocities()) > 0.02)

    # --- internals ----------------------------------------------------------------------
    def _follow_present(self, idx: np.ndarray) -> None:
        q = self.present()[idx].clip(self._lo[idx], self._hi[idx])
        self.twin.data.act[self._act_adr[idx]] = q
        m, d = self.twin.model, self.twin.data
        m.actuator_actrange[self._act[idx], 0] = q
        m.actuator_actrange[self._act[idx], 1] = q
        d.ctrl[self._act[idx]] = 0.0

    def _arm_ramp(self, i: int) -> None:
        if not self.enabled[i]:
            return
        m, d = self.twin.model, self.twin.data
        a = self._act[i]
        setpoint = d.act[self._act_adr[i]]
        goal = self.goal[i]
        m.actuator_actrange[a, 0] = min(setpoint, goal)
        m.actuator_actrange[a, 1] = max(setpoint, goal)
        d.ctrl[a] = np.sign(goal - setpoint) * self.speed[i]

    def _apply_force(self) -> None:
        cap = self.twin.stall_torque_nm * self.limit * self.enabled
        m = self.twin.model
        m.actuator_forcerange[self._act, 0] = -cap
        m.actuator_forcerange[self._act, 1] = cap
