"""What the state machine tells whoever watches a run: one object, every method a no-op here,
so a watcher overrides only what it needs (a recorder, a test's tripwire)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..perception.detect import Detection
    from .actions import PickPlace
    from .state_machine import Transition

__all__ = ["Observer"]


class Observer:
    """The state machine's events, in the order they happen."""

    def on_transition(self, transition: Transition) -> None:
        """A state change, logged with the backend's time and a reason."""

    def on_frames(self, frames: list) -> None:
        """The raw frames of a look, before detection."""

    def on_detections(self, t_s: float, seen: list[Detection]) -> None:
        """What a look detected, at t_s [s]."""

    def on_grasp(self, action: PickPlace) -> None:
        """The block of a pick-and-place is in the hand."""

    def on_slide_sample(self, t_s: float, xy_m: np.ndarray) -> None:
        """A sliding block's (x, y) [m] as the camera saw it at t_s [s]."""

    def on_step(self) -> None:
        """Before every trajectory sample and between states (a watcher may request an e-stop)."""
