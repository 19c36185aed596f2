"""Fixture geometry for the twin: each wacky pick n' place pocket as four low static walls.

Use as ``Twin(blocks=..., extras=[fixture_extras(start.fixtures)])``. The walls collide with
blocks and the arm like the board does (contype 1, conaffinity 3, scene.xml's world class) and
are visible to the camera (group 0). Sizes: workcell.POCKET_* [interpretation].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco

from ..twin import Twin
from ..workcell import BLOCK_SIZE_M, POCKET_CLEARANCE_M, POCKET_HEIGHT_M, POCKET_WALL_M
from .types import Fixture, StartState

__all__ = ["fixture_extras", "build_twin", "POCKET_RGBA"]

#: Pocket colour: a mid grey, unlike any block colour or the white board [interpretation].
POCKET_RGBA = (0.45, 0.45, 0.48, 1.0)


def fixture_extras(fixtures: Sequence[Fixture]) -> Callable[[mujoco.MjSpec], None]:
    """A Twin ``extras`` callable adding one static pocket body per fixture, named after it."""
    fixtures = tuple(fixtures)

    def add(spec: mujoco.MjSpec) -> None:
        inner = BLOCK_SIZE_M / 2 + POCKET_CLEARANCE_M  # half the opening
        mid = inner + POCKET_WALL_M / 2  # wall centre line
        half_len = inner + POCKET_WALL_M  # walls meet at the corners
        h = POCKET_HEIGHT_M / 2
        for f in fixtures:
            body = spec.worldbody.add_body(name=f"fixture_{f.name}", pos=[f.x_m, f.y_m, 0.0])
            body.quat = [math.cos(f.yaw_rad / 2), 0.0, 0.0, math.sin(f.yaw_rad / 2)]
            walls = (
                ((mid, 0.0), (POCKET_WALL_M / 2, half_len)),
                ((-mid, 0.0), (POCKET_WALL_M / 2, half_len)),
                ((0.0, mid), (half_len, POCKET_WALL_M / 2)),
                ((0.0, -mid), (half_len, POCKET_WALL_M / 2)),
            )
            for i, ((x, y), (sx, sy)) in enumerate(walls):
                body.add_geom(
                    name=f"fixture_{f.name}_wall{i}",
                    type=mujoco.mjtGeom.mjGEOM_BOX,
                    pos=[x, y, h],
                    size=[sx, sy, h],
                    rgba=list(POCKET_RGBA),
                    contype=1,
                    conaffinity=3,
                    condim=3,
                    friction=[0.5, 0.005, 0.0001],
                )

    return add


def build_twin(start: StartState, **kwargs: object) -> Twin:
    """The twin of a run's start: the layout's blocks (block0, block1, ... in layout order) and
    the fixtures' pockets; ``kwargs`` go to Twin (scene, pillars, extras, ...)."""
    extras = list(kwargs.pop("extras", ()))  # type: ignore[call-overload]
    if start.fixtures:
        extras.append(fixture_extras(start.fixtures))
    return Twin(blocks=start.layout.twin_blocks(), extras=extras, **kwargs)  # type: ignore[arg-type]
