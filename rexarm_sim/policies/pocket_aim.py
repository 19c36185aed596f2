"""Where to send a cube so that it drops into its pocket, learned from the misses.

A pocket leaves ~2 mm round a cube, and the arm's own error is a few mm, so a try can miss.
How it missed tells which way to go next, and how far only roughly:

* It lies flat (in the pocket but off its centre or yaw, or flat on top of a wall): the camera
  sees where it is, and the next try aims that much the other way (a fraction of it).
* It is tipped onto a wall (one edge up on the wall, its top some 4 mm higher than a flat
  cube's): its top face leans away from that wall, so the seen miss points away from it, and
  the next try moves that way. How far it was off does not show; the step is a search: the
  first is about the pocket's room, and each time the cube comes to rest on the opposite wall
  the step is halved (the aim is then between two tries that tipped opposite ways).

This is the only correction of a place into a pocket: the machine's landing correction learns
from plain places, where nothing but the arm moves the block (control/place_correction.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params_check import require_positive
from ..workcell import BLOCK_SIZE_M, POCKET_HEIGHT_M

__all__ = ["PocketAimParams", "PocketAim"]


@dataclass(frozen=True)
class PocketAimParams:
    """PocketAim's tunables."""

    #: A cube shows its top this close to a block side up when it lies flat [m] (in its pocket
    #: or flat on a wall's top, POCKET_HEIGHT_M higher); in between, it is tipped onto a wall.
    flat_tol_m: float = 0.0025
    #: After a flat miss the aim moves this fraction of the miss against it (the camera reads a
    #: centre to ~1 mm; the whole miss would chase that noise) ...
    gain: float = 0.7
    #: ... at most this far in one go [m]: more than the pocket's room round a cube.
    max_flat_step_m: float = 0.004
    #: After a tip onto a wall the aim moves this far away from that wall first [m]: the
    #: pocket's room round a cube ...
    first_step_m: float = 0.002
    #: ... halved each time the cube tips the other way, down to this [m] (the camera's ~0.5 mm
    #: on the top of a tipped cube).
    min_step_m: float = 0.0005
    #: The aim stays within this of the pocket's centre [m]: the arm's own misses are smaller
    #: (a 1 deg offset on every joint moves the hand ~8 mm at full reach, mostly along it).
    max_m: float = 0.006
    #: A cube seen further than this from the pocket's centre was dropped or knocked, not
    #: aimed wrong, and teaches nothing [m].
    max_miss_m: float = 0.012

    def __post_init__(self) -> None:
        require_positive(self, "flat_tol_m", "max_flat_step_m", "first_step_m", "min_step_m", "max_m", "max_miss_m")
        if not 0 < self.gain <= 1:
            raise ValueError(f"PocketAimParams.gain must be in (0, 1], got {self.gain!r}")


class PocketAim:
    """One pocket's aim: the offset [m] to add to its centre for the next try."""

    def __init__(self, params: PocketAimParams = PocketAimParams()) -> None:
        self.params = params
        self.offset = np.zeros(2)
        self.step_m = params.first_step_m
        self._last_tip: np.ndarray | None = None  # unit direction of the last tipped miss

    def tipped(self, top_z_m: float) -> bool:
        """Whether a cube whose top face is seen at this height rests tipped onto a wall."""
        dz = float(top_z_m) - BLOCK_SIZE_M
        tol = self.params.flat_tol_m
        return tol <= dz <= POCKET_HEIGHT_M - tol

    def missed(self, seen_top_m: np.ndarray, centre_xy_m: np.ndarray) -> None:
        """Learn from a try whose cube is seen (top-face centre, x y z [m]) off the pocket's centre."""
        p = self.params
        miss = np.asarray(seen_top_m, float)[:2] - np.asarray(centre_xy_m, float)[:2]
        n = float(np.hypot(*miss))
        if not np.isfinite(n) or n < 1e-4 or n > p.max_miss_m:
            return
        if self.tipped(float(seen_top_m[2])):
            u = miss / n
            if self._last_tip is not None and float(u @ self._last_tip) < 0:
                self.step_m = max(self.step_m / 2, p.min_step_m)  # tipped the other way: between the two
            self.offset = self.offset + self.step_m * u
            self._last_tip = u
        else:
            self.offset = self.offset - miss * min(p.gain, p.max_flat_step_m / n)
        r = float(np.hypot(*self.offset))
        if r > p.max_m:
            self.offset *= p.max_m / r
