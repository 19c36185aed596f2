"""The servos' internal setpoints, replayed from a bridge log's commands.

A Dynamixel servo does not jump to a new goal: its setpoint walks towards the goal register at
the moving-speed register's rate (the twin's intvelocity actuators model exactly this). The
setpoint is a function of the commands alone, so it can be rebuilt from the log and fed to an
identification model whose actuators track a given setpoint (a position servo with the same
kp): the physics then differ only by the plant's parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .log import LogData

__all__ = ["Commands", "commands_of", "setpoints"]


@dataclass(frozen=True)
class Commands:
    """Per servo, the command events of a log: at ``t_s[j][k]`` servo j's goal and speed
    became ``goal_rad[j][k]``, ``speed_rad_s[j][k]``; its setpoint was ``start_rad[j]`` before."""

    t_s: list[np.ndarray]
    goal_rad: list[np.ndarray]
    speed_rad_s: list[np.ndarray]
    start_rad: np.ndarray


def commands_of(log: LogData) -> Commands:
    """The distinct (time, goal, speed) events of each servo in a log. The setpoints start at
    the goals in force when logging started: a log starts with the arm holding (a freshly
    enabled servo's goal is where it stands; a goal held for long has been reached)."""
    ts, goals, speeds = [], [], []
    for j in range(log.goal_rad.shape[1]):
        t, g, v = log.command_t_s[:, j], log.goal_rad[:, j], log.speed_rad_s[:, j]
        changed = np.ones(len(t), dtype=bool)
        changed[1:] = (np.diff(t) != 0) | (np.diff(g) != 0) | (np.diff(v) != 0)
        idx = np.flatnonzero(changed)
        ts.append(np.maximum(t[idx], log.t_s[0]))
        goals.append(g[idx])
        speeds.append(v[idx])
    return Commands(ts, goals, speeds, log.start_goal_rad.copy())


def setpoints(cmd: Commands, times_s: np.ndarray, delay_s: float = 0.0) -> np.ndarray:
    """(len(times_s), 7) setpoints [rad] at the given increasing times, each command taking
    effect ``delay_s`` after it was sent. Between two events a setpoint moves at the speed
    towards the goal and stops there."""
    times_s = np.asarray(times_s, dtype=float)
    out = np.empty((len(times_s), len(cmd.t_s)))
    for j, (ev_t, goals, speeds) in enumerate(zip(cmd.t_s, cmd.goal_rad, cmd.speed_rad_s)):
        ev_t = ev_t + delay_s
        s = float(cmd.start_rad[j])
        out[: np.searchsorted(times_s, ev_t[0], side="left"), j] = s  # before the first event: the start
        for k in range(len(ev_t)):
            t0 = ev_t[k]
            t1 = ev_t[k + 1] if k + 1 < len(ev_t) else np.inf
            lo, hi = np.searchsorted(times_s, t0, side="left"), np.searchsorted(times_s, t1, side="left")
            gap = goals[k] - s
            if hi > lo:
                out[lo:hi, j] = s + np.sign(gap) * np.minimum(speeds[k] * (times_s[lo:hi] - t0), abs(gap))
            if np.isfinite(t1):
                s += np.sign(gap) * min(speeds[k] * (t1 - t0), abs(gap))
    return out
