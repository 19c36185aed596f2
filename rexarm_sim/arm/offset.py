"""An arm seen through joint offsets: the controller commands and reads the links' true angles,
the servos get and report their own (true angle = reported angle + offset).

Every command still goes through the inner arm's limits and board guard, in the servos' own
angles, so no offset estimate can move a joint past its limit. The guard judges the nominal
arm at those angles, as it always has; a correction kept within the guard's floor is checked
at ``to_servo`` of its configuration.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..robot import ARM_JOINTS
from .base import Arm, Feedback

__all__ = ["OffsetArm"]


class OffsetArm(Arm):
    """``inner`` with ``offsets()`` (six arm joints [rad], read at every call) added to what it
    reports and taken from what it is sent; the gripper is passed through unchanged."""

    def __init__(self, inner: Arm, offsets: Callable[[], np.ndarray]) -> None:
        self.inner, self._offsets = inner, offsets
        self.backend = inner.backend

    def _full(self) -> np.ndarray:
        d = np.zeros(len(ARM_JOINTS) + 1)
        d[: len(ARM_JOINTS)] = self._offsets()
        return d

    def _send_goals(self, idx: np.ndarray, q: np.ndarray) -> np.ndarray:
        d = self._full()[idx]
        return self.inner._send_goals(idx, q - d) + d

    def _write_goals(self, idx: np.ndarray, q_rad: np.ndarray) -> None:  # _send_goals goes to the inner arm
        raise AssertionError("OffsetArm writes through its inner arm's _send_goals")

    def _write_speeds(self, idx: np.ndarray, speed_rad_s: np.ndarray) -> None:
        self.inner._write_speeds(idx, speed_rad_s)

    def _write_torque_limits(self, idx: np.ndarray, fraction: np.ndarray) -> None:
        self.inner._write_torque_limits(idx, fraction)

    def _write_torque_enable(self, enabled: bool) -> None:
        self.inner._write_torque_enable(enabled)

    def servo_feedback(self) -> Feedback:
        """The servos' own reading, no offsets added."""
        return self.inner.feedback()

    def to_servo(self, q_rad: np.ndarray) -> np.ndarray:
        return np.asarray(q_rad, float) - self._offsets()

    def feedback(self) -> Feedback:
        fb = self.inner.feedback()
        d = self._full()
        if not d.any():
            return fb
        return Feedback(fb.t_s, fb.positions_rad + d, fb.speeds_rad_s, fb.loads)

    def goals(self) -> np.ndarray:
        return self.inner.goals() + self._full()  # type: ignore[attr-defined]

    def now(self) -> float:
        return self.inner.now()

    def _wait(self, duration_s: float) -> None:
        self.inner._wait(duration_s)

    def estop(self) -> None:
        stop = getattr(self.inner, "estop", None)
        if callable(stop):
            stop()
        else:
            self.inner.disable_torque()

    def describe(self) -> str:
        return self.inner.describe()

    def close(self) -> None:
        self.inner.close()
