"""The arm's horn offsets, learned from where the camera sees placed blocks land.

A horn mounted a little off its mark makes every joint angle the servo reports differ from the
link's true angle by a constant (plant.JointParams.offset_deg). The hand then misses where the
planner sent it by a few millimetres that change over the board, at the pick and at the place
alike; the block is gripped off its planned spot and lands off its target.

Each pick-and-place is a measurement of those offsets: the joint angles the servos reported at
the grasp and at the release, where the block stood before the pick, and where it landed.
Carried rigidly from the one to the other (centred on the closing axis by the boards, held
wherever it was along the boards and up the hand), the block lands where the forward
kinematics of the true angles put it. The offsets that explain the landings best, with a prior
that keeps them small while there are few landings, are a regularised least-squares fit
(Gauss-Newton on six unknowns). The controller then commands every joint less its offset
(arm/offset.py), so its planning stays in the links' true angles.

What the landings pin down are the combinations of offsets that move a block across the board;
those that only raise or tilt the hand are left to the prior (at zero), so the hand's height is
corrected less well than its place on the board.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics import fk
from ..params_check import require_counts, require_positive
from ..planning.grasps import CLAMP_CENTRE_X_M

__all__ = ["HornOffsetParams", "Landing", "HornOffsets"]

_N = 6  # arm joints


@dataclass(frozen=True)
class HornOffsetParams:
    """Tunables of the horn-offset fit.

    prior_deg: the prior's spread of each offset [deg]: horns lined up by eye sit within about
        a degree of their marks (models/rexarm/randomize.toml), a standard deviation of ~0.6.
    landing_sigma_m: spread of a landing about where the offsets put it [m]: the camera reads a
        centre to ~1 mm and a block settles ~1 mm off where it is let go.
    max_offset_deg: the largest offset believed [deg]; a fit beyond it is clipped: twice the
        degree of a horn lined up by eye.
    max_error_m: a landing further than this from where the nominal arm would have put it is a
        mishap (knocked, tipped, slid), not an offset: it is not kept [m]. A degree on every
        joint moves the hand about 8 mm.
    outlier_m: once ``settled`` landings are kept, one further than this from where the fitted
        offsets put it is a mishap too [m]: the fit explains offsets' landings to about
        landing_sigma_m, and one knocked block kept would bias every move after it.
    settled: landings kept before the fit is trusted to judge a new one.
    iterations: Gauss-Newton steps of each fit (the landing is nearly linear in the offsets).
    """

    prior_deg: float = 0.6
    landing_sigma_m: float = 0.0015
    max_offset_deg: float = 2.0
    max_error_m: float = 0.015
    outlier_m: float = 0.008
    settled: int = 4
    iterations: int = 4

    def __post_init__(self) -> None:
        require_positive(self, "prior_deg", "landing_sigma_m", "max_offset_deg", "max_error_m", "outlier_m")
        require_counts(self, "iterations", "settled")


@dataclass(frozen=True)
class Landing:
    """One pick-and-place as the servos and the camera saw it.

    q_grasp_rad, q_release_rad: the six arm joints the servos reported when the gripper closed
    on the block and when it opened (their own angles, before any offset correction);
    block_centre_m: the block's centre before the pick (world, as seen); commanded_xy_m: where
    the place was sent (world); seen_xy_m: where the camera saw it land.
    """

    q_grasp_rad: np.ndarray
    block_centre_m: np.ndarray
    q_release_rad: np.ndarray
    commanded_xy_m: np.ndarray
    seen_xy_m: np.ndarray


def predicted_xy(landing: Landing, offsets_rad: np.ndarray) -> np.ndarray:
    """Where the block lands if the true joint angles are the reported ones plus offsets."""
    Ta = fk(np.asarray(landing.q_grasp_rad, float) + offsets_rad)
    held = Ta[:3, :3].T @ (np.asarray(landing.block_centre_m, float) - Ta[:3, 3])
    held[0] = CLAMP_CENTRE_X_M  # the closing boards centre it across the hand
    Tb = fk(np.asarray(landing.q_release_rad, float) + offsets_rad)
    return (Tb[:3, :3] @ held + Tb[:3, 3])[:2]


class HornOffsets:
    """The landings seen so far and the offsets they imply (zero before the first)."""

    def __init__(self, params: HornOffsetParams = HornOffsetParams()) -> None:
        self.params = params
        self.landings: list[Landing] = []
        self.offsets_rad = np.zeros(_N)

    def __len__(self) -> int:
        return len(self.landings)

    def record(self, landing: Landing) -> bool:
        """Keep one landing and fit again; False (not kept) when it is too far off to be offsets:
        from the nominal arm's landing, or (once the fit has settled) from the fit's."""
        p = self.params
        seen = np.asarray(landing.seen_xy_m, float)[:2]
        e = seen - predicted_xy(landing, np.zeros(_N))
        if not np.all(np.isfinite(e)) or float(np.hypot(*e)) > p.max_error_m:
            return False
        miss = float(np.hypot(*(seen - predicted_xy(landing, self.offsets_rad))))
        if len(self.landings) >= p.settled and miss > p.outlier_m:
            return False
        self.landings.append(landing)
        self.offsets_rad = self._fit()
        return True

    def residuals(self) -> list[np.ndarray]:
        """Each kept landing's error that the current offsets do not explain (seen - predicted)."""
        return self.residuals_at(self.offsets_rad)

    def residuals_at(self, offsets_rad: np.ndarray) -> list[np.ndarray]:
        """Each kept landing's error under the given offsets (seen - predicted)."""
        return [np.asarray(l.seen_xy_m, float)[:2] - predicted_xy(l, offsets_rad) for l in self.landings]

    def _fit(self) -> np.ndarray:
        p = self.params
        w_prior = p.landing_sigma_m / math.radians(p.prior_deg)  # the prior, in landing units
        cap = math.radians(p.max_offset_deg)
        x = self.offsets_rad.copy()
        h = 1e-6
        for _ in range(p.iterations):
            r = np.concatenate(self.residuals_at(x))
            J = np.empty((len(r), _N))
            for j in range(_N):
                dx = np.zeros(_N)
                dx[j] = h
                J[:, j] = -(np.concatenate(self.residuals_at(x + dx)) - r) / h  # d(predicted)/d(offset)
            A = np.vstack([J, w_prior * np.eye(_N)])
            b = np.concatenate([r + J @ x, np.zeros(_N)])  # the linearised problem in x itself
            x = np.clip(np.linalg.lstsq(A, b, rcond=None)[0], -cap, cap)
        return x
