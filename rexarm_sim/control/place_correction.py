"""Where the arm really puts a block, beyond what its horn offsets explain, learned from the
camera while a run goes on.

An arm that is not the model (sag, backlash, a block that settles) puts a block a few
millimetres from where it was sent, by an amount that changes slowly over the board. The
state machine first fits the arm's horn offsets to the landings (horn_offsets.py) and hands
this correction what they leave unexplained: each landing's residual (seen minus where the
fitted offsets put it), kept with where it was commanded. The next place is sent to the target
minus the residual expected there: a kernel-weighted mean of those seen near it, shrunk towards
zero while there are few of them. Errors too large to be a bias (a block knocked or tipped) are
not kept. ``record`` alone (seen minus commanded) serves a caller without the offsets' fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params_check import require_positive

__all__ = ["PlaceCorrectionParams", "PlaceCorrection"]


@dataclass(frozen=True)
class PlaceCorrectionParams:
    """Tunables of the landing-error correction.

    bandwidth_m: errors seen this far from a target weigh e^-1/2 as much as one seen on it: the
        bias of a ±1 deg horn offset changes by about a third over 0.1 m of reach.
    max_error_m: a landing further off than this is a mishap, not a bias (a 1 deg offset on
        every joint moves the hand about 8 mm).
    prior_weight: weight of a zero-error prior, in landings: one landing's error is half
        believed (the camera reads a centre to about 1 mm).
    max_step_m: the largest correction applied, so that no estimate sends the hand far from
        where the planner was asked to go.
    """

    bandwidth_m: float = 0.10
    max_error_m: float = 0.012
    prior_weight: float = 1.0
    max_step_m: float = 0.010

    def __post_init__(self) -> None:
        require_positive(self, "bandwidth_m", "max_error_m", "max_step_m")
        if not self.prior_weight >= 0:
            raise ValueError(f"PlaceCorrectionParams.prior_weight must be >= 0, got {self.prior_weight!r}")


class PlaceCorrection:
    """Landing errors seen so far, and the command that should land a block on a target."""

    def __init__(self, params: PlaceCorrectionParams = PlaceCorrectionParams()) -> None:
        self.params = params
        self._where: list[np.ndarray] = []  # commanded (x, y) [m]
        self._error: list[np.ndarray] = []  # seen - commanded (x, y) [m]

    def __len__(self) -> int:
        return len(self._error)

    def record(self, commanded_xy: np.ndarray, seen_xy: np.ndarray) -> bool:
        """Keep one landing; False (not kept) when it is too far off to be a bias."""
        c, s = np.asarray(commanded_xy, float)[:2], np.asarray(seen_xy, float)[:2]
        e = s - c
        if not np.all(np.isfinite(e)) or float(np.hypot(*e)) > self.params.max_error_m:
            return False
        self._where.append(c)
        self._error.append(e)
        return True

    def replace(self, commanded_xy: list[np.ndarray], errors_xy: list[np.ndarray]) -> None:
        """Forget what was kept and keep these errors instead (each where it was commanded): the
        landings' errors once a model (the horn offsets) has explained part of them."""
        self._where, self._error = [], []
        for c, e in zip(commanded_xy, errors_xy):
            self.record(c, np.asarray(c, float)[:2] + e)

    def expected_error(self, target_xy: np.ndarray) -> np.ndarray:
        """The landing error expected at target (x, y) [m]; zero before any landing."""
        if not self._error:
            return np.zeros(2)
        p = self.params
        t = np.asarray(target_xy, float)[:2]
        d2 = np.sum((np.array(self._where) - t) ** 2, axis=1)
        w = np.exp(-0.5 * d2 / p.bandwidth_m**2)
        e = (w[:, None] * np.array(self._error)).sum(axis=0) / (w.sum() + p.prior_weight)
        n = float(np.hypot(*e))
        return e * (p.max_step_m / n) if n > p.max_step_m else e

    def command_for(self, target_xy: np.ndarray) -> np.ndarray:
        """Where to send a block so that it lands on target (x, y) [m]."""
        t = np.asarray(target_xy, float)[:2]
        return t - self.expected_error(t)
