"""The arm's geoms as the clearance queries see them (planning/clearance.py): which geoms of
the model are its links, its hand and its gripper boards, found from the model's tree, and
each geom's shape as a box swept by a sphere or a disk."""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["PARTS", "arm_geoms", "geom_shapes"]

#: The arm's parts a query may ask about.
PARTS = ("links", "hand", "boards")
_COLLISION_GROUP, _VISUAL_GROUP = 3, 2


def arm_geoms(m: mujoco.MjModel) -> dict[str, list[int]]:
    """The arm's geoms by part, from the model's tree: boards are the collision geoms of bodies
    moved by a slide joint, the hand the collision geoms of the rest of the subtree holding the
    tcp site, links the collision and visual geoms of the rest of the arm."""
    hand_body = int(m.site_bodyid[m.site("tcp").id])
    arm_root = int(m.body("turntable").id)

    def ancestors(b: int) -> set[int]:
        out = {b}
        while b:
            b = int(m.body_parentid[b])
            out.add(b)
        return out

    parts: dict[str, list[int]] = {p: [] for p in PARTS}
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        up = ancestors(b)
        if arm_root not in up or m.geom_group[g] not in (_COLLISION_GROUP, _VISUAL_GROUP):
            continue
        slide = any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
                    for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))
        part = "boards" if slide else "hand" if hand_body in up else "links"
        if m.geom_group[g] == _COLLISION_GROUP or part == "links":
            parts[part].append(g)
    return parts


def geom_shapes(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each geom as a box's half-sizes (G, 3), swept by a sphere's radius (G,) and by a radius
    in its local x-y plane (G,): a box, capsule or cylinder exactly, anything else its
    bounding sphere."""
    lin, rnd, disk = np.zeros((m.ngeom, 3)), np.zeros(m.ngeom), np.zeros(m.ngeom)
    T = mujoco.mjtGeom
    for g in range(m.ngeom):
        t, s = m.geom_type[g], m.geom_size[g]
        if t == T.mjGEOM_BOX:
            lin[g] = s
        elif t == T.mjGEOM_CAPSULE:
            lin[g, 2], rnd[g] = s[1], s[0]
        elif t == T.mjGEOM_CYLINDER:
            lin[g, 2], disk[g] = s[1], s[0]
        else:
            rnd[g] = m.geom_rbound[g]
    return lin, rnd, disk
