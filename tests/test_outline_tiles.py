"""The faces' samples and outlines found in one pass over a canvas are those found face by face
(the detector's steps on each face's image alone): the colour sample 2 px off the edges (the
whole face's when little is left), the outline's candidates, the opening, the depth face
standing in where little of the outline shows, the edge pixels in order and the point sums."""

import cv2
import numpy as np

from rexarm_sim.perception.tiles import FaceTiles, pack_rgb, unpack_rgb

_OPEN = np.ones((3, 3), np.uint8)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _alone(face, rgb, lit_p, rng):
    """The detector's per-face steps on one face's image: sample, candidates, outline."""
    core = cv2.erode(face, np.ones((5, 5), np.uint8))
    sample = cv2.mean(rgb, core if cv2.countNonZero(core) >= 9 else face)[:3]
    near = cv2.dilate(face, np.ones((7, 7), np.uint8))
    cand = np.flatnonzero(near)
    lit = (rng.random(cand.size) < lit_p).astype(np.uint8)
    rgb_face = np.zeros(face.shape, np.uint8)
    rgb_face.ravel()[cand] = lit
    rgb_face = cv2.morphologyEx(rgb_face, cv2.MORPH_OPEN, _OPEN)
    outlined = cv2.countNonZero(rgb_face) > 0.5 * cv2.countNonZero(face)
    pts = rgb_face if outlined else face
    inner = cv2.erode(pts, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    edge = cv2.findNonZero(cv2.subtract(pts, inner)).reshape(-1, 2)
    every = cv2.findNonZero(pts).reshape(-1, 2)
    return sample, cand, rgb.reshape(-1, 3)[cand], lit, (outlined, edge, (len(every), *every.sum(axis=0).tolist()))


def test_one_pass_finds_what_each_face_alone_does():
    rng = np.random.default_rng(5)
    faces, rgbs, want = [], [], []
    for k in range(12):
        fh, fw = rng.integers(2, 30, size=2)  # the face's box; two are too small for the eroded sample
        face = np.zeros((fh + 10, fw + 10), np.uint8)  # keeping 5 px round it
        face[5 : 5 + fh, 5 : 5 + fw] = 1
        face[5, 5] = 0 if k % 2 else 1  # not all rectangles
        rgb = rng.integers(0, 256, (*face.shape, 3), dtype=np.uint8)
        faces.append(face)
        rgbs.append(rgb)
        want.append(_alone(face, rgb, 0.9 if k % 3 else 0.3, rng))  # every third: the face stands in
    live = [k != 4 for k in range(12)]
    tiles = FaceTiles(faces, rgbs, np.ones((5, 5), np.uint8), 9, np.ones((7, 7), np.uint8))
    assert tiles.samples() == [w[0] for w in want]
    # (both kinds of sample: the eroded face's, and the whole one's for the smallest)
    assert {w[0] != cv2.mean(r, f)[:3] for w, r, f in zip(want, rgbs, faces)} == {True, False}
    tiles.outline_candidates(live)
    assert tiles.counts.tolist() == [len(w[1]) if a else 0 for w, a in zip(want, live)]
    kept = [w for w, a in zip(want, live) if a]
    np.testing.assert_array_equal(unpack_rgb(tiles.px), np.concatenate([w[2] for w in kept]))
    np.testing.assert_array_equal(tiles.px, pack_rgb(np.concatenate([w[2] for w in kept])))
    got = tiles.trace(np.concatenate([w[3] for w in kept]), [int(f.sum()) for f in faces])
    assert {w[4][0] for w in kept} == {True, False}
    for (o, e, s), w, a in zip(got, want, live):
        if a:
            assert o == w[4][0] and s == w[4][2]
            np.testing.assert_array_equal(e, w[4][1])
