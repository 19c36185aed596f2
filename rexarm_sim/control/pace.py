"""The built-in controller's speed setting: one multiple of every designed move speed.

Skills and the slider plan their moves at their own constants (joint speeds of transits and
approaches, tcp speeds of lines); ``scaled`` multiplies each by the setting of the run in
progress, which the built-in controller sets from ``TaskInfo.speed_scale`` for the length of a
run. Outside ``speed`` (execute, teach, tests) the setting is 1: the constants as they are.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from contextvars import ContextVar

from ..errors import PlanningError

__all__ = ["speed", "scaled", "speed_scale", "MIN_SCALE", "MAX_SCALE"]

#: Accepted settings: below 0.1 a run would mostly wait; at 3 the 3 rad/s transits ask 9 rad/s,
#: past every servo's no-load speed (the arm clips the command to what the servo can do).
MIN_SCALE = 0.1
MAX_SCALE = 3.0

_SCALE: ContextVar[float] = ContextVar("speed_scale", default=1.0)


def speed_scale() -> float:
    """The setting in force (1 outside ``speed``)."""
    return _SCALE.get()


def scaled(v: float) -> float:
    """A designed speed [rad/s or m/s] at the setting in force."""
    return v * _SCALE.get()


@contextlib.contextmanager
def speed(scale: float) -> Iterator[None]:
    """Moves planned inside go at ``scale`` times their designed speeds."""
    if not MIN_SCALE <= scale <= MAX_SCALE:
        raise PlanningError(f"speed setting must be {MIN_SCALE:g}-{MAX_SCALE:g} (a multiple of the designed speeds), "
                            f"got {scale:g}")
    token = _SCALE.set(float(scale))
    try:
        yield
    finally:
        _SCALE.reset(token)
