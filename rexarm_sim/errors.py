"""The error tree. Every error the package raises on purpose derives from RexarmError.

The CLI turns any RexarmError into one line on stderr and exit code 2; anything else is a bug
and keeps its traceback.
"""

from __future__ import annotations

__all__ = [
    "RexarmError",
    "ModelError",
    "KinematicsError",
    "UnreachableError",
    "CommandError",
    "PlanningError",
    "BackendError",
    "HardwareError",
    "PerceptionError",
    "FileFormatError",
    "ControllerError",
    "TimeUp",
]


class RexarmError(Exception):
    """Root of every error raised on purpose by rexarm_sim."""


class ModelError(RexarmError):
    """The MJCF/URDF model is missing, malformed, or disagrees with the kinematics."""


class KinematicsError(RexarmError):
    """A kinematics query was malformed (wrong shape, NaN)."""


class UnreachableError(KinematicsError):
    """No inverse-kinematics solution exists; the message says why."""


class PlanningError(RexarmError):
    """No motion plan achieves a pick, place or slide; the message says what was tried."""


class CommandError(RexarmError):
    """An arm command was malformed (wrong length, NaN, unknown joint)."""


class BackendError(RexarmError):
    """An unknown backend name, or a backend that cannot start."""


class HardwareError(RexarmError):
    """A fault reported by, or while talking to, real or virtual servos."""


class PerceptionError(RexarmError):
    """A camera frame, calibration or detection input is unusable (shape, dtype, no depth)."""


class FileFormatError(RexarmError):
    """A user-supplied file (waypoints, task, layout, profile) is missing or malformed.

    The message stays one line: control characters quoted from the file (a key spelt with a
    newline or a carriage return) are shown escaped."""

    def __init__(self, message: str = "", *args: object) -> None:
        super().__init__(_one_line(str(message)), *args)


def _one_line(text: str) -> str:
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in text)


class ControllerError(RexarmError):
    """A plug-in controller (``FILE.py:NAME`` or ``module:NAME``) cannot be loaded or called."""


class TimeUp(BaseException):
    """A run's time limit has passed; raised at the controller's next arm command or wait.
    Not an Exception, so that a controller's ``except Exception`` does not swallow it."""
