"""The faces' outlines traced in one pass over a canvas are those traced face by face: the
opening, the depth face standing in where little of the outline shows, the edge pixels in
order and the point sums."""

import cv2
import numpy as np

from rexarm_sim.perception.tiles import OutlineTiles

_OPEN = np.ones((3, 3), np.uint8)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _alone(shape, cand, lit, face, n_face):
    """The detector's per-face steps on one box."""
    rgb_face = np.zeros(shape, np.uint8)
    rgb_face.ravel()[cand] = lit
    rgb_face = cv2.morphologyEx(rgb_face, cv2.MORPH_OPEN, _OPEN)
    outlined = cv2.countNonZero(rgb_face) > 0.5 * n_face
    pts = rgb_face if outlined else face
    edge = cv2.findNonZero(cv2.subtract(pts, cv2.erode(pts, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)))
    every = cv2.findNonZero(pts).reshape(-1, 2)
    return outlined, edge.reshape(-1, 2), (len(every), *every.sum(axis=0).tolist())


def test_one_pass_traces_what_each_face_alone_does():
    rng = np.random.default_rng(5)
    shapes, cands, lits, faces, n_faces, nears, rgbs = [], [], [], [], [], [], []
    for k in range(12):
        h, w = rng.integers(12, 40, size=2)
        near = np.zeros((h, w), np.uint8)
        near[2 : h - 2, 2 : w - 2] = 1  # the near face keeps 2 px off the box's edges
        face = np.zeros((h, w), np.uint8)
        face[5 : h - 5, 4 : w - 4] = 1
        cand = np.flatnonzero(near)
        keep = 0.9 if k % 3 else 0.3  # every third shows little of its outline: the face stands in
        lit = (rng.random(cand.size) < keep).astype(np.uint8)
        shapes.append((int(h), int(w)))
        nears.append(near)
        rgbs.append(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
        cands.append(cand)
        lits.append(lit)
        faces.append(face)
        n_faces.append(int(face.sum()))
    tiles = OutlineTiles(nears, rgbs)
    assert tiles.counts.tolist() == [len(c) for c in cands]
    np.testing.assert_array_equal(tiles.px, np.concatenate([r.reshape(-1, 3)[c] for r, c in zip(rgbs, cands)]))
    got = tiles.trace(np.concatenate(lits), faces, n_faces)
    want = [_alone(*a) for a in zip(shapes, cands, lits, faces, n_faces)]
    assert {o for o, _, _ in want} == {True, False}
    for (o, e, s), (wo, we, ws) in zip(got, want):
        assert o == wo and s == ws
        np.testing.assert_array_equal(e, we)
