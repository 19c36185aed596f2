"""Frames and the Camera interface every consumer uses, plus the camera backend registry."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import BackendError, PerceptionError

__all__ = ["Frame", "Camera", "FRAME_SHAPE", "DEPTH_INVALID", "register_camera", "make_camera", "camera_names", "check_frame"]

#: (rows, cols) of both Kinect v1 streams.
FRAME_SHAPE = (480, 640)
#: Raw depth value meaning "no data" (11-bit all ones).
DEPTH_INVALID = 2047


def check_frame(rgb: np.ndarray, depth_raw: np.ndarray) -> None:
    """Raise PerceptionError unless rgb is (480, 640, 3) uint8 and depth (480, 640) uint16 11-bit."""
    h, w = FRAME_SHAPE
    if not isinstance(rgb, np.ndarray) or rgb.shape != (h, w, 3) or rgb.dtype != np.uint8:
        got = f"{rgb.shape} {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        raise PerceptionError(f"RGB frame must be ({h}, {w}, 3) uint8, got {got}")
    if not isinstance(depth_raw, np.ndarray) or depth_raw.shape != (h, w) or depth_raw.dtype != np.uint16:
        got = f"{depth_raw.shape} {depth_raw.dtype}" if isinstance(depth_raw, np.ndarray) else type(depth_raw).__name__
        raise PerceptionError(f"depth frame must be ({h}, {w}) uint16 raw 11-bit values, got {got}")
    if int(depth_raw.max(initial=0)) > DEPTH_INVALID:
        raise PerceptionError(f"depth frame holds values above {DEPTH_INVALID}: not raw 11-bit Kinect data")


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame: RGB (480, 640, 3) uint8, raw depth (480, 640) uint16 (2047 = no data),
    and the backend clock's time [s]. Validated on construction."""

    rgb: np.ndarray
    depth_raw: np.ndarray
    t_s: float

    def __post_init__(self) -> None:
        check_frame(self.rgb, self.depth_raw)

    @property
    def valid_depth_fraction(self) -> float:
        return np.count_nonzero(self.depth_raw != DEPTH_INVALID) / self.depth_raw.size


class Camera(ABC):
    """A source of Frames. A context manager; close() releases the device."""

    backend: str = "?"

    @abstractmethod
    def grab(self) -> Frame:
        """The next frame."""

    def describe(self) -> str:
        return self.backend

    def close(self) -> None:
        """Release the device. Safe to call twice."""

    def __enter__(self) -> Camera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_CAMERAS: dict[str, Callable[..., Camera]] = {}


def register_camera(name: str) -> Callable[[Callable[..., Camera]], Callable[..., Camera]]:
    def deco(factory: Callable[..., Camera]) -> Callable[..., Camera]:
        _CAMERAS[name] = factory
        return factory

    return deco


def _load_builtin() -> None:
    from . import freenect, replay, sim  # noqa: F401  (register "kinect", "replay", "sim")


def camera_names() -> list[str]:
    _load_builtin()
    return sorted(_CAMERAS)


def make_camera(name: str, **kwargs: object) -> Camera:
    """Create the camera backend registered as ``name``; unknown names list the valid ones."""
    _load_builtin()
    try:
        factory = _CAMERAS[name]
    except KeyError:
        raise BackendError(f"unknown camera backend {name!r}; available: {', '.join(sorted(_CAMERAS))}") from None
    return factory(**kwargs)
