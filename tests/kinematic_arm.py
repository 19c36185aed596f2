"""Shared by the slide's tests: an Arm that stands where each goal sends it at once (kinematics
only), on a clock, keeping every goal it was sent; a subclass says where a goal leaves it."""

from __future__ import annotations

import numpy as np

from rexarm_sim.arm import Arm, Feedback
from rexarm_sim.robot import JOINTS


class KinematicArm(Arm):
    """Goes where it is sent at once (``reached`` may say otherwise); counts its waits."""

    backend = "kinematic"

    def __init__(self, q0: np.ndarray) -> None:
        self.q = np.r_[np.asarray(q0, dtype=float)[:6], 0.0]
        self.t, self.waits, self.sent = 0.0, 0, []

    def reached(self, q: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Where goals q (all joints; idx the ones just written) leave the arm: at them."""
        return q

    def _write_goals(self, idx, q_rad):
        idx = np.asarray(idx)
        q = self.q.copy()
        q[idx] = q_rad
        self.sent.append(q[:6].copy())
        self.q = self.reached(q, idx)

    def _write_speeds(self, idx, speed_rad_s):
        pass

    def _write_torque_limits(self, idx, fraction):
        pass

    def _write_torque_enable(self, enabled):
        pass

    def feedback(self):
        return Feedback(self.t, self.q.copy(), np.zeros(len(JOINTS)), np.zeros(len(JOINTS)))

    def now(self):
        return self.t

    def _wait(self, duration_s):
        self.t += duration_s
        self.waits += 1
