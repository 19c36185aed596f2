"""A guarded line: followed as follow() does, the tcp read in between, stopped where it stands
above the goals sent (the tool has come down on something).

The camera sees only a column's top: a lower block that has drifted off the top's footprint is
found only when a board or the hand comes down on it. Stopped then, the tool rises off it
before it presses the column over.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...arm.base import Arm
from ...kinematics import fk, fk_many
from ...trajectory import Trajectory
from ..follow import Aborted
from .params import DEFAULT_PARAMS, SlideParams

__all__ = ["Met", "follow_guarded"]


class Met(Exception):
    """A guarded line met something: q is a configuration on it, above where it did."""

    def __init__(self, q: np.ndarray) -> None:
        super().__init__("met something")
        self.q = q


def follow_guarded(arm: Arm, cmd: Trajectory, params: SlideParams = DEFAULT_PARAMS,
                   abort: Callable[[], bool] | None = None) -> int | None:
    """follow() that also reads the tcp every params.column_guard_poll_s: the index of the
    sample last sent when the tcp stood column_guard_m (and column_guard_lag_s of the goals'
    descent) above the goals' line, else None. Aborted when ``abort`` says so."""
    p = params
    z = fk_many(cmd.q_rad)[:, 2, 3]
    t0 = arm.now()
    for k in range(1, len(cmd)):
        if abort is not None and abort():
            raise Aborted("stopped")
        dt = cmd.t_s[k] - cmd.t_s[k - 1]
        arm.set_speeds(np.abs(cmd.q_rad[k] - cmd.q_rad[k - 1]) / dt if dt > 0 else np.zeros(cmd.q_rad.shape[1]))
        arm.set_positions(cmd.q_rad[k])
        t_a, t_b = t0 + cmd.t_s[k - 1], t0 + cmd.t_s[k]
        down_m_s = abs(z[k] - z[k - 1]) / dt if dt > 0 else 0.0
        allow = p.column_guard_m + p.column_guard_lag_s * down_m_s
        while (now := arm.now()) < t_b - 1e-9:
            arm.wait_until(min(t_b, now + p.column_guard_poll_s))
            f = min(1.0, (arm.now() - t_a) / dt) if dt > 0 else 1.0
            if fk(arm.feedback().positions_rad[:6])[2, 3] - (z[k - 1] + f * (z[k] - z[k - 1])) > allow:
                return k
    if fk(arm.feedback().positions_rad[:6])[2, 3] - z[-1] > p.column_guard_m:
        return len(cmd) - 1
    return None
