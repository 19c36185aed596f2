"""The servos' internal setpoints, replayed from a bridge log's commands.

A Dynamixel servo does not jump to a new goal: its setpoint walks towards the goal register at
the moving-speed register's rate (the twin's intvelocity actuators model exactly this). The
setpoint is a function of the commands alone, so it can be rebuilt from the log and fed to an
identification model whose actuators track a given setpoint (a position servo with the same
kp): the physics then differ only by the plant's parameters.
"""

from __future__ import annotations

import numpy as np

from .log import LogData

__all__ = ["Commands", "commands_of", "setpoints"]


class Commands:
    """The command events of a log: at ``t_s[k]`` the goals and speeds became ``goal_rad[k]``,
    ``speed_rad_s[k]``; ``start_rad`` is the setpoint at ``t_s[0]`` (where the joints were)."""

    def __init__(self, t_s: np.ndarray, goal_rad: np.ndarray, speed_rad_s: np.ndarray, start_rad: np.ndarray) -> None:
        self.t_s, self.goal_rad, self.speed_rad_s, self.start_rad = t_s, goal_rad, speed_rad_s, start_rad


def commands_of(log: LogData) -> Commands:
    """The distinct (time, goal, speed) events of a log, from its first cycle on."""
    t = log.command_t_s
    changed = np.ones(len(t), dtype=bool)
    changed[1:] = (np.diff(t) != 0) | np.any(np.diff(log.goal_rad, axis=0) != 0, axis=1) | np.any(
        np.diff(log.speed_rad_s, axis=0) != 0, axis=1)
    idx = np.flatnonzero(changed)
    t_ev = np.maximum(t[idx], log.t_s[0])
    return Commands(t_ev, log.goal_rad[idx], log.speed_rad_s[idx], log.q_rad[0].copy())


def setpoints(cmd: Commands, times_s: np.ndarray, delay_s: float = 0.0) -> np.ndarray:
    """(len(times_s), 7) setpoints [rad] at the given increasing times, each command taking
    effect ``delay_s`` after it was sent. Between two events the setpoint moves at the speed
    towards the goal and stops there."""
    times_s = np.asarray(times_s, dtype=float)
    out = np.empty((len(times_s), cmd.goal_rad.shape[1]))
    ev_t = cmd.t_s + delay_s
    s = cmd.start_rad.astype(float).copy()
    # times before the first event hold the start
    first = np.searchsorted(times_s, ev_t[0], side="left")
    out[:first] = s
    for k in range(len(ev_t)):
        t0 = ev_t[k]
        t1 = ev_t[k + 1] if k + 1 < len(ev_t) else np.inf
        lo, hi = np.searchsorted(times_s, t0, side="left"), np.searchsorted(times_s, t1, side="left")
        goal, speed = cmd.goal_rad[k], cmd.speed_rad_s[k]
        gap = goal - s
        if hi > lo:
            dt = times_s[lo:hi, None] - t0
            out[lo:hi] = s + np.sign(gap) * np.minimum(speed * dt, np.abs(gap))
        if np.isfinite(t1):
            s = s + np.sign(gap) * np.minimum(speed * (t1 - t0), np.abs(gap))
    return out
