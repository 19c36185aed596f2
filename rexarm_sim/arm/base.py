"""The Arm interface every controller uses, and the backend registry.

Limits are enforced here, below every controller and above every backend: a command is
validated (length, NaN), clipped to the joint limits and to the servo's register range, and
refused when it would put the tool below the board (guard.py); the call returns what was
actually sent. Backends only implement the ``_write_*`` hooks.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import BackendError, CommandError
from .guard import BOARD_MARGIN_M, board_top_z_m, tool_below, tool_lowest_z_m
from ..robot import (
    ARM_JOINTS,
    GRIPPER_CLOSED_RAD,
    GRIPPER_OPEN_RAD,
    JOINT_SERVO,
    JOINTS,
    LOWER_RAD,
    UPPER_RAD,
    SERVO_MODELS,
)

__all__ = ["Arm", "Feedback", "register_backend", "make_arm", "make_twin_arm", "backend_names"]

_SERVOS = [SERVO_MODELS[JOINT_SERVO[j]] for j in JOINTS]
#: Smallest moving speed a driver may send: register value 1 (0 means "no speed control").
MIN_SPEED_RAD_S = np.array([s.speed_unit_rad_s for s in _SERVOS])
#: Largest moving speed the register holds (1023 units).
MAX_SPEED_RAD_S = np.array([s.speed_unit_rad_s * s.max_speed_register for s in _SERVOS])
#: Longest single wait [s]: longer is a caller's bug (an hour of stepping the twin).
MAX_WAIT_S = 3600.0
#: Position resolution of each servo [rad/tick].
RESOLUTION_RAD = np.array([s.range_rad / s.ticks for s in _SERVOS])


@dataclass(frozen=True)
class Feedback:
    """One read of the servos, JOINTS order (arm joints then gripper)."""

    t_s: float  # backend clock [s]
    positions_rad: np.ndarray
    speeds_rad_s: np.ndarray
    loads: np.ndarray  # signed fraction of stall torque, as the present-load register reports

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {
            j: {"q_rad": float(q), "speed_rad_s": float(v), "load": float(l)}
            for j, q, v, l in zip(JOINTS, self.positions_rad, self.speeds_rad_s, self.loads)
        }


class Arm(ABC):
    """Six arm joints + the gripper, through one interface, whatever drives them.

    Arrays are in JOINTS order. Commands take either 6 values (arm joints, gripper untouched)
    or 7 (arm and gripper). The arm is a context manager: leaving it releases torque.
    """

    backend: str = "?"

    # --- what a backend provides --------------------------------------------------------
    @abstractmethod
    def _write_goals(self, idx: np.ndarray, q_rad: np.ndarray) -> None: ...

    @abstractmethod
    def _write_speeds(self, idx: np.ndarray, speed_rad_s: np.ndarray) -> None: ...

    @abstractmethod
    def _write_torque_limits(self, idx: np.ndarray, fraction: np.ndarray) -> None: ...

    @abstractmethod
    def _write_torque_enable(self, enabled: bool) -> None: ...

    @abstractmethod
    def feedback(self) -> Feedback:
        """Read present position [rad], speed [rad/s] and load of every servo."""

    @abstractmethod
    def now(self) -> float:
        """The backend's clock [s]: simulated time in the twin, monotonic time on hardware."""

    @abstractmethod
    def _wait(self, duration_s: float) -> None:
        """Let the arm run for duration_s > 0 of the backend's clock (validated by wait)."""

    def servo_feedback(self) -> Feedback:
        """The servos' own reading: feedback(), unless the arm reports its links' true angles
        (arm/offset.py)."""
        return self.feedback()

    def to_servo(self, q_rad: np.ndarray) -> np.ndarray:
        """The servos' own angles for arm-joint angles as commanded (six, or rows of six): the
        same, unless the arm takes horn offsets off its commands (arm/offset.py)."""
        return np.asarray(q_rad, float)

    def describe(self) -> str:
        """One line naming the backend, printed at start by every command."""
        return self.backend

    def close(self) -> None:
        """Release torque and any resources. Safe to call twice."""
        self.disable_torque()

    # --- the public commands ------------------------------------------------------------
    def set_positions(self, q_rad: Sequence[float] | np.ndarray) -> np.ndarray:
        """Command goal positions [rad]; returns the goals sent after clipping to limits."""
        idx, q = self._validate(q_rad, "set_positions", "q_rad")
        return self._send_goals(idx, q)

    def set_speeds(self, speed_rad_s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Command moving speeds [rad/s] (magnitudes); returns the speeds sent.

        Clipped to the register's range: at least one unit (0 would mean "no speed control"),
        at most 1023 units; rounded to whole units.
        """
        idx, v = self._validate(speed_rad_s, "set_speeds", "speed_rad_s")
        unit = MIN_SPEED_RAD_S[idx]
        v = np.clip(np.round(np.abs(v) / unit), 1, 1023) * unit
        self._write_speeds(idx, v)
        return v

    def set_torque_limits(self, fraction: Sequence[float] | np.ndarray) -> np.ndarray:
        """Command torque limits as fractions of stall torque [0, 1]; returns what was sent."""
        idx, f = self._validate(fraction, "set_torque_limits", "fraction")
        f = np.round(np.clip(f, 0.0, 1.0) * 1023.0) / 1023.0
        self._write_torque_limits(idx, f)
        return f

    def enable_torque(self) -> None:
        self._write_torque_enable(True)

    def disable_torque(self) -> None:
        self._write_torque_enable(False)

    def set_gripper(self, angle_rad: float) -> float:
        """Command the gripper servo angle [rad] (0 = open); returns the goal sent."""
        return self._set_one(6, angle_rad)

    def open_gripper(self) -> float:
        return self._set_one(6, GRIPPER_OPEN_RAD)

    def close_gripper(self) -> float:
        return self._set_one(6, GRIPPER_CLOSED_RAD)

    def wait(self, duration_s: float) -> None:
        """Let the arm run for duration_s of the backend's clock [s] (0 or less: return at once)."""
        d = self._seconds(duration_s, "wait", "duration_s")
        if d > MAX_WAIT_S:
            raise CommandError(f"wait: duration_s = {d:g} s is too long (accepted: at most {MAX_WAIT_S:g} s per call)")
        if d > 0:
            self._wait(d)

    def wait_until(self, t_s: float) -> None:
        """Wait until the backend clock reads t_s (returns at once if already past)."""
        self.wait(self._seconds(t_s, "wait_until", "t_s") - self.now())

    def __enter__(self) -> Arm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- helpers ------------------------------------------------------------------------
    def _set_one(self, i: int, value: float) -> float:
        if not _finite_real(value):
            raise CommandError(f"{JOINTS[i]} goal must be a finite number [rad], got {value!r}")
        return float(self._send_goals(np.array([i]), np.array([float(value)]))[0])

    def _send_goals(self, idx: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Round to whole encoder ticks inside the joint limits, write, return what was sent."""
        lo, hi, res = LOWER_RAD[idx], UPPER_RAD[idx], RESOLUTION_RAD[idx]
        q = np.clip(q, lo, hi)  # first: a huge finite goal would overflow q / res
        ticks = np.clip(np.round(q / res), np.ceil(lo / res - 1e-9), np.floor(hi / res + 1e-9))
        q = ticks * res
        if len(idx) >= len(ARM_JOINTS):  # the six arm joints come together (6 or 7 values)
            if tool_below(q[: len(ARM_JOINTS)], board_top_z_m() - BOARD_MARGIN_M):
                z = tool_lowest_z_m(q[: len(ARM_JOINTS)])
                raise CommandError(
                    f"set_positions: the goal puts the tool {(board_top_z_m() - z) * 1e3:.1f} mm below the board surface "
                    f"(accepted: at most {BOARD_MARGIN_M * 1e3:g} mm below); q_deg = {np.round(np.degrees(q[:6]), 1).tolist()}"
                )
        self._write_goals(idx, q)
        return q

    @staticmethod
    def _seconds(value: object, what: str, arg: str) -> float:
        if not _finite_real(value):
            raise CommandError(f"{what}: {arg} must be a finite number of seconds, got {value!r}")
        return float(value)

    @staticmethod
    def _validate(values: Sequence[float] | np.ndarray, what: str, arg: str) -> tuple[np.ndarray, np.ndarray]:
        try:
            v = np.asarray(values, dtype=float).reshape(-1)
        except (TypeError, ValueError, OverflowError) as e:  # OverflowError: an int past 1e308
            raise CommandError(f"{what}: {arg} must be numbers, got {values!r}") from e
        if v.size == len(ARM_JOINTS):
            idx = np.arange(6)
        elif v.size == len(JOINTS):
            idx = np.arange(7)
        else:
            raise CommandError(
                f"{what}: expected 6 values ({', '.join(ARM_JOINTS)}) or 7 (with gripper), got {v.size}"
            )
        bad = [JOINTS[i] for i, x in zip(idx, v) if not math.isfinite(x)]
        if bad:
            raise CommandError(f"{what}: {arg} is not finite for {', '.join(bad)}")
        return idx, v


def _finite_real(value: object) -> bool:
    """A real number (not a bool) that a float holds and that is finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int past 1e308
        return False


# --- registry -----------------------------------------------------------------------------
_BACKENDS: dict[str, Callable[..., Arm]] = {}
#: Per backend, the options that make it drive a given twin (besides ``twin=``).
_ON_TWIN: dict[str, dict[str, object]] = {}


def register_backend(
    name: str, *, on_twin: dict[str, object] | None = None
) -> Callable[[Callable[..., Arm]], Callable[..., Arm]]:
    """Class decorator: make an Arm implementation available as ``--backend name``;
    ``on_twin``: the options that, with ``twin=``, make it drive that twin (make_twin_arm)."""

    def deco(factory: Callable[..., Arm]) -> Callable[..., Arm]:
        _BACKENDS[name] = factory
        _ON_TWIN[name] = dict(on_twin or {})
        return factory

    return deco


def backend_names() -> list[str]:
    _load_builtin_backends()
    return sorted(_BACKENDS)


def make_arm(name: str, **kwargs: object) -> Arm:
    """Create the arm backend registered as ``name``; unknown names list the valid ones."""
    _load_builtin_backends()
    try:
        factory = _BACKENDS[name]
    except KeyError:
        raise BackendError(f"unknown arm backend {name!r}; available: {', '.join(sorted(_BACKENDS))}") from None
    return factory(**kwargs)


def make_twin_arm(name: str, twin: object, **kwargs: object) -> Arm:
    """The backend registered as ``name`` driving ``twin`` (the bus backend through a virtual
    bus served on it), so a camera on the same twin sees the world the arm moves."""
    _load_builtin_backends()
    if name not in _BACKENDS:
        make_arm(name)  # raises, listing the valid names
    return make_arm(name, twin=twin, **_ON_TWIN[name], **kwargs)


def _load_builtin_backends() -> None:
    from . import dynamixel, sim  # noqa: F401  (register "hw" and "sim")
