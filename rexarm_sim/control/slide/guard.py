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
    """follow(), the tcp read at each sample time: the index of the sample where it stood
    column_guard_m (and column_guard_lag_s of the goals' descent) above the goals' line, else
    None. Aborted when ``abort`` says so. It sends, waits and reads as follow() does, so an
    unguarded line and a guarded one that meets nothing run the same."""
    p = params
    z = fk_many(cmd.q_rad)[:, 2, 3]
    t0 = arm.now()
    for k in range(1, len(cmd)):
        if abort is not None and abort():
            raise Aborted("stopped")
        dt = cmd.t_s[k] - cmd.t_s[k - 1]
        arm.set_speeds(np.abs(cmd.q_rad[k] - cmd.q_rad[k - 1]) / dt if dt > 0 else np.zeros(cmd.q_rad.shape[1]))
        arm.set_positions(cmd.q_rad[k])
        arm.wait_until(t0 + cmd.t_s[k])
        allow = p.column_guard_m + p.column_guard_lag_s * (abs(z[k] - z[k - 1]) / dt if dt > 0 else 0.0)
        if fk(arm.feedback().positions_rad[:6])[2, 3] - z[k] > allow:
            return k
    return None
